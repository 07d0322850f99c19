//! The registry's tunables against what the shaders really hold, per
//! technique, both ways:
//!
//! - **Specialization constants**, from the SPIR-V shaderc produces: every
//!   `ParamBinding::Specialization(id)` is an `OpDecorate <x> SpecId <id>`
//!   in at least one of the technique's compiled stages, and every SpecId
//!   in them is a tunable of that technique. The renderer owns no
//!   specialization ids of its own (glsl/common declares only the relief
//!   extras' 10..13, which are tunables of the techniques that opt in), so
//!   there is no shared set to allow.
//! - **Uniform slots**, from the preprocessed GLSL (includes resolved,
//!   macros expanded, inactive `#if` branches gone): every
//!   `ParamBinding::Uniform(slot)` is read as `asp_tunable(slot)` in a
//!   function reachable from some stage's `main`, and no reachable
//!   `asp_tunable` reads a slot the registry does not declare. The SPIR-V
//!   is no help here: at shaderc's default level a slot is a function
//!   argument, not a constant index. A slot must therefore be a literal (or
//!   `c ? a : b` of literals) after macro expansion, and `material.tunables`
//!   is read only inside `asp_tunable`; the test fails on anything else
//!   rather than guess.
//!
//! Each stage is compiled (and preprocessed) in every variant that can
//! change what it contains: as the renderer compiles it by default, with
//! each renderer define on its own, and with each value of each
//! `ParamBinding::Define` tunable. A guard test fails when the GLSL tests a
//! define this list does not cover.

mod support;

use std::collections::{BTreeMap, BTreeSet};

use asperity::shader::ShaderCompiler;
use asperity::technique::{ParamBinding, ParamKind, ParamSpec, REGISTRY, TechniqueInfo};

/// The defines the renderer adds per pipeline variant
/// (src/render/: analysis targets, their cost counters, back-face flagging, the wireframe pass,
/// power-of-two maps' mask addressing, hardware sampling, the draw modes of
/// the inside-the-shell and wall pipelines, gathered height cells, an albedo
/// map, the sRGB encode of a host's UNORM target, a double-sided material).
const RENDERER_DEFINES: &[&str] = &[
    "ASP_ANALYSIS",
    "ASP_COST_COUNTERS",
    "ASP_FLAG_BACK_FACES",
    "ASP_WIREFRAME",
    "ASP_POW2_MAPS",
    "ASP_HARDWARE_SAMPLING",
    "ASP_DRAW_MODES",
    "ASP_HEIGHT_GATHER",
    "ASP_ALBEDO_MAP",
    "ASP_ENCODE_SRGB",
    "ASP_DOUBLE_SIDED",
    "ASP_DEPTH_ONLY",
    "ASP_UV_FRAMES",
];

/// The host shading hook's define: its value names a hook registered with
/// the compiler, so each technique is also compiled with asperity's own
/// BRDF as the hook (`glsl/host/brdf.glsl`, what `HostHook::brdf` hands in).
const HOOK_DEFINE: &str = asperity::shader::hook::HOOK_DEFINE;

/// Registers asperity's BRDF as a host hook with `sc`; its define value.
fn brdf_hook(sc: &ShaderCompiler) -> String {
    let file = asperity::shader::hook::DEFAULT_HOOK;
    let text = sc
        .read("reflection", file)
        .expect("the default hook is in glsl/");
    sc.register_hook(asperity::shader::HookSource {
        file: format!("glsl/{file}"),
        text,
    })
}

/// Uniform tunables the registry declares that no shader of the technique
/// reads: the renderer reads them on the CPU (emboss picks its light-colour
/// pass, `PassWhen::ColoredLight`; mesh-displacement cuts its dense mesh,
/// `BaseMesh::DensePatches`). They are `ParamBinding::Host` by nature, and
/// belong there once tunables are typed (tests/extremes.rs keys
/// its min/max and budget cases on `Uniform` today, so the change is not a
/// one-liner). Listed so they show; an entry that no longer applies fails.
const CPU_READ_UNIFORMS: &[(&str, &str)] =
    &[("emboss", "colored_light"), ("mesh-displacement", "level")];

/// SPIR-V's magic number, `OpDecorate` and its `SpecId` decoration.
const SPIRV_MAGIC: u32 = 0x0723_0203;
const OP_DECORATE: u32 = 71;
const DECORATION_SPEC_ID: u32 = 1;

