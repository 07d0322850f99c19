//! A child run of the binary reaped with `wait4`, for its own peak RSS.

use std::ffi::OsStr;
use std::io::Read;
use std::process::{Command, Stdio};
use std::time::Instant;

const BIN: &str = env!("CARGO_BIN_EXE_asperity");

/// What a child run of the binary did.
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    /// Peak resident set of the child, KiB (`ru_maxrss`).
    pub max_rss_kib: i64,
    pub seconds: f64,
}

/// Runs the binary with `args` and `env` (the budget variables removed
/// first), reaping it with `wait4` for its own peak RSS.
pub fn run(args: &[&OsStr], env: &[(&str, &str)]) -> Run {
    let mut cmd = Command::new(BIN);
    cmd.env_remove(asperity::budget::MEMORY_LIMIT_VAR)
        .env_remove(asperity::budget::WORK_LIMIT_VAR)
        .env("LP_NUM_THREADS", "2")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let start = Instant::now();
    // Reaped by wait4 below, which std's wait cannot replace (no rusage).
    #[allow(clippy::zombie_processes)]
    let mut child = cmd.spawn().expect("the binary starts");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        out.read_to_string(&mut s).unwrap();
        s
    });
    let mut stderr = String::new();
    err.read_to_string(&mut stderr).unwrap();
    let stdout = reader.join().unwrap();
    let mut status = 0;
    // SAFETY: a zeroed rusage is a valid out-parameter; the pid is our
    // child's, reaped here once (Child's drop does not wait).
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as libc::pid_t, "wait4 failed");
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    Run {
        code,
        stdout,
        stderr,
        max_rss_kib: usage.ru_maxrss,
        seconds: start.elapsed().as_secs_f64(),
    }
}
