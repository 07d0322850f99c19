//! The constants the Rust side and the GLSL each spell out for themselves
//! agree, read from the shader sources under `glsl/` (no device needed):
//!
//! - the analysis status codes: `metrics::geometry::status` against
//!   `ASP_STATUS_*` (`glsl/common/outputs.glsl`);
//! - the draw modes: `render::plan::DrawMode::shader_id` against
//!   `ASP_DRAW_*` and the outside pipeline's constant `ASP_RELIEF_MODE`
//!   (`glsl/common/relief.glsl`);
//! - the GPU surface kinds: `scene::surface::GPU_*` against
//!   `ASP_SURFACE_*` (`glsl/common/surface.glsl`);
//! - the address modes: `surface::AddressMode::shader_id` against
//!   `ASP_ADDRESS_*` (`glsl/common/height.glsl`);
//! - the light set: `lighting::MAX_LIGHTS` and `scene::desc::MAX_LIGHTS`
//!   against `ASP_MAX_LIGHTS` and the shaders' `lights[]` array, and
//!   `lighting::POINT_D_MIN` against `ASP_POINT_D_MIN`
//!   (`glsl/common/lighting.glsl`);
//! - the binding model: every `layout(set, binding)` the technique shaders
//!   declare against `render::pipelines::shared_set_layouts` (both ways,
//!   with the descriptor kind), the height, normal and albedo maps' slots
//!   (`HEIGHT_BINDING`, `derived::bindings`, `ALBEDO_BINDING`) against
//!   `glsl/common/bindings.glsl`, and each derived map kind's slots against
//!   the textures its techniques' own shaders declare;
//! - the tessellation technique: its `mode` words against `ASP_MODE_*`, its
//!   uniform tunables' slots against their `ASP_<NAME>` slot defines, and
//!   `surface::tess_bound::LEVELS` against `ASP_BOUND_LEVELS`
//!   (`glsl/tess-displacement/main.tesc`);
//! - the cone map's `surface::cone_map::C_MAX` against `ASP_CONE_C_MAX`, and
//!   the VDM table's `surface::vdm::MAX_K` against `ASP_VDM_MAX_GROUPS`
//!   vec4 groups (`glsl/vdm/main.frag`);
//! - loop bounds: a tunable a shader reads as
//!   `clamp(int(asp_tunable(slot)), lo, ASP_BOUND)` has `lo..=ASP_BOUND` as
//!   its declared range, so no value the scene accepts is silently capped.
//!
//! Each failure names the GLSL file and define, the Rust item, and both
//! values.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use asperity::gpu::BindingKind;
use asperity::lighting;
use asperity::metrics::geometry::status;
use asperity::render::derived;
use asperity::render::pipelines::{
    ALBEDO_BINDING, HEIGHT_BINDING, material_texture_bindings, shared_set_layouts,
};
use asperity::render::plan::DrawMode;
use asperity::scene::surface::{GPU_CYLINDER, GPU_MESH, GPU_PLANE, GPU_SPHERE, GPU_TORUS};
use asperity::surface::AddressMode;
use asperity::technique::{
    DerivedMapKind, ParamBinding, ParamKind, ParamSpec, REGISTRY, TechniqueInfo, relief_extras,
};

/// The shader sources' root.
fn glsl_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("glsl")
}

/// The text of `glsl/<path>`.
fn glsl(path: &str) -> String {
    let full = glsl_root().join(path);
    std::fs::read_to_string(&full).unwrap_or_else(|e| panic!("{}: {e}", full.display()))
}

/// Every shader file under `glsl/<dir>`, as (path relative to `glsl/`, text).
fn glsl_dir(dir: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut entries: Vec<_> = std::fs::read_dir(glsl_root().join(dir))
        .unwrap_or_else(|e| panic!("glsl/{dir}: {e}"))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let rel = format!("{dir}/{name}");
        if p.is_dir() {
            out.extend(glsl_dir(&rel));
        } else {
            out.push((rel.clone(), glsl(&rel)));
        }
    }
    out
}

/// The line without its `//` comment.
fn code(line: &str) -> &str {
    line.split("//").next().unwrap_or("").trim()
}

