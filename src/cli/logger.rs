//! The stderr logger the binary installs first, at `ASPERITY_LOG`'s level.

use super::progress::PROGRESS_OFF;

/// The CLI's logger: the library's `log` records on stderr. `ASPERITY_LOG`
/// (off, error, warn, info, debug, trace; default warn) sets the level.
struct StderrLogger {
    level: log::LevelFilter,
}

impl log::Log for StderrLogger {
    fn enabled(&self, meta: &log::Metadata<'_>) -> bool {
        meta.level() <= self.level
    }

    fn log(&self, record: &log::Record<'_>) {
        use std::io::Write as _;
        if !self.enabled(record.metadata()) {
            return;
        }
        // Best effort: a closed stderr is no error.
        let mut err = std::io::stderr().lock();
        let level = match record.level() {
            log::Level::Error => "error",
            log::Level::Warn => "warning",
            log::Level::Info => "info",
            log::Level::Debug => "debug",
            log::Level::Trace => "trace",
        };
        let _ = writeln!(err, "{level}: {}", record.args());
    }

    fn flush(&self) {}
}

/// Installs [`StderrLogger`] at `ASPERITY_LOG`'s level.
pub fn install_logger() {
    let text = std::env::var("ASPERITY_LOG").unwrap_or_default();
    let level = match text.trim().parse::<log::LevelFilter>() {
        Ok(level) => level,
        Err(_) if text.trim().is_empty() => log::LevelFilter::Warn,
        Err(_) => {
            eprintln!(
                "warning: ASPERITY_LOG={text}: not a level (off, error, warn, info, debug, trace); using warn"
            );
            log::LevelFilter::Warn
        }
    };
    PROGRESS_OFF.store(
        level == log::LevelFilter::Off,
        std::sync::atomic::Ordering::Relaxed,
    );
    if log::set_logger(Box::leak(Box::new(StderrLogger { level }))).is_ok() {
        log::set_max_level(level);
    }
}
