//! The plan: what a scene needs, decided before anything is built.
//!
//! From the materials' techniques the plan derives which height maps are
//! loaded or generated, which normal maps are derived or loaded, which albedo
//! maps are decoded, which shader variants compile, and which meshes are
//! tessellated. Nothing outside the plan is computed, compiled or uploaded;
//! the renderer records what each item cost, and `--explain` prints both.

use crate::scene::desc::{LoadedScene, ObjectDesc, Sampling};
use crate::scene::maps::reference_jacobian;
use crate::scene::surface::BaseSurface;
use crate::technique::{self, MapKind, TechniqueInfo};
use serde::Serialize;
use std::time::Duration;

/// Default mesh density per surface kind [along u, along v]: per-pixel
/// techniques ride these polygons, so curved bases get enough of them for a
/// small chord error.
pub fn default_density(surface: &BaseSurface) -> [u32; 2] {
    match surface {
        BaseSurface::Plane { .. } => [1, 1],
        BaseSurface::Sphere { .. } => [96, 48],
        BaseSurface::Cylinder { .. } => [96, 8],
        BaseSurface::Torus { .. } => [96, 48],
    }
}

/// The scene's mesh density of an object (techniques drawing patches or a
/// dense displaced grid get theirs from [`crate::render::tess::base_density`];
/// the renderer writes the density it built back into the plan).
pub fn object_density(o: &ObjectDesc) -> [u32; 2] {
    o.density.unwrap_or_else(|| default_density(&o.surface))
}

/// Where a material's normal map comes from, if its technique needs one.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormalSource {
    Derived,
    Loaded(std::path::PathBuf),
}

#[derive(Clone, Debug, Serialize)]
pub struct PlannedMaterial {
    pub name: String,
    pub technique: &'static str,
    /// The height map is loaded or generated (for the shader, or only as the
    /// source of a derived normal map).
    pub height: bool,
    /// The technique's shaders sample the height map, so it is uploaded; a
    /// height map that only feeds a derived normal map stays on the CPU.
    pub height_sampled: bool,
    pub normal: Option<NormalSource>,
    /// For a derived normal map: the distinct reference Jacobians
    /// `(|P_u|, |P_v|)` of the objects using this material, in object order;
    /// one map is derived for each (see [`reference_jacobian`]).
    pub derived_for: Vec<[f64; 2]>,
    pub albedo_map: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct PlannedObject {
    pub name: String,
    pub material: String,
    pub surface: String,
    pub density: [u32; 2],
    pub triangles: u64,
}

/// One pipeline variant: a technique's stages with this scene's defines.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct Variant {
    pub technique: &'static str,
    pub analysis: bool,
}

/// What one plan item cost when the renderer built it.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Cost {
    pub item: String,
    pub millis: f64,
}

/// What kind of device memory an upload filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum UploadKind {
    /// A sampled texture; with `mips` the device adds a generated chain
    /// (about a third more memory than the bytes uploaded).
    Texture { mips: bool },
    /// Vertex or index data.
    Buffer,
    /// A uniform buffer (frame, material, object constants).
    Uniform,
}

/// One item the renderer put on the device, and its size.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Upload {
    pub item: String,
    #[serde(flatten)]
    pub kind: UploadKind,
    pub bytes: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    pub sampling: Sampling,
    pub materials: Vec<PlannedMaterial>,
    pub objects: Vec<PlannedObject>,
    pub variants: Vec<Variant>,
    /// Filled by the renderer: shader compiles, derived maps, meshes, uploads.
    pub costs: Vec<Cost>,
    /// Chord error per object (max, rms), world units; filled when built.
    pub chord_errors: Vec<(String, f64, f64)>,
    /// Shader files actually compiled this render (cache misses).
    pub compiled: Vec<String>,
    /// Filled by the renderer: every texture and buffer uploaded, in bytes.
    pub uploads: Vec<Upload>,
    /// Per tessellated object: factor mode, patches, predicted factors and
    /// how many patches clamp at the device's maximum (filled when built).
    pub tessellation: Vec<crate::render::tess::TessReport>,
    /// Objects of marching (shell-riding) techniques whose relief shell holds
    /// the eye: drawn from inside (filled when built).
    pub inside_shell: Vec<String>,
    /// Per vdm material: the table built (grid, downsampling, sampling,
    /// curvatures, bytes, cache; filled when built).
    pub vdm: Vec<crate::render::vdm::VdmReport>,
}