/// Instructions whose operands name an id without using its value: debug
/// names and lines, decorations, the spec constants' own definitions'
/// result ids (skipped below).
const NOT_A_USE: &[u32] = &[3, 4, 5, 6, 7, 8, 71, 72, 317, 330];
/// `OpSpecConstantTrue` .. `OpSpecConstantOp`: word 2 is the result id.
const SPEC_CONSTANT_OPS: std::ops::RangeInclusive<u32> = 48..=52;

/// The module's instructions: `(opcode, every word after the first)`.
fn instructions(words: &[u32]) -> Vec<(u32, &[u32])> {
    assert!(
        words.len() >= 5 && words[0] == SPIRV_MAGIC,
        "not a SPIR-V module"
    );
    let mut out = Vec::new();
    let mut i = 5;
    while i < words.len() {
        let count = (words[i] >> 16) as usize;
        assert!(
            count > 0 && i + count <= words.len(),
            "malformed instruction at word {i}"
        );
        out.push((words[i] & 0xffff, &words[i + 1..i + count]));
        i += count;
    }
    out
}

/// The specialization ids of a module (`OpDecorate <x> SpecId <n>`: the
/// `n`s) whose constant some instruction uses. A constant glsl/common
/// declares but the stage never reads (the relief extras a technique does
/// not offer) switches nothing and is left out; an operand word that merely
/// equals its id counts as a use, so this errs toward reporting.
fn spec_ids(words: &[u32]) -> BTreeSet<u32> {
    let ins = instructions(words);
    let targets: BTreeMap<u32, u32> = ins
        .iter()
        .filter(|(op, w)| *op == OP_DECORATE && w.len() >= 3 && w[1] == DECORATION_SPEC_ID)
        .map(|(_, w)| (w[0], w[2]))
        .collect();
    let mut used = BTreeSet::new();
    for (op, w) in &ins {
        if NOT_A_USE.contains(op) {
            continue;
        }
        for (k, word) in w.iter().enumerate() {
            let own_result = SPEC_CONSTANT_OPS.contains(op) && k == 1;
            if !own_result && let Some(id) = targets.get(word) {
                used.insert(*id);
            }
        }
    }
    used
}

/// The values a `Define` tunable can take (the define is its index).
fn define_values(p: &ParamSpec) -> Vec<i64> {
    match p.kind {
        ParamKind::Bool => vec![0, 1],
        ParamKind::Choice { options } => (0..options.len() as i64).collect(),
        ParamKind::Int { min, max } => (min..=max).collect(),
        ParamKind::Float { .. } => panic!("{}: a float cannot be a define", p.name),
    }
}

/// Every define set a stage of `t` is compiled with: the default variant,
/// each renderer define added on its own, the host hook `hook` (a
/// registered hook's define value), each `Define` tunable's values.
fn variants(t: &TechniqueInfo, hook: &str) -> Vec<Vec<(String, String)>> {
    let defaults: Vec<(String, String)> = t
        .params
        .iter()
        .filter_map(|p| match p.binding {
            ParamBinding::Define(name) => Some((name.to_string(), format!("{}", p.default as i64))),
            _ => None,
        })
        .collect();
    let mut out = vec![defaults.clone()];
    for d in RENDERER_DEFINES {
        let mut v = defaults.clone();
        v.push((d.to_string(), "1".to_string()));
        out.push(v);
    }
    let mut hooked = defaults.clone();
    hooked.push((HOOK_DEFINE.to_string(), hook.to_string()));
    out.push(hooked);
    for p in t.params {
        if let ParamBinding::Define(name) = p.binding {
            for value in define_values(p) {
                let mut v: Vec<(String, String)> = defaults
                    .iter()
                    .filter(|(n, _)| n != name)
                    .cloned()
                    .collect();
                v.push((name.to_string(), value.to_string()));
                if !out.contains(&v) {
                    out.push(v);
                }
            }
        }
    }
    out
}

fn borrowed(defines: &[(String, String)]) -> Vec<(&str, &str)> {
    defines
        .iter()
        .map(|(n, v)| (n.as_str(), v.as_str()))
        .collect()
}

