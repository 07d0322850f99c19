//! The cost model: device-independent figures of what a technique's
//! fragment stage did, from the analysis render's cost target (location 3,
//! `glsl/common/cost.glsl`): per pixel the texel fetches, gathers and
//! filtered samples of the fragment the pixel shows, and its search steps.
//!
//! A CPU rasteriser's milliseconds do not carry to a GPU; these counts do.
//! The step figures over pixel blocks are the divergence a SIMD machine
//! pays: a block shades together, under one mask, for as long as its
//! slowest pixel searches, so `steps_max_block8` (4 x 2 pixels, llvmpipe's
//! and an 8-wide SIMD's block) and `steps_max_block32` (8 x 4 pixels, a
//! 32-wide wave) are the mean over blocks of the block's largest count.

use serde::{Deserialize, Serialize};

/// Block sides `(columns, rows)` of the SIMD8 and SIMD32 figures.
pub const BLOCK8: (u32, u32) = (4, 2);
/// See [`BLOCK8`].
pub const BLOCK32: (u32, u32) = (8, 4);

/// The cost model of one render. Keys are stable (`asperity accuracy
/// --json`'s `cost_model`, the bench rows).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CostModel {
    /// Pixels some object drew (the means are over these).
    pub covered_pixels: u64,
    /// Texture instructions per covered pixel: texel fetches, gathers and
    /// filtered samples.
    pub fetches_per_pixel: f64,
    /// Of them, `textureGather`s (one instruction, four texels).
    pub gathers_per_pixel: f64,
    /// Of them, filtered samples (`texture`, `textureGrad`: hardware
    /// sampling).
    pub filtered_per_pixel: f64,
    /// Search steps per covered pixel (height samples of a march, node
    /// tests, cone steps; `asp_iterations`).
    pub steps_mean: f64,
    /// The largest step count of a pixel.
    pub steps_max: f64,
    /// Mean over the 4 x 2 blocks with a covered pixel of the block's
    /// largest step count.
    pub steps_max_block8: f64,
    /// Mean over the 8 x 4 blocks with a covered pixel of the block's
    /// largest step count.
    pub steps_max_block32: f64,
}

/// The cost model of a `width x height` frame from its cost target `cost`
/// and base-uv target `base` (row-major; a pixel is covered where the
/// object id, `base[i][2]`, is set). `None` when the sizes disagree; all
/// zero with no covered pixel.
pub fn cost_model(
    cost: &[[f32; 4]],
    base: &[[f32; 4]],
    width: u32,
    height: u32,
) -> Option<CostModel> {
    let n = width as usize * height as usize;
    if cost.len() != n || base.len() != n {
        return None;
    }
    let covered = |i: usize| base[i][2] > 0.0;
    let mut m = CostModel::default();
    let (mut fetches, mut gathers, mut filtered, mut steps) = (0.0, 0.0, 0.0, 0.0);
    for (_, c) in cost.iter().enumerate().filter(|(i, _)| covered(*i)) {
        m.covered_pixels += 1;
        fetches += f64::from(c[0]);
        gathers += f64::from(c[1]);
        filtered += f64::from(c[2]);
        steps += f64::from(c[3]);
        m.steps_max = m.steps_max.max(f64::from(c[3]));
    }
    if m.covered_pixels == 0 {
        return Some(m);
    }
    let px = m.covered_pixels as f64;
    m.fetches_per_pixel = (fetches + gathers + filtered) / px;
    m.gathers_per_pixel = gathers / px;
    m.filtered_per_pixel = filtered / px;
    m.steps_mean = steps / px;
    let step = |x: u32, y: u32| {
        let i = (y * width + x) as usize;
        covered(i).then(|| f64::from(cost[i][3]))
    };
    m.steps_max_block8 = block_max_mean(width, height, BLOCK8, &step);
    m.steps_max_block32 = block_max_mean(width, height, BLOCK32, &step);
    Some(m)
}

/// Mean over the `(bw, bh)` blocks tiling the frame from its top-left
/// corner (the last ones cut at the edges) that hold a value of the
/// block's largest value; 0 with none.
fn block_max_mean(
    width: u32,
    height: u32,
    (bw, bh): (u32, u32),
    value: &dyn Fn(u32, u32) -> Option<f64>,
) -> f64 {
    let (mut sum, mut blocks) = (0.0, 0u64);
    for by in (0..height).step_by(bh as usize) {
        for bx in (0..width).step_by(bw as usize) {
            let largest = (by..(by + bh).min(height))
                .flat_map(|y| (bx..(bx + bw).min(width)).map(move |x| (x, y)))
                .filter_map(|(x, y)| value(x, y))
                .reduce(f64::max);
            if let Some(v) = largest {
                sum += v;
                blocks += 1;
            }
        }
    }
    if blocks == 0 {
        0.0
    } else {
        sum / blocks as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An 8 x 4 frame: steps = x + 10 y on covered pixels, the right half
    /// of the bottom row uncovered.
    fn frame() -> (Vec<[f32; 4]>, Vec<[f32; 4]>) {
        let (mut cost, mut base) = (vec![], vec![]);
        for y in 0..4u32 {
            for x in 0..8u32 {
                let covered = !(y == 3 && x >= 4);
                let s = if covered { (x + 10 * y) as f32 } else { 0.0 };
                cost.push([2.0, 1.0, 0.0, s]);
                base.push([0.0, 0.0, if covered { 1.0 } else { 0.0 }, s]);
            }
        }
        (cost, base)
    }

    #[test]
    fn block_figures_are_the_mean_of_each_blocks_largest_step_count() {
        let (cost, base) = frame();
        let m = cost_model(&cost, &base, 8, 4).unwrap();
        assert_eq!(m.covered_pixels, 28);
        assert_eq!(m.fetches_per_pixel, 3.0);
        assert_eq!(m.gathers_per_pixel, 1.0);
        // 4 x 2 blocks: rows 0-1 give maxima 13 and 17, rows 2-3 give 33
        // (row 3's left half) and 27 (row 2 only: row 3's right half is
        // uncovered).
        assert_eq!(m.steps_max_block8, (13.0 + 17.0 + 33.0 + 27.0) / 4.0);
        // One 8 x 4 block: its largest covered count, 33.
        assert_eq!(m.steps_max_block32, 33.0);
        assert_eq!(m.steps_max, 33.0);
        let sum: f64 = (0..28).map(|i| f64::from((i % 8) + 10 * (i / 8))).sum();
        assert_eq!(m.steps_mean, sum / 28.0);
    }

    #[test]
    fn an_empty_frame_has_zero_figures_and_a_wrong_size_none() {
        let (cost, mut base) = frame();
        for b in &mut base {
            b[2] = 0.0;
        }
        assert_eq!(cost_model(&cost, &base, 8, 4), Some(CostModel::default()));
        assert_eq!(cost_model(&cost, &base, 8, 3), None);
    }
}