/// Every `#define NAME VALUE` of `text` (a name may appear once per `#if`
/// branch), as (name, value text).
fn defines(text: &str) -> Vec<(String, String)> {
    text.lines()
        .filter_map(|l| code(l).strip_prefix("#define "))
        .filter_map(|rest| {
            let (name, value) = rest.trim().split_once(char::is_whitespace)?;
            Some((name.to_string(), value.trim().to_string()))
        })
        .collect()
}

/// A define's value as a number: a literal, or a parenthesised `a / b` of
/// literals (`(1.0 / 64.0)`); `None` for anything else (an expression of
/// other defines, a vector).
fn number(value: &str) -> Option<f64> {
    let v = value.trim();
    let v = v
        .strip_prefix('(')
        .and_then(|v| v.strip_suffix(')'))
        .unwrap_or(v);
    if let Some((a, b)) = v.split_once('/') {
        return Some(number(a)? / number(b)?);
    }
    v.parse().ok()
}

/// The one numeric value `file` defines `name` to (the branch that is a
/// literal where an `#if` gives it others).
fn define(file: &str, name: &str) -> f64 {
    let found: Vec<f64> = defines(&glsl(file))
        .into_iter()
        .filter(|(n, _)| n == name)
        .filter_map(|(_, v)| number(&v))
        .collect();
    match found[..] {
        [v] => v,
        _ => panic!("glsl/{file}: want one numeric #define {name}, found {found:?}"),
    }
}

/// Every numeric define of `file` named `prefix` + suffix, by suffix.
fn defines_with_prefix(file: &str, prefix: &str) -> BTreeMap<String, f64> {
    defines(&glsl(file))
        .into_iter()
        .filter_map(|(n, v)| Some((n.strip_prefix(prefix)?.to_string(), number(&v)?)))
        .collect()
}

/// Fails unless the GLSL defines `glsl_file`'s `prefix*` are exactly
/// `rust` (by suffix; `rust_item` + suffix names each Rust value), naming
/// both sides of each difference.
fn same_family(glsl_file: &str, prefix: &str, rust_item: &str, rust: &[(&str, f64)]) {
    let shader = defines_with_prefix(glsl_file, prefix);
    let rust: BTreeMap<String, f64> = rust.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    let mut errors = Vec::new();
    for (name, v) in &rust {
        match shader.get(name) {
            Some(g) if g == v => {}
            Some(g) => errors.push(format!(
                "glsl/{glsl_file}: {prefix}{name} = {g}, but {rust_item}{name} = {v}"
            )),
            None => errors.push(format!(
                "glsl/{glsl_file}: no {prefix}{name}, but {rust_item}{name} = {v}"
            )),
        }
    }
    for (name, g) in &shader {
        if !rust.contains_key(name) {
            errors.push(format!(
                "glsl/{glsl_file}: {prefix}{name} = {g}, but there is no {rust_item}{name}"
            ));
        }
    }
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

/// Fails unless `glsl_file`'s `name` is `rust`, naming both.
fn same_value(glsl_file: &str, name: &str, rust_item: &str, rust: f64) {
    let g = define(glsl_file, name);
    assert_eq!(
        g, rust,
        "glsl/{glsl_file}: {name} = {g}, but {rust_item} = {rust}"
    );
}

#[test]
fn status_codes_match_outputs_glsl() {
    // BACKGROUND (0) is the cleared target: the shaders never write it.
    let codes = [
        ("HIT", status::HIT),
        ("MISS", status::MISS),
        ("CLAMPED", status::CLAMPED),
        ("FADED", status::FADED),
        ("FALLBACK", status::FALLBACK),
        ("NO_TANGENT", status::NO_TANGENT),
        ("WALL", status::WALL),
        ("OUT_OF_STEPS", status::OUT_OF_STEPS),
    ];
    assert_eq!(
        asperity::render::renderer::STATUS_OUT_OF_STEPS,
        status::OUT_OF_STEPS as f32,
        "src/render/renderer.rs STATUS_OUT_OF_STEPS"
    );
    let rust: Vec<(&str, f64)> = codes.iter().map(|(n, v)| (*n, f64::from(*v))).collect();
    same_family(
        "common/outputs.glsl",
        "ASP_STATUS_",
        "src/metrics/geometry.rs status::",
        &rust,
    );
    assert!(
        codes.iter().all(|(_, v)| *v != status::BACKGROUND),
        "src/metrics/geometry.rs: a status code equals status::BACKGROUND = {}",
        status::BACKGROUND
    );
}

/// Each draw mode's suffix in `ASP_DRAW_*` (the outside mode has none: it
/// is the outside pipeline's constant `ASP_RELIEF_MODE`).
fn draw_define(mode: DrawMode) -> Option<&'static str> {
    match mode {
        DrawMode::Outside => None,
        DrawMode::InsideBase => Some("INSIDE_BASE"),
        DrawMode::InsideShell => Some("INSIDE_SHELL"),
        DrawMode::InsideWall => Some("INSIDE_WALL"),
        DrawMode::OutsideWall => Some("OUTSIDE_WALL"),
    }
}

