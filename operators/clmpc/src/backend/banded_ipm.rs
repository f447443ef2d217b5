//! An interior-point method that solves its Newton steps on the QP's banded KKT system, with
//! Clarabel behind it for every QP it does not solve.
//!
//! The method is Mehrotra's primal–dual predictor–corrector for
//! `min ½ zᵀPz + qᵀz  s.t.  E z = f,  G z + s = h,  s ≥ 0` (the [`QpView`]'s rows: the first
//! `equalities` are `E`, the others `G`). Each iteration eliminates the slacks and the
//! inequality multipliers λ (the scaling `W = λ/s` is diagonal) and solves
//!
//! ```text
//! [ P + GᵀWG   Eᵀ ] [Δz]   [ r₁ ]
//! [ E          0  ] [Δν] = [ r₂ ]
//! ```
//!
//! twice (predictor and corrector) with one LDLᵀ factorisation. In the tracker's sparse form
//! every row touches the variables of one or two neighbouring steps, so in a step-by-step order
//! this matrix is a band a few entries wide: the factorisation costs `O(N·b²)` for its `N`
//! unknowns and band `b`, with no index lookups, against Clarabel's general sparse LDLᵀ of the
//! full KKT system with one row per constraint. The order is computed once per sparsity pattern
//! (reverse Cuthill–McKee on the variables, then each equality's multiplier right after the last
//! variable it touches, so that no multiplier is eliminated before a variable of its row and
//! every pivot keeps its size). A static regularisation of 1e-9 (`+δ` on the variables' diagonal,
//! `−δ` on the multipliers') keeps every pivot away from zero; the error it makes in a step is
//! seen in the next iteration's residuals, which are computed from the QP's own data. One step of
//! iterative refinement against the exact matrix is optional ([`BandedIpm::with_refinement`]):
//! on the tracker's QPs it costs a third of the solve and changes no iteration count
//! (`cargo bench -p clmpc --bench peers`).
//!
//! It stops on Clarabel's own tolerances (1e-8 on the gap, absolute or relative, and on the
//! residuals, each scaled as Clarabel scales it) and certifies only that. Everything else — a
//! QP that needs more than [`MAX_ITERATIONS`], a primal residual that stops falling, a pivot that
//! vanishes, a step that stalls, infeasibility — is handed to Clarabel ([`ClarabelBackend`],
//! updated in place with everything that changed since it last solved), which then decides the
//! status, infeasibility certificates included. So a safety stop is still Clarabel's answer, and
//! a solution this method returns meets Clarabel's tolerances on the QP's own data.

use super::{Changed, ClarabelBackend, QpBackend, QpStatus, QpView, Strategy};

/// Iterations after which the QP is handed to Clarabel (the tracker's feasible QPs take 4–9;
/// from 10 on, two iterations that do not halve the primal residual hand it over too).
pub const MAX_ITERATIONS: u32 = 20;
/// Static regularisation of the factorised matrix.
const DELTA: f64 = 1e-9;
/// Clarabel's default tolerances (`tol_gap_abs`, `tol_gap_rel`, `tol_feas`).
const TOL: f64 = 1e-8;

/// The interior-point method on the banded KKT system, with Clarabel as its fallback.
pub struct BandedIpm {
    structure: Option<Structure>,
    factors: Factors,
    iterate: Iterate,
    clarabel: ClarabelBackend,
    /// What changed since Clarabel last saw the QP (`None`: it is up to date).
    unseen: Option<Changed>,
    tol: f64,
    x: Vec<f64>,
    iterations: u32,
    solved: u64,
    handed_over: u64,
}

impl std::fmt::Debug for BandedIpm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BandedIpm")
            .field("band", &self.structure.as_ref().map(|s| s.band))
            .field("solved", &self.solved)
            .field("handed_over", &self.handed_over)
            .finish_non_exhaustive()
    }
}

impl Default for BandedIpm {
    fn default() -> Self {
        Self {
            structure: None,
            factors: Factors::default(),
            iterate: Iterate::default(),
            clarabel: ClarabelBackend::new(Strategy::UpdateInPlace),
            unseen: Some(Changed::All),
            tol: TOL,
            x: Vec::new(),
            iterations: 0,
            solved: 0,
            handed_over: 0,
        }
    }
}

