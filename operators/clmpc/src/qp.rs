//! The condensed QP of eq. (3)–(5) in Clarabel's form
//! `min ½ Uᵀ P U + qᵀ U  s.t.  A_c U + s = b,  s ≥ 0`.
//!
//! Cost: `J = Σ_{k=1..n} (k_p y_k² + k_d θ_k²) + λ Σ_{k=0..n−1} (u_k − c_k)²
//! + μ Σ_{k=0..n−1} (u_k − u_{k−1})²`, with `Y = 𝒜x₀ + ℬU + 𝒞 = f + ℬU` (eq. 3), so
//! `P = 2(ℬᵀQℬ + λI + μΔᵀΔ)` and `q = 2ℬᵀQ f − 2λ c − 2μ u_{−1} e₀`.
//!
//! Constraints, per predicted state k = 1..n, the six rows of eq. (4) `D x_k + d_k ≥ 0`
//! ([`Arms::d_rows`]); stacked, eq. (5): `𝒟ℬU + 𝒟f + d_gap ≥ 0`, i.e. `A_c = −𝒟ℬ`,
//! `b = 𝒟f + d_gap`; then `|u_k| ≤ u_max` as two rows per step. Row order: the 6n footprint
//! rows (step-major), then `u_k ≤ u_max`, `−u_k ≤ u_max` for each k.
//!
//! P and the sparsity of A_c are fixed by `n`; A_c's values change with Δs, the footprint and the
//! driving direction only; q and b change every cycle.

use crate::corridor::Tolerances;
use crate::footprint::Arms;
use crate::model::Prediction;
use clarabel::algebra::CscMatrix;

/// Weights of the cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Weights {
    pub k_p: f64,
    pub k_d: f64,
    pub lambda: f64,
    pub mu: f64,
}

/// Footprint rows per step.
pub(crate) const ROWS_PER_STEP: usize = 6;
/// All rows per step (footprint and the two input bounds).
pub(crate) const ALL_ROWS_PER_STEP: usize = ROWS_PER_STEP + 2;

/// Per-cycle data that goes into q and b.
pub(crate) struct CycleData<'a> {
    pub x0: [f64; 2],
    /// Path curvature held over each step, `c_0..c_{n−1}`.
    pub curvature: &'a [f64],
    /// Tolerances δ_l(k), δ_r(k) for the states k = 1..n.
    pub tolerances: &'a [Tolerances],
    /// Bound on |u_k|, 1/m.
    pub u_max: f64,
    /// Control applied in the previous cycle (for the rate term).
    pub u_prev: f64,
}

/// The QP data, built once per (n, Δs, weights) and refreshed in place.
#[derive(Debug, Clone)]
pub(crate) struct CondensedQp {
    pub pred: Prediction,
    pub weights: Weights,
    pub arms: Arms,
    pub p: CscMatrix<f64>,
    pub a: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub b: Vec<f64>,
    /// Free response f = 𝒜x₀ + 𝒞 of the last update.
    pub free: Vec<f64>,
}

impl CondensedQp {
    pub fn new(n: usize, ds: f64, weights: Weights, arms: Arms) -> Self {
        let pred = Prediction::new(n, ds);
        let p = build_p(&pred, &weights);
        let a = build_a(&pred, &arms);
        Self {
            pred,
            weights,
            arms,
            p,
            a,
            q: vec![0.0; n],
            b: vec![0.0; ALL_ROWS_PER_STEP * n],
            free: vec![0.0; 2 * n],
        }
    }

    /// Rewrites the values of A_c for new lever arms (same sparsity). Returns whether they
    /// changed.
    pub fn set_arms(&mut self, arms: Arms) -> bool {
        if arms == self.arms {
            return false;
        }
        self.arms = arms;
        fill_a_values(&self.pred, &arms, &mut self.a.nzval);
        true
    }