#[test]
fn draw_modes_match_relief_glsl() {
    let modes = [
        DrawMode::Outside,
        DrawMode::InsideBase,
        DrawMode::InsideShell,
        DrawMode::InsideWall,
        DrawMode::OutsideWall,
    ];
    let rust: Vec<(&str, f64)> = modes
        .iter()
        .filter_map(|m| Some((draw_define(*m)?, f64::from(m.shader_id()))))
        .collect();
    same_family(
        "common/relief.glsl",
        "ASP_DRAW_",
        "src/render/plan.rs DrawMode::shader_id of ",
        &rust,
    );
    same_value(
        "common/relief.glsl",
        "ASP_RELIEF_MODE",
        "src/render/plan.rs DrawMode::Outside.shader_id()",
        f64::from(DrawMode::Outside.shader_id()),
    );
}

#[test]
fn surface_kinds_match_surface_glsl() {
    let kinds = [
        ("PLANE", GPU_PLANE),
        ("SPHERE", GPU_SPHERE),
        ("CYLINDER", GPU_CYLINDER),
        ("TORUS", GPU_TORUS),
        ("MESH", GPU_MESH),
    ];
    let rust: Vec<(&str, f64)> = kinds.iter().map(|(n, v)| (*n, f64::from(*v))).collect();
    same_family(
        "common/surface.glsl",
        "ASP_SURFACE_",
        "src/scene/surface.rs GPU_",
        &rust,
    );
}

#[test]
fn address_modes_match_height_glsl() {
    let modes = [
        ("REPEAT", AddressMode::Repeat),
        ("CLAMP", AddressMode::Clamp),
        ("MIRROR_REPEAT", AddressMode::MirrorRepeat),
    ];
    // Exhaustive: a new mode fails to compile here until it is listed above.
    for (_, m) in &modes {
        match m {
            AddressMode::Repeat | AddressMode::Clamp | AddressMode::MirrorRepeat => {}
        }
    }
    let rust: Vec<(&str, f64)> = modes
        .iter()
        .map(|(n, m)| (*n, f64::from(m.shader_id())))
        .collect();
    same_family(
        "common/height.glsl",
        "ASP_ADDRESS_",
        "src/surface/sample.rs AddressMode::shader_id of ",
        &rust,
    );
}

#[test]
fn light_set_matches_lighting_glsl() {
    let file = "common/lighting.glsl";
    same_value(
        file,
        "ASP_MAX_LIGHTS",
        "src/lighting.rs MAX_LIGHTS",
        lighting::MAX_LIGHTS as f64,
    );
    same_value(
        file,
        "ASP_MAX_LIGHTS",
        "src/scene/desc.rs MAX_LIGHTS",
        asperity::scene::desc::MAX_LIGHTS as f64,
    );
    same_value(
        file,
        "ASP_POINT_D_MIN",
        "src/lighting.rs POINT_D_MIN",
        lighting::POINT_D_MIN,
    );
    // The light array is sized by the define, not by a literal of its own.
    let arrays: Vec<String> = glsl(file)
        .lines()
        .map(code)
        .filter(|l| l.starts_with("AspLight ") && l.contains('['))
        .map(str::to_string)
        .collect();
    assert_eq!(
        arrays,
        ["AspLight lights[ASP_MAX_LIGHTS];"],
        "glsl/{file}: the light array is not sized by ASP_MAX_LIGHTS (src/lighting.rs MAX_LIGHTS = {})",
        lighting::MAX_LIGHTS
    );
}