/// `text` without `//` and `/* */` comments and preprocessor lines.
fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("//") {
            rest = r.find('\n').map_or("", |i| &r[i..]);
        } else if let Some(r) = rest.strip_prefix("/*") {
            rest = r.find("*/").map_or("", |i| &r[i + 2..]);
            out.push(' ');
        } else {
            let c = rest.chars().next().unwrap_or(' ');
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out.lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n")
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The identifier that ends `text` (after trailing spaces), if any.
fn last_ident(text: &str) -> Option<&str> {
    let t = text.trim_end();
    let start = t.rfind(|c: char| !is_ident(c)).map_or(0, |i| i + 1);
    let id = &t[start..];
    (!id.is_empty() && !id.starts_with(|c: char| c.is_ascii_digit())).then_some(id)
}

/// Top-level function definitions of preprocessed GLSL: name to bodies
/// (overloads keep every body, which can only over-count calls).
fn functions(code: &str) -> BTreeMap<String, Vec<String>> {
    let mut out: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let (mut depth, mut head_start, mut body_start) = (0usize, 0usize, 0usize);
    let mut name: Option<String> = None;
    for (i, c) in code.char_indices() {
        match c {
            '{' => {
                if depth == 0 {
                    // `type name(args)` before the brace: a definition; a
                    // block or struct has no `)` there.
                    let head = code[head_start..i].trim_end();
                    name = head
                        .strip_suffix(')')
                        .and_then(|h| h.find('(').map(|p| &h[..p]))
                        .and_then(last_ident)
                        .map(str::to_string);
                    body_start = i + 1;
                }
                depth += 1;
            }
            '}' => {
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    if let Some(n) = name.take() {
                        out.entry(n)
                            .or_default()
                            .push(code[body_start..i].to_string());
                    }
                    head_start = i + 1;
                }
            }
            ';' if depth == 0 => head_start = i + 1,
            _ => {}
        }
    }
    out
}

/// Identifiers directly followed by `(` in `body`: the calls (and
/// constructors, which match no function and are ignored).
fn calls(body: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in body.match_indices('(') {
        if let Some(id) = last_ident(&body[..i]) {
            out.insert(id.to_string());
        }
    }
    out
}

/// The argument of the call whose `(` is at `open`.
fn argument(text: &str, open: usize) -> &str {
    let mut depth = 0;
    for (i, c) in text[open..].char_indices() {
        match c {
            '(' => depth += 1,
            ')' => {
                depth -= 1;
                if depth == 0 {
                    return &text[open + 1..open + i];
                }
            }
            _ => {}
        }
    }
    panic!("unbalanced call at {open}");
}

/// The slots a slot expression can name: a literal, or `c ? a : b` of literals.
fn slots_of(arg: &str) -> Result<Vec<u32>, String> {
    let lit = |s: &str| s.trim().trim_end_matches(['u', 'U']).parse::<u32>().ok();
    if let Some(n) = lit(arg) {
        return Ok(vec![n]);
    }
    if let Some((_, branches)) = arg.split_once('?')
        && let Some((a, b)) = branches.split_once(':')
        && let (Some(a), Some(b)) = (lit(a), lit(b))
    {
        return Ok(vec![a, b]);
    }
    Err(format!(
        "asp_tunable({}): the slot must be a literal after macro expansion (or c ? a : b of literals)",
        arg.trim()
    ))
}

/// The uniform slots preprocessed `text` reads from code reachable from
/// `main`; `Err` for a read this test cannot resolve.
fn uniform_slots(text: &str) -> Result<BTreeSet<u32>, String> {
    let code = code_only(text);
    let funcs = functions(&code);
    let mut reachable = BTreeSet::new();
    let mut todo = vec!["main".to_string()];
    while let Some(f) = todo.pop() {
        if !reachable.insert(f.clone()) {
            continue;
        }
        for body in funcs.get(&f).into_iter().flatten() {
            todo.extend(calls(body).into_iter().filter(|c| funcs.contains_key(c)));
        }
    }
    let mut slots = BTreeSet::new();
    for f in &reachable {
        for body in funcs.get(f).into_iter().flatten() {
            if f != "asp_tunable" && body.contains("tunables") {
                return Err(format!(
                    "{f} reads material.tunables directly; read a slot with asp_tunable(slot)"
                ));
            }
            for (at, _) in body.match_indices("asp_tunable") {
                let after = &body[at + "asp_tunable".len()..];
                let before_ok = !body[..at].ends_with(is_ident);
                let open = after.len() - after.trim_start().len();
                if before_ok && after[open..].starts_with('(') {
                    let paren = at + "asp_tunable".len() + open;
                    slots.extend(slots_of(argument(body, paren))?);
                }
            }
        }
    }
    Ok(slots)
}