impl BandedIpm {
    /// The method with tolerance `tol` on the gap and the residuals instead of 1e-8 (its
    /// Clarabel fallback too): for comparing with a peer at its tolerance.
    pub fn with_tolerance(mut self, tol: f64) -> Self {
        self.tol = tol;
        self.clarabel = self.clarabel.with_tolerance(tol);
        self
    }

    /// The same with one step of iterative refinement after each solve of the factorised
    /// system against the unregularised matrix (`true`), or without it (`false`, the default).
    pub fn with_refinement(mut self, refine: bool) -> Self {
        self.factors.refine = refine;
        self
    }

    /// QPs this method solved itself, and QPs it handed to Clarabel, since it was made.
    pub fn counts(&self) -> (u64, u64) {
        (self.solved, self.handed_over)
    }

    /// The width of the band of the factorised matrix (entries below the diagonal), once a QP
    /// has been seen.
    pub fn band(&self) -> Option<usize> {
        self.structure.as_ref().map(|s| s.band)
    }

    fn hand_over(&mut self, qp: QpView<'_>) -> QpStatus {
        self.handed_over += 1;
        let changed = self.unseen.take().unwrap_or(Changed::Vectors);
        let status = self.clarabel.solve(qp, changed);
        self.x.clear();
        self.x.extend_from_slice(self.clarabel.solution());
        self.iterations += self.clarabel.iterations();
        status
    }
}

/// The stronger of two changes.
fn merge(a: Option<Changed>, b: Changed) -> Changed {
    match (a, b) {
        (Some(Changed::All), _) | (_, Changed::All) => Changed::All,
        (Some(Changed::ConstraintMatrix), _) | (_, Changed::ConstraintMatrix) => {
            Changed::ConstraintMatrix
        }
        _ => Changed::Vectors,
    }
}

impl QpBackend for BandedIpm {
    fn solve(&mut self, qp: QpView<'_>, changed: Changed) -> QpStatus {
        self.unseen = Some(merge(self.unseen, changed));
        let fits = self.structure.as_ref().is_some_and(|s| s.fits(qp));
        if changed == Changed::All || !fits {
            self.structure = Structure::new(qp);
        }
        let Some(st) = self.structure.as_ref() else {
            return self.hand_over(qp);
        };
        let (outcome, iterations) = st.solve(qp, &mut self.factors, &mut self.iterate, self.tol);
        self.iterations = iterations;
        if outcome == Outcome::Solved {
            self.solved += 1;
            self.x.clear();
            self.x.extend_from_slice(&self.iterate.z);
            QpStatus::Solved
        } else {
            self.hand_over(qp)
        }
    }

    fn solution(&self) -> &[f64] {
        &self.x
    }

    fn iterations(&self) -> u32 {
        self.iterations
    }
}

/// What depends on the sparsity only: the rows, the order, where each product lands in the band.
#[derive(Debug)]
struct Structure {
    nv: usize,
    ne: usize,
    ni: usize,
    /// Entries of `A` by row: `row_ptr[r]..row_ptr[r+1]` index `cols` and `nz` (into `a.nzval`).
    row_ptr: Vec<usize>,
    cols: Vec<usize>,
    nz: Vec<usize>,
    /// `P` (upper triangle) as (row, column, index into `p.nzval`, band slot).
    p_entries: Vec<(usize, usize, usize, usize)>,
    /// For each inequality row, the band slots of its products `g_a g_b`, pairs in entry order
    /// (`a ≤ b`), as offsets into `pair_slots` from `pair_ptr`.
    pair_ptr: Vec<usize>,
    pair_slots: Vec<usize>,
    /// For each equality entry (same order as its row's entries), its band slot.
    eq_slots: Vec<usize>,
    /// Position of each unknown (variables, then equality multipliers) in the factorised order.
    pos: Vec<usize>,
    /// Diagonal slots of the variables and of the multipliers.
    diag_v: Vec<usize>,
    diag_e: Vec<usize>,
    band: usize,
    a_nnz: usize,
    p_nnz: usize,
}

