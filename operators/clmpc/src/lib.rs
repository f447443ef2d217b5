//! # clmpc — constrained linear MPC path tracking for the forkflow forklift
//!
//! The controller of the paper's section 3: a linear spatial model of the lateral and heading
//! errors (eq. 3), a quadratic cost in the predicted errors and the curvature commands, and the
//! four footprint corners kept inside the corridor tolerances at every predicted step (eq. 4–5).
//! The QP is solved by an interior-point method on its banded KKT system ([`BandedIpm`]), with
//! Clarabel deciding every QP that method does not solve (infeasible ones above all). The output is the curvature `u₀` (yaw per metre travelled),
//! turned into `ω = u₀·|v|` with a speed from a separate law (curvature, cost ahead, end of path,
//! acceleration ramp).
//!
//! ## What is solved
//!
//! - Error state `x = [y, θ]` of the control point (wheelbase centre) against the path, found by
//!   projecting the pose ([`TrackingError`]); model `dy/ds = θ`, `dθ/ds = u − c`, discretised
//!   exactly over steps Δs: eq. (3) `Y = 𝒜x₀ + ℬU + 𝒞`, with `c_k` the path's mean curvature over
//!   step k ([`ReferencePath::mean_curvature`]).
//! - Cost `Σ k_p y_k² + k_d θ_k² + λ Σ (u_k − c_k)² + μ Σ (u_k − u_{k−1})²`. The control weight is
//!   on `u − c`, not `u`, so that an arc is followed without a steady lateral offset.
//! - Constraints, eq. (4)–(5): the enlarged rectangle's corners `y + ℓθ ± W/2` inside
//!   `[−δ_r(k), δ_l(k)]` at every predicted state, plus `|u_k| ≤ min(κ_max, ω_max/|v|)`. Each end
//!   of the footprint is held to the free space along its own half, and the cross-section at the
//!   control point to the narrowest of both ([`Tolerances`], [`Arms::d_rows`]).
//! - Tolerances: constant (Move) or probed along the path normal in the costmap (Avoid, the
//!   dynamic corridor of Figure 9) through [`FreeSpace`].
//! - Two layouts of the same QP ([`Formulation`]): condensed (the paper's, n variables, dense) and
//!   sparse (states kept as variables, banded; the default, 3–20× faster).
//!
//! Pure algorithm: no clock, no I/O, no threads. One [`Clmpc::step`] per control cycle, fed a
//! [`ClmpcInput`]; an infeasible horizon is not an error but a [`Status::SafetyStop`] with zero
//! speed (the paper's predictive safety stop).
//!
//! ```
//! use clmpc::{Clmpc, ClmpcInput, ClmpcParams, Corridor, Direction, Pose, ReferencePath, Status};
//! let mut mpc = Clmpc::new(ClmpcParams::default())?;
//! let path = ReferencePath::new(&[(0.0, 0.0), (20.0, 0.0)])?;
//! let out = mpc.step(&ClmpcInput {
//!     pose: Pose { x_m: 0.0, y_m: 1.0, yaw_rad: 0.0 },
//!     speed_mps: 1.0,
//!     path: Some(&path),
//!     direction: Direction::Forward,
//!     dt_s: 0.05,
//!     corridor: Corridor::Constant { left_m: 1.5, right_m: 1.5 },
//!     cost_ahead: 0,
//! });
//! assert_eq!(out.status, Status::Solved);
//! assert!(out.command.omega_radps < 0.0); // turning right, back to the centre line
//! # Ok::<(), clmpc::ClmpcError>(())
//! ```
#![warn(missing_docs)]

pub mod backend;
mod corridor;
mod footprint;
mod model;
pub mod operator;
mod params;
mod path;
mod qp;
mod qp_sparse;
mod speed;
pub mod tracker;

pub use backend::{BandedIpm, ClarabelBackend, QpBackend, QpStatus, Strategy};
pub use corridor::{Corridor, FreeSpace, Tolerances};
pub use footprint::{Arms, Corners, FootprintCorners};
pub use forklift::Footprint;
pub use params::{ClmpcError, ClmpcParams, Formulation, MAX_STEPS};
pub use path::{ReferencePath, wrap_angle};
pub use tracker::{Situation, TrackCommand, Tracker, TrackerError};

