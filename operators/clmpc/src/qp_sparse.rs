//! The same QP with the states kept as variables ("sparse" or "simultaneous" form): eq. (3) is
//! imposed step by step as equalities instead of being substituted.
//!
//! Variables `z = [u_0 … u_{n−1}, y_1, θ_1, …, y_n, θ_n]`. Cost
//! `P = 2·blockdiag(λI + μΔᵀΔ, Q)`, `q = [−2λc − 2μu_{−1}e₀; 0]`. Rows, in order:
//! - 2n equalities (zero cone) `x_{k+1} − A x_k − B u_k = −B c_k`, with `A x_0` moved to the
//!   right-hand side for k = 0;
//! - 6n footprint rows `−D x_k + s = d_k` (eq. 4, [`Arms::d_rows`]);
//! - 2n input bounds `±u_k ≤ u_max`.
//!
//! Every row touches at most five variables, so the KKT system is banded and an interior-point
//! iteration costs O(n) instead of the condensed form's O(n³).

use crate::footprint::Arms;
use crate::model::Prediction;
use crate::qp::{CycleData, ROWS_PER_STEP, Weights};
use clarabel::algebra::CscMatrix;

#[derive(Debug, Clone)]
pub(crate) struct SparseQp {
    pub pred: Prediction,
    pub weights: Weights,
    pub arms: Arms,
    pub p: CscMatrix<f64>,
    pub a: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub b: Vec<f64>,
}

impl SparseQp {
    pub fn new(n: usize, ds: f64, weights: Weights, arms: Arms) -> Self {
        let pred = Prediction::new(n, ds);
        let p = build_p(n, &weights);
        let a = build_a(n, ds, &arms);
        Self {
            pred,
            weights,
            arms,
            p,
            a,
            q: vec![0.0; 3 * n],
            b: vec![0.0; (2 + ROWS_PER_STEP + 2) * n],
        }
    }

    /// Rows of the zero cone (the dynamics).
    pub fn equalities(&self) -> usize {
        2 * self.pred.n
    }

    pub fn set_arms(&mut self, arms: Arms) -> bool {
        if arms == self.arms {
            return false;
        }
        self.arms = arms;
        self.a = build_a(self.pred.n, self.pred.ds, &arms);
        true
    }

    pub fn update(&mut self, d: &CycleData<'_>) {
        let n = self.pred.n;
        let ds = self.pred.ds;
        let w = self.weights;
        self.q.fill(0.0);
        for j in 0..n {
            self.q[j] = -2.0 * w.lambda * d.curvature[j];
        }
        self.q[0] -= 2.0 * w.mu * d.u_prev;
        let (by, bt) = (0.5 * ds * ds, ds);
        for k in 0..n {
            let c = d.curvature[k];
            let (mut ry, mut rt) = (-by * c, -bt * c);
            if k == 0 {
                ry += d.x0[0] + ds * d.x0[1];
                rt += d.x0[1];
            }
            self.b[2 * k] = ry;
            self.b[2 * k + 1] = rt;
        }
        let base = 2 * n;
        let hw = self.arms.half_width_m;
        for k in 0..n {
            let t = &d.tolerances[k];
            let gaps = [
                t.left_lead_m,
                t.left_trail_m,
                t.left_m(),
                t.right_lead_m,
                t.right_trail_m,
                t.right_m(),
            ];
            for (r, g) in gaps.iter().enumerate() {
                self.b[base + ROWS_PER_STEP * k + r] = g - hw;
            }
        }
        let base = base + ROWS_PER_STEP * n;
        for k in 0..2 * n {
            self.b[base + k] = d.u_max;
        }
    }
}

fn build_p(n: usize, w: &Weights) -> CscMatrix<f64> {
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..n {
        if j > 0 {
            rowval.push(j - 1);
            nzval.push(-2.0 * w.mu);
        }
        rowval.push(j);
        nzval.push(2.0 * (w.lambda + w.mu * if j + 1 < n { 2.0 } else { 1.0 }));
        colptr.push(rowval.len());
    }
    for k in 0..n {
        for (i, g) in [w.k_p, w.k_d].into_iter().enumerate() {
            rowval.push(n + 2 * k + i);
            nzval.push(2.0 * g);
            colptr.push(rowval.len());
        }
    }
    CscMatrix::new(3 * n, 3 * n, colptr, rowval, nzval)
}

