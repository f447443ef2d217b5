//! The OSQP peer (ADMM), on the identical QP: `b ≤ A x ≤ b` on the equality rows, `−∞ ≤ A x ≤ b`
//! on the others. Warm-started from the previous
//! cycle's solution; q and b are updated in place, A when the footprint or direction changes.

use super::{Changed, QpBackend, QpStatus, QpView};
use osqp::{CscMatrix, Problem, Settings, Status};
use std::borrow::Cow;

/// OSQP 0.6 with tolerances 1e-5 and solution polishing.
pub struct OsqpBackend {
    settings: Settings,
    problem: Option<Problem>,
    lower: Vec<f64>,
    x: Vec<f64>,
    iterations: u32,
}

impl std::fmt::Debug for OsqpBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OsqpBackend")
            .field("iterations", &self.iterations)
            .finish_non_exhaustive()
    }
}

impl Default for OsqpBackend {
    fn default() -> Self {
        Self::with_tolerance(1e-5)
    }
}

impl OsqpBackend {
    /// OSQP with absolute and relative tolerance `eps`, polishing and warm start.
    pub fn with_tolerance(eps: f64) -> Self {
        Self {
            settings: Settings::default()
                .verbose(false)
                .eps_abs(eps)
                .eps_rel(eps)
                .polish(true)
                .warm_start(true)
                .max_iter(10_000),
            problem: None,
            lower: Vec::new(),
            x: Vec::new(),
            iterations: 0,
        }
    }
}

fn csc(m: &clarabel::algebra::CscMatrix<f64>) -> CscMatrix<'_> {
    CscMatrix {
        nrows: m.m,
        ncols: m.n,
        indptr: Cow::Borrowed(&m.colptr),
        indices: Cow::Borrowed(&m.rowval),
        data: Cow::Borrowed(&m.nzval),
    }
}

impl QpBackend for OsqpBackend {
    fn solve(&mut self, qp: QpView<'_>, changed: Changed) -> QpStatus {
        match (&mut self.problem, changed) {
            (Some(p), Changed::Vectors) => {
                p.update_lin_cost(qp.q);
                self.lower[..qp.equalities].copy_from_slice(&qp.b[..qp.equalities]);
                p.update_bounds(&self.lower, qp.b);
            }
            (Some(p), Changed::ConstraintMatrix) => {
                p.update_A(csc(qp.a));
                p.update_lin_cost(qp.q);
                self.lower[..qp.equalities].copy_from_slice(&qp.b[..qp.equalities]);
                p.update_bounds(&self.lower, qp.b);
            }
            _ => {
                self.lower = vec![f64::NEG_INFINITY; qp.b.len()];
                self.lower[..qp.equalities].copy_from_slice(&qp.b[..qp.equalities]);
                match Problem::new(
                    csc(qp.p),
                    qp.q,
                    csc(qp.a),
                    &self.lower,
                    qp.b,
                    &self.settings,
                ) {
                    Ok(p) => self.problem = Some(p),
                    Err(_) => {
                        self.problem = None;
                        return QpStatus::SetupFailed;
                    }
                }
            }
        }
        let Some(problem) = self.problem.as_mut() else {
            return QpStatus::SetupFailed;
        };
        let status = problem.solve();
        self.iterations = status.iter();
        let (mapped, x) = match &status {
            Status::Solved(s) => (QpStatus::Solved, Some(s.x())),
            Status::SolvedInaccurate(s) => (QpStatus::SolvedInaccurate, Some(s.x())),
            Status::MaxIterationsReached(_) => (QpStatus::IterationLimit, None),
            Status::PrimalInfeasible(_) | Status::PrimalInfeasibleInaccurate(_) => {
                (QpStatus::Infeasible, None)
            }
            _ => (QpStatus::Other, None),
        };
        self.x.clear();
        if let Some(x) = x {
            self.x.extend_from_slice(x);
        }
        mapped
    }

    fn solution(&self) -> &[f64] {
        &self.x
    }

    fn iterations(&self) -> u32 {
        self.iterations
    }
}
