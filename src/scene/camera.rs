//! The camera, in f64, shared by the GPU path and the CPU ground truth.
//!
//! Conventions: world is right-handed and y-up; view space looks down -z with
//! +y up; the projection is Vulkan's (clip y points down, depth in [0, 1]).
//! Rays go through pixel centres (x + 0.5, y + 0.5), pixel (0, 0) top-left.
//!
//! Precision: the GPU never sees world coordinates. Each object's
//! model-view matrix is composed in f64 relative to the eye
//! (`R_view * (T(object - eye) * R * S)`) and only then rounded to f32, so an
//! object 1e4 units from the origin renders as precisely as one at it.

use glam::{DMat3, DMat4, DVec2, DVec3, DVec4};

/// A ray in world space; `dir` is unit length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point, world units.
    pub origin: DVec3,
    /// Unit direction of travel.
    pub dir: DVec3,
}

impl Ray {
    /// The point `origin + t dir`, `t` in world units along the ray.
    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + self.dir * t
    }
}

/// A pinhole camera: position, orientation, vertical field of view, image size and clip planes.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Eye position in world space.
    pub eye: DVec3,
    /// World to view rotation (rows are right, up, -forward).
    pub view_rotation: DMat3,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Near clip distance along the view axis, world units (> 0); maps to depth 0.
    pub near: f64,
    /// Far clip distance along the view axis, world units; maps to depth 1.
    pub far: f64,
}

/// A unit "up" that is not parallel to `forward`, preferring world +y; at the
/// zenith it falls back to a horizontal direction so the orbit camera's
/// azimuth still orients the image.
fn safe_up(forward: DVec3, fallback: DVec3) -> DVec3 {
    let up = DVec3::Y;
    if forward.cross(up).length_squared() > 1e-12 {
        up
    } else {
        fallback
    }
}

impl Camera {
    /// A camera at `eye` looking at `target`.
    pub fn look_at(
        eye: DVec3,
        target: DVec3,
        up: DVec3,
        fov_y_deg: f64,
        (width, height): (u32, u32),
        (near, far): (f64, f64),
    ) -> Camera {
        // In f64 with overflow-safe scaling: a huge or tiny (finite,
        // non-zero) `up` or eye-to-target offset orients the camera as its
        // unit vector would. The scene's validation refuses a zero offset
        // and a zero `up`; the fallbacks only keep the library total.
        let forward = crate::scene::numbers::unit(target - eye).unwrap_or(DVec3::NEG_Z);
        let up_unit = crate::scene::numbers::unit(up).unwrap_or(DVec3::Y);
        // `up` itself where its cross product with `forward` cannot over- or
        // underflow (every ordinary scene, bit for bit as before), its unit
        // vector where it could.
        let up = if up.length_squared().is_finite() && up.length_squared() >= 1e-200 {
            up
        } else {
            up_unit
        };
        // Parallel or not is decided on the unit vectors, whatever |up| is.
        let up = if forward.cross(up_unit).length_squared() > 1e-12 {
            up
        } else {
            safe_up(forward, DVec3::NEG_Z)
        };
        let right = crate::scene::numbers::unit(forward.cross(up)).unwrap_or(DVec3::X);
        let true_up = right.cross(forward);
        let view_rotation = DMat3::from_cols(right, true_up, -forward).transpose();
        Camera {
            eye,
            view_rotation,
            fov_y_deg,
            width,
            height,
            near,
            far,
        }
    }