impl Plan {
    /// Plans `scene`; `analysis` adds the analysis variant of each technique.
    pub fn new(scene: &LoadedScene, analysis: bool) -> Plan {
        let desc = &scene.desc;
        let used: Vec<&String> = {
            let mut v: Vec<&String> = desc.objects.iter().map(|o| &o.material).collect();
            v.sort();
            v.dedup();
            v
        };
        let mut materials = Vec::new();
        let mut variants: Vec<Variant> = Vec::new();
        for name in used {
            let Some(m) = desc.materials.get(name) else {
                continue;
            };
            let Some(t) = technique::find(&m.technique) else {
                continue;
            };
            let needs_height = t.uses(MapKind::Height) || t.uses(MapKind::Displacement);
            let normal = t.uses(MapKind::Normal).then(|| match &m.normal_map {
                Some(p) => NormalSource::Loaded(scene.resolve(p)),
                None => NormalSource::Derived,
            });
            let height = needs_height || matches!(normal, Some(NormalSource::Derived));
            let mut derived_for: Vec<[f64; 2]> = Vec::new();
            if matches!(normal, Some(NormalSource::Derived)) {
                for o in desc.objects.iter().filter(|o| &o.material == name) {
                    let j = reference_jacobian(o);
                    if !derived_for.contains(&j) {
                        derived_for.push(j);
                    }
                }
            }
            materials.push(PlannedMaterial {
                name: name.clone(),
                technique: t.name,
                height,
                height_sampled: needs_height,
                normal,
                derived_for,
                albedo_map: m.albedo_map.is_some(),
            });
            let v = Variant {
                technique: t.name,
                analysis,
            };
            if !variants.contains(&v) {
                variants.push(v);
            }
        }
        let objects = desc
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let density = object_density(o);
                PlannedObject {
                    name: o.name.clone().unwrap_or_else(|| format!("object{i}")),
                    material: o.material.clone(),
                    surface: surface_kind(&o.surface).to_string(),
                    density,
                    triangles: 2 * density[0] as u64 * density[1] as u64,
                }
            })
            .collect();
        Plan {
            sampling: desc.image.sampling,
            materials,
            objects,
            variants,
            costs: Vec::new(),
            chord_errors: Vec::new(),
            compiled: Vec::new(),
            uploads: Vec::new(),
            tessellation: Vec::new(),
            inside_shell: Vec::new(),
            vdm: Vec::new(),
        }
    }

    pub fn techniques(&self) -> Vec<&'static TechniqueInfo> {
        let mut out: Vec<&'static TechniqueInfo> = Vec::new();
        for v in &self.variants {
            if let Some(t) = technique::find(v.technique)
                && !out.iter().any(|o| o.name == t.name)
            {
                out.push(t);
            }
        }
        out
    }

    pub fn record_upload(&mut self, item: impl Into<String>, kind: UploadKind, bytes: u64) {
        self.uploads.push(Upload {
            item: item.into(),
            kind,
            bytes,
        });
    }

    /// Bytes of every upload whose kind `pick` accepts.
    pub fn bytes_of(&self, pick: impl Fn(&UploadKind) -> bool) -> u64 {
        self.uploads
            .iter()
            .filter(|u| pick(&u.kind))
            .map(|u| u.bytes)
            .sum()
    }

    pub fn record(&mut self, item: impl Into<String>, took: Duration) {
        self.costs.push(Cost {
            item: item.into(),
            millis: took.as_secs_f64() * 1e3,
        });
    }

    /// The human-readable plan, with costs once built.
    pub fn explain(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!("plan (sampling: {:?})\n", self.sampling));
        s.push_str("  objects:\n");
        for o in &self.objects {
            let chord = self
                .chord_errors
                .iter()
                .find(|(n, _, _)| n == &o.name)
                .map(|(_, max, rms)| format!(", chord error max {max:.3e} rms {rms:.3e}"))
                .unwrap_or_default();
            s.push_str(&format!(
                "    {}: {} [{}x{}] = {} triangles, material {}{chord}\n",
                o.name, o.surface, o.density[0], o.density[1], o.triangles, o.material
            ));
        }
        if !self.inside_shell.is_empty() {
            s.push_str(&format!(
                "  eye inside the relief shell of: {} (marches start at the eye: the lowest level drawn facing it, the shell from behind, the side walls)\n",
                self.inside_shell.join(", ")
            ));
        }
        if !self.tessellation.is_empty() {
            s.push_str("  tessellation (CPU twin of the TCS factors, before culling):\n");
            for t in &self.tessellation {
                s.push_str(&format!(
                    "    {}: mode {}, {} patches, edge factors {:.2}..{:.2}, {} patches clamped at the device maximum {}\n",
                    t.object, t.mode, t.patches, t.min_factor, t.max_factor, t.clamped, t.max_level
                ));
            }
        }
        if !self.vdm.is_empty() {
            s.push_str("  vdm tables (view-dependent displacement precompute):\n");
            for v in &self.vdm {
                s.push_str(&format!("    {}\n", v.line()));
            }
        }
        s.push_str("  materials:\n");
        for m in &self.materials {
            let normal = match &m.normal {
                None => "none".to_string(),
                Some(NormalSource::Derived) => {
                    let js: Vec<String> = m
                        .derived_for
                        .iter()
                        .map(|[u, v]| format!("{u:.4}x{v:.4}"))
                        .collect();
                    format!("derived from height for |P_u|x|P_v| {}", js.join(", "))
                }
                Some(NormalSource::Loaded(p)) => format!("loaded {}", p.display()),
            };
            s.push_str(&format!(
                "    {}: technique {}, height map {}, normal map {normal}, albedo map {}\n",
                m.name,
                m.technique,
                match (m.height, m.height_sampled) {
                    (true, true) => "yes",
                    (true, false) => "only as the normal map's source",
                    _ => "no",
                },
                if m.albedo_map { "yes" } else { "no" },
            ));
        }
        s.push_str("  variants:\n");
        for v in &self.variants {
            s.push_str(&format!(
                "    {}{}\n",
                v.technique,
                if v.analysis { " +analysis" } else { "" }
            ));
        }
        if !self.compiled.is_empty() {
            s.push_str("  compiled:\n");
            for c in &self.compiled {
                s.push_str(&format!("    {c}\n"));
            }
        }
        if !self.uploads.is_empty() {
            s.push_str("  uploads:\n");
            for u in &self.uploads {
                s.push_str(&format!("    {:<48} {:>9} bytes\n", u.item, u.bytes));
            }
        }
        if !self.costs.is_empty() {
            s.push_str("  costs:\n");
            for c in &self.costs {
                s.push_str(&format!("    {:<48} {:>9.2} ms\n", c.item, c.millis));
            }
        }
        s
    }
}

pub fn surface_kind(s: &BaseSurface) -> &'static str {
    match s {
        BaseSurface::Plane { .. } => "plane",
        BaseSurface::Sphere { .. } => "sphere",
        BaseSurface::Cylinder { .. } => "cylinder",
        BaseSurface::Torus { .. } => "torus",
    }
}
