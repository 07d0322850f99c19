//! `--explain`: the plan in words, one section after another.

use crate::render::derived;
use crate::render::maps::NormalSource;
use crate::render::plan::device::LAVAPIPE_PATCH_SPLIT;
use crate::render::plan::types::{DrawMode, Plan, PlannedObject, accumulation_words};

impl Plan {
    /// The human-readable plan: the device and what was decided for it,
    /// the objects, the notes on them, the tessellation twin, the
    /// materials, then the variants, passes and uploads.
    pub fn explain(&self) -> String {
        let mut s = String::new();
        self.explain_device(&mut s);
        s.push_str("  objects:\n");
        for o in &self.objects {
            self.explain_object(o, &mut s);
        }
        self.explain_notes(&mut s);
        self.explain_tessellation(&mut s);
        self.explain_materials(&mut s);
        self.explain_pipelines(&mut s);
        s
    }

    /// The plan's sampling and size, the device, the workarounds in force,
    /// what `technique = "auto"` chose.
    fn explain_device(&self, s: &mut String) {
        s.push_str(&format!(
            "plan (sampling: {:?}, {}x{})\n",
            self.sampling, self.image[0], self.image[1]
        ));
        s.push_str(&format!(
            "  device: {} (max image side {}, max tessellation level {})\n",
            self.device.device,
            self.device.max_image_dimension_2d,
            self.device.max_tessellation_level
        ));
        for w in &self.workarounds {
            s.push_str(&format!("  workaround {}: {}\n", w.name, w.why));
        }
        for d in &self.auto {
            for line in d.explain(6) {
                s.push_str(&format!("  {line}\n"));
            }
        }
    }

