//! Link Debian's static glslang and SPIRV-Tools behind shaderc.
//!
//! Debian 12's `libshaderc_combined.a` is not really combined: it lacks
//! glslang and SPIRV-Tools. shaderc-sys (feature `prefer-static-linking`)
//! links that archive; the libraries it needs are appended here, after every
//! crate's own libraries, in one group so their order does not matter.
//! `scripts/setup.sh` installs `libshaderc-dev`, `glslang-dev` and
//! `spirv-tools`, which provide these archives.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=ASPERITY_GLSLANG_LIB_DIR");
    let dir = std::env::var("ASPERITY_GLSLANG_LIB_DIR")
        .unwrap_or_else(|_| "/usr/lib/x86_64-linux-gnu".to_string());
    println!("cargo:rustc-link-search=native={dir}");
    let libs = [
        "glslang",
        "MachineIndependent",
        "GenericCodeGen",
        "OSDependent",
        "OGLCompiler",
        "HLSL",
        "SPIRV",
        "glslang-default-resource-limits",
        "SPIRV-Tools-opt",
        "SPIRV-Tools",
    ];
    let mut group = String::from("-Wl,--start-group");
    for lib in libs {
        let path = format!("{dir}/lib{lib}.a");
        if std::path::Path::new(&path).exists() {
            group.push(',');
            group.push_str(&path);
        }
    }
    group.push_str(",--end-group");
    println!("cargo:rustc-link-arg={group}");
    println!("cargo:rustc-link-arg=-lstdc++");
}
