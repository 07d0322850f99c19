//! The std140 blocks of `glsl/common/bindings.glsl`, written field by field
//! (every member is a vec4, ivec4 or mat4, so std140 adds no hidden padding),
//! and the scene's lights in view space, as the frame block holds them.

use crate::lighting::Light;
use crate::scene::camera::Camera;
use crate::scene::desc::LightDesc;
use glam::{DMat4, DVec3, Mat4};

/// Appends std140 members in declaration order.
#[derive(Default)]
pub struct Std140 {
    bytes: Vec<u8>,
}

impl Std140 {
    /// Appends a `vec4` (16 bytes).
    pub fn vec4(&mut self, v: [f32; 4]) -> &mut Self {
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// Appends an `ivec4` (16 bytes).
    pub fn ivec4(&mut self, v: [i32; 4]) -> &mut Self {
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// Column-major, as GLSL reads a `mat4`.
    pub fn mat4(&mut self, m: Mat4) -> &mut Self {
        for x in m.to_cols_array() {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// Appends an f64 matrix as a `mat4`, rounded to f32 (64 bytes, column-major).
    pub fn dmat4(&mut self, m: DMat4) -> &mut Self {
        self.mat4(m.as_mat4())
    }
    /// The bytes written so far.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
}

/// Size of the frame block for `max_lights` lights.
pub fn frame_block_size(max_lights: usize) -> usize {
    64 + 16 * 3 + 32 * max_lights
}

/// The scene's lights in view space, as the shaders receive them.
pub fn view_lights(lights: &[LightDesc], camera: &Camera) -> Vec<Light> {
    view_lights_with(lights, |p| camera.to_view(p), |d| camera.dir_to_view(d))
}

/// The lights in view space, with `point` and `direction` taking world
/// positions and (unit) directions there.
pub fn view_lights_with(
    lights: &[LightDesc],
    point: impl Fn(DVec3) -> DVec3,
    direction: impl Fn(DVec3) -> DVec3,
) -> Vec<Light> {
    lights
        .iter()
        .map(|l| match l {
            LightDesc::Directional {
                direction: d,
                color,
                intensity,
            } => Light::directional(
                // Overflow-safe in f64 (validation refuses a zero vector;
                // were one to get here, the readback's finite check names it).
                direction(crate::scene::unit(DVec3::from(*d)).unwrap_or(DVec3::ZERO)),
                DVec3::from(*color),
                *intensity,
            ),
            LightDesc::Point {
                position,
                color,
                intensity,
            } => Light::point(
                point(DVec3::from(*position)),
                DVec3::from(*color),
                *intensity,
            ),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_pack_without_padding() {
        let mut w = Std140::default();
        w.mat4(Mat4::IDENTITY).vec4([1.0; 4]).ivec4([2; 4]);
        assert_eq!(w.bytes().len(), 64 + 16 + 16);
        assert_eq!(&w.bytes()[0..4], &1.0f32.to_le_bytes());
        assert_eq!(&w.bytes()[80..84], &2i32.to_le_bytes());
        assert_eq!(frame_block_size(4), 240);
    }
}