use backend::Changed;
use corridor::ToleranceSpec;
use qp::{CycleData, Qp, Weights};

/// Driving direction along the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Direction {
    /// Front first, `v > 0`.
    #[default]
    Forward,
    /// Forks first, `v < 0`: the rear becomes the leading end (D_f ↔ D_r) and the heading
    /// error is measured against the reversed tangent.
    Reverse,
}

/// A planar pose of the control point (wheelbase centre) in the path's frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x, metres.
    pub x_m: f64,
    /// y, metres.
    pub y_m: f64,
    /// Heading of the robot's front, radians.
    pub yaw_rad: f64,
}

/// What the controller needs each cycle.
#[derive(Debug, Clone, Copy)]
pub struct ClmpcInput<'a> {
    /// Robot pose in the path's frame.
    pub pose: Pose,
    /// Measured longitudinal speed, m/s, signed (negative when backing up).
    pub speed_mps: f64,
    /// The reference path, in the order of travel; `None`: no path, the robot stops.
    pub path: Option<&'a ReferencePath>,
    /// Driving direction.
    pub direction: Direction,
    /// Time since the previous cycle, seconds (from message stamps); drives the speed ramp.
    pub dt_s: f64,
    /// Corridor tolerances.
    pub corridor: Corridor<'a>,
    /// Highest costmap cost (0..=254) along the path ahead; slows the robot above
    /// [`ClmpcParams::slow_cost`]. 0 if unknown.
    pub cost_ahead: u8,
}

/// Why the robot is stopped by a safety stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// At predicted step `step` (1-based) the free space `free_m = δ_l + δ_r` (the narrowest
    /// the footprint meets, [`Tolerances::min_width_m`]) is narrower than the (enlarged)
    /// footprint width `needed_m`: no command can keep it inside.
    TooNarrow {
        /// 1-based horizon step.
        step: usize,
        /// δ_l + δ_r there, metres.
        free_m: f64,
        /// Enlarged footprint width, metres.
        needed_m: f64,
    },
    /// The solver proved that no command keeps the footprint inside over the horizon.
    Infeasible,
    /// The solver did not finish (iteration limit, numerical trouble); the status says which.
    SolverFailed(QpStatus),
    /// An input was not finite or out of range; the string names it.
    InvalidInput(&'static str),
}

/// How a cycle ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Status {
    /// The QP was solved; the command tracks the path.
    Solved,
    /// Predictive safety stop: zero speed, and why.
    SafetyStop(StopReason),
    /// The robot is at (within [`ClmpcParams::end_tolerance_m`]) or past the end of the path:
    /// zero speed.
    EndOfPath,
    /// No path was given: zero speed.
    NoPath,
}

/// The command for the base.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Longitudinal speed, m/s, negative in reverse.
    pub v_mps: f64,
    /// Yaw rate, rad/s, counter-clockwise positive.
    pub omega_radps: f64,
}

/// The pose projected on the path.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingError {
    /// Arc length of the projection, metres.
    pub s_m: f64,
    /// Lateral error y of the control point, left of the path positive, metres.
    pub lateral_m: f64,
    /// Heading error θ against the tangent (the reversed tangent in reverse), in (−π, π].
    pub heading_rad: f64,
}

/// One predicted state of the horizon, with what constrained it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PredictedStep {
    /// Arc length of this state, metres.
    pub s_m: f64,
    /// Predicted lateral error y_k, metres.
    pub lateral_m: f64,
    /// Predicted heading error θ_k, radians.
    pub heading_rad: f64,
    /// Control u_{k−1} that leads to this state, 1/m.
    pub u_per_m: f64,
    /// Path curvature c_{k−1} held over the step to this state, 1/m.
    pub curvature_per_m: f64,
    /// Tolerances δ_l(k), δ_r(k) used (margin already taken off), metres.
    pub tolerances: Tolerances,
    /// The corners as the constraints see them (linearised, enlarged), lateral, metres.
    pub corners: Corners,
    /// The predicted pose of the control point in the path's frame (for pictures).
    pub pose: Pose,
}