impl Structure {
    fn new(qp: QpView<'_>) -> Option<Self> {
        let nv = qp.p.n;
        let rows = qp.b.len();
        let ne = qp.equalities.min(rows);
        let ni = rows - ne;
        if qp.a.n != nv || qp.a.m != rows || qp.p.m != nv || qp.q.len() != nv {
            return None;
        }
        // A by rows.
        let mut count = vec![0usize; rows + 1];
        for &r in &qp.a.rowval {
            count[r + 1] += 1;
        }
        for r in 0..rows {
            count[r + 1] += count[r];
        }
        let row_ptr = count.clone();
        let mut next = count;
        let nnz = qp.a.rowval.len();
        let (mut cols, mut nz) = (vec![0; nnz], vec![0; nnz]);
        for j in 0..nv {
            for k in qp.a.colptr[j]..qp.a.colptr[j + 1] {
                let r = qp.a.rowval[k];
                cols[next[r]] = j;
                nz[next[r]] = k;
                next[r] += 1;
            }
        }
        // The variables' graph: P, and the variables sharing an inequality or an equality row.
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); nv];
        let mut link = |a: usize, b: usize| {
            if a != b {
                adj[a].push(b);
                adj[b].push(a);
            }
        };
        for j in 0..nv {
            for k in qp.p.colptr[j]..qp.p.colptr[j + 1] {
                link(qp.p.rowval[k], j);
            }
        }
        for r in 0..rows {
            let e = &cols[row_ptr[r]..row_ptr[r + 1]];
            for (i, &a) in e.iter().enumerate() {
                for &b in &e[i + 1..] {
                    link(a, b);
                }
            }
        }
        for l in &mut adj {
            l.sort_unstable();
            l.dedup();
        }
        let order_v = reverse_cuthill_mckee(&adj);
        // Each multiplier after the last of its row's variables.
        let mut rank_v = vec![0usize; nv];
        for (i, &v) in order_v.iter().enumerate() {
            rank_v[v] = i;
        }
        let mut after: Vec<Vec<usize>> = vec![Vec::new(); nv + 1];
        for e in 0..ne {
            let last = cols[row_ptr[e]..row_ptr[e + 1]]
                .iter()
                .map(|&c| rank_v[c] + 1)
                .max()
                .unwrap_or(nv);
            after[last].push(nv + e);
        }
        let mut pos = vec![0usize; nv + ne];
        let mut at = 0;
        for e in &after[0] {
            pos[*e] = at;
            at += 1;
        }
        for (i, &v) in order_v.iter().enumerate() {
            pos[v] = at;
            at += 1;
            for &e in &after[i + 1] {
                pos[e] = at;
                at += 1;
            }
        }
        // The band: the farthest pair of coupled unknowns.
        let mut band = 0;
        for (a, l) in adj.iter().enumerate() {
            for &b in l {
                band = band.max(pos[a].abs_diff(pos[b]));
            }
        }
        for e in 0..ne {
            for &c in &cols[row_ptr[e]..row_ptr[e + 1]] {
                band = band.max(pos[nv + e].abs_diff(pos[c]));
            }
        }
        let width = band + 1;
        let slot = |a: usize, b: usize| {
            let (i, j) = (pos[a].max(pos[b]), pos[a].min(pos[b]));
            i * width + (i - j)
        };
        let mut p_entries = Vec::new();
        for j in 0..nv {
            for k in qp.p.colptr[j]..qp.p.colptr[j + 1] {
                let i = qp.p.rowval[k];
                if i <= j {
                    p_entries.push((i, j, k, slot(i, j)));
                }
            }
        }
        let mut pair_ptr = vec![0];
        let mut pair_slots = Vec::new();
        for r in ne..rows {
            let e = &cols[row_ptr[r]..row_ptr[r + 1]];
            for (i, &a) in e.iter().enumerate() {
                for &b in &e[i..] {
                    pair_slots.push(slot(a, b));
                }
            }
            pair_ptr.push(pair_slots.len());
        }
        let mut eq_slots = Vec::new();
        for e in 0..ne {
            for &c in &cols[row_ptr[e]..row_ptr[e + 1]] {
                eq_slots.push(slot(nv + e, c));
            }
        }
        let diag_v = (0..nv).map(|v| slot(v, v)).collect();
        let diag_e = (0..ne).map(|e| slot(nv + e, nv + e)).collect();
        Some(Self {
            nv,
            ne,
            ni,
            row_ptr,
            cols,
            nz,
            p_entries,
            pair_ptr,
            pair_slots,
            eq_slots,
            pos,
            diag_v,
            diag_e,
            band,
            a_nnz: qp.a.nzval.len(),
            p_nnz: qp.p.nzval.len(),
        })
    }

    /// Whether this structure was made for the QP's sizes.
    fn fits(&self, qp: QpView<'_>) -> bool {
        qp.p.n == self.nv
            && qp.equalities == self.ne
            && qp.b.len() == self.ne + self.ni
            && qp.a.nzval.len() == self.a_nnz
            && qp.p.nzval.len() == self.p_nnz
    }

    fn n(&self) -> usize {
        self.nv + self.ne
    }

    /// `out = P z` (P symmetric, stored upper).
    fn p_times(&self, qp: QpView<'_>, z: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for &(i, j, k, _) in &self.p_entries {
            let v = qp.p.nzval[k];
            out[i] += v * z[j];
            if i != j {
                out[j] += v * z[i];
            }
        }
    }

    /// `A`'s values in row order (as `cols`).
    fn row_values(&self, qp: QpView<'_>, vals: &mut Vec<f64>) {
        vals.clear();
        vals.extend(self.nz.iter().map(|&k| qp.a.nzval[k]));
    }

    /// `out[r] = (A z)[r]` for every row, `vals` from [`Structure::row_values`].
    fn a_times(&self, vals: &[f64], z: &[f64], out: &mut [f64]) {
        for (r, o) in out.iter_mut().enumerate() {
            let (lo, hi) = (self.row_ptr[r], self.row_ptr[r + 1]);
            *o = vals[lo..hi]
                .iter()
                .zip(&self.cols[lo..hi])
                .map(|(v, &c)| v * z[c])
                .sum();
        }
    }

    /// `out += Aᵀ y` over every row.
    fn at_times_add(&self, vals: &[f64], y: &[f64], out: &mut [f64]) {
        for (r, &yr) in y.iter().enumerate() {
            if yr == 0.0 {
                continue;
            }
            let (lo, hi) = (self.row_ptr[r], self.row_ptr[r + 1]);
            for (v, &c) in vals[lo..hi].iter().zip(&self.cols[lo..hi]) {
                out[c] += v * yr;
            }
        }
    }

    /// Fills the band with `P + GᵀWG + δI` and the equalities (`−δ` on their diagonal).
    fn assemble(&self, qp: QpView<'_>, vals: &[f64], w: &[f64], band: &mut Vec<f64>) {
        band.clear();
        band.resize(self.n() * (self.band + 1), 0.0);
        for &(_, _, k, s) in &self.p_entries {
            band[s] += qp.p.nzval[k];
        }
        for (i, &wi) in w.iter().enumerate() {
            let r = self.ne + i;
            let (lo, hi) = (self.row_ptr[r], self.row_ptr[r + 1]);
            let mut s = self.pair_ptr[i];
            for a in lo..hi {
                let ga = wi * vals[a];
                for &vb in &vals[a..hi] {
                    band[self.pair_slots[s]] += ga * vb;
                    s += 1;
                }
            }
        }
        for k in self.row_ptr[0]..self.row_ptr[self.ne] {
            band[self.eq_slots[k]] += vals[k];
        }
        for &d in &self.diag_v {
            band[d] += DELTA;
        }
        for &d in &self.diag_e {
            band[d] -= DELTA;
        }
    }

    /// `out = [P + GᵀWG, Eᵀ; E, 0] x` (no regularisation), `x` and `out` in unknown order;
    /// `rows` is scratch.
    fn kkt_times(
        &self,
        qp: QpView<'_>,
        vals: &[f64],
        w: &[f64],
        x: &[f64],
        out: &mut [f64],
        rows: &mut Vec<f64>,
    ) {
        let (nv, ne) = (self.nv, self.ne);
        let (xz, xe) = x.split_at(nv);
        let (oz, oe) = out.split_at_mut(nv);
        self.p_times(qp, xz, oz);
        rows.resize(ne + self.ni, 0.0);
        self.a_times(vals, xz, rows);
        oe.copy_from_slice(&rows[..ne]);
        for (r, &wi) in rows[ne..].iter_mut().zip(w) {
            *r *= wi;
        }
        rows[..ne].copy_from_slice(xe);
        self.at_times_add(vals, rows, oz);
    }

    /// Solves the factorised system for `rhs` (unknown order) into `x`, with one refinement step
    /// against the unregularised matrix when `f.refine`.
    fn solve_kkt(
        &self,
        qp: QpView<'_>,
        vals: &[f64],
        w: &[f64],
        rhs: &[f64],
        x: &mut Vec<f64>,
        f: &mut Factors,
    ) {
        let n = self.n();
        f.perm.resize(n, 0.0);
        for (u, &p) in self.pos.iter().enumerate() {
            f.perm[p] = rhs[u];
        }
        ldl_solve(&f.band, &f.d, self.band, &mut f.perm);
        x.resize(n, 0.0);
        for (u, &p) in self.pos.iter().enumerate() {
            x[u] = f.perm[p];
        }
        if !f.refine {
            return;
        }
        f.res.resize(n, 0.0);
        self.kkt_times(qp, vals, w, x, &mut f.res, &mut f.rows);
        for (u, &p) in self.pos.iter().enumerate() {
            f.perm[p] = rhs[u] - f.res[u];
        }
        ldl_solve(&f.band, &f.d, self.band, &mut f.perm);
        for (u, &p) in self.pos.iter().enumerate() {
            x[u] += f.perm[p];
        }
    }

    /// Runs the method: how it ended (the solution in `it.z` when solved), and its iterations.
    fn solve(&self, qp: QpView<'_>, f: &mut Factors, it: &mut Iterate, tol: f64) -> (Outcome, u32) {
        let (nv, ne, ni) = (self.nv, self.ne, self.ni);
        it.resize(nv, ne, ni);
        self.row_values(qp, &mut it.vals);
        let Iterate {
            vals,
            z,
            nu,
            s,
            lam,
            w,
            rhs,
            dx,
            gz,
            pz,
            rd,
            rp,
            ds,
            dl,
            tvec,
            y,
        } = it;
        let vals: &[f64] = vals;
        let (fe, h) = qp.b.split_at(ne);
        // Start: the minimiser of ½zᵀPz + qᵀz + ½‖Gz − h‖² on E z = f, then s and λ from the
        // inequality residual, each shifted inside its cone (CVXOPT's rule).
        w.fill(1.0);
        if !self.factor(qp, vals, w, f) {
            return (Outcome::Pivot, 0);
        }
        rhs[..nv].iter_mut().zip(qp.q).for_each(|(r, q)| *r = -q);
        y[..ne].fill(0.0);
        y[ne..].copy_from_slice(h);
        self.at_times_add(vals, y, &mut rhs[..nv]);
        rhs[nv..].copy_from_slice(fe);
        self.solve_kkt(qp, vals, w, rhs, dx, f);
        z.copy_from_slice(&dx[..nv]);
        nu.copy_from_slice(&dx[nv..]);
        self.a_times(vals, z, gz);
        let slack = |i: usize| h[i] - gz[ne + i];
        let min_s = (0..ni).map(slack).fold(f64::INFINITY, f64::min);
        let max_s = (0..ni).map(slack).fold(f64::NEG_INFINITY, f64::max);
        let shift_s = if min_s > 0.0 { 0.0 } else { 1.0 - min_s };
        let shift_l = if -max_s > 0.0 { 0.0 } else { 1.0 + max_s };
        for i in 0..ni {
            s[i] = slack(i) + shift_s;
            lam[i] = -slack(i) + shift_l;
        }
        let norm = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let (q_inf, b_inf) = (norm(qp.q), norm(qp.b));
        let mut outcome = Outcome::IterationLimit;
        let mut res_history = [f64::INFINITY; 3];
        let mut iterations = 0;
        loop {
            // Residuals r_d = Pz + q + Eᵀν + Gᵀλ and r_p = (Ez − f, Gz + s − h), and Clarabel's
            // tests on them: gap absolute or relative, each residual relative to the data's and
            // the iterate's sizes.
            self.p_times(qp, z, pz);
            y[..ne].copy_from_slice(nu);
            y[ne..].copy_from_slice(lam);
            rd.fill(0.0);
            self.at_times_add(vals, y, rd);
            for ((r, p), q) in rd.iter_mut().zip(pz.iter()).zip(qp.q) {
                *r += p + q;
            }
            self.a_times(vals, z, gz);
            for r in 0..ne {
                rp[r] = gz[r] - fe[r];
            }
            for i in 0..ni {
                rp[ne + i] = gz[ne + i] + s[i] - h[i];
            }
            let zpz: f64 = pz.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
            let qz: f64 = qp.q.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
            let by: f64 = qp.b.iter().zip(y.iter()).map(|(a, b)| a * b).sum();
            let pcost = 0.5 * zpz + qz;
            let dcost = -0.5 * zpz - by;
            if !(pcost.is_finite() && dcost.is_finite()) {
                outcome = Outcome::NotFinite;
                break;
            }
            let gap = (pcost - dcost).abs();
            let gap_rel = gap / pcost.abs().min(dcost.abs()).max(1.0);
            let (z_inf, s_inf, y_inf) = (norm(z), norm(s), norm(y));
            let res_p = norm(rp) / (b_inf + z_inf + s_inf).max(1.0);
            let res_d = norm(rd) / (q_inf + z_inf + y_inf).max(1.0);
            if (gap < tol || gap_rel < tol) && res_p < tol && res_d < tol {
                outcome = Outcome::Solved;
                break;
            }
            if iterations == MAX_ITERATIONS {
                break;
            }
            // An infeasible QP keeps its primal residual while the multipliers grow: after a few
            // iterations without halving it in two, let Clarabel decide.
            res_history[iterations as usize % 3] = res_p;
            if iterations >= 10 && res_p > 0.5 * res_history[(iterations as usize + 1) % 3] {
                outcome = Outcome::NoProgress;
                break;
            }
            iterations += 1;
            let mu = s.iter().zip(lam.iter()).map(|(si, l)| si * l).sum::<f64>() / ni.max(1) as f64;
            for ((wi, l), si) in w.iter_mut().zip(lam.iter()).zip(s.iter()) {
                *wi = l / si;
            }
            if !self.factor(qp, vals, w, f) {
                outcome = Outcome::Pivot;
                break;
            }
            // The predictor (affine, σ = 0), then the corrector with Mehrotra's centring
            // σ = (μ_aff/μ)³ and second-order term Δs_aff∘Δλ_aff, on one factorisation.
            let mut alpha = 0.0;
            for corrector in [false, true] {
                let sigma_mu = if corrector && ni > 0 {
                    let m: f64 = (0..ni)
                        .map(|k| (s[k] + alpha * ds[k]) * (lam[k] + alpha * dl[k]))
                        .sum();
                    let mu_aff = m / ni as f64;
                    (mu_aff / mu).powi(3) * mu
                } else {
                    0.0
                };
                for i in 0..ni {
                    let mut rc = -s[i] * lam[i];
                    if corrector {
                        rc += sigma_mu - ds[i] * dl[i];
                    }
                    // t = (r_c + λ∘r_i)/s
                    tvec[i] = (rc + lam[i] * rp[ne + i]) / s[i];
                }
                // rhs = [−r_d − Gᵀt; −r_e]
                for (r, d) in rhs[..nv].iter_mut().zip(rd.iter()) {
                    *r = -d;
                }
                y[..ne].fill(0.0);
                for i in 0..ni {
                    y[ne + i] = -tvec[i];
                }
                self.at_times_add(vals, y, &mut rhs[..nv]);
                for r in 0..ne {
                    rhs[nv + r] = -rp[r];
                }
                self.solve_kkt(qp, vals, w, rhs, dx, f);
                // Δs = −r_i − GΔz, Δλ = W∘GΔz + t.
                self.a_times(vals, &dx[..nv], gz);
                for i in 0..ni {
                    let gdz = gz[ne + i];
                    ds[i] = -rp[ne + i] - gdz;
                    dl[i] = w[i] * gdz + tvec[i];
                }
                let mut amax: f64 = f64::INFINITY;
                for i in 0..ni {
                    if ds[i] < 0.0 {
                        amax = amax.min(-s[i] / ds[i]);
                    }
                    if dl[i] < 0.0 {
                        amax = amax.min(-lam[i] / dl[i]);
                    }
                }
                alpha = if corrector {
                    (0.99 * amax).min(1.0)
                } else {
                    amax.min(1.0)
                };
            }
            if alpha.is_nan() || alpha <= 1e-10 {
                outcome = Outcome::Stalled;
                break;
            }
            for (zi, d) in z.iter_mut().zip(&dx[..nv]) {
                *zi += alpha * d;
            }
            for (v, d) in nu.iter_mut().zip(&dx[nv..]) {
                *v += alpha * d;
            }
            for i in 0..ni {
                s[i] += alpha * ds[i];
                lam[i] += alpha * dl[i];
            }
        }
        (outcome, iterations)
    }

    /// Assembles and factorises the band for scaling `w`; `false` if a pivot vanished.
    fn factor(&self, qp: QpView<'_>, vals: &[f64], w: &[f64], f: &mut Factors) -> bool {
        self.assemble(qp, vals, w, &mut f.band);
        ldl_factor(&mut f.band, &mut f.d, self.band, &mut f.col)
    }
}

