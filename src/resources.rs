//! The memory and work budgets the environment allows a command: the
//! memory budget is `ASPERITY_MEMORY_LIMIT` (bytes, or with a `K`, `M`,
//! `G` or `T` suffix, powers of 1024) or, by default, half of the
//! machine's physical memory (`MemTotal` of `/proc/meminfo`; 8 GiB where it
//! cannot be read); the work budget is `ASPERITY_WORK_LIMIT` (seconds of
//! estimated precompute, default [`DEFAULT_WORK_SECONDS`]).
//!
//! `budget` estimates a command against them from what its scene says;
//! work that happens while a scene is read (a glTF mesh's import) checks
//! its own estimate here first ([`Budget::check_step`]), before it
//! allocates.

use crate::error::UserFault;
use crate::io::show_bytes;
use std::path::{Path, PathBuf};

/// The environment variable that sets the memory budget.
pub const MEMORY_LIMIT_VAR: &str = "ASPERITY_MEMORY_LIMIT";
/// The environment variable that sets the work budget, in seconds.
pub const WORK_LIMIT_VAR: &str = "ASPERITY_WORK_LIMIT";
/// The default work budget: estimated seconds of map precompute (generators).
pub const DEFAULT_WORK_SECONDS: f64 = 120.0;
/// The memory budget where the machine's memory cannot be read.
pub const FALLBACK_MEMORY_BYTES: u64 = 8 << 30;

/// The limits a `budget::Estimate` is checked against.
#[derive(Clone, Debug, PartialEq)]
pub struct Budget {
    /// Bytes.
    pub memory_bytes: u64,
    /// Where the memory figure came from (for the refusal).
    pub memory_source: String,
    /// Seconds of estimated map precompute.
    pub work_seconds: f64,
}

/// Why a command was refused, or a budget could not be read.
#[derive(Debug, thiserror::Error)]
pub enum BudgetError {
    /// The estimate exceeds the memory budget.
    #[error(
        "{}: needs about {} of memory ({}), over the budget of {} ({})",
        .file.display(), show_bytes(*.bytes), .largest, show_bytes(*.limit), .source_
    )]
    Memory {
        /// The scene (or sweep) file.
        file: PathBuf,
        /// The estimate.
        bytes: u64,
        /// The budget.
        limit: u64,
        /// Where the budget came from.
        source_: String,
        /// The largest items, `what: size` joined by `; `.
        largest: String,
    },
    /// The estimated precompute exceeds the work budget.
    #[error(
        "{}: precomputing its maps would take about {:.0} s ({}), over the work budget of {:.0} s ({WORK_LIMIT_VAR}=SECONDS raises it)",
        .file.display(), .seconds, .largest, .limit
    )]
    Work {
        /// The scene file.
        file: PathBuf,
        /// The estimate, seconds.
        seconds: f64,
        /// The budget, seconds.
        limit: f64,
        /// The largest items, `what: seconds` joined by `; `.
        largest: String,
    },
    /// One step done while a scene is read exceeds the memory budget alone.
    #[error(
        "{what} needs about {} of memory at its peak, over the budget of {} ({})",
        show_bytes(*.bytes), show_bytes(*.limit), .source_
    )]
    Step {
        /// The step (`importing mesh 'm' of m.gltf: ...`).
        what: String,
        /// The step's estimated peak.
        bytes: u64,
        /// The budget.
        limit: u64,
        /// Where the budget came from.
        source_: String,
    },
    /// A budget variable that does not parse.
    #[error("{var}={value}: {expected}")]
    Variable {
        /// The variable.
        var: &'static str,
        /// Its value.
        value: String,
        /// What it should be.
        expected: &'static str,
    },
}

impl UserFault for BudgetError {
    fn is_user_error(&self) -> bool {
        true
    }
}

/// Parses a memory size: a whole number of bytes, or one with a `K`, `M`,
/// `G` or `T` suffix (powers of 1024; `KiB`, `MB`, ... are read alike).
pub fn parse_bytes(text: &str) -> Option<u64> {
    let t = text.trim();
    let digits = t.find(|c: char| !c.is_ascii_digit()).unwrap_or(t.len());
    let (number, unit) = t.split_at(digits);
    let number: u64 = number.parse().ok()?;
    let shift = match unit.trim().to_ascii_uppercase().as_str() {
        "" | "B" => 0,
        "K" | "KB" | "KIB" => 10,
        "M" | "MB" | "MIB" => 20,
        "G" | "GB" | "GIB" => 30,
        "T" | "TB" | "TIB" => 40,
        _ => return None,
    };
    number.checked_mul(1u64 << shift)
}

/// The most of `/proc/meminfo` read: 64 KiB, far more than its few dozen
/// lines. A pseudo-file, its stat size is 0, but
/// [`crate::io::read_input_text`] reads it to its end through the limit's
/// window all the same.
const MAX_MEMINFO_BYTES: u64 = 64 << 10;

