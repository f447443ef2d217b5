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

/// Clarabel, with presolve off so that in-place updates are always allowed.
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
    /// A backend with the given strategy and quiet default settings (tolerances 1e-8).
    pub fn new(strategy: Strategy) -> Self {
        let settings = DefaultSettings::<f64> {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: 100,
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