/// Everything a cycle produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ClmpcOutput {
    /// How the cycle ended.
    pub status: Status,
    /// The command; zero unless `status` is [`Status::Solved`].
    pub command: Command,
    /// First control u₀, yaw per metre travelled (1/m); 0 when stopped.
    pub u0_per_m: f64,
    /// Projection of the pose, when there was a path.
    pub error: Option<TrackingError>,
    /// Predicted states k = 1..n. Solved: the optimal ones. Safety stop: the prediction with
    /// `u = c` (following the path's curvature), with the tolerances that made it fail. Empty
    /// for `EndOfPath`, `NoPath` and invalid inputs.
    pub horizon: Vec<PredictedStep>,
    /// What the solver said, when it ran.
    pub qp_status: Option<QpStatus>,
    /// Solver iterations, when it ran.
    pub qp_iterations: u32,
}

impl ClmpcOutput {
    fn stopped(status: Status, error: Option<TrackingError>) -> Self {
        Self {
            status,
            command: Command::default(),
            u0_per_m: 0.0,
            error,
            horizon: Vec::new(),
            qp_status: None,
            qp_iterations: 0,
        }
    }
}

/// The controller: the QP built once, updated each cycle, and the little state the speed
/// ramp and the rate term need.
pub struct Clmpc<B: QpBackend = BandedIpm> {
    params: ClmpcParams,
    footprint: Footprint,
    qp: Qp,
    backend: B,
    changed: Changed,
    /// Direction the constraint matrix is built for.
    direction: Direction,
    /// Speed (along the direction of travel, ≥ 0) commanded last cycle.
    last_speed: Option<f64>,
    last_u0: f64,
    curv: Vec<f64>,
    tol: Vec<Tolerances>,
}

impl<B: QpBackend> std::fmt::Debug for Clmpc<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Clmpc")
            .field("params", &self.params)
            .field("last_speed", &self.last_speed)
            .field("last_u0", &self.last_u0)
            .finish_non_exhaustive()
    }
}

impl Clmpc<BandedIpm> {
    /// A controller with the default backend: the interior-point method on the banded KKT
    /// system, Clarabel (updated in place) for every QP it does not solve itself.
    pub fn new(params: ClmpcParams) -> Result<Self, ClmpcError> {
        Self::with_backend(params, BandedIpm::default())
    }
}

fn weights(p: &ClmpcParams) -> Weights {
    Weights {
        k_p: p.k_p,
        k_d: p.k_d,
        lambda: p.lambda,
        mu: p.mu,
    }
}

