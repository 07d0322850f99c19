//! The numbers every scene module checks against: the range a world
//! length or coordinate may take (the GPU gets them as f32), how a number
//! is shown in a message, and the overflow-safe unit vector. A leaf: it
//! names no other scene module.

use glam::DVec3;

/// Largest magnitude of a world coordinate (camera eye and target, point
/// light positions, translations), a world length (surface sizes and radii,
/// camera distance, height scale, times the object's scale) and a light's
/// colour, intensity or the background: the GPU gets them as f32, and the
/// squared distance between two such points (3 (2e18)^2 = 1.2e37) stays
/// below f32's 3.4e38.
pub const MAX_MAGNITUDE: f64 = 1e18;
/// Smallest non-zero world length (a surface size or radius, scale,
/// height scale, also times the object's scale): its square (1e-36) stays a
/// normal f32 (above 1.2e-38), so an object this small is still an object
/// on the GPU, not a zero-area one.
pub const MIN_LENGTH: f64 = 1e-18;
/// `v` for a message: plain where that is short, in exponent form
/// (`1e-300`) where the plain form would run to hundreds of digits.
pub fn show(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The representable range, as messages quote it.
pub const LENGTH_RANGE: &str = "1e-18..=1e18 (f32 on the GPU)";

/// `v / |v|` in f64 for any finite non-zero `v`, `None` for zero or a
/// non-finite component. Where `|v|^2` over- or underflows (a component
/// beyond about 1e154 or below about 1e-154) `v` is first divided by its
/// largest absolute component; elsewhere this is exactly glam's
/// `normalize`, so the directions of ordinary scenes keep every bit.
pub fn unit(v: DVec3) -> Option<DVec3> {
    let l2 = v.length_squared();
    if l2.is_finite() && l2 >= f64::MIN_POSITIVE {
        return Some(v.normalize());
    }
    let m = v.abs().max_element();
    if !(m.is_finite() && m > 0.0) {
        return None;
    }
    Some((v / m).normalize())
}
