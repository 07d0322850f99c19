//! Randomised truncated SVD of a large f32 matrix (Halko, Martinsson and
//! Tropp's range finder with power iterations), hand-written: the matrix is
//! only ever read (in f32, through a map on each entry) and multiplied by
//! thin f64 blocks; the small dense work is classical Gram–Schmidt applied
//! twice and a one-sided Jacobi SVD. Every reduction runs over a fixed
//! number of row chunks summed in order, so the result does not depend on
//! the number of threads.

use super::par::*;

/// Row chunks of the `Aᵀ X` reduction (fixed, for determinism).
const CHUNKS: usize = 64;

/// A read-only row-major `rows x cols` matrix whose entries pass through
/// `value` on every read.
pub(super) struct Matrix<'a, F: Fn(f32) -> f32 + Sync> {
    pub(super) data: &'a [f32],
    pub(super) rows: usize,
    pub(super) cols: usize,
    pub(super) value: F,
}

/// `A ≈ W Bᵀ`: `weights` is `rows x k` (row-major, left singular vectors
/// times the singular values), `basis` is `cols x k` (orthonormal columns),
/// `singular` the `k` singular values, descending.
#[derive(Clone, Debug)]
pub(super) struct Factors {
    pub(super) k: usize,
    pub(super) weights: Vec<f64>,
    pub(super) basis: Vec<f64>,
    pub(super) singular: Vec<f64>,
}

impl<F: Fn(f32) -> f32 + Sync> Matrix<'_, F> {
    /// `A X` for `X` `cols x l` row-major: `rows x l`.
    fn mul(&self, x: &[f64], l: usize) -> Vec<f64> {
        let mut y = vec![0.0; self.rows * l];
        y.par_chunks_mut(l).enumerate().for_each(|(r, out)| {
            let row = &self.data[r * self.cols..(r + 1) * self.cols];
            for (c, &a) in row.iter().enumerate() {
                let a = f64::from((self.value)(a));
                if a != 0.0 {
                    let xr = &x[c * l..(c + 1) * l];
                    for (o, &v) in out.iter_mut().zip(xr) {
                        *o += a * v;
                    }
                }
            }
        });
        y
    }

    /// `Aᵀ Y` for `Y` `rows x l` row-major: `cols x l`.
    fn mul_t(&self, y: &[f64], l: usize) -> Vec<f64> {
        let per = self.rows.div_ceil(CHUNKS).max(1);
        let partials: Vec<Vec<f64>> = (0..self.rows.div_ceil(per))
            .into_par_iter()
            .map(|chunk| {
                let mut z = vec![0.0; self.cols * l];
                for r in chunk * per..((chunk + 1) * per).min(self.rows) {
                    let row = &self.data[r * self.cols..(r + 1) * self.cols];
                    let yr = &y[r * l..(r + 1) * l];
                    for (c, &a) in row.iter().enumerate() {
                        let a = f64::from((self.value)(a));
                        if a != 0.0 {
                            for (o, &v) in z[c * l..(c + 1) * l].iter_mut().zip(yr) {
                                *o += a * v;
                            }
                        }
                    }
                }
                z
            })
            .collect();
        let mut z = vec![0.0; self.cols * l];
        for p in &partials {
            for (o, v) in z.iter_mut().zip(p) {
                *o += v;
            }
        }
        z
    }
}

/// Deterministic standard normals (SplitMix64 + Box–Muller).
fn gaussian(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    let mut next = || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        // (0, 1]
        ((z >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let (a, b) = (next(), next());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        })
        .collect()
}

/// Orthonormalises the `l` columns of the row-major `n x l` block in place
/// (classical Gram–Schmidt, twice). A column that is (numerically) in the
/// span of the previous ones becomes zero.
fn orthonormalize(q: &mut [f64], n: usize, l: usize) {
    for j in 0..l {
        let norm0 = column_norm(q, n, l, j);
        for _ in 0..2 {
            let dots: Vec<f64> = (0..j)
                .map(|p| (0..n).map(|r| q[r * l + p] * q[r * l + j]).sum())
                .collect();
            for r in 0..n {
                let mut v = q[r * l + j];
                for (p, d) in dots.iter().enumerate() {
                    v -= d * q[r * l + p];
                }
                q[r * l + j] = v;
            }
        }
        let norm = column_norm(q, n, l, j);
        let keep = norm > 1e-12 * norm0.max(f64::MIN_POSITIVE) && norm > 0.0;
        for r in 0..n {
            q[r * l + j] = if keep { q[r * l + j] / norm } else { 0.0 };
        }
    }
}

fn column_norm(q: &[f64], n: usize, l: usize, j: usize) -> f64 {
    (0..n).map(|r| q[r * l + j].powi(2)).sum::<f64>().sqrt()
}

