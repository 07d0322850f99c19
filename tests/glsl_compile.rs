//! Every GLSL file under glsl/ compiles with the shaderc this build links
//! (Debian's glslang is newer than its shaderc, so this is checked, not assumed).

mod support;

#[test]
fn every_glsl_file_compiles() {
    let sc = support::shaders();
    let files = sc.list_sources();
    assert!(files.len() >= 4, "found only {files:?}");
    let mut failures = Vec::new();
    for f in &files {
        let result = if f.ends_with(".glsl") {
            sc.check_include(f)
        } else {
            sc.compile("glsl-check", f, &[]).map(|_| ())
        };
        if let Err(e) = result {
            failures.push(format!("{f}: {e}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