    /// Fills q and b for one cycle.
    pub fn update(&mut self, d: &CycleData<'_>) {
        let n = self.pred.n;
        let w = self.weights;
        self.pred.free_response(d.x0, d.curvature, &mut self.free);
        // q_j = 2 Σ_{i ≥ j} (A^{i−j}B)ᵀ Q f_i − 2λ c_j
        for j in 0..n {
            let mut acc = 0.0;
            for i in j..n {
                let blk = self.pred.blocks[i - j];
                acc += blk[0] * w.k_p * self.free[2 * i] + blk[1] * w.k_d * self.free[2 * i + 1];
            }
            self.q[j] = 2.0 * acc - 2.0 * w.lambda * d.curvature[j];
        }
        self.q[0] -= 2.0 * w.mu * d.u_prev;
        // b: 𝒟 f + d_gap, then the input bounds
        let rows = self.arms.d_rows();
        let hw = self.arms.half_width_m;
        const R: usize = ROWS_PER_STEP;
        for k in 0..n {
            let (y, th) = (self.free[2 * k], self.free[2 * k + 1]);
            let t = &d.tolerances[k];
            let gaps = [
                t.left_lead_m,
                t.left_trail_m,
                t.left_m(),
                t.right_lead_m,
                t.right_trail_m,
                t.right_m(),
            ];
            for r in 0..R {
                self.b[R * k + r] = rows[r][0] * y + rows[r][1] * th + gaps[r] - hw;
            }
        }
        for k in 0..n {
            self.b[R * n + 2 * k] = d.u_max;
            self.b[R * n + 2 * k + 1] = d.u_max;
        }
    }

    /// The constraint slacks `b − A_c U` for a control sequence (6 footprint rows per step, then
    /// the input bounds): all ≥ 0 when U is feasible. Used by tests to check a solution.
    #[cfg(test)]
    pub fn slacks(&self, u: &[f64]) -> Vec<f64> {
        let mut s = self.b.clone();
        for (j, uj) in u.iter().enumerate().take(self.a.n) {
            for idx in self.a.colptr[j]..self.a.colptr[j + 1] {
                s[self.a.rowval[idx]] -= self.a.nzval[idx] * uj;
            }
        }
        s
    }
}