/// How a run of the method ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    /// The tolerances are met.
    Solved,
    /// [`MAX_ITERATIONS`] without meeting them.
    IterationLimit,
    /// A pivot of the factorisation was zero or not finite.
    Pivot,
    /// The step to the boundary of the cone vanished.
    Stalled,
    /// The primal residual stopped falling.
    NoProgress,
    /// The costs are no longer finite.
    NotFinite,
}

/// The vectors of one run of the method: `A`'s values by row, the iterate `(z, ν, s, λ)`, the
/// scaling `W`, the Newton system's right-hand side and solution, `A z` (or `A Δz`), `P z`,
/// the dual and primal residuals, the steps of `s` and `λ`, the scaled complementarity term
/// and the multipliers `(ν, λ)` stacked.
#[derive(Debug, Default)]
struct Iterate {
    vals: Vec<f64>,
    z: Vec<f64>,
    nu: Vec<f64>,
    s: Vec<f64>,
    lam: Vec<f64>,
    w: Vec<f64>,
    rhs: Vec<f64>,
    dx: Vec<f64>,
    gz: Vec<f64>,
    pz: Vec<f64>,
    rd: Vec<f64>,
    rp: Vec<f64>,
    ds: Vec<f64>,
    dl: Vec<f64>,
    tvec: Vec<f64>,
    y: Vec<f64>,
}