/// One `layout(..., set = S, binding = B) uniform|buffer ...` declaration.
#[derive(Clone, Debug)]
struct Declared {
    file: String,
    set: u32,
    binding: u32,
    kind: BindingKind,
    /// The sampler's or block's name.
    name: String,
}

/// The resource declarations of one shader file.
fn declarations(file: &str, text: &str) -> Vec<Declared> {
    let mut out = Vec::new();
    for line in text.lines().map(code) {
        let Some(rest) = line.strip_prefix("layout(") else {
            continue;
        };
        let Some((qualifiers, decl)) = rest.split_once(')') else {
            continue;
        };
        let mut set = None;
        let mut binding = None;
        for q in qualifiers.split(',') {
            let Some((key, value)) = q.split_once('=') else {
                continue;
            };
            match key.trim() {
                "set" => set = value.trim().parse().ok(),
                "binding" => binding = value.trim().parse().ok(),
                _ => {}
            }
        }
        let (Some(set), Some(binding)) = (set, binding) else {
            continue;
        };
        let words: Vec<&str> = decl
            .split(|c: char| c.is_whitespace() || c == ';' || c == '{')
            .filter(|w| !w.is_empty())
            .collect();
        let (kind, name) = match words[..] {
            [.., "buffer", name] => (BindingKind::StorageBuffer, name),
            ["uniform", ty, name] if ty.starts_with("sampler") => {
                (BindingKind::CombinedImageSampler, name)
            }
            ["uniform", name] => (BindingKind::UniformBuffer, name),
            _ => panic!("glsl/{file}: unparsed resource declaration {line:?}"),
        };
        out.push(Declared {
            file: file.to_string(),
            set,
            binding,
            kind,
            name: name.to_string(),
        });
    }
    out
}

/// The folders (under `glsl/`) of a technique's own stages and passes.
fn technique_dirs(t: &TechniqueInfo) -> BTreeSet<String> {
    let s = &t.stages;
    [
        Some(s.vertex),
        s.tess_control,
        s.tess_evaluation,
        Some(s.fragment),
    ]
    .into_iter()
    .flatten()
    .chain(t.passes.iter().map(|p| p.fragment))
    .map(|p| p.split('/').next().unwrap().to_string())
    .collect()
}

/// Every resource the technique shaders (their folders and `common/`)
/// declare, as (folder, declaration).
fn technique_declarations() -> Vec<(String, Declared)> {
    let mut dirs: BTreeSet<String> = REGISTRY.iter().flat_map(|t| technique_dirs(t)).collect();
    dirs.insert("common".to_string());
    dirs.into_iter()
        .flat_map(|d| {
            glsl_dir(&d)
                .into_iter()
                .flat_map(|(f, text)| declarations(&f, &text))
                .map(move |decl| (d.clone(), decl))
        })
        .collect()
}

