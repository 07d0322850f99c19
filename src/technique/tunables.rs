//! A material's tunables, validated once and kept typed.
//!
//! The scene parser checks every `[materials.M.params.T]` value against the
//! registry; [`ResolvedTunables::resolve`] turns the material's values (or
//! the defaults) into one record that the specialization constants, the
//! material uniforms, the preprocessor defines, the mesh densities and the
//! tessellation CPU twin all read. Nothing re-parses a `toml::Value` after
//! this.

use super::{ParamBinding, ParamKind, TechniqueInfo, check_param};
use crate::scene::desc::MaterialDesc;
use serde::Serialize;

/// Slots of the material's `tunables` uniform (`vec4[4]`).
pub const UNIFORM_SLOTS: usize = 16;

/// Every tunable of one technique for one material, in the registry's
/// order, as numbers (a bool is 0 or 1, a choice its index).
#[derive(Clone, Debug, Serialize)]
pub struct ResolvedTunables {
    #[serde(serialize_with = "technique_name")]
    technique: &'static TechniqueInfo,
    /// `(name, value, set by the material)` per tunable.
    values: Vec<(&'static str, f64, bool)>,
}

fn technique_name<S: serde::Serializer>(
    t: &&'static TechniqueInfo,
    s: S,
) -> Result<S::Ok, S::Error> {
    s.serialize_str(t.name)
}

impl PartialEq for ResolvedTunables {
    fn eq(&self, other: &Self) -> bool {
        self.technique.name == other.technique.name && self.values == other.values
    }
}

impl ResolvedTunables {
    /// Validates material `m`'s values for technique `t`; `Err` is one line
    /// naming the key (`materials.NAME.params.T.KEY: ...`).
    pub fn resolve(
        t: &'static TechniqueInfo,
        material: &str,
        m: &MaterialDesc,
    ) -> Result<ResolvedTunables, String> {
        let given = m.params.get(t.name);
        let mut values = Vec::with_capacity(t.params.len());
        for p in t.params {
            let set = given.and_then(|ps| ps.get(p.name));
            let value = match set {
                Some(v) => check_param(t.name, p.name, v).map_err(|e| {
                    format!("materials.{material}.params.{}.{}: {e}", t.name, p.name)
                })?,
                None => p.default,
            };
            values.push((p.name, value, set.is_some()));
        }
        Ok(ResolvedTunables {
            technique: t,
            values,
        })
    }

    /// Every tunable at its default.
    pub fn defaults(t: &'static TechniqueInfo) -> ResolvedTunables {
        ResolvedTunables {
            technique: t,
            values: t
                .params
                .iter()
                .map(|p| (p.name, p.default, false))
                .collect(),
        }
    }

    /// The technique these tunables belong to.
    pub fn technique(&self) -> &'static TechniqueInfo {
        self.technique
    }

    /// The value of tunable `name` (0 for a name the technique lacks).
    pub fn get(&self, name: &str) -> f64 {
        self.values
            .iter()
            .find(|(n, _, _)| *n == name)
            .map_or(0.0, |(_, v, _)| *v)
    }

    /// Whether the technique has tunable `name`.
    pub fn has(&self, name: &str) -> bool {
        self.values.iter().any(|(n, _, _)| *n == name)
    }

    /// The tunables the material set (not left at their defaults).
    pub fn explicit(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        self.values
            .iter()
            .filter(|(_, _, set)| *set)
            .map(|(n, v, _)| (*n, *v))
    }

    /// `name = value` for each tunable the material set, values as the
    /// scene file writes them (a choice's word, true/false, a whole number).
    pub fn describe_explicit(&self) -> Vec<String> {
        self.bound()
            .zip(&self.values)
            .filter(|(_, (_, _, set))| *set)
            .map(|((p, v), _)| {
                let value = match p.kind {
                    ParamKind::Choice { options } => options
                        .get(v as usize)
                        .map_or(format!("{v}"), |o| format!("\"{o}\"")),
                    ParamKind::Bool => (v != 0.0).to_string(),
                    ParamKind::Int { .. } => format!("{}", v as i64),
                    ParamKind::Float { .. } => format!("{v}"),
                };
                format!("{} = {value}", p.name)
            })
            .collect()
    }