/// What a technique's stages hold, over every variant.
#[derive(Default)]
struct Seen {
    spec_ids: BTreeSet<u32>,
    slots: BTreeSet<u32>,
}

fn seen(sc: &ShaderCompiler, t: &TechniqueInfo) -> Result<Seen, String> {
    let mut seen = Seen::default();
    let hook = brdf_hook(sc);
    for defines in variants(t, &hook) {
        let defines = borrowed(&defines);
        for file in t.stage_files() {
            let compiled = sc
                .compile(t.name, file, &defines)
                .map_err(|e| format!("{file} {defines:?}: {e}"))?;
            seen.spec_ids.extend(spec_ids(&compiled.spirv));
            let text = sc
                .preprocess(t.name, file, &defines)
                .map_err(|e| format!("{file} {defines:?}: {e}"))?;
            seen.slots
                .extend(uniform_slots(&text).map_err(|e| format!("{file} {defines:?}: {e}"))?);
        }
    }
    Ok(seen)
}

/// Every disagreement between `t`'s registry entry and its shaders, and the
/// [`CPU_READ_UNIFORMS`] entries that excused one.
fn mismatches(t: &TechniqueInfo, seen: &Seen) -> (Vec<String>, Vec<(&'static str, &'static str)>) {
    let (mut out, mut excused) = (Vec::new(), Vec::new());
    let declared = |want: fn(ParamBinding) -> Option<u32>| -> BTreeMap<u32, &str> {
        t.params
            .iter()
            .filter_map(|p| want(p.binding).map(|id| (id, p.name)))
            .collect()
    };
    let spec = declared(|b| match b {
        ParamBinding::Specialization(id) => Some(id),
        _ => None,
    });
    let uniform = declared(|b| match b {
        ParamBinding::Uniform(slot) => Some(slot),
        _ => None,
    });
    for (id, name) in &spec {
        if !seen.spec_ids.contains(id) {
            out.push(format!(
                "{}: tunable '{name}' is Specialization({id}), but no compiled stage has SpecId {id} (SpecIds found: {:?})",
                t.name, seen.spec_ids
            ));
        }
    }
    for id in seen.spec_ids.difference(&spec.keys().copied().collect()) {
        out.push(format!(
            "{}: a compiled stage has SpecId {id}, but no tunable of the registry entry is Specialization({id}) (declared: {spec:?})",
            t.name
        ));
    }
    for (slot, name) in &uniform {
        if !seen.slots.contains(slot) && CPU_READ_UNIFORMS.contains(&(t.name, *name)) {
            excused.push((t.name, *name));
        } else if !seen.slots.contains(slot) {
            out.push(format!(
                "{}: tunable '{name}' is Uniform({slot}), but no stage reads asp_tunable({slot}) (slots read: {:?})",
                t.name, seen.slots
            ));
        }
    }
    for slot in seen.slots.difference(&uniform.keys().copied().collect()) {
        out.push(format!(
            "{}: a stage reads asp_tunable({slot}), but no tunable of the registry entry is Uniform({slot}) (declared: {uniform:?})",
            t.name
        ));
    }
    (out, excused)
}