/// The machine's physical memory (`MemTotal`), where `/proc/meminfo` says.
fn machine_memory() -> Option<u64> {
    let text = crate::io::read_input_text(Path::new("/proc/meminfo"), MAX_MEMINFO_BYTES).ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line
        .trim_start_matches("MemTotal:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    kib.checked_mul(1024)
}

impl Budget {
    /// The budget the environment sets: [`MEMORY_LIMIT_VAR`] and
    /// [`WORK_LIMIT_VAR`], else half the machine's memory and
    /// [`DEFAULT_WORK_SECONDS`]; a bad `ASPERITY_MAX_INPUT_BYTES`
    /// ([`crate::io::max_input_bytes`]) is refused here too.
    pub fn from_env() -> Result<Budget, BudgetError> {
        // Not a budget figure, but a limit variable read by every command
        // that reads a scene: refused here, before anything is read.
        if let Err(crate::io::InputFault::BadLimit(value)) = crate::io::max_input_bytes() {
            return Err(BudgetError::Variable {
                var: crate::io::MAX_INPUT_BYTES_VAR,
                value,
                expected: crate::io::MAX_INPUT_BYTES_EXPECTED,
            });
        }
        let (memory_bytes, memory_source) = match std::env::var(MEMORY_LIMIT_VAR) {
            Ok(v) => match parse_bytes(&v) {
                Some(b) if b > 0 => (b, format!("{MEMORY_LIMIT_VAR}={}", v.trim())),
                _ => {
                    return Err(BudgetError::Variable {
                        var: MEMORY_LIMIT_VAR,
                        value: v,
                        expected: "expected a positive size in bytes, or with a K, M, G or T suffix (e.g. 16G)",
                    });
                }
            },
            Err(_) => match machine_memory() {
                Some(m) => (
                    m / 2,
                    format!(
                        "half of this machine's {} of memory; {MEMORY_LIMIT_VAR}=SIZE, e.g. 64G, raises it",
                        show_bytes(m)
                    ),
                ),
                None => (
                    FALLBACK_MEMORY_BYTES,
                    format!(
                        "this machine's memory is unknown; {MEMORY_LIMIT_VAR}=SIZE, e.g. 64G, raises it"
                    ),
                ),
            },
        };
        let work_seconds = match std::env::var(WORK_LIMIT_VAR) {
            Ok(v) => match v.trim().parse::<f64>() {
                Ok(s) if s.is_finite() && s > 0.0 => s,
                _ => {
                    return Err(BudgetError::Variable {
                        var: WORK_LIMIT_VAR,
                        value: v,
                        expected: "expected a positive number of seconds",
                    });
                }
            },
            Err(_) => DEFAULT_WORK_SECONDS,
        };
        Ok(Budget {
            memory_bytes,
            memory_source,
            work_seconds,
        })
    }
}

impl Budget {
    /// Refuses one step estimated at `bytes` at its peak (`what` names it,
    /// as the refusal starts) when that alone exceeds the memory budget:
    /// for work done while a scene is read, before `budget`'s estimate of
    /// the whole command can run.
    pub fn check_step(&self, what: &str, bytes: u64) -> Result<(), BudgetError> {
        if bytes > self.memory_bytes {
            return Err(BudgetError::Step {
                what: what.to_string(),
                bytes,
                limit: self.memory_bytes,
                source_: self.memory_source.clone(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn the_machines_memory_is_read_from_proc_meminfo_through_the_input_layer() {
        // A pseudo-file of stat size 0: read to its end all the same.
        let total = machine_memory().expect("/proc/meminfo has MemTotal");
        assert!(total >= 1 << 20, "{total}");
    }

    #[test]
    fn a_step_over_the_memory_budget_is_refused_naming_it() {
        let budget = Budget {
            memory_bytes: 1 << 20,
            memory_source: "test".into(),
            work_seconds: 1.0,
        };
        let m = budget
            .check_step("importing mesh 'm'", 3 << 20)
            .unwrap_err()
            .to_string();
        assert_eq!(
            m,
            "importing mesh 'm' needs about 3 MiB of memory at its peak, over the budget of 1 MiB (test)"
        );
        assert!(budget.check_step("importing mesh 'm'", 1 << 20).is_ok());
    }

    #[test]
    fn sizes_parse_with_binary_suffixes_and_refuse_the_rest() {
        assert_eq!(parse_bytes("4096"), Some(4096));
        assert_eq!(parse_bytes("16G"), Some(16 << 30));
        assert_eq!(parse_bytes("512 MiB"), Some(512 << 20));
        assert_eq!(parse_bytes("2k"), Some(2048));
        assert_eq!(parse_bytes("1.5G"), None);
        assert_eq!(parse_bytes("-1"), None);
        assert_eq!(parse_bytes("20000000T"), None, "overflow");
        assert_eq!(show_bytes(1536), "1.500 KiB");
        assert_eq!(show_bytes(16 << 30), "16 GiB");
    }
}
