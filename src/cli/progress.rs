//! The CLI's progress reporter: indicatif bars on stderr for the library's
//! [`asperity::io::Progress`] calls.

/// `ASPERITY_LOG=off`: no progress bars or progress notes either.
pub static PROGRESS_OFF: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The CLI's [`asperity::io::Progress`]: one indicatif bar per stage on
/// stderr, with the steps done, elapsed time and ETA, drawn only when
/// stderr is a terminal (indicatif's `ProgressDrawTarget::stderr()` hides
/// itself otherwise, so tests and CI logs get no bar); notes are lines on
/// stderr either way.
struct BarProgress {
    bar: std::sync::Mutex<Option<indicatif::ProgressBar>>,
}

impl BarProgress {
    fn finish(&self) {
        if let Ok(mut b) = self.bar.lock()
            && let Some(bar) = b.take()
        {
            bar.finish_and_clear();
        }
    }
}

impl asperity::io::Progress for BarProgress {
    fn stage(&self, name: &str, total: u64, unit: &str) {
        use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
        self.finish();
        let bar = if total > 0 {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            // Short enough for an 80-column terminal.
            let template = format!("{{msg}} [{{bar:20}}] {{pos}}/{{len}} {unit}, ETA {{eta}}");
            if let Ok(style) = ProgressStyle::with_template(&template) {
                bar.set_style(style.progress_chars("#>."));
            }
            bar
        } else {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template("{spinner} {msg}, {elapsed} elapsed") {
                bar.set_style(style);
            }
            bar.enable_steady_tick(std::time::Duration::from_millis(200));
            bar
        };
        bar.set_message(name.to_string());
        if let Ok(mut b) = self.bar.lock() {
            *b = Some(bar);
        }
    }

    fn advance(&self, done: u64) {
        if let Ok(b) = self.bar.lock()
            && let Some(bar) = b.as_ref()
            && done > bar.position()
        {
            bar.set_position(done);
        }
    }

    fn note(&self, line: &str) {
        match self.bar.lock().ok().as_deref().and_then(Option::as_ref) {
            Some(bar) if !bar.is_hidden() => bar.println(line),
            _ => eprintln!("{line}"),
        }
    }
}

impl Drop for BarProgress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// The progress sink of a command: bars on stderr (see [`BarProgress`]),
/// none with `ASPERITY_LOG=off`.
pub fn cli_progress() -> asperity::io::ProgressSink {
    if PROGRESS_OFF.load(std::sync::atomic::Ordering::Relaxed) {
        return None;
    }
    Some(std::sync::Arc::new(BarProgress {
        bar: std::sync::Mutex::new(None),
    }))
}