#[test]
fn registry_spec_ids_and_uniform_slots_match_the_compiled_shaders_both_ways() {
    let sc = support::shaders();
    let (mut failures, mut excused) = (Vec::new(), Vec::new());
    for t in REGISTRY {
        match seen(&sc, t) {
            Ok(s) => {
                let (f, e) = mismatches(t, &s);
                failures.extend(f);
                excused.extend(e);
            }
            Err(e) => failures.push(format!("{}: {e}", t.name)),
        }
    }
    for entry in CPU_READ_UNIFORMS {
        if !excused.contains(entry) {
            failures.push(format!(
                "CPU_READ_UNIFORMS lists {entry:?}, which a shader now reads or the registry no longer declares as Uniform: remove it"
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// The names a GLSL file tests with `#ifdef`, `#ifndef`, `#if`, `#elif`.
fn tested_macros(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let l = line.trim_start();
        let Some(rest) = l.strip_prefix('#') else {
            continue;
        };
        let rest = rest.trim_start();
        let cond = ["ifdef", "ifndef", "if", "elif"].iter().find_map(|d| {
            rest.strip_prefix(d)
                .filter(|r| r.starts_with([' ', '\t', '(']))
        });
        if let Some(cond) = cond {
            let cond = cond.split("//").next().unwrap_or("");
            for word in cond.split(|c: char| !is_ident(c)) {
                if word.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
                    && word != "defined"
                {
                    out.insert(word.to_string());
                }
            }
        }
    }
    out
}

/// `#define NAME` lines of a GLSL file.
fn defined_macros(text: &str) -> BTreeSet<String> {
    text.lines()
        .filter_map(|l| {
            let rest = l.trim_start().strip_prefix('#')?.trim_start();
            let rest = rest.strip_prefix("define")?;
            let name: String = rest
                .trim_start()
                .chars()
                .take_while(|c| is_ident(*c))
                .collect();
            (!name.is_empty()).then_some(name)
        })
        .collect()
}

#[test]
fn every_define_the_glsl_tests_is_a_variant_the_reflection_compiles() {
    let sc = support::shaders();
    let (mut tested, mut defined) = (BTreeSet::new(), BTreeSet::new());
    for f in sc.list_sources() {
        if f.starts_with("selftest/") || f.starts_with("tests/") {
            continue;
        }
        let text = sc.read("reflection", &f).expect("readable GLSL");
        tested.extend(tested_macros(&text));
        defined.extend(defined_macros(&text));
    }
    let covered: BTreeSet<String> = RENDERER_DEFINES
        .iter()
        .chain([&HOOK_DEFINE])
        .map(|d| d.to_string())
        .chain(REGISTRY.iter().flat_map(|t| {
            t.params.iter().filter_map(|p| match p.binding {
                ParamBinding::Define(name) => Some(name.to_string()),
                _ => None,
            })
        }))
        .collect();
    let uncovered: Vec<&String> = tested
        .iter()
        .filter(|m| !defined.contains(*m) && !covered.contains(*m))
        .collect();
    assert!(
        uncovered.is_empty(),
        "the GLSL tests {uncovered:?}, which neither glsl/ defines nor the reflection test compiles as a variant (RENDERER_DEFINES or a ParamBinding::Define)"
    );
}

#[test]
fn the_parsers_find_what_they_should() {
    // A hand-made module: OpDecorate %7 SpecId 3, OpDecorate %9 SpecId 4,
    // OpDecorate %8 Location 0, %7 and %9 = OpSpecConstant %2 0, and
    // %10 = OpIAdd %2 %7 %7: SpecId 3 is used, SpecId 4 only declared.
    let words = [
        SPIRV_MAGIC,
        0x0001_0600,
        0,
        11,
        0,
        (4 << 16) | OP_DECORATE,
        7,
        DECORATION_SPEC_ID,
        3,
        (4 << 16) | OP_DECORATE,
        9,
        DECORATION_SPEC_ID,
        4,
        (4 << 16) | OP_DECORATE,
        8,
        30,
        0,
        (4 << 16) | 50,
        2,
        7,
        0,
        (4 << 16) | 50,
        2,
        9,
        0,
        (5 << 16) | 128,
        2,
        10,
        7,
        7,
    ];
    assert_eq!(spec_ids(&words), BTreeSet::from([3]));
    let glsl = "float asp_tunable(int slot) { return material.tunables[slot / 4][slot % 4]; }\n\
                float unused() { return asp_tunable(7); }\n\
                float shadow(bool soft) { return asp_tunable(soft ? 9 : 8); }\n\
                void main() { /* asp_tunable(5) */ float x = asp_tunable( 2 ) + shadow(true); }\n";
    assert_eq!(uniform_slots(glsl), Ok(BTreeSet::from([2, 8, 9])));
    assert!(uniform_slots("void main() { float x = asp_tunable(i); }").is_err());
    assert!(uniform_slots("void main() { float x = material.tunables[0].x; }").is_err());
}
