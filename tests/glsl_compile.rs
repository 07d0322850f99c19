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

/// The table build.rs embeds is the `glsl/` tree as it is on disk: every
/// file, byte for byte, and nothing else.
#[test]
fn the_embedded_glsl_tree_is_the_one_on_disk() {
    fn walk(root: &std::path::Path, dir: &std::path::Path, out: &mut Vec<(String, String)>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap();
                let rel: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                out.push((rel.join("/"), std::fs::read_to_string(&p).unwrap()));
            }
        }
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("glsl");
    let mut disk = Vec::new();
    walk(&root, &root, &mut disk);
    disk.sort();
    let embedded: Vec<(String, String)> = asperity::shader::embedded_sources()
        .iter()
        .map(|(p, t)| (p.to_string(), t.to_string()))
        .collect();
    let names = |v: &[(String, String)]| v.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(&embedded), names(&disk));
    for ((path, a), (_, b)) in embedded.iter().zip(&disk) {
        assert!(a == b, "{path}: the embedded copy differs from the file");
    }
    // Every entry is found by its path (the lookup is a binary search over
    // the table's order).
    for (path, text) in &embedded {
        assert_eq!(
            asperity::shader::embedded_source(path),
            Some(text.as_str()),
            "{path}"
        );
    }
}
