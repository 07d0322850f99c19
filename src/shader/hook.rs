//! A host's shading hook as the compiler sees it: GLSL text with the host's
//! file name, included where a fragment stage includes
//! `<host/hook.glsl>` ([`HOOK_INCLUDE`], from `glsl/common/hook.glsl`) when
//! the stage is compiled with [`HOOK_DEFINE`] set to the hook's
//! [`HookSource::define_value`] (its content hash, so the SPIR-V caches,
//! in memory and on disk, key on the hook's text and file name). The hook
//! is registered with the compiler first ([`crate::shader::ShaderCompiler::register_hook`]);
//! without the define `<host/hook.glsl>` is [`DEFAULT_HOOK`], asperity's
//! BRDF as a hook. shaderc names the host's file in its diagnostics, with
//! the host file's own line numbers ([`hook_error_line`]).

use crate::io::ContentHash;

/// The include path a stage names for the host's hook.
pub const HOOK_INCLUDE: &str = "host/hook.glsl";

/// The define that selects a registered hook (its value: the hook's
/// [`HookSource::define_value`]).
pub const HOOK_DEFINE: &str = "ASP_HOST_HOOK";

/// What [`HOOK_INCLUDE`] names without a hook: asperity's own BRDF.
pub const DEFAULT_HOOK: &str = "host/brdf.glsl";

/// A hook's text and the file name its messages name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HookSource {
    /// The host's file name (only for messages: nothing is read from it).
    pub file: String,
    /// The GLSL text.
    pub text: String,
}

impl HookSource {
    /// The hook's content key: SHA-256 (first 64 bits) of its file name and
    /// text.
    pub fn key(&self) -> u64 {
        let mut h = ContentHash::new();
        h.write(b"asperity host shading hook 1\0");
        h.write(&(self.file.len() as u64).to_le_bytes());
        h.write(self.file.as_bytes());
        h.write(self.text.as_bytes());
        h.finish().0
    }

    /// The value of [`HOOK_DEFINE`] that selects this hook
    /// ([`define_value`] of its key).
    pub fn define_value(&self) -> String {
        define_value(self.key())
    }
}

/// The value of [`HOOK_DEFINE`] for a hook's key: `h` and 16 hex digits
/// (an identifier: the preprocessor lexes a define's value, and digits
/// followed by letters are a malformed number).
pub fn define_value(key: u64) -> String {
    format!("h{key:016x}")
}

/// The first error shaderc reported in the hook's own file, as one line
/// `FILE:LINE: error: ...`; `None` when no diagnostic names the file.
pub fn hook_error_line(message: &str, file: &str) -> Option<String> {
    message.lines().find_map(|line| {
        let rest = line.trim().strip_prefix(file)?.strip_prefix(':')?;
        let (number, tail) = rest.split_once(':')?;
        number.trim().parse::<u32>().ok()?;
        Some(format!("{file}:{}:{}", number.trim(), tail.trim_end()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hooks_error_line_is_the_first_in_its_file() {
        let msg = "pom/main.frag:12: warning: x\nengine/gbuffer.glsl:7: error: 'nope' : undeclared identifier\nengine/gbuffer.glsl:9: error: later\n2 errors generated.";
        assert_eq!(
            hook_error_line(msg, "engine/gbuffer.glsl").as_deref(),
            Some("engine/gbuffer.glsl:7: error: 'nope' : undeclared identifier")
        );
        assert_eq!(hook_error_line(msg, "other.glsl"), None);
    }

    #[test]
    fn the_key_follows_the_text_and_the_file_name() {
        let a = HookSource {
            file: "a.glsl".into(),
            text: "void asp_host_shade(AspSurface s) {}".into(),
        };
        let b = HookSource {
            text: format!("{} ", a.text),
            ..a.clone()
        };
        let c = HookSource {
            file: "c.glsl".into(),
            ..a.clone()
        };
        assert_ne!(a.key(), b.key());
        assert_ne!(a.key(), c.key());
        assert_eq!(a.define_value().len(), 17);
    }
}