    /// An orbit camera: `elevation_deg` above the target's horizontal plane,
    /// `azimuth_deg` around +y measured from +z towards +x.
    pub fn orbit(
        target: DVec3,
        elevation_deg: f64,
        azimuth_deg: f64,
        distance: f64,
        fov_y_deg: f64,
        size: (u32, u32),
        clip: (f64, f64),
    ) -> Camera {
        let (el, az) = (elevation_deg.to_radians(), azimuth_deg.to_radians());
        let offset = DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos());
        let eye = target + offset * distance;
        // Seen from the zenith, "up" in the image points away from the camera's azimuth.
        let fallback = -DVec3::new(az.sin(), 0.0, az.cos());
        let up = safe_up(-offset, fallback);
        Camera::look_at(eye, target, up, fov_y_deg, size, clip)
    }

    /// Width over height of the image, in pixels.
    pub fn aspect(&self) -> f64 {
        self.width as f64 / self.height as f64
    }

    /// World direction the camera looks along.
    pub fn forward(&self) -> DVec3 {
        -self.view_rotation.row(2)
    }

    /// Vulkan projection: right-handed view, clip y down, depth in [0, 1].
    pub fn projection(&self) -> DMat4 {
        let mut p = DMat4::perspective_rh(
            self.fov_y_deg.to_radians(),
            self.aspect(),
            self.near,
            self.far,
        );
        p.y_axis.y = -p.y_axis.y;
        p
    }

    /// World → view for a point expressed relative to `origin`, i.e. the
    /// matrix that maps `q` to the view-space position of `origin + q`.
    pub fn view_from_offset(&self, origin: DVec3) -> DMat4 {
        let rel = self.view_rotation * (origin - self.eye);
        DMat4::from_cols(
            self.view_rotation.x_axis.extend(0.0),
            self.view_rotation.y_axis.extend(0.0),
            self.view_rotation.z_axis.extend(0.0),
            rel.extend(1.0),
        )
    }

    /// World → view, as a host engine's view matrix.
    pub fn view_matrix(&self) -> DMat4 {
        self.view_from_offset(DVec3::ZERO)
    }

    /// World point to view space (f64).
    pub fn to_view(&self, p: DVec3) -> DVec3 {
        self.view_rotation * (p - self.eye)
    }

    /// World direction to view space.
    pub fn dir_to_view(&self, d: DVec3) -> DVec3 {
        self.view_rotation * d
    }

    /// The ray through the centre of pixel (`x`, `y`), both integers.
    pub fn pixel_ray(&self, x: u32, y: u32) -> Ray {
        self.ray_at(x as f64 + 0.5, y as f64 + 0.5)
    }

    /// The ray through continuous pixel coordinates (0,0 = top-left corner).
    pub fn ray_at(&self, px: f64, py: f64) -> Ray {
        let tan = (self.fov_y_deg.to_radians() * 0.5).tan();
        let ndc_x = 2.0 * px / self.width as f64 - 1.0;
        let ndc_y = 2.0 * py / self.height as f64 - 1.0;
        let view_dir = DVec3::new(ndc_x * tan * self.aspect(), -ndc_y * tan, -1.0).normalize();
        Ray {
            origin: self.eye,
            dir: self.view_rotation.transpose() * view_dir,
        }
    }

    /// Continuous pixel coordinates of a world point and its view depth
    /// (positive in front), or `None` behind the camera.
    pub fn project(&self, p: DVec3) -> Option<(DVec2, f64)> {
        let v = self.to_view(p);
        if v.z >= 0.0 {
            return None;
        }
        let clip = self.projection() * DVec4::new(v.x, v.y, v.z, 1.0);
        let ndc = clip.truncate() / clip.w;
        Some((
            DVec2::new(
                (ndc.x + 1.0) * 0.5 * self.width as f64,
                (ndc.y + 1.0) * 0.5 * self.height as f64,
            ),
            -v.z,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera::orbit(DVec3::ZERO, 30.0, 40.0, 5.0, 45.0, (320, 200), (0.1, 100.0))
    }

    #[test]
    fn pixel_ray_reprojects_to_its_pixel_centre() {
        let c = cam();
        for (x, y) in [(0, 0), (319, 199), (160, 100), (17, 123)] {
            let r = c.pixel_ray(x, y);
            let (px, depth) = c.project(r.at(3.7)).unwrap();
            assert!((px.x - (x as f64 + 0.5)).abs() < 1e-9, "{px:?}");
            assert!((px.y - (y as f64 + 0.5)).abs() < 1e-9, "{px:?}");
            assert!(depth > 0.0);
        }
    }

    #[test]
    fn top_of_image_is_up_and_target_is_centred() {
        let c = cam();
        let (centre, _) = c.project(DVec3::ZERO).unwrap();
        assert!((centre - DVec2::new(160.0, 100.0)).length() < 1e-9);
        let (above, _) = c.project(DVec3::new(0.0, 0.5, 0.0)).unwrap();
        assert!(above.y < centre.y, "world +y appears higher (smaller row)");
    }

    #[test]
    fn zenith_orbit_is_finite_and_looks_down() {
        let c = Camera::orbit(DVec3::ZERO, 90.0, 0.0, 2.0, 45.0, (64, 64), (0.1, 10.0));
        assert!(c.view_rotation.is_finite());
        assert!((c.forward() - DVec3::NEG_Y).length() < 1e-12);
    }

    #[test]
    fn relative_view_matrix_matches_f64_at_1e4_units() {
        let c = Camera::orbit(
            DVec3::splat(1e4),
            20.0,
            10.0,
            3.0,
            45.0,
            (64, 64),
            (0.1, 10.0),
        );
        let origin = DVec3::splat(1e4) + DVec3::new(0.25, 0.0, -0.125);
        let m = c.view_from_offset(origin).as_mat4();
        let q = glam::Vec3::new(0.001, 0.0, 0.002);
        let gpu = m.transform_point3(q).as_dvec3();
        let exact = c.to_view(origin + q.as_dvec3());
        assert!((gpu - exact).length() < 1e-6, "{}", (gpu - exact).length());
    }
}