#[test]
fn binding_model_matches_shared_set_layouts() {
    let pipelines = "src/render/pipelines.rs shared_set_layouts()";
    let rust: BTreeMap<(u32, u32), BindingKind> = shared_set_layouts()
        .iter()
        .enumerate()
        .flat_map(|(set, layout)| {
            layout
                .bindings
                .iter()
                .map(move |b| ((set as u32, b.binding), b.kind))
        })
        .collect();
    let declared = technique_declarations();
    let mut errors = Vec::new();
    let mut seen = BTreeSet::new();
    for (_, d) in &declared {
        seen.insert((d.set, d.binding));
        match rust.get(&(d.set, d.binding)) {
            Some(k) if *k == d.kind => {}
            Some(k) => errors.push(format!(
                "glsl/{}: {} at set {} binding {} is {:?}, but {pipelines} has {k:?} there",
                d.file, d.name, d.set, d.binding, d.kind
            )),
            None => errors.push(format!(
                "glsl/{}: {} at set {} binding {} ({:?}), but {pipelines} has no such binding",
                d.file, d.name, d.set, d.binding, d.kind
            )),
        }
    }
    for ((set, binding), k) in &rust {
        if !seen.contains(&(*set, *binding)) {
            errors.push(format!(
                "{pipelines} has set {set} binding {binding} ({k:?}), but no technique shader under glsl/ declares it"
            ));
        }
    }
    let textures: BTreeSet<u32> = rust
        .iter()
        .filter(|((set, _), _)| *set == 1)
        .filter(|(_, k)| **k == BindingKind::CombinedImageSampler)
        .map(|((_, b), _)| *b)
        .collect();
    let listed: BTreeSet<u32> = material_texture_bindings().into_iter().collect();
    if textures != listed {
        errors.push(format!(
            "src/render/pipelines.rs: material_texture_bindings() = {listed:?}, but shared_set_layouts() set 1's textures are {textures:?}"
        ));
    }
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

#[test]
fn map_slots_match_bindings_glsl() {
    let file = "common/bindings.glsl";
    let declared = declarations(file, &glsl(file));
    let slot = |name: &str| -> u32 {
        let d: Vec<&Declared> = declared.iter().filter(|d| d.name == name).collect();
        match d[..] {
            [d] if d.set == 1 => d.binding,
            _ => panic!("glsl/{file}: want one set 1 declaration of {name}, found {d:?}"),
        }
    };
    let normal = derived::bindings(DerivedMapKind::NormalMap);
    for (name, rust_item, rust) in [
        (
            "height_map",
            "src/render/pipelines.rs HEIGHT_BINDING",
            &[HEIGHT_BINDING][..],
        ),
        (
            "normal_map",
            "src/render/derived.rs bindings(NormalMap)",
            normal,
        ),
        (
            "albedo_map",
            "src/render/pipelines.rs ALBEDO_BINDING",
            &[ALBEDO_BINDING][..],
        ),
    ] {
        let g = slot(name);
        assert_eq!(
            [g],
            rust,
            "glsl/{file}: {name} at binding {g}, but {rust_item} = {rust:?}"
        );
    }
}

#[test]
fn derived_map_slots_match_their_techniques_shaders() {
    let common: BTreeSet<u32> = glsl_dir("common")
        .iter()
        .flat_map(|(f, text)| declarations(f, text))
        .filter(|d| d.set == 1)
        .map(|d| d.binding)
        .collect();
    let mut errors = Vec::new();
    for t in REGISTRY {
        let dirs = technique_dirs(t);
        let own: Vec<Declared> = dirs
            .iter()
            .flat_map(|d| glsl_dir(d))
            .flat_map(|(f, text)| declarations(&f, &text))
            .filter(|d| d.set == 1 && d.kind == BindingKind::CombinedImageSampler)
            .collect();
        let kinds: Vec<DerivedMapKind> = t
            .derived
            .iter()
            .copied()
            .chain(t.derived_if.iter().map(|d| d.kind))
            .collect();
        let rust: BTreeSet<u32> = kinds
            .iter()
            .flat_map(|k| derived::bindings(*k).iter().copied())
            .collect();
        for d in &own {
            if !rust.contains(&d.binding) {
                errors.push(format!(
                    "glsl/{}: {} at set 1 binding {}, but src/render/derived.rs bindings() of {}'s derived maps {kinds:?} are {rust:?}",
                    d.file, d.name, d.binding, t.name
                ));
            }
        }
        for b in &rust {
            if !common.contains(b) && !own.iter().any(|d| d.binding == *b) {
                errors.push(format!(
                    "src/render/derived.rs: bindings() of {}'s derived maps {kinds:?} hold {b}, but neither glsl/common/ nor {dirs:?} declares set 1 binding {b}",
                    t.name
                ));
            }
        }
    }
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

fn technique(name: &str) -> &'static TechniqueInfo {
    REGISTRY
        .iter()
        .find(|t| t.name == name)
        .unwrap_or_else(|| panic!("no technique {name}"))
}

fn param(t: &TechniqueInfo, name: &str) -> &'static ParamSpec {
    let found = t.params.iter().find(|p| p.name == name);
    found.unwrap_or_else(|| panic!("{}: no tunable {name}", t.name))
}