/// Triplets, then CSC (explicit zeros kept so that the sparsity never depends on values).
fn build_a(n: usize, ds: f64, arms: &Arms) -> CscMatrix<f64> {
    let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    let mut push = |i: usize, j: usize, v: f64| {
        ii.push(i);
        jj.push(j);
        vv.push(v);
    };
    let xcol = |k: usize, s: usize| n + 2 * (k - 1) + s; // column of y_k (s = 0) or θ_k (s = 1)
    for k in 0..n {
        // y_{k+1} − y_k − Δs θ_k − Δs²/2 u_k
        let (ry, rt) = (2 * k, 2 * k + 1);
        push(ry, xcol(k + 1, 0), 1.0);
        push(ry, k, -0.5 * ds * ds);
        push(rt, xcol(k + 1, 1), 1.0);
        push(rt, k, -ds);
        if k > 0 {
            push(ry, xcol(k, 0), -1.0);
            push(ry, xcol(k, 1), -ds);
            push(rt, xcol(k, 1), -1.0);
        }
    }
    let base = 2 * n;
    for k in 1..=n {
        for (r, row) in arms.d_rows().iter().enumerate() {
            let i = base + ROWS_PER_STEP * (k - 1) + r;
            push(i, xcol(k, 0), -row[0]);
            push(i, xcol(k, 1), -row[1]);
        }
    }
    let base = base + ROWS_PER_STEP * n;
    for k in 0..n {
        push(base + 2 * k, k, 1.0);
        push(base + 2 * k + 1, k, -1.0);
    }
    let m = base + 2 * n;
    // CSC by column, rows sorted (no duplicates are pushed).
    let mut order: Vec<usize> = (0..ii.len()).collect();
    order.sort_by_key(|&t| (jj[t], ii[t]));
    let mut colptr = vec![0; 3 * n + 1];
    for &t in &order {
        colptr[jj[t] + 1] += 1;
    }
    for j in 0..3 * n {
        colptr[j + 1] += colptr[j];
    }
    let rowval = order.iter().map(|&t| ii[t]).collect();
    let nzval = order.iter().map(|&t| vv[t]).collect();
    CscMatrix::new(m, 3 * n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Direction;
    use crate::corridor::Tolerances;
    use crate::{Footprint, FootprintCorners};

    #[test]
    fn equalities_reproduce_the_model_and_rows_match_the_condensed_form() {
        let arms = Footprint::new(0.45, 0.92, 0.8).arms(Direction::Forward, 0.04);
        let w = Weights {
            k_p: 2.2,
            k_d: 4.0,
            lambda: 1.0,
            mu: 0.5,
        };
        let n = 6;
        let mut sp = SparseQp::new(n, 0.1, w, arms);
        assert!(sp.a.check_format().is_ok() && sp.p.check_format().is_ok());
        let mut cd = crate::qp::CondensedQp::new(n, 0.1, w, arms);
        let curv = [0.1, 0.0, -0.2, 0.3, 0.0, 0.05];
        let tol: Vec<_> = (0..n)
            .map(|k| Tolerances {
                left_lead_m: 1.5,
                left_trail_m: 1.4 - 0.01 * k as f64,
                right_lead_m: 1.2,
                right_trail_m: 1.3,
            })
            .collect();
        let data = CycleData {
            x0: [0.3, -0.1],
            curvature: &curv,
            tolerances: &tol,
            u_max: 0.8,
            u_prev: 0.2,
        };
        sp.update(&data);
        cd.update(&data);
        let u = [0.2, -0.1, 0.4, 0.0, 0.3, -0.5];
        let x = sp.pred.predict(data.x0, &u, &curv);
        let mut z = u.to_vec();
        for s in &x {
            z.extend_from_slice(s);
        }
        // b − A z: zero on the equalities, and the condensed slacks on the rest
        let mut s = sp.b.clone();
        for (j, zj) in z.iter().enumerate() {
            for idx in sp.a.colptr[j]..sp.a.colptr[j + 1] {
                s[sp.a.rowval[idx]] -= sp.a.nzval[idx] * zj;
            }
        }
        for (r, v) in s[..2 * n].iter().enumerate() {
            assert!(v.abs() < 1e-14, "equality row {r}: {v}");
        }
        let sc = cd.slacks(&u);
        for (a, b) in s[2 * n..].iter().zip(&sc) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        // The costs agree up to the constant: ½zᵀPz + qᵀz vs ½UᵀP_cU + q_cᵀU, compared at two
        // points so that the constant cancels.
        let cost_sparse = |z: &[f64]| quad(&sp.p, &sp.q, z);
        let cost_cond = |u: &[f64]| quad(&cd.p, &cd.q, u);
        let u2 = [0.0; 6];
        let x2 = sp.pred.predict(data.x0, &u2, &curv);
        let mut z2 = u2.to_vec();
        for s in &x2 {
            z2.extend_from_slice(s);
        }
        let d_sparse = cost_sparse(&z) - cost_sparse(&z2);
        let d_cond = cost_cond(&u) - cost_cond(&u2);
        assert!((d_sparse - d_cond).abs() < 1e-12, "{d_sparse} vs {d_cond}");
    }

    fn quad(p: &CscMatrix<f64>, q: &[f64], x: &[f64]) -> f64 {
        let mut v: f64 = q.iter().zip(x).map(|(a, b)| a * b).sum();
        for j in 0..p.n {
            for idx in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[idx];
                let f = if i == j { 0.5 } else { 1.0 };
                v += f * p.nzval[idx] * x[i] * x[j];
            }
        }
        v
    }
}
