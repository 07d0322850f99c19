//! Validation-layer messages, counted per instance.
//!
//! The debug-utils messenger receives a pointer to this instance's own
//! [`ValidationCounters`] as `user_data`, so two contexts in one process (or
//! parallel tests) never see each other's messages.

use ash::vk;
use std::ffi::CStr;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU32, Ordering};

/// What the validation layer said to one instance.
#[derive(Default)]
pub(crate) struct ValidationCounters {
    errors: AtomicU32,
    warnings: AtomicU32,
    messages: Mutex<Vec<String>>,
}

/// A snapshot of the validation messages seen so far.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ValidationReport {
    /// Error-severity messages received, all of them (not capped like `messages`).
    pub errors: u32,
    /// Warning-severity messages received, all of them.
    pub warnings: u32,
    /// The first messages (errors and warnings), for the failure report.
    pub messages: Vec<String>,
}

impl ValidationCounters {
    pub(crate) fn report(&self) -> ValidationReport {
        ValidationReport {
            errors: self.errors.load(Ordering::SeqCst),
            warnings: self.warnings.load(Ordering::SeqCst),
            messages: self.messages.lock().map(|m| m.clone()).unwrap_or_default(),
        }
    }
}

/// Keeps at most this many messages: the counters carry the totals.
const MAX_KEPT: usize = 32;

/// The `log` target of the validation layer's messages: errors at `Error`,
/// warnings at `Info`. Each is counted whatever the logger does with it.
pub const VALIDATION_TARGET: &str = "asperity::validation";

/// # Safety
/// Called by the validation layer with `user_data` pointing at the
/// [`ValidationCounters`] registered with the messenger, which outlives it.
pub(crate) unsafe extern "system" fn messenger_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut std::ffi::c_void,
) -> vk::Bool32 {
    if user_data.is_null() || data.is_null() {
        return vk::FALSE;
    }
    // SAFETY: see the function's contract.
    let counters = unsafe { &*(user_data as *const ValidationCounters) };
    let message = unsafe {
        let p = (*data).p_message;
        if p.is_null() {
            String::new()
        } else {
            CStr::from_ptr(p).to_string_lossy().into_owned()
        }
    };
    let kind = if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        counters.errors.fetch_add(1, Ordering::SeqCst);
        log::error!(target: VALIDATION_TARGET, "validation layer: {message}");
        "error"
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
        counters.warnings.fetch_add(1, Ordering::SeqCst);
        // At info: the CLI (default level warn) stays quiet about
        // warnings, as before; errors fail the command anyway.
        log::info!(target: VALIDATION_TARGET, "validation layer: {message}");
        "warning"
    } else {
        return vk::FALSE;
    };
    if let Ok(mut kept) = counters.messages.lock()
        && kept.len() < MAX_KEPT
    {
        kept.push(format!("{kind}: {message}"));
    }
    vk::FALSE
}