#[test]
fn tessellation_constants_match_main_tesc() {
    let file = "tess-displacement/main.tesc";
    let t = technique("tess-displacement");
    let ParamKind::Choice { options } = param(t, "mode").kind else {
        panic!("tess-displacement: mode is not a choice");
    };
    let modes: Vec<(String, f64)> = options
        .iter()
        .enumerate()
        .map(|(i, w)| (w.to_uppercase(), i as f64))
        .collect();
    let modes: Vec<(&str, f64)> = modes.iter().map(|(n, i)| (n.as_str(), *i)).collect();
    same_family(
        file,
        "ASP_MODE_",
        "src/technique/tess_displacement.rs MODES index of ",
        &modes,
    );
    let mut slots = 0;
    for p in t.params {
        if let ParamBinding::Uniform(slot) = p.binding {
            let name = format!("ASP_{}", p.name.to_uppercase());
            let item = format!(
                "src/technique/tess_displacement.rs {}'s Uniform slot",
                p.name
            );
            same_value(file, &name, &item, f64::from(slot));
            slots += 1;
        }
    }
    assert!(slots > 0, "tess-displacement has no uniform tunables");
    same_value(
        file,
        "ASP_BOUND_LEVELS",
        "src/surface/tess_bound.rs LEVELS",
        asperity::surface::tess_bound::LEVELS as f64,
    );
}

#[test]
fn cone_and_vdm_limits_match_their_shaders() {
    same_value(
        "cone-step/main.frag",
        "ASP_CONE_C_MAX",
        "src/surface/cone_map.rs C_MAX",
        asperity::surface::cone_map::C_MAX,
    );
    let groups = define("vdm/main.frag", "ASP_VDM_MAX_GROUPS");
    let k = asperity::surface::vdm::MAX_K;
    assert_eq!(
        f64::from(k.div_ceil(4)),
        groups,
        "glsl/vdm/main.frag: ASP_VDM_MAX_GROUPS = {groups} vec4 groups, but src/surface/vdm/mod.rs MAX_K = {k} needs {}",
        k.div_ceil(4)
    );
}

/// Every `clamp(int(asp_tunable(SLOTS)), LO, HI)` of `text`: the slots (a
/// literal, or both arms of `c ? a : b`), `LO` and `HI` as written.
fn clamped_tunables(text: &str) -> Vec<(Vec<u32>, String, String)> {
    let key = "clamp(int(asp_tunable(";
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find(key) {
        rest = &rest[at + key.len()..];
        let Some((arg, tail)) = rest.split_once("))") else {
            break;
        };
        let slots = match arg.split_once('?') {
            Some((_, arms)) => arms.split(':').map(|a| a.trim().parse().ok()).collect(),
            None => vec![arg.trim().parse().ok()],
        };
        let Some(slots) = slots.into_iter().collect::<Option<Vec<u32>>>() else {
            panic!("asp_tunable({arg}) in a clamp: not a literal slot");
        };
        let Some((bounds, _)) = tail.split_once(')') else {
            break;
        };
        let bounds: Vec<&str> = bounds.split(',').map(str::trim).collect();
        if let ["", lo, hi] = bounds[..] {
            out.push((slots, lo.to_string(), hi.to_string()));
        }
    }
    out
}

