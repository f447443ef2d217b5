//! The Clarabel backend (interior point).

use super::{Changed, QpBackend, QpStatus, QpView};
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus,
    SupportedConeT::{self, NonnegativeConeT, ZeroConeT},
};

/// Whether the solver object is kept and its data overwritten between cycles, or built anew.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Keep the solver; `update_q` / `update_b` (and `update_A` when the footprint or direction
    /// changes) each cycle. No allocation, no symbolic factorisation after the first cycle.
    UpdateInPlace,
    /// Build a new `DefaultSolver` every cycle.
    Rebuild,
}

/// Clarabel, with presolve off so that in-place updates are always allowed, and without
/// iterative refinement of its KKT solves.
///
/// Refinement corrects each linear solve for Clarabel's static regularisation (1e-8 on the KKT
/// diagonal) by residual steps. On this QP — a few hundred rows, equilibrated — one solve is
/// direction enough: the iterations are the same, and the answer meets the same tolerances
/// (1e-8), since the solver stops only when the residuals, computed from the problem's own data,
/// are within them. Refinement took about a third of the cycle (`cargo bench -p clmpc --bench
/// peers`: 0.63× without it, docs/benchmarks.md).
pub struct ClarabelBackend {
    strategy: Strategy,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    x: Vec<f64>,
    iterations: u32,
}

impl std::fmt::Debug for ClarabelBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelBackend")
            .field("strategy", &self.strategy)
            .field("iterations", &self.iterations)
            .finish_non_exhaustive()
    }
}

impl Default for ClarabelBackend {
    fn default() -> Self {
        Self::new(Strategy::UpdateInPlace)
    }
}

impl ClarabelBackend {
    /// A backend with the given strategy, quiet, Clarabel's default tolerances (1e-8) and no
    /// iterative refinement.
    pub fn new(strategy: Strategy) -> Self {
        Self::with_refinement(strategy, false)
    }

    /// Like [`ClarabelBackend::new`], with Clarabel's iterative refinement on (Clarabel's own
    /// default, the benchmarks' baseline) or off (the tracker's).
    pub fn with_refinement(strategy: Strategy, refine: bool) -> Self {
        let settings = DefaultSettings::<f64> {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: 100,
            iterative_refinement_enable: refine,
            ..DefaultSettings::default()
        };
        Self {
            strategy,
            settings,
            solver: None,
            x: Vec::new(),
            iterations: 0,
        }
    }

    /// The same with tolerance `tol` on the duality gap (absolute and relative) and on the
    /// residuals, instead of Clarabel's 1e-8: for comparing with a peer at its tolerance.
    pub fn with_tolerance(mut self, tol: f64) -> Self {
        self.settings.tol_gap_abs = tol;
        self.settings.tol_gap_rel = tol;
        self.settings.tol_feas = tol;
        self
    }

    /// The strategy in use.
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    fn build(&mut self, qp: QpView<'_>) -> Result<(), QpStatus> {
        let mut cones: Vec<SupportedConeT<f64>> = Vec::with_capacity(2);
        if qp.equalities > 0 {
            cones.push(ZeroConeT(qp.equalities));
        }
        cones.push(NonnegativeConeT(qp.b.len() - qp.equalities));
        match DefaultSolver::new(qp.p, qp.q, qp.a, qp.b, &cones, self.settings.clone()) {
            Ok(s) => {
                self.solver = Some(s);
                Ok(())
            }
            Err(_) => {
                self.solver = None;
                Err(QpStatus::SetupFailed)
            }
        }
    }

    fn update(&mut self, qp: QpView<'_>, changed: Changed) -> Result<(), QpStatus> {
        let rebuild = match (&mut self.solver, self.strategy, changed) {
            (Some(s), Strategy::UpdateInPlace, Changed::Vectors | Changed::ConstraintMatrix) => {
                let a_ok = changed == Changed::Vectors || s.update_A(&qp.a.nzval).is_ok();
                !(a_ok && s.update_q(qp.q).is_ok() && s.update_b(qp.b).is_ok())
            }
            _ => true,
        };
        if rebuild { self.build(qp) } else { Ok(()) }
    }
}

fn map_status(s: SolverStatus) -> QpStatus {
    match s {
        SolverStatus::Solved => QpStatus::Solved,
        SolverStatus::AlmostSolved => QpStatus::SolvedInaccurate,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::Infeasible
        }
        SolverStatus::MaxIterations => QpStatus::IterationLimit,
        SolverStatus::NumericalError | SolverStatus::InsufficientProgress => {
            QpStatus::NumericalError
        }
        _ => QpStatus::Other,
    }
}

impl QpBackend for ClarabelBackend {
    fn solve(&mut self, qp: QpView<'_>, changed: Changed) -> QpStatus {
        if let Err(status) = self.update(qp, changed) {
            return status;
        }
        let Some(solver) = self.solver.as_mut() else {
            return QpStatus::SetupFailed;
        };
        solver.solve();
        self.x.clear();
        self.x.extend_from_slice(&solver.solution.x);
        self.iterations = solver.solution.iterations;
        map_status(solver.solution.status)
    }

    fn solution(&self) -> &[f64] {
        &self.x
    }

    fn iterations(&self) -> u32 {
        self.iterations
    }
}