    fn bound(&self) -> impl Iterator<Item = (&super::ParamSpec, f64)> + '_ {
        self.technique
            .params
            .iter()
            .zip(&self.values)
            .map(|(p, (_, v, _))| (p, *v))
    }

    /// `(SpecId, bits)` of every specialization-constant tunable.
    pub fn specialization(&self) -> Vec<(u32, u32)> {
        self.bound()
            .filter_map(|(p, v)| match p.binding {
                ParamBinding::Specialization(id) => Some((
                    id,
                    match p.kind {
                        ParamKind::Float { .. } => (v as f32).to_bits(),
                        ParamKind::Int { .. } => v as i32 as u32,
                        ParamKind::Bool => (v != 0.0) as u32,
                        ParamKind::Choice { .. } => v as u32,
                    },
                )),
                _ => None,
            })
            .collect()
    }

    /// The preprocessor defines (`NAME=index`) of every define tunable.
    pub fn defines(&self) -> Vec<(String, String)> {
        self.bound()
            .filter_map(|(p, v)| match p.binding {
                ParamBinding::Define(name) => Some((name.to_string(), format!("{}", v as i64))),
                _ => None,
            })
            .collect()
    }

    /// The material's `tunables` uniform: each uniform tunable in its slot.
    pub fn uniforms(&self) -> [f32; UNIFORM_SLOTS] {
        let mut out = [0.0f32; UNIFORM_SLOTS];
        for (p, v) in self.bound() {
            if let ParamBinding::Uniform(slot) = p.binding {
                out[slot as usize] = v as f32;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn material(toml_params: &str) -> MaterialDesc {
        let text = format!("technique = \"pom\"\n[params.pom]\n{toml_params}\n");
        toml::from_str(&text).expect("a material")
    }

    #[test]
    fn resolves_values_and_defaults_once() {
        let t = super::super::find("pom").unwrap();
        let r = ResolvedTunables::resolve(t, "m", &material("")).unwrap();
        assert_eq!(r, ResolvedTunables::defaults(t));
        let first = t.params[0];
        let value = match first.kind {
            ParamKind::Int { max, .. } => toml::Value::Integer(max),
            ParamKind::Float { max, .. } => toml::Value::Float(max),
            ParamKind::Bool => toml::Value::Boolean(first.default == 0.0),
            ParamKind::Choice { options } => toml::Value::String(options[options.len() - 1].into()),
        };
        let m = material(&format!("{} = {value}", first.name));
        let r = ResolvedTunables::resolve(t, "m", &m).unwrap();
        assert_ne!(r.get(first.name), first.default);
        assert_eq!(r.explicit().count(), 1);
        assert_eq!(r.describe_explicit().len(), 1);
        let tess = super::super::find("tess-displacement").unwrap();
        let m: MaterialDesc = toml::from_str(
            "technique = \"tess-displacement\"\n[params.tess-displacement]\nmode = \"screen\"\ncull = false\n",
        )
        .unwrap();
        let r = ResolvedTunables::resolve(tess, "m", &m).unwrap();
        assert_eq!(r.describe_explicit(), ["mode = \"screen\"", "cull = false"]);
    }

    #[test]
    fn a_bad_value_names_its_key() {
        let t = super::super::find("pom").unwrap();
        let p = t.params[0];
        let m = material(&format!("{} = \"nonsense-word\"", p.name));
        let e = ResolvedTunables::resolve(t, "bricks", &m).unwrap_err();
        assert!(
            e.starts_with(&format!("materials.bricks.params.pom.{}:", p.name)),
            "{e}"
        );
    }
}