impl Iterate {
    /// Every vector at its size for `nv` variables, `ne` equalities and `ni` inequalities, zero
    /// (`vals` is [`Structure::row_values`]'s to fill).
    fn resize(&mut self, nv: usize, ne: usize, ni: usize) {
        let (n, m) = (nv + ne, ne + ni);
        for (v, len) in [
            (&mut self.z, nv),
            (&mut self.nu, ne),
            (&mut self.s, ni),
            (&mut self.lam, ni),
            (&mut self.w, ni),
            (&mut self.rhs, n),
            (&mut self.dx, n),
            (&mut self.gz, m),
            (&mut self.pz, nv),
            (&mut self.rd, nv),
            (&mut self.rp, m),
            (&mut self.ds, ni),
            (&mut self.dl, ni),
            (&mut self.tvec, ni),
            (&mut self.y, m),
        ] {
            v.clear();
            v.resize(len, 0.0);
        }
    }
}

/// The factorised matrix and what solving with it needs.
#[derive(Debug, Default)]
struct Factors {
    /// Whether each solve takes one refinement step against the unregularised matrix.
    refine: bool,
    band: Vec<f64>,
    d: Vec<f64>,
    col: Vec<f64>,
    perm: Vec<f64>,
    res: Vec<f64>,
    rows: Vec<f64>,
}