    /// One object: its mesh, and how its walls, patches and draws are drawn.
    fn explain_object(&self, o: &PlannedObject, s: &mut String) {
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
        if let Some(c) = &o.cell_levels {
            s.push_str(&format!(
                "      adaptive mesh over the {}x{} patch cells for {} px at the scene's camera (levels: {}), shared edges at the finer side's level, fanned on the coarser\n",
                c.grid[0],
                c.grid[1],
                c.max_error_px,
                c.histogram()
                    .iter()
                    .map(|(l, n)| format!("{l}: {n} cells"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        if let Some(sides) = o.sides {
            let skirt = self.materials[o.material_index]
                .walls
                .is_some_and(|k| self.variants[k].skirt);
            let how = if o.draws.contains(&DrawMode::OutsideWall) && skirt {
                ": a skirt drawn on the boundary (the side walls from the lowest level up to the exact bilinear h there, per pixel)"
            } else if o.draws.contains(&DrawMode::OutsideWall) {
                ": the side walls drawn from outside too (a wall point below the surface at its boundary is a wall hit, above it the march starts there)"
            } else if o.draws.contains(&DrawMode::InsideWall) {
                ": the side walls drawn from inside the shell"
            } else {
                ""
            };
            s.push_str(&format!("      relief_sides {}{how}\n", sides.word()));
        }
        if let Some(g) = &o.quad_grid {
            s.push_str(&format!(
                "      drawn as {} quad patches (the quad domain) on a grid whose inner lines lie on texel centres, {} x {} texels apart\n",
                u64::from(g.nu) * u64::from(g.nv),
                g.texels[0],
                g.texels[1],
            ));
        }
        if o.patches_per_draw > 0 {
            s.push_str(&format!(
                "      drawn {} patches per draw ({})\n",
                o.patches_per_draw, LAVAPIPE_PATCH_SPLIT.name
            ));
        }
    }

    /// The texel sizes, the warnings, the objects whose shell holds the eye.
    fn explain_notes(&self, s: &mut String) {
        for (name, [u, v]) in &self.texel_sizes {
            s.push_str(&format!(
                "  {name}: a height texel spans {u:.4e} x {v:.4e} world units (u x v)\n"
            ));
        }
        for w in &self.warnings {
            s.push_str(&format!("  warning: {w}\n"));
        }
        if !self.inside_shell.is_empty() {
            s.push_str(&format!(
                "  eye inside the relief shell of: {} (marches start at the eye: the lowest level drawn facing it, the shell from behind, the side walls)\n",
                self.inside_shell.join(", ")
            ));
        }
    }

    /// The tessellation twin's prediction per tessellated object.
    fn explain_tessellation(&self, s: &mut String) {
        if !self.tessellation.is_empty() {
            s.push_str("  tessellation (CPU twin of the TCS factors, before culling):\n");
            for t in &self.tessellation {
                s.push_str(&format!(
                    "    {}: mode {}, {} patches, edge factors {:.2}..{:.2}, {} patches clamped at the device maximum {}\n",
                    t.object, t.mode, t.patches, t.min_factor, t.max_factor, t.clamped, t.max_level
                ));
                if let Some(n) = t.triangles {
                    s.push_str(&format!(
                        "      {n} triangles from the tessellator, every patch drawn\n"
                    ));
                }
                if !t.edge_levels.is_empty() {
                    let bins: Vec<String> = t
                        .edge_levels
                        .iter()
                        .map(|(l, n)| format!("{l}: {n}"))
                        .collect();
                    s.push_str(&format!(
                        "      edge levels (patch edges): {}\n",
                        bins.join(", ")
                    ));
                }
                if t.better_diagonal > 0 {
                    s.push_str(&format!(
                        "      {} quad patches kept at level 1 by their better diagonal (drawn along it: the device's level-1 diagonal is probed at prepare)\n",
                        t.better_diagonal
                    ));
                }
            }
        }
    }

    /// Each material: its technique, maps, tunables and derived maps.
    fn explain_materials(&self, s: &mut String) {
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
                Some(NormalSource::Pixels([w, h])) => format!("given as {w}x{h} pixels"),
            };
            s.push_str(&format!(
                "    {}: technique {}, height map {}, normal map {normal}, albedo map {}\n",
                m.name,
                m.technique,
                match (m.height, m.height_sampled) {
                    (true, true) => "yes",
                    (true, false) => "only as a derived map's source",
                    _ => "no",
                },
                if m.albedo_map { "yes" } else { "no" },
            ));
            let set = m.tunables.describe_explicit();
            if !set.is_empty() {
                s.push_str(&format!("      tunables set: {}\n", set.join(", ")));
            }
            if let Some(h) = &m.height_map {
                s.push_str(&format!(
                    "      height map: {}x{} texels, {}-bit, {} channel(s), {}\n",
                    h.width,
                    h.height,
                    h.bits,
                    h.channels,
                    h.height_rule()
                ));
            }
            if let Some(r) = &m.height_rule {
                s.push_str(&format!("      height rule: {r}\n"));
            }
            if let Some([w, h]) = m.albedo_size {
                s.push_str(&format!("      albedo map: {w}x{h} texels, sRGB 8-bit\n"));
            }
            for d in &m.derived {
                s.push_str(&format!("      {}\n", derived::explain(d, &m.name)));
            }
        }
    }

    /// The variants, the passes, the accumulation target and the uploads.
    fn explain_pipelines(&self, s: &mut String) {
        s.push_str("  variants:\n");
        for v in &self.variants {
            s.push_str(&format!("    {}\n", v.label()));
        }
        s.push_str("  passes:\n");
        for p in &self.passes {
            s.push_str(&format!("    {} [{}]\n", p.name, p.techniques.join(", ")));
        }
        if let Some(f) = self.accumulation {
            s.push_str(&format!(
                "  accumulation target: {} (the multi-pass materials blend into it)\n",
                accumulation_words(f)
            ));
        }
        s.push_str("  uploads:\n");
        for u in &self.uploads {
            s.push_str(&format!("    {:<48} {:>9} bytes\n", u.item, u.bytes));
        }
    }
}
