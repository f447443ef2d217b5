//! QP solvers behind one trait. [`BandedIpm`] is the default: an interior-point method on the
//! tracker's banded KKT system that hands every QP it does not solve to [`ClarabelBackend`]
//! (infeasible ones included); an OSQP peer sits beside them behind the `osqp` cargo feature (for
//! the benchmark).

mod banded_ipm;
mod clarabel_qp;
#[cfg(feature = "osqp")]
mod osqp_qp;

pub use banded_ipm::{BandedIpm, MAX_ITERATIONS};
pub use clarabel_qp::{ClarabelBackend, Strategy};
#[cfg(feature = "osqp")]
pub use osqp_qp::OsqpBackend;

use clarabel::algebra::CscMatrix;

/// How a solve ended, solver-independent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to full accuracy.
    Solved,
    /// Solved to reduced accuracy (accepted).
    SolvedInaccurate,
    /// No control sequence satisfies the constraints (a certificate was found, possibly at
    /// reduced accuracy).
    Infeasible,
    /// Iteration limit reached.
    IterationLimit,
    /// Numerical trouble, or lack of progress.
    NumericalError,
    /// The solver refused the data (a bug: sizes are ours).
    SetupFailed,
    /// Anything else the solver reported.
    Other,
}

impl QpStatus {
    /// Whether the solution can be used.
    pub fn is_solved(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::SolvedInaccurate)
    }
}

/// A QP `min ½ xᵀPx + qᵀx  s.t.  A x = b` on the first `equalities` rows and `A x ≤ b` on the
/// others (Clarabel: `A x + s = b`, `s` in the zero cone then the nonnegative cone). `p` holds
/// the upper triangle. The sparsity of `p` and `a` never changes for one instance of the
/// controller.
#[derive(Debug, Clone, Copy)]
pub struct QpView<'a> {
    /// Hessian, upper triangle, CSC.
    pub p: &'a CscMatrix<f64>,
    /// Linear cost (a `Vec` because Clarabel's update traits want a sized type).
    pub q: &'a Vec<f64>,
    /// Constraint matrix, CSC.
    pub a: &'a CscMatrix<f64>,
    /// Constraint bound.
    pub b: &'a Vec<f64>,
    /// Number of leading equality rows.
    pub equalities: usize,
}

/// What changed since the previous call to [`QpBackend::solve`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Changed {
    /// Only `q` and `b` changed.
    Vectors,
    /// The values of `a` changed as well (same sparsity).
    ConstraintMatrix,
    /// Everything, sizes included: set up from scratch.
    All,
}

/// A QP solver the controller can use.
pub trait QpBackend {
    /// Solves the QP; `changed` tells what differs from the previous call (the first call is
    /// always given [`Changed::All`]).
    fn solve(&mut self, qp: QpView<'_>, changed: Changed) -> QpStatus;
    /// Primal solution of the last solve (empty before the first).
    fn solution(&self) -> &[f64];
    /// Iterations of the last solve.
    fn iterations(&self) -> u32;
}