/// Reverse Cuthill–McKee: a breadth-first order from a node of least degree, neighbours by
/// increasing degree, reversed; every connected part in turn.
fn reverse_cuthill_mckee(adj: &[Vec<usize>]) -> Vec<usize> {
    let n = adj.len();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut by_degree: Vec<usize> = (0..n).collect();
    by_degree.sort_by_key(|&v| (adj[v].len(), v));
    for &start in &by_degree {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        let first = order.len();
        order.push(start);
        let mut head = first;
        while head < order.len() {
            let v = order[head];
            head += 1;
            let mut next: Vec<usize> = adj[v].iter().copied().filter(|&u| !seen[u]).collect();
            next.sort_by_key(|&u| (adj[u].len(), u));
            for u in next {
                seen[u] = true;
                order.push(u);
            }
        }
    }
    order.reverse();
    order
}

/// In-place LDLᵀ of a symmetric band matrix (lower band, row `i` at `i·(b+1)`, entry `(i, j)`
/// at offset `i − j`), without pivoting. `false` if a pivot is not a finite non-zero.
fn ldl_factor(m: &mut [f64], d: &mut Vec<f64>, b: usize, col: &mut Vec<f64>) -> bool {
    let w = b + 1;
    let n = m.len() / w;
    d.clear();
    d.resize(n, 0.0);
    col.clear();
    col.resize(w, 0.0);
    for j in 0..n {
        let lo = j.saturating_sub(b);
        let len = j - lo;
        // col[t] = L(j, j−1−t)·d_{j−1−t}, t < len
        let mut djj = m[j * w];
        {
            let row = &m[j * w + 1..j * w + 1 + len];
            let dd = &d[lo..j];
            for ((c, &l), &dk) in col[..len].iter_mut().zip(row).zip(dd.iter().rev()) {
                let ld = l * dk;
                *c = ld;
                djj -= l * ld;
            }
        }
        if !(djj.is_finite() && djj.abs() > 1e-300) {
            return false;
        }
        d[j] = djj;
        let inv = 1.0 / djj;
        let hi = (j + b + 1).min(n);
        for i in j + 1..hi {
            // L(i, k) for k = j−1, j−2, … ≥ max(i−b, lo): offsets i−j+1, i−j+2, …
            let off = i - j;
            let reach = (b - off).min(len);
            let row = &mut m[i * w..(i + 1) * w];
            let mut v = row[off];
            for (l, c) in row[off + 1..off + 1 + reach].iter().zip(&col[..reach]) {
                v -= l * c;
            }
            row[off] = v * inv;
        }
    }
    true
}