impl<B: QpBackend> Clmpc<B> {
    /// A controller with the given QP backend.
    pub fn with_backend(params: ClmpcParams, backend: B) -> Result<Self, ClmpcError> {
        params.validate()?;
        let n = params.steps();
        let footprint = Footprint::new(params.front_m, params.rear_m, params.width_m);
        let arms = footprint.arms(Direction::Forward, params.enlarge);
        Ok(Self {
            params,
            footprint,
            qp: Qp::new(params.formulation, n, params.step_m, weights(&params), arms),
            backend,
            changed: Changed::All,
            direction: Direction::Forward,
            last_speed: None,
            last_u0: 0.0,
            curv: vec![0.0; n],
            tol: vec![Tolerances::default(); n],
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &ClmpcParams {
        &self.params
    }

    /// The footprint in use (not enlarged).
    pub fn footprint(&self) -> Footprint {
        self.footprint
    }

    /// Number of horizon steps n.
    pub fn steps(&self) -> usize {
        self.qp.pred().n
    }

    /// Replaces the parameters (e.g. a new footprint when a load is picked up). Only what
    /// depends on the changed fields is rebuilt: a new footprint rewrites the constraint
    /// matrix's values; new Δs, horizon or weights rebuild the QP.
    pub fn set_params(&mut self, params: ClmpcParams) -> Result<(), ClmpcError> {
        params.validate()?;
        let old = self.params;
        self.params = params;
        self.footprint = Footprint::new(params.front_m, params.rear_m, params.width_m);
        let arms = self.footprint.arms(self.direction, params.enlarge);
        if params.steps() != self.qp.pred().n
            || params.step_m != old.step_m
            || weights(&params) != self.qp.weights()
            || params.formulation != self.qp.formulation()
        {
            let n = params.steps();
            self.qp = Qp::new(params.formulation, n, params.step_m, weights(&params), arms);
            self.curv = vec![0.0; n];
            self.tol = vec![Tolerances::default(); n];
            self.changed = Changed::All;
        } else if self.qp.set_arms(arms) && self.changed == Changed::Vectors {
            self.changed = Changed::ConstraintMatrix;
        }
        Ok(())
    }

    /// Forgets the speed ramp's and the rate term's memory: the next cycle ramps from the
    /// measured speed. Call when the controller is engaged again after the FSM held the robot.
    pub fn reset(&mut self) {
        self.last_speed = None;
        self.last_u0 = 0.0;
    }

    /// One control cycle.
    pub fn step(&mut self, input: &ClmpcInput<'_>) -> ClmpcOutput {
        let out = self.cycle(input);
        if out.status == Status::Solved {
            self.last_speed = Some(out.command.v_mps.abs());
            self.last_u0 = out.u0_per_m;
        } else {
            self.last_speed = Some(0.0);
            self.last_u0 = 0.0;
        }
        out
    }

    fn cycle(&mut self, input: &ClmpcInput<'_>) -> ClmpcOutput {
        let p = self.params;
        let Some(path) = input.path else {
            return ClmpcOutput::stopped(Status::NoPath, None);
        };
        if let Some(what) = invalid_input(input) {
            return ClmpcOutput::stopped(Status::SafetyStop(StopReason::InvalidInput(what)), None);
        }
        // Projection and error state.
        let pose = input.pose;
        let proj = path.project(pose.x_m, pose.y_m);
        let flip = match input.direction {
            Direction::Forward => 0.0,
            Direction::Reverse => std::f64::consts::PI,
        };
        let error = TrackingError {
            s_m: proj.s_m,
            lateral_m: proj.lateral_m,
            heading_rad: wrap_angle(pose.yaw_rad + flip - proj.path_heading_rad),
        };
        let remaining = path.length_m() - proj.s_m;
        if remaining <= p.end_tolerance_m {
            return ClmpcOutput::stopped(Status::EndOfPath, Some(error));
        }
        // Footprint for the direction: a new direction rewrites A_c's values.
        self.direction = input.direction;
        let arms = self.footprint.arms(input.direction, p.enlarge);
        if self.qp.set_arms(arms) && self.changed == Changed::Vectors {
            self.changed = Changed::ConstraintMatrix;
        }
        let n = self.qp.pred().n;
        let ds = p.step_m;
        for k in 0..n {
            self.curv[k] = path.mean_curvature(proj.s_m + k as f64 * ds, ds);
        }
        corridor::tolerances(
            input.corridor,
            path,
            proj.s_m,
            ds,
            &arms,
            &ToleranceSpec {
                margin_m: p.margin_m,
                probe_spacing_m: p.probe_spacing_m,
                probe_max_m: p.probe_max_m,
            },
            &mut self.tol,
        );
        // Speed first: the yaw-rate limit bounds the curvature through it.
        let speed = speed::speed(
            &p,
            &self.curv,
            remaining,
            input.cost_ahead,
            self.last_speed,
            input.direction,
            input.speed_mps,
            input.dt_s,
        );
        let u_max = if speed > 0.0 {
            p.max_curvature_per_m.min(p.max_yaw_rate_radps / speed)
        } else {
            p.max_curvature_per_m
        };
        let x0 = [error.lateral_m, error.heading_rad];
        self.qp.update(&CycleData {
            x0,
            curvature: &self.curv,
            tolerances: &self.tol,
            u_max,
            u_prev: self.last_u0,
        });
        // Free space narrower than the robot: infeasible whatever the solver does.
        let needed = 2.0 * arms.half_width_m;
        if let Some(k) = (0..n).find(|&k| self.tol[k].min_width_m() < needed) {
            let reason = StopReason::TooNarrow {
                step: k + 1,
                free_m: self.tol[k].min_width_m(),
                needed_m: needed,
            };
            let horizon = self.horizon(proj.s_m, path, x0, None, input.direction);
            return ClmpcOutput {
                horizon,
                ..ClmpcOutput::stopped(Status::SafetyStop(reason), Some(error))
            };
        }
        let status = self.backend.solve(self.qp.view(), self.changed);
        self.changed = if status == QpStatus::SetupFailed {
            Changed::All
        } else {
            Changed::Vectors
        };
        let iterations = self.backend.iterations();
        // Both formulations put U first.
        let solution_ok = status.is_solved()
            && self.backend.solution().len() >= n
            && self.backend.solution()[..n].iter().all(|u| u.is_finite());
        if !solution_ok {
            let reason = match status {
                QpStatus::Infeasible => StopReason::Infeasible,
                s => StopReason::SolverFailed(s),
            };
            let horizon = self.horizon(proj.s_m, path, x0, None, input.direction);
            return ClmpcOutput {
                horizon,
                qp_status: Some(status),
                qp_iterations: iterations,
                ..ClmpcOutput::stopped(Status::SafetyStop(reason), Some(error))
            };
        }
        let u = self.backend.solution()[..n].to_vec();
        let u0 = u[0];
        let sign = match input.direction {
            Direction::Forward => 1.0,
            Direction::Reverse => -1.0,
        };
        let omega = (u0 * speed).clamp(-p.max_yaw_rate_radps, p.max_yaw_rate_radps);
        let horizon = self.horizon(proj.s_m, path, x0, Some(&u), input.direction);
        ClmpcOutput {
            status: Status::Solved,
            command: Command {
                v_mps: sign * speed,
                omega_radps: omega,
            },
            u0_per_m: u0,
            error: Some(error),
            horizon,
            qp_status: Some(status),
            qp_iterations: iterations,
        }
    }

    /// Predicted states for `u` (or `u = c` when `None`), with tolerances and corners.
    fn horizon(
        &self,
        s0: f64,
        path: &ReferencePath,
        x0: [f64; 2],
        u: Option<&[f64]>,
        direction: Direction,
    ) -> Vec<PredictedStep> {
        let n = self.qp.pred().n;
        let ds = self.qp.pred().ds;
        let u: Vec<f64> = match u {
            Some(u) => u.to_vec(),
            None => self.curv.clone(),
        };
        let states = self.qp.pred().predict(x0, &u, &self.curv);
        let flip = match direction {
            Direction::Forward => 0.0,
            Direction::Reverse => std::f64::consts::PI,
        };
        (0..n)
            .map(|k| {
                let s = s0 + (k + 1) as f64 * ds;
                let [y, th] = states[k];
                let ((px, py), t) = path.frame_at(s);
                PredictedStep {
                    s_m: s,
                    lateral_m: y,
                    heading_rad: th,
                    u_per_m: u[k],
                    curvature_per_m: self.curv[k],
                    tolerances: self.tol[k],
                    corners: self.qp.arms().linear_corners(y, th),
                    pose: Pose {
                        x_m: px - t.1 * y,
                        y_m: py + t.0 * y,
                        yaw_rad: wrap_angle(path.heading_at(s) + th - flip),
                    },
                }
            })
            .collect()
    }

    /// The QP data of the last cycle, for tests.
    #[cfg(test)]
    pub(crate) fn qp(&self) -> &Qp {
        &self.qp
    }

    /// The backend.
    pub fn backend(&self) -> &B {
        &self.backend
    }
}

fn invalid_input(input: &ClmpcInput<'_>) -> Option<&'static str> {
    let p = input.pose;
    if !(p.x_m.is_finite() && p.y_m.is_finite() && p.yaw_rad.is_finite()) {
        return Some("pose");
    }
    if !input.speed_mps.is_finite() {
        return Some("speed_mps");
    }
    if !(input.dt_s.is_finite() && input.dt_s >= 0.0) {
        return Some("dt_s");
    }
    if let Corridor::Constant { left_m, right_m } = input.corridor
        && !(left_m.is_finite() && right_m.is_finite())
    {
        return Some("corridor tolerances");
    }
    None
}

#[cfg(test)]
mod tests;
