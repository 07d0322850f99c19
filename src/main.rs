//! The asperity command line: a thin shell over the library. This file
//! parses the arguments and hands each command to its module under
//! `src/cli/`; what the commands share is `cli::common`.
//!
//! Exit codes: 0 success, 2 bad input (scene, flag, file), 1 internal failure.

mod cli;

use clap::Parser;
use cli::args::{Cli, Command};
use cli::common::UserError;
use std::process::ExitCode;

/// Runs the parsed command.
fn run(cli: &Cli) -> anyhow::Result<()> {
    cli::cache::remove_stale_temps(&cli.command);
    match &cli.command {
        Command::View(args) => cli::view::run(cli, args),
        Command::Cache { command } => cli::cache::run(command),
        Command::Reference(args) => cli::reference::run(args),
        Command::Accuracy(args) => cli::accuracy::run(cli, args),
        Command::Render(args) => cli::render::run(cli, args),
        Command::Gallery(args) => cli::gallery::run(cli, args),
        Command::Profile(args) => cli::profile::run(args),
        Command::Bench(args) => cli::bench::run(cli, args),
        Command::Report(args) => cli::report::run(args),
        Command::Vdm { command } => cli::vdm::run(command),
        Command::Techniques { json } => cli::techniques::run(*json),
        Command::Info { json } => cli::info::run(cli, *json),
        Command::Selftest(args) => cli::selftest::run(cli, args),
    }
}

/// Rust starts a binary with SIGPIPE ignored, so a write to a closed pipe
/// (`asperity cache info | head -1`) returns EPIPE and `println!` panics
/// with "Broken pipe". A command-line tool ends quietly there instead, as
/// the shell's own tools do: the default action, which ends the process.
/// Files are written atomically (temporary file, then rename), so ending
/// mid-write never leaves a partial output.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first in main, before any thread starts; SIG_DFL is
    // a valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    restore_sigpipe();
    cli::logger::install_logger();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => {
            // --help and --version print in full.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line, as every other bad input: clap's first line (the
            // error itself), without its usage and tips.
            let text = e.to_string();
            let line = text
                .lines()
                .map(str::trim)
                .find(|l| !l.is_empty())
                .unwrap_or("error: bad arguments");
            if line.starts_with("error:") {
                eprintln!("{line}");
            } else {
                eprintln!("error: {line}");
            }
            return ExitCode::from(2);
        }
    };
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.downcast_ref::<UserError>().is_some() {
                // One line, whatever a library message holds (with the
                // context added on the way out, if any).
                let text = format!("{e:#}");
                let parts: Vec<&str> = text
                    .lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty())
                    .collect();
                eprintln!("error: {}", parts.join("; "));
                ExitCode::from(2)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}