/// Solves `L D Lᵀ x = r` in place on the factors of [`ldl_factor`].
fn ldl_solve(m: &[f64], d: &[f64], b: usize, x: &mut [f64]) {
    let w = b + 1;
    let n = d.len();
    // L y = r, row by row: x[i] −= Σ L(i, i−t) x[i−t].
    for i in 0..n {
        let len = i.min(b);
        let row = &m[i * w + 1..i * w + 1 + len];
        let (done, rest) = x.split_at_mut(i);
        let mut v = rest[0];
        for (l, xk) in row.iter().zip(done.iter().rev()) {
            v -= l * xk;
        }
        rest[0] = v;
    }
    for (xi, di) in x.iter_mut().zip(d) {
        *xi /= di;
    }
    // Lᵀ x = y from the last row up: once x[i] is final, take row i's share out of x[k < i].
    for i in (0..n).rev() {
        let len = i.min(b);
        let row = &m[i * w + 1..i * w + 1 + len];
        let (before, rest) = x.split_at_mut(i);
        let xi = rest[0];
        for (l, xk) in row.iter().zip(before.iter_mut().rev()) {
            *xk -= l * xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dense symmetric quasi-definite matrix with band `b`, stored both ways.
    #[allow(clippy::needless_range_loop)]
    fn banded(n: usize, b: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<f64>) {
        let mut rng = seed;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((rng >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut a = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in i.saturating_sub(b)..i {
                let v = next();
                a[i][j] = v;
                a[j][i] = v;
            }
            // Alternating signs: a quasi-definite pattern.
            a[i][i] = if i % 3 == 2 { -2.0 } else { 2.0 } + next();
        }
        let w = b + 1;
        let mut m = vec![0.0; n * w];
        for i in 0..n {
            for j in i.saturating_sub(b)..=i {
                m[i * w + (i - j)] = a[i][j];
            }
        }
        (a, m)
    }

    #[test]
    fn the_band_factorisation_solves_what_the_dense_matrix_multiplies() {
        for (n, b, seed) in [(1, 0, 1), (7, 2, 2), (40, 5, 3), (25, 24, 4)] {
            let (a, mut m) = banded(n, b, seed);
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() + 0.1).collect();
            let r: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| a[i][j] * x[j]).sum())
                .collect();
            let (mut d, mut col) = (Vec::new(), Vec::new());
            assert!(ldl_factor(&mut m, &mut d, b, &mut col));
            let mut y = r.clone();
            ldl_solve(&m, &d, b, &mut y);
            for (xi, yi) in x.iter().zip(&y) {
                assert!((xi - yi).abs() < 1e-9, "n = {n}, b = {b}: {xi} vs {yi}");
            }
        }
    }

    #[test]
    fn a_zero_pivot_is_refused() {
        let mut m = vec![0.0, 0.0, 1.0, 1.0]; // [[0, 1], [1, 1]], band 1
        let (mut d, mut col) = (Vec::new(), Vec::new());
        assert!(!ldl_factor(&mut m, &mut d, 1, &mut col));
    }

    #[test]
    fn cuthill_mckee_orders_a_shuffled_chain_along_the_chain() {
        // The chain 3 – 0 – 4 – 1 – 2: any order along it has band 1.
        let adj = vec![vec![3, 4], vec![4, 2], vec![1], vec![0], vec![0, 1]];
        let order = reverse_cuthill_mckee(&adj);
        let mut pos = [0; 5];
        for (i, &v) in order.iter().enumerate() {
            pos[v] = i;
        }
        for (a, l) in adj.iter().enumerate() {
            for &b in l {
                assert_eq!(pos[a].abs_diff(pos[b]), 1, "{order:?}");
            }
        }
    }
}
