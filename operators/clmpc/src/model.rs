//! The linear spatial model and its stacked prediction, eq. (3): `Y = 𝒜 x₀ + ℬ U + 𝒞`.
//!
//! Error state `x = [y, θ]` (lateral and heading error), control `u` = the curvature driven
//! (yaw per metre travelled). For small `θ` and `c·y`, `dy/ds = θ`, `dθ/ds = u − c`; holding `u`
//! and the path curvature `c` over a step `Δs` this double integrator discretises exactly to
//! `x_{k+1} = A x_k + B (u_k − c_k)` with `A = [[1, Δs], [0, 1]]`, `B = [Δs²/2, Δs]ᵀ`.

/// `A^m B = [Δs²(m + ½), Δs]` — the column of ℬ seen `m` steps after the control acts.
pub(crate) fn a_pow_b(ds: f64, m: usize) -> [f64; 2] {
    [ds * ds * (m as f64 + 0.5), ds]
}

/// One step of the discrete model.
pub(crate) fn step(ds: f64, x: [f64; 2], u_minus_c: f64) -> [f64; 2] {
    [
        x[0] + ds * x[1] + 0.5 * ds * ds * u_minus_c,
        x[1] + ds * u_minus_c,
    ]
}

/// The stacked prediction for `n` steps of `Δs`. ℬ is block lower-triangular, so it is kept as
/// its `n` distinct blocks `A^m B`.
#[derive(Debug, Clone)]
pub(crate) struct Prediction {
    pub n: usize,
    pub ds: f64,
    /// `A^m B` for `m = 0..n`.
    pub blocks: Vec<[f64; 2]>,
}

impl Prediction {
    pub fn new(n: usize, ds: f64) -> Self {
        Self {
            n,
            ds,
            blocks: (0..n).map(|m| a_pow_b(ds, m)).collect(),
        }
    }

    /// Entry of ℬ: row `r` of the stacked state (2 per step: y then θ of `x_{r/2+1}`),
    /// column `j` (control `u_j`).
    #[cfg(test)]
    pub fn b_entry(&self, r: usize, j: usize) -> f64 {
        let i = r / 2;
        if j > i {
            0.0
        } else {
            self.blocks[i - j][r % 2]
        }
    }

    /// Free response `𝒜 x₀ + 𝒞` (2n values, y and θ interleaved), with `𝒞 = −ℬ c`.
    pub fn free_response(&self, x0: [f64; 2], curv: &[f64], out: &mut [f64]) {
        let mut x = x0;
        for k in 0..self.n {
            x = step(self.ds, x, -curv[k]);
            out[2 * k] = x[0];
            out[2 * k + 1] = x[1];
        }
    }

    /// Full prediction `Y = 𝒜 x₀ + ℬ U + 𝒞` by stepping (the same numbers, O(n)).
    pub fn predict(&self, x0: [f64; 2], u: &[f64], curv: &[f64]) -> Vec<[f64; 2]> {
        let mut x = x0;
        (0..self.n)
            .map(|k| {
                x = step(self.ds, x, u[k] - curv[k]);
                x
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

    /// 𝒜 as a dense matrix: blocks `A^{k}`, k = 1..n.
    fn calligraphic_a(n: usize, ds: f64) -> DMatrix<f64> {
        let a = Matrix2::new(1.0, ds, 0.0, 1.0);
        let mut m = DMatrix::zeros(2 * n, 2);
        let mut p = a;
        for k in 0..n {
            m.view_mut((2 * k, 0), (2, 2)).copy_from(&p);
            p *= a;
        }
        m
    }

    fn calligraphic_b(pred: &Prediction) -> DMatrix<f64> {
        DMatrix::from_fn(2 * pred.n, pred.n, |r, j| pred.b_entry(r, j))
    }

    #[test]
    fn stacked_matrices_by_hand_n3() {
        let ds = 0.1;
        let pred = Prediction::new(3, ds);
        let b = calligraphic_b(&pred);
        // Hand-computed: A^m B = [ds²(m+½), ds].
        #[rustfmt::skip]
        let want = DMatrix::from_row_slice(6, 3, &[
            0.005, 0.0,   0.0,
            0.1,   0.0,   0.0,
            0.015, 0.005, 0.0,
            0.1,   0.1,   0.0,
            0.025, 0.015, 0.005,
            0.1,   0.1,   0.1,
        ]);
        assert!((&b - &want).abs().max() < 1e-15, "{b}");
        #[rustfmt::skip]
        let want_a = DMatrix::from_row_slice(6, 2, &[
            1.0, 0.1, 0.0, 1.0,
            1.0, 0.2, 0.0, 1.0,
            1.0, 0.3, 0.0, 1.0,
        ]);
        assert!((calligraphic_a(3, ds) - want_a).abs().max() < 1e-15);
        // 𝒞 = −ℬ c for c = [0.5, 0, −1]
        let c = DVector::from_vec(vec![0.5, 0.0, -1.0]);
        let cc = -&b * &c;
        let want_c = [-0.0025, -0.05, -0.0075, -0.05, -0.0075, 0.05];
        for (got, want) in cc.iter().zip(want_c) {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
    }

    #[test]
    fn stacked_prediction_equals_stepping() {
        let n = 20;
        let ds = 0.1;
        let pred = Prediction::new(n, ds);
        let x0 = [0.7, -0.2];
        let u: Vec<f64> = (0..n).map(|k| 0.3 * (k as f64 * 0.7).sin()).collect();
        let c: Vec<f64> = (0..n).map(|k| 0.1 * (k as f64 * 0.3).cos()).collect();
        let y_stack = calligraphic_a(n, ds) * Vector2::new(x0[0], x0[1])
            + calligraphic_b(&pred) * (DVector::from_vec(u.clone()) - DVector::from_vec(c.clone()));
        // stepping A, B n times with the full matrices
        let a = Matrix2::new(1.0, ds, 0.0, 1.0);
        let bm = Vector2::new(ds * ds / 2.0, ds);
        let mut x = Vector2::new(x0[0], x0[1]);
        let stepped = pred.predict(x0, &u, &c);
        let mut free = vec![0.0; 2 * n];
        pred.free_response(x0, &c, &mut free);
        let free_stack = calligraphic_a(n, ds) * Vector2::new(x0[0], x0[1])
            - calligraphic_b(&pred) * DVector::from_vec(c.clone());
        for k in 0..n {
            x = a * x + bm * (u[k] - c[k]);
            assert!((y_stack[2 * k] - x[0]).abs() < 1e-12);
            assert!((y_stack[2 * k + 1] - x[1]).abs() < 1e-12);
            assert!((stepped[k][0] - x[0]).abs() < 1e-12);
            assert!((stepped[k][1] - x[1]).abs() < 1e-12);
            assert!((free[2 * k] - free_stack[2 * k]).abs() < 1e-12);
            assert!((free[2 * k + 1] - free_stack[2 * k + 1]).abs() < 1e-12);
        }
    }
}