/// One-sided Jacobi on the row-major `n x l` block `z`: returns `v` (`l x l`,
/// row-major) with `z v` having orthogonal columns; `z` is replaced by
/// `z v`.
fn jacobi(z: &mut [f64], n: usize, l: usize) -> Vec<f64> {
    let mut v = vec![0.0; l * l];
    for i in 0..l {
        v[i * l + i] = 1.0;
    }
    for _sweep in 0..60 {
        let mut rotated = false;
        for p in 0..l {
            for q in p + 1..l {
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for r in 0..n {
                    let (a, b) = (z[r * l + p], z[r * l + q]);
                    alpha += a * a;
                    beta += b * b;
                    gamma += a * b;
                }
                if gamma == 0.0 || gamma.abs() <= 1e-15 * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let cs = 1.0 / (1.0 + t * t).sqrt();
                let sn = cs * t;
                for r in 0..n {
                    let (a, b) = (z[r * l + p], z[r * l + q]);
                    z[r * l + p] = cs * a - sn * b;
                    z[r * l + q] = sn * a + cs * b;
                }
                for r in 0..l {
                    let (a, b) = (v[r * l + p], v[r * l + q]);
                    v[r * l + p] = cs * a - sn * b;
                    v[r * l + q] = sn * a + cs * b;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    v
}

/// The rank-`k` randomised SVD with `oversample` extra columns and `power`
/// power iterations. `k` is cut to `min(rows, cols)`.
pub(super) fn truncated_svd<F: Fn(f32) -> f32 + Sync>(
    a: &Matrix<'_, F>,
    k: usize,
    oversample: usize,
    power: usize,
    seed: u64,
) -> Factors {
    let full = a.rows.min(a.cols);
    let k = k.min(full);
    let l = (k + oversample).min(full).max(1);
    let omega = gaussian(a.cols * l, seed);
    let mut q = a.mul(&omega, l);
    orthonormalize(&mut q, a.rows, l);
    for _ in 0..power {
        let mut z = a.mul_t(&q, l);
        orthonormalize(&mut z, a.cols, l);
        q = a.mul(&z, l);
        orthonormalize(&mut q, a.rows, l);
    }
    // B = Qᵀ A, held as Z = Bᵀ = Aᵀ Q (cols x l). Z V = U Σ, so
    // A ≈ Q B = (Q V) Σ Uᵀ.
    let mut z = a.mul_t(&q, l);
    let v = jacobi(&mut z, a.cols, l);
    let mut sigma: Vec<(f64, usize)> = (0..l).map(|j| (column_norm(&z, a.cols, l, j), j)).collect();
    sigma.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
    let kept = &sigma[..k];
    let mut basis = vec![0.0; a.cols * k];
    for (m, &(s, j)) in kept.iter().enumerate() {
        if s > 0.0 {
            for c in 0..a.cols {
                basis[c * k + m] = z[c * l + j] / s;
            }
        }
    }
    // weights = Q V[:, j] σ_j
    let mut weights = vec![0.0; a.rows * k];
    weights.par_chunks_mut(k).enumerate().for_each(|(r, out)| {
        let qr = &q[r * l..(r + 1) * l];
        for (m, &(s, j)) in kept.iter().enumerate() {
            let dot: f64 = (0..l).map(|i| qr[i] * v[i * l + j]).sum();
            out[m] = dot * s;
        }
    });
    Factors {
        k,
        weights,
        basis,
        singular: kept.iter().map(|x| x.0).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_low_rank_matrix_exactly() {
        // rank 3: sum of three outer products.
        let (rows, cols) = (40, 25);
        let mut data = vec![0.0f32; rows * cols];
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = (r as f64, c as f64);
                data[r * cols + c] =
                    (1.0 + 0.1 * x + 0.3 * (y * 0.7).sin() * (x * 0.2).cos() + 0.01 * x * y) as f32;
            }
        }
        let m = Matrix {
            data: &data,
            rows,
            cols,
            value: |v| v,
        };
        let f = truncated_svd(&m, 3, 5, 2, 1);
        let mut worst = 0.0f64;
        for r in 0..rows {
            for c in 0..cols {
                let got: f64 = (0..3)
                    .map(|i| f.weights[r * 3 + i] * f.basis[c * 3 + i])
                    .sum();
                worst = worst.max((got - f64::from(data[r * cols + c])).abs());
            }
        }
        // Measured 1.6e-6 (the f32 input itself is rounded to ~1e-7 of 5).
        assert!(worst < 1e-5, "worst {worst}");
        assert!(f.singular[0] >= f.singular[1] && f.singular[1] >= f.singular[2]);
        // The basis is orthonormal.
        for i in 0..3 {
            for j in 0..3 {
                let d: f64 = (0..cols)
                    .map(|c| f.basis[c * 3 + i] * f.basis[c * 3 + j])
                    .sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((d - want).abs() < 1e-10, "{i},{j}: {d}");
            }
        }
    }
}