#[test]
fn clamped_tunables_match_their_declared_ranges() {
    // The value of a bound as written: a literal or a define of the
    // technique's shaders (its folders and common/).
    fn bound(files: &[(String, String)], text: &str) -> f64 {
        if let Some(v) = number(text) {
            return v;
        }
        let found: Vec<f64> = files
            .iter()
            .flat_map(|(_, t)| defines(t))
            .filter(|(n, _)| n == text)
            .filter_map(|(_, v)| number(&v))
            .collect();
        match found[..] {
            [v, ..] if found.iter().all(|w| *w == v) => v,
            _ => panic!("bound {text}: want one numeric #define, found {found:?}"),
        }
    }
    /// Why `p` disagrees with the clamp to `lo..=hi` (`shown` as written).
    fn range_error(
        who: &str,
        file: &str,
        p: &ParamSpec,
        lo: f64,
        hi: f64,
        shown: &str,
    ) -> Option<String> {
        let ParamKind::Int { min, max } = p.kind else {
            return Some(format!(
                "glsl/{file}: {} is clamped to {shown}, but {who}'s {} is not an Int tunable",
                p.name, p.name
            ));
        };
        ((min as f64, max as f64) != (lo, hi)).then(|| {
            format!(
                "glsl/{file}: {} clamped to {shown} = {lo}..={hi}, but {who}'s {} is Int {{ min: {min}, max: {max} }}",
                p.name, p.name
            )
        })
    }
    let common = glsl_dir("common");
    let mut errors = Vec::new();
    let mut checked = 0;
    let by_slot = |params: &'static [ParamSpec], slot: u32| {
        params
            .iter()
            .find(|p| p.binding == ParamBinding::Uniform(slot))
    };
    for t in REGISTRY {
        let mut files: Vec<(String, String)> =
            technique_dirs(t).iter().flat_map(|d| glsl_dir(d)).collect();
        let own = files.len();
        files.extend(common.iter().cloned());
        for (file, text) in &files[..own] {
            for (slots, lo, hi) in clamped_tunables(text) {
                let (l, h) = (bound(&files, &lo), bound(&files, &hi));
                for slot in slots {
                    let who = format!("technique {} (src/technique/)", t.name);
                    checked += 1;
                    match by_slot(t.params, slot) {
                        Some(p) => errors.extend(range_error(&who, file, p, l, h, &format!("{lo}..={hi}"))),
                        None => errors.push(format!(
                            "glsl/{file}: asp_tunable({slot}) is clamped, but {} has no tunable in uniform slot {slot}",
                            t.name
                        )),
                    }
                }
            }
        }
    }
    // common/ clamps only the relief extras' tunables.
    for (file, text) in &common {
        for (slots, lo, hi) in clamped_tunables(text) {
            let (l, h) = (bound(&common, &lo), bound(&common, &hi));
            for slot in slots {
                let who = "src/technique/relief_extras.rs PARAMS";
                checked += 1;
                match by_slot(&relief_extras::PARAMS, slot) {
                    Some(p) => errors.extend(range_error(who, file, p, l, h, &format!("{lo}..={hi}"))),
                    None => errors.push(format!(
                        "glsl/{file}: asp_tunable({slot}) is clamped, but {who} has no tunable in uniform slot {slot}"
                    )),
                }
            }
        }
    }
    assert!(errors.is_empty(), "{}", errors.join("\n"));
    assert!(checked > 0, "no clamped tunable found");
}

#[test]
fn the_parsers_read_what_they_should() {
    assert_eq!(number("(1.0 / 64.0)"), Some(1.0 / 64.0));
    assert_eq!(number("1e-3"), Some(1e-3));
    assert_eq!(number("object.surface.w"), None);
    assert_eq!(
        defines("#define ASP_A 1 // one\n  // #define ASP_B 2\n#define ASP_C\n"),
        [("ASP_A".to_string(), "1".to_string())]
    );
    let d = declarations(
        "x",
        "layout(std140, set = 2, binding = 0) uniform AspObject {\n\
         layout(set = 1, binding = 9) uniform sampler2D cone_map;\n\
         layout(location = 0) in vec3 p;\n",
    );
    let got: Vec<(u32, u32, BindingKind, &str)> = d
        .iter()
        .map(|d| (d.set, d.binding, d.kind, d.name.as_str()))
        .collect();
    assert_eq!(
        got,
        [
            (2, 0, BindingKind::UniformBuffer, "AspObject"),
            (1, 9, BindingKind::CombinedImageSampler, "cone_map"),
        ]
    );
    assert_eq!(
        clamped_tunables("clamp(int(asp_tunable(soft ? 9 : 8)), 1, ASP_RELIEF_MAX_STEPS)"),
        [(
            vec![9, 8],
            "1".to_string(),
            "ASP_RELIEF_MAX_STEPS".to_string()
        )]
    );
}