/// P = 2(ℬᵀQℬ + λI + μΔᵀΔ), upper triangle, dense, column-major CSC.
fn build_p(pred: &Prediction, w: &Weights) -> CscMatrix<f64> {
    let n = pred.n;
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(n * (n + 1) / 2);
    let mut nzval = Vec::with_capacity(n * (n + 1) / 2);
    colptr.push(0);
    for j in 0..n {
        for i in 0..=j {
            // (ℬᵀQℬ)_{ij} = Σ_{k ≥ max(i,j)} (A^{k−i}B)ᵀ Q (A^{k−j}B)
            let mut v = 0.0;
            for k in j..n {
                let bi = pred.blocks[k - i];
                let bj = pred.blocks[k - j];
                v += w.k_p * bi[0] * bj[0] + w.k_d * bi[1] * bj[1];
            }
            if i == j {
                v += w.lambda;
                // ΔᵀΔ: u_0 − u_{−1} and u_k − u_{k−1}: diagonal 2 except the last (1).
                v += w.mu * if j + 1 < n { 2.0 } else { 1.0 };
            } else if i + 1 == j {
                v -= w.mu;
            }
            rowval.push(i);
            nzval.push(2.0 * v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// A_c = [−𝒟ℬ; I ⊗ [1, −1]ᵀ], sparsity of the block lower triangle kept even where a value is 0.
fn build_a(pred: &Prediction, arms: &Arms) -> CscMatrix<f64> {
    const R: usize = ROWS_PER_STEP;
    let n = pred.n;
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for k in j..n {
            for r in 0..R {
                rowval.push(R * k + r);
            }
        }
        rowval.push(R * n + 2 * j);
        rowval.push(R * n + 2 * j + 1);
        colptr.push(rowval.len());
    }
    let mut nzval = vec![0.0; rowval.len()];
    fill_a_values(pred, arms, &mut nzval);
    CscMatrix::new(ALL_ROWS_PER_STEP * n, n, colptr, rowval, nzval)
}

fn fill_a_values(pred: &Prediction, arms: &Arms, nzval: &mut [f64]) {
    let n = pred.n;
    let rows = arms.d_rows();
    let mut idx = 0;
    for j in 0..n {
        for k in j..n {
            let blk = pred.blocks[k - j];
            for row in rows {
                nzval[idx] = -(row[0] * blk[0] + row[1] * blk[1]);
                idx += 1;
            }
        }
        nzval[idx] = 1.0;
        nzval[idx + 1] = -1.0;
        idx += 2;
    }
}

/// The QP in either formulation.
#[derive(Debug, Clone)]
pub(crate) enum Qp {
    Condensed(CondensedQp),
    Sparse(crate::qp_sparse::SparseQp),
}

impl Qp {
    pub fn new(f: crate::Formulation, n: usize, ds: f64, weights: Weights, arms: Arms) -> Self {
        match f {
            crate::Formulation::Condensed => Qp::Condensed(CondensedQp::new(n, ds, weights, arms)),
            crate::Formulation::Sparse => {
                Qp::Sparse(crate::qp_sparse::SparseQp::new(n, ds, weights, arms))
            }
        }
    }
    pub fn formulation(&self) -> crate::Formulation {
        match self {
            Qp::Condensed(_) => crate::Formulation::Condensed,
            Qp::Sparse(_) => crate::Formulation::Sparse,
        }
    }
    pub fn pred(&self) -> &Prediction {
        match self {
            Qp::Condensed(q) => &q.pred,
            Qp::Sparse(q) => &q.pred,
        }
    }
    pub fn weights(&self) -> Weights {
        match self {
            Qp::Condensed(q) => q.weights,
            Qp::Sparse(q) => q.weights,
        }
    }
    pub fn arms(&self) -> Arms {
        match self {
            Qp::Condensed(q) => q.arms,
            Qp::Sparse(q) => q.arms,
        }
    }
    pub fn set_arms(&mut self, arms: Arms) -> bool {
        match self {
            Qp::Condensed(q) => q.set_arms(arms),
            Qp::Sparse(q) => q.set_arms(arms),
        }
    }
    pub fn update(&mut self, d: &CycleData<'_>) {
        match self {
            Qp::Condensed(q) => q.update(d),
            Qp::Sparse(q) => q.update(d),
        }
    }
    pub fn view(&self) -> crate::backend::QpView<'_> {
        match self {
            Qp::Condensed(q) => crate::backend::QpView {
                p: &q.p,
                q: &q.q,
                a: &q.a,
                b: &q.b,
                equalities: 0,
            },
            Qp::Sparse(q) => crate::backend::QpView {
                p: &q.p,
                q: &q.q,
                a: &q.a,
                b: &q.b,
                equalities: q.equalities(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Direction;
    use crate::{Footprint, FootprintCorners};
    use nalgebra::DMatrix;

    fn dense(m: &CscMatrix<f64>) -> DMatrix<f64> {
        let mut d = DMatrix::zeros(m.m, m.n);
        for j in 0..m.n {
            for idx in m.colptr[j]..m.colptr[j + 1] {
                d[(m.rowval[idx], j)] = m.nzval[idx];
            }
        }
        d
    }

    fn weights() -> Weights {
        Weights {
            k_p: 2.2,
            k_d: 4.0,
            lambda: 1.0,
            mu: 0.3,
        }
    }

    fn arms() -> Arms {
        Footprint::new(0.45, 0.92, 0.8).arms(Direction::Forward, 0.04)
    }

    #[test]
    fn p_is_symmetric_positive_definite_and_matches_dense_formula() {
        for n in [1, 2, 5, 20, 40] {
            let qp = CondensedQp::new(n, 0.1, weights(), arms());
            assert!(qp.p.check_format().is_ok());
            let upper = dense(&qp.p);
            // full symmetric P from its upper triangle
            let full = DMatrix::from_fn(
                n,
                n,
                |i, j| {
                    if i <= j { upper[(i, j)] } else { upper[(j, i)] }
                },
            );
            // dense formula: 2(BᵀQB + λI + μΔᵀΔ)
            let b = DMatrix::from_fn(2 * n, n, |r, j| qp.pred.b_entry(r, j));
            let q = DMatrix::from_fn(2 * n, 2 * n, |r, c| {
                if r != c {
                    0.0
                } else if r % 2 == 0 {
                    2.2
                } else {
                    4.0
                }
            });
            let delta = DMatrix::from_fn(n, n, |r, c| {
                if r == c {
                    1.0
                } else if r == c + 1 {
                    -1.0
                } else {
                    0.0
                }
            });
            let want = (b.transpose() * q * &b
                + DMatrix::identity(n, n)
                + delta.transpose() * &delta * 0.3)
                * 2.0;
            assert!((&full - &want).abs().max() < 1e-12, "n = {n}");
            assert!((&full - full.transpose()).abs().max() == 0.0);
            let eig = full.symmetric_eigenvalues();
            let min = eig.iter().copied().fold(f64::INFINITY, f64::min);
            // λ = 1 bounds the spectrum below by 2λ = 2.
            assert!(min >= 2.0 - 1e-9, "n = {n}, min eigenvalue {min}");
            assert!(full.clone().cholesky().is_some());
        }
    }

    #[test]
    fn a_and_b_are_eq5_by_hand_n2() {
        let ar = arms();
        let mut qp = CondensedQp::new(2, 0.1, weights(), ar);
        assert!(qp.a.check_format().is_ok());
        let a = dense(&qp.a);
        assert_eq!((a.nrows(), a.ncols()), (16, 2));
        let (lf, lr) = (ar.lead_m, ar.trail_m);
        // u_0 acts on x_1 through B = [0.005, 0.1] and on x_2 through AB = [0.015, 0.1].
        let row = |y: f64, t: f64| {
            [
                y + lf * t, // −(−y − lf θ)
                y - lr * t,
                y,
                -y - lf * t,
                -y + lr * t,
                -y,
            ]
        };
        let x1u0 = row(0.005, 0.1);
        let x2u0 = row(0.015, 0.1);
        let x2u1 = row(0.005, 0.1);
        for r in 0..6 {
            assert!((a[(r, 0)] - x1u0[r]).abs() < 1e-15);
            assert_eq!(a[(r, 1)], 0.0);
            assert!((a[(6 + r, 0)] - x2u0[r]).abs() < 1e-15);
            assert!((a[(6 + r, 1)] - x2u1[r]).abs() < 1e-15);
        }
        assert_eq!(a[(12, 0)], 1.0);
        assert_eq!(a[(13, 0)], -1.0);
        assert_eq!(a[(14, 1)], 1.0);
        assert_eq!(a[(15, 1)], -1.0);
        assert_eq!(a[(12, 1)], 0.0);
        // b with x0 = (0.2, 0.1), no curvature, δ_l = 1.5 (1.4 along the trailing half),
        // δ_r = 1.2
        let c = [0.0, 0.0];
        let t = Tolerances {
            left_lead_m: 1.5,
            left_trail_m: 1.4,
            right_lead_m: 1.2,
            right_trail_m: 1.2,
        };
        qp.update(&CycleData {
            x0: [0.2, 0.1],
            curvature: &c,
            tolerances: &[t, t],
            u_max: 0.7,
            u_prev: 0.0,
        });
        // free response x1 = (0.21, 0.1)
        let hw = ar.half_width_m;
        let want = [
            1.5 - hw - 0.21 - lf * 0.1,
            1.4 - hw - 0.21 + lr * 0.1,
            1.4 - hw - 0.21,
            1.2 - hw + 0.21 + lf * 0.1,
            1.2 - hw + 0.21 - lr * 0.1,
            1.2 - hw + 0.21,
        ];
        for (r, w) in want.iter().enumerate() {
            assert!((qp.b[r] - w).abs() < 1e-15, "row {r}");
        }
        assert_eq!(&qp.b[12..], &[0.7; 4]);
    }

    #[test]
    fn set_arms_keeps_the_sparsity_and_matches_a_fresh_build() {
        let mut qp = CondensedQp::new(7, 0.1, weights(), arms());
        let rev = Footprint::new(0.45, 0.92, 0.8).arms(Direction::Reverse, 0.04);
        let before = (qp.a.colptr.clone(), qp.a.rowval.clone());
        assert!(qp.set_arms(rev));
        assert!(!qp.set_arms(rev));
        let fresh = CondensedQp::new(7, 0.1, weights(), rev);
        assert_eq!(before, (qp.a.colptr.clone(), qp.a.rowval.clone()));
        assert_eq!(qp.a.nzval, fresh.a.nzval);
    }
}
