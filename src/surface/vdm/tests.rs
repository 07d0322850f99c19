//! VDM precompute checks at 32x32 texels x 4 θ x 16 φ x 4 curvatures.

use std::f64::consts::FRAC_PI_2;

use glam::{DVec2, DVec3};

use super::*;
use crate::surface::generators::{Constant, GeneratorDesc, MapSize, Ramp};
use crate::surface::sample::sample_bilinear;

const N: u32 = 32;

fn params(s_texels: f64, curvatures: CurvatureRange) -> VdmParams {
    VdmParams {
        theta_samples: 4,
        phi_samples: 16,
        curvatures,
        ..VdmParams::new(s_texels, 1.0)
    }
}

fn bricks() -> HeightMap {
    // bricks-plane's bricks at 32 texels.
    crate::surface::generators::fixtures::bricks(N)
}

fn cobbles() -> HeightMap {
    crate::surface::generators::fixtures::cobbles(N)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("asperity-vdm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn constant_map_closed_forms() {
    let h0 = 0.25;
    let map = GeneratorDesc::Constant(Constant {
        size: MapSize::square(8),
        value: h0,
    })
    .generate()
    .unwrap();
    let h0 = map.value(0, 0);
    let s = 3.0;
    let tracer = Tracer::new(&map, AddressMode::Repeat, s);
    let slab = s * (1.0 - h0);
    let mut worst = 0.0f64;
    for i in 0..8 {
        let theta = (f64::from(i) + 0.5) * FRAC_PI_2 / 8.0;
        for j in 0..16 {
            let phi = f64::from(j) * 0.4;
            // c = 0: the slab depth over cos θ.
            let d = tracer.depth(3.0, 5.0, theta, phi, 0.0).unwrap();
            worst = worst.max((d - slab / theta.cos()).abs() / (slab / theta.cos()));
            // c ≠ 0: the ray against the circle of radius 1/c - D about the
            // centre: c² t² - 2 c cosθ t + 1 - (1 - cD)² = 0.
            for c in [0.05, -0.05, 0.12] {
                let q = 1.0 - (1.0 - c * slab).powi(2);
                let disc = theta.cos().powi(2) - q;
                let want = (disc >= 0.0).then(|| q / (c * (theta.cos() + disc.sqrt())));
                let got = tracer.depth(3.0, 5.0, theta, phi, c);
                match (got, want) {
                    (Some(g), Some(w)) => worst = worst.max((g - w).abs() / w),
                    (None, None) => {}
                    _ => panic!("θ {theta} c {c}: got {got:?}, want {want:?}"),
                }
            }
        }
    }
    // Measured 2.4e-16 relative.
    assert!(worst < 1e-12, "worst relative error {worst}");

    // The max-view angle: cos θ_max = sqrt(1 - (1 - cD)²) for c > 0.
    let p = VdmParams {
        theta_samples: 8,
        phi_samples: 4,
        curvatures: CurvatureRange::covering(-0.12, 0.12, 3),
        ..VdmParams::new(s, 1.0)
    };
    let raw = RawTable::compute(&map, &p, None).unwrap();
    let c = p.curvatures.value(2);
    let want = (1.0 - (1.0 - c * slab).powi(2)).sqrt().acos();
    let got = f64::from(raw.max_view_angle(2, 2, 1, 2));
    // 12 halvings of an 11.25° bracket: 0.003°; f32 storage.
    assert!((got - want).abs() < 1e-4, "θ_max {got} vs {want}");
    assert_eq!(
        f64::from(raw.max_view_angle(2, 2, 1, 0)),
        FRAC_PI_2 as f32 as f64
    );
    // Misses beyond θ_max hold the chord fill.
    let ti = 7;
    assert!(p.theta(ti) > want);
    assert_eq!(raw.depth(2, 2, ti, 1, 2), None);
    let chord = 2.0 * p.theta(ti).cos() / c;
    assert!((f64::from(raw.filled(2, 2, ti, 1, 2)) - chord).abs() < 1e-5 * chord);
}

#[test]
fn ramp_closed_form() {
    // Texel i holds (i + 0.5) / W: with clamp addressing the bilinear
    // reconstruction is h = (X + 0.5) / W between the first and last centres.
    let map = GeneratorDesc::Ramp(Ramp {
        size: MapSize {
            width: N,
            height: 4,
        },
        from: 0.0,
        to: 1.0,
    })
    .generate()
    .unwrap();
    let s = 4.0;
    let g = 1.0 / f64::from(N);
    let tracer = Tracer::new(&map, AddressMode::Clamp, s);
    let mut checked = 0;
    let mut worst = 0.0f64;
    for x in 0..N {
        let x0 = f64::from(x);
        let h0 = map.value(x, 1);
        for i in 0..8 {
            let theta = (f64::from(i) + 0.5) * FRAC_PI_2 / 8.0;
            for phi in [0.0, 0.7, 2.0, std::f64::consts::PI] {
                // S - t cosθ = S (h0 + g t sinθ cosφ).
                let den = theta.cos() + s * g * theta.sin() * phi.cos();
                let t = s * (1.0 - h0) / den;
                let xh = x0 + t * theta.sin() * phi.cos();
                if den <= 0.0 || !(0.0..=f64::from(N - 1)).contains(&xh) {
                    continue;
                }
                let got = tracer.depth(x0, 1.0, theta, phi, 0.0).unwrap();
                worst = worst.max((got - t).abs());
                checked += 1;
            }
        }
    }
    assert!(checked > 600, "{checked}");
    // Measured 2.7e-15 texels (the texels are 16-bit: exactly linear?
    // they are quantised, so allow the quantisation's slope error).
    assert!(worst < 1e-3, "worst {worst}");
}

#[test]
fn tracer_heights_are_the_ground_truth_reconstruction() {
    let map = bricks();
    let tracer = Tracer::new(&map, AddressMode::Repeat, 1.0);
    for k in 0..500 {
        let (x, y) = (
            f64::from(k) * 0.173 - 7.0,
            f64::from(k * 7 % 500) * 0.091 - 3.0,
        );
        let h = tracer.height(x, y);
        let uv = DVec2::new((x + 0.5) / f64::from(N), (y + 0.5) / f64::from(N));
        let want = sample_bilinear(&map, uv, AddressMode::Repeat);
        assert!((h - want).abs() < 1e-12, "{x},{y}: {h} vs {want}");
    }
}

#[test]
fn curved_path_tends_to_the_straight_one() {
    let map = cobbles();
    let tracer = Tracer::new(&map, AddressMode::Repeat, 2.0);
    let mut worst = 0.0f64;
    for k in 0..400 {
        let (x, y) = (f64::from(k % 32), f64::from(k / 32 % 32));
        let theta = 0.1 + 1.3 * f64::from(k % 7) / 6.0;
        let phi = f64::from(k) * 0.37;
        let flat = tracer.depth(x, y, theta, phi, 0.0).unwrap();
        for c in [1e-9, -1e-9] {
            let curved = tracer.depth(x, y, theta, phi, c).unwrap();
            worst = worst.max((curved - flat).abs());
        }
    }
    // O(c t²) apart: t < 60 texels gives < 4e-6.
    assert!(worst < 1e-5, "worst {worst}");
}

#[test]
fn raw_table_is_deterministic_and_matches_the_tracer() {
    let map = cobbles();
    let p = params(1.5, CurvatureRange::covering(-0.1, 0.1, 4));
    let a = RawTable::compute(&map, &p, None).unwrap();
    // One thread gives the same table as the pool (without the `parallel`
    // feature the build is sequential anyway).
    #[cfg(feature = "parallel")]
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    #[cfg(feature = "parallel")]
    {
        let b = one.install(|| RawTable::compute(&map, &p, None).unwrap());
        assert!(a.depth == b.depth && a.mvm == b.mvm);
    }
    let tracer = Tracer::new(&map, p.address, 1.5);
    for (x, y, ti, pj, ck) in [(0, 0, 0, 0, 0), (5, 9, 3, 11, 3), (31, 31, 2, 15, 1)] {
        let want = tracer.depth(
            f64::from(x),
            f64::from(y),
            p.theta(ti),
            p.phi(pj),
            p.curvatures.value(ck),
        );
        assert_eq!(a.depth(x, y, ti, pj, ck), want.map(|d| d as f32));
    }
    // The factorisation is deterministic too.
    let fa = a.factorize(4, 2);
    #[cfg(feature = "parallel")]
    let fb = one.install(|| a.factorize(4, 2));
    #[cfg(not(feature = "parallel"))]
    let fb = a.factorize(4, 2);
    assert_eq!(fa, fb);
}

#[test]
fn full_rank_reconstructs_exactly() {
    let map = bricks();
    let p = params(1.28, CurvatureRange::covering(-0.15, 0.15, 4));
    let raw = RawTable::compute(&map, &p, None).unwrap();
    assert!(raw.miss_fraction() > 0.01, "{}", raw.miss_fraction());
    let full = raw.factorize(p.columns(), p.mvm_columns());
    assert_eq!(full.k as usize, p.columns());
    let err = measure(&raw, &full);
    // Measured: max 9.5e-7 texels (f32 rounding), RMSE 1.1e-7, no hit/miss
    // disagreement.
    assert!(err.depth.max < 1e-4, "{:?}", err.depth);
    assert_eq!(err.hit_miss_disagreement, 0.0);
}

/// The factors bit for bit (the singular values travel as JSON text, to
/// within an ulp).
fn assert_same_factors(a: &Compressed, b: &Compressed) {
    assert_eq!((a.k, a.k_mvm), (b.k, b.k_mvm));
    assert!(a.d_weights == b.d_weights && a.d_basis == b.d_basis);
    assert!(a.mvm_weights == b.mvm_weights && a.mvm_basis == b.mvm_basis);
}

#[test]
fn cache_hits_on_the_same_inputs_only() {
    let dir = scratch("cache");
    // Eleven builds: a 16x16 map and 2 x 8 directions keep it short.
    let map = downsample(&cobbles(), 16).0;
    let p = VdmParams {
        theta_samples: 2,
        phi_samples: 8,
        ..params(1.0, CurvatureRange::covering(-0.05, 0.1, 4))
    };
    let opts = BuildOptions {
        cache_dir: Some(dir.clone()),
        progress: None,
    };
    let first = build(&map, &p, &opts).unwrap();
    assert!(!first.cache_hit);
    let second = build(&map, &p, &opts).unwrap();
    assert!(second.cache_hit);
    assert_same_factors(&second.compressed, &first.compressed);
    assert_eq!(second.stats.entries, first.stats.entries);
    let changed = [
        VdmParams {
            height_scale: 1.1,
            ..p
        },
        VdmParams {
            world_per_texel: 0.9,
            ..p
        },
        VdmParams {
            theta_samples: 3,
            ..p
        },
        VdmParams {
            phi_samples: 4,
            ..p
        },
        VdmParams {
            curvatures: CurvatureRange::covering(-0.05, 0.12, 4),
            ..p
        },
        VdmParams { k: 4, ..p },
        VdmParams { k_mvm: 2, ..p },
        VdmParams {
            address: AddressMode::Clamp,
            ..p
        },
    ];
    for q in &changed {
        assert!(!build(&map, q, &opts).unwrap().cache_hit, "{q:?}");
    }
    // A different map with the same parameters.
    let mut other = map.texels().to_vec();
    other[0] ^= 1;
    let other = HeightMap::from_fn(16, 16, map.bits(), |i, j| {
        f64::from(other[(j * 16 + i) as usize]) / f64::from(map.bits().max_value())
    })
    .unwrap();
    assert!(!build(&other, &p, &opts).unwrap().cache_hit);
    // A corrupt cache file is rebuilt, not trusted.
    let path = dir.join(format!("{:016x}.vdm", first.key));
    std::fs::write(&path, b"ASPVDM\0\x01garbage").unwrap();
    assert!(!build(&map, &p, &opts).unwrap().cache_hit);
    assert!(matches!(
        VdmTable::from_bytes(b"nope", Path::new("x")),
        Err(VdmError::Corrupt { .. })
    ));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gpu_layout_holds_the_f16_factors() {
    let map = cobbles();
    let p = VdmParams {
        k: 6,
        k_mvm: 3,
        ..params(1.0, CurvatureRange::covering(-0.05, 0.1, 4))
    };
    let table = build(&map, &p, &BuildOptions::default()).unwrap();
    let gpu = table.gpu_layout();
    assert_eq!((gpu.d_weights.width, gpu.d_weights.layers), (N, 2));
    assert_eq!(
        (gpu.d_eigen.width, gpu.d_eigen.height, gpu.d_eigen.layers),
        (16, 4, 8)
    );
    assert_eq!((gpu.mvm_eigen.height, gpu.mvm_eigen.layers), (1, 4));
    assert_eq!(gpu.d_eigen.address_u, AddressMode::Repeat);
    assert_eq!(gpu.d_eigen.address_v, AddressMode::Clamp);
    let half = table.compressed.to_f16();
    let groups = 2;
    for (x, y, ti, pj, ck) in [(3, 4, 0, 5, 0), (31, 0, 3, 15, 3), (10, 20, 2, 7, 1)] {
        let mut sum = 0.0f32;
        for g in 0..groups {
            let w = gpu.d_weights.texel(x, y, g);
            let e = gpu.d_eigen.texel(pj, ti, ck * groups + g);
            sum += (0..4).map(|c| w[c] * e[c]).sum::<f32>();
        }
        let row = (y * N + x) as usize;
        let col = ((ck * 4 + ti) * 16 + pj) as usize;
        let want = half.depth(row, col);
        assert!(
            (sum - want).abs() <= 1e-5 * want.abs().max(1.0),
            "{sum} vs {want}"
        );
        // The padding channels of the last group are zero.
        assert_eq!(gpu.d_weights.texel(x, y, 1)[2..], [0.0, 0.0]);
    }
    // Sizes: 8 bytes a texel.
    assert_eq!(gpu.d_weights.bytes.len(), 32 * 32 * 2 * 8);
    assert_eq!(gpu.total_bytes() as u64, table.stats.compressed_bytes);
    // The file round-trips.
    let back = VdmTable::from_bytes(&table.to_bytes(), Path::new("t")).unwrap();
    assert_same_factors(&back.compressed, &table.compressed);
    assert_eq!(back.params, table.params);
}

#[test]
fn bad_parameters_are_refused() {
    let map = cobbles();
    let p = params(1.0, CurvatureRange::covering(-0.05, 0.1, 4));
    let bad = [
        VdmParams { k: 0, ..p },
        VdmParams { k: 17, ..p },
        VdmParams {
            height_scale: f64::NAN,
            ..p
        },
        VdmParams {
            world_per_texel: 0.0,
            ..p
        },
        VdmParams {
            theta_samples: 0,
            ..p
        },
        VdmParams {
            curvatures: CurvatureRange::covering(-1.0, 1.0, 4),
            ..p
        },
    ];
    for q in bad {
        assert!(matches!(
            build(&map, &q, &BuildOptions::default()),
            Err(VdmError::InvalidParameter { .. })
        ));
    }
}

#[test]
fn downsampling_box_filters() {
    let map = HeightMap::from_fn(10, 6, BitDepth::Sixteen, |i, j| f64::from(i + j) / 20.0).unwrap();
    let (small, f) = downsample(&map, 4);
    assert_eq!((f, small.width(), small.height()), (3, 4, 2));
    // Block (0, 0): texels i, j in 0..3 -> mean (i + j) / 20 = 2 / 20.
    assert!((small.value(0, 0) - 0.1).abs() < 1e-4);
    // The last column averages the single texel column 9 (rows 0..3).
    assert!((small.value(3, 0) - 10.0 / 20.0).abs() < 1e-4);
    assert_eq!(downsample(&map, 10).1, 1);
}

#[test]
fn direction_angles_invert_the_ray() {
    let (theta, phi) = (0.7f64, 4.0f64);
    let dir = DVec3::new(
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        -theta.cos(),
    );
    let (t, p) = direction_angles(dir * 3.0);
    assert!((t - theta).abs() < 1e-12 && (p - phi).abs() < 1e-12);
}

#[test]
fn two_curvature_samples_take_zero_and_the_wider_side() {
    // Two samples cannot hold both signs with 0 on a sample; they gave an
    // infinite step ("step: inf", refused) before.
    let up = CurvatureRange::covering(-0.1, 0.2, 2);
    assert_eq!((up.zero_index, up.step), (0, 0.2));
    assert_eq!((up.value(0), up.value(1)), (0.0, 0.2));
    let down = CurvatureRange::covering(-0.3, 0.1, 2);
    assert_eq!((down.zero_index, down.step), (1, 0.3));
    assert_eq!((down.value(0), down.value(1)), (-0.3, 0.0));
    let mut p = params(1.0, up);
    p.validate(8, 8).unwrap();
    p.curvatures = down;
    p.validate(8, 8).unwrap();
}
