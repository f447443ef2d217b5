//! Tunables of the controller and their checks.

use crate::FootprintCorners;
use forklift::Footprint;

/// How the QP is laid out for the solver; both give the same optimum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Formulation {
    /// Eq. (3) substituted into the cost and the constraints (eq. 5): n variables, dense
    /// matrices. The paper's and the note's form.
    Condensed,
    /// States kept as variables, eq. (3) imposed step by step as equalities: 3n variables,
    /// banded matrices, O(n) per solver iteration.
    #[default]
    Sparse,
}

/// Every tunable of the CLMPC, in one `Copy` struct. Units are in the names; the defaults
/// ([`ClmpcParams::default`]) are the paper's (section 4.2.1) where it gives them and the
/// forklift of section 4.1 (1.37 m × 0.80 m) otherwise.
///
/// Check a set with [`ClmpcParams::validate`]; [`crate::Clmpc::new`] does it for you.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClmpcParams {
    /// Prediction horizon along the path, metres. Default 2.0 (section 4.2.1).
    pub horizon_m: f64,
    /// Sampling step along the path, metres; the horizon holds `n = horizon_m / step_m` steps
    /// and must be a whole multiple of it. Default 0.1 (n = 20).
    pub step_m: f64,
    /// Weight on the squared lateral error `y_k²` (m⁻² per step). Default 2.2 (section 4.2.1).
    pub k_p: f64,
    /// Weight on the squared heading error `θ_k²` (rad⁻² per step). Default 4.0 (section 4.2.1).
    pub k_d: f64,
    /// Weight on the squared control `(u_k − c_k)²`: the curvature driven minus the path's
    /// (m² per step). Must be > 0 (it keeps the QP strictly convex). Default 1.0.
    pub lambda: f64,
    /// Weight on the squared control rate `(u_k − u_{k−1})²`, `u_{−1}` being the command of the
    /// previous cycle (m² per step). Default 0 (off).
    pub mu: f64,
    /// Distance from the control point (wheelbase centre) to the front end, metres. Default 0.45.
    pub front_m: f64,
    /// Distance from the control point to the rear end (fork tips), metres. Default 0.92.
    pub rear_m: f64,
    /// Width of the footprint, metres. Default 0.80.
    pub width_m: f64,
    /// Relative enlargement of `front_m`, `rear_m` and `width_m` in the corner constraints, to
    /// cover linearisation and model errors (paper, after eq. 4: "≈ 4 %"). Default 0.04.
    pub enlarge: f64,
    /// Largest heading error (rad) for which the enlarged linear corners must bound the exact
    /// ones, the model's lateral drift over the whole horizon included
    /// ([`crate::FootprintCorners::conservative_theta_max`]); [`ClmpcParams::validate`] checks `enlarge`
    /// against it. Default 0.30 (4 % covers 0.300 rad over 2 m for the default footprint).
    pub theta_max_rad: f64,
    /// Safety margin taken off every corridor tolerance δ_l, δ_r, metres. Default 0.0: the
    /// paper's tuning run (and the note's reference figures) keep the corners inside the
    /// corridor walls themselves.
    pub margin_m: f64,
    /// Largest curvature the controller may command, 1/m. Default 2.0.
    pub max_curvature_per_m: f64,
    /// Largest yaw rate, rad/s: bounds the commanded curvature by `max_yaw_rate_radps / |v|`.
    /// Default 1.0.
    pub max_yaw_rate_radps: f64,
    /// Cruise speed, m/s. Default 1.0 (section 4.2.1).
    pub cruise_mps: f64,
    /// Acceleration and deceleration limit of the speed ramp, m/s². Default 0.5.
    pub max_accel_mps2: f64,
    /// Lateral acceleration limit `v²·|c|` on the path's curvature ahead, m/s². Default 0.5.
    pub max_lat_accel_mps2: f64,
    /// Costmap cost (0..=254) from which the speed is lowered. Default 100.
    pub slow_cost: u8,
    /// Speed at cost 253 (inscribed) and above, m/s; linear between `slow_cost` and 253.
    /// Default 0.3.
    pub slow_speed_mps: f64,
    /// The robot is at the end of the path when less than this remains, metres. Default 0.02.
    pub end_tolerance_m: f64,
    /// Spacing of the free-space probes along the path, metres (dynamic corridor only).
    /// Default 0.05 (one costmap cell).
    pub probe_spacing_m: f64,
    /// Farthest a free-space probe looks to either side, metres. Default 3.0.
    pub probe_max_m: f64,
    /// How far (in seconds of full acceleration) the ramp's starting point may be from the
    /// measured speed: the ramp goes on from the previous command, but never from a value the
    /// robot is not following. Default 0.5.
    pub ramp_tracking_s: f64,
    /// QP layout. Default [`Formulation::Sparse`] (faster; see the crate's benchmark).
    pub formulation: Formulation,
}

impl Default for ClmpcParams {
    fn default() -> Self {
        Self {
            horizon_m: 2.0,
            step_m: 0.1,
            k_p: 2.2,
            k_d: 4.0,
            lambda: 1.0,
            mu: 0.0,
            front_m: Footprint::UNLOADED.front_m,
            rear_m: Footprint::UNLOADED.rear_m,
            width_m: Footprint::UNLOADED.width_m,
            enlarge: forklift::CORNER_ENLARGE,
            theta_max_rad: 0.30,
            margin_m: 0.0,
            max_curvature_per_m: 2.0,
            max_yaw_rate_radps: 1.0,
            cruise_mps: 1.0,
            max_accel_mps2: 0.5,
            max_lat_accel_mps2: 0.5,
            slow_cost: 100,
            slow_speed_mps: 0.3,
            end_tolerance_m: 0.02,
            probe_spacing_m: 0.05,
            probe_max_m: 3.0,
            ramp_tracking_s: 0.5,
            formulation: Formulation::Sparse,
        }
    }
}

/// Largest number of horizon steps accepted (the condensed QP is dense in `n`).
pub const MAX_STEPS: usize = 400;

/// Why a parameter set, or a path, was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClmpcError {
    /// A parameter is out of its range.
    #[error("parameter `{name}` = {value} is invalid: it must be {requirement}")]
    InvalidParam {
        /// Field name in [`ClmpcParams`].
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// `horizon_m` is not a whole multiple of `step_m`, or gives too many steps.
    #[error("horizon {horizon_m} m is not a whole number (1..={MAX_STEPS}) of {step_m} m steps")]
    HorizonSteps {
        /// The horizon given.
        horizon_m: f64,
        /// The step given.
        step_m: f64,
    },
    /// The enlarged linear corners do not bound the exact ones up to `theta_max_rad`.
    #[error(
        "with enlarge = {enlarge}, the linearised corners bound the exact ones only up to \
         |θ| = {conservative_up_to_rad:.3} rad, less than theta_max_rad = {theta_max_rad}"
    )]
    NotConservative {
        /// The enlargement given.
        enlarge: f64,
        /// Up to where the linearisation is conservative.
        conservative_up_to_rad: f64,
        /// The bound asked for.
        theta_max_rad: f64,
    },
    /// A reference path has fewer than two distinct points, or a non-finite coordinate.
    #[error("reference path invalid: {0}")]
    InvalidPath(&'static str),
    /// The QP solver refused the problem at construction (a bug: dimensions are ours).
    #[error("QP solver setup failed: {0}")]
    SolverSetup(String),
}

impl ClmpcParams {
    /// Number of horizon steps `n = horizon_m / step_m`.
    ///
    /// Only meaningful for a validated set.
    pub fn steps(&self) -> usize {
        (self.horizon_m / self.step_m).round() as usize
    }

    /// Refuses nonsense: non-finite or negative sizes, a horizon that is not a whole number of
    /// steps, λ ≤ 0 (the QP would not be strictly convex), and an enlargement that does not make
    /// the linear corners conservative up to `theta_max_rad`.
    pub fn validate(&self) -> Result<(), ClmpcError> {
        fn check(
            name: &'static str,
            value: f64,
            ok: bool,
            requirement: &'static str,
        ) -> Result<(), ClmpcError> {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(ClmpcError::InvalidParam {
                    name,
                    value,
                    requirement,
                })
            }
        }
        let p = self;
        check("horizon_m", p.horizon_m, p.horizon_m > 0.0, "> 0")?;
        check("step_m", p.step_m, p.step_m > 0.0, "> 0")?;
        let ratio = p.horizon_m / p.step_m;
        if !((ratio - ratio.round()).abs() <= 1e-6 * ratio.max(1.0)
            && ratio.round() >= 1.0
            && ratio.round() <= MAX_STEPS as f64)
        {
            return Err(ClmpcError::HorizonSteps {
                horizon_m: p.horizon_m,
                step_m: p.step_m,
            });
        }
        check("k_p", p.k_p, p.k_p >= 0.0, ">= 0")?;
        check("k_d", p.k_d, p.k_d >= 0.0, ">= 0")?;
        check("lambda", p.lambda, p.lambda > 0.0, "> 0")?;
        check("mu", p.mu, p.mu >= 0.0, ">= 0")?;
        check("front_m", p.front_m, p.front_m >= 0.0, ">= 0")?;
        check("rear_m", p.rear_m, p.rear_m >= 0.0, ">= 0")?;
        check("width_m", p.width_m, p.width_m > 0.0, "> 0")?;
        check(
            "enlarge",
            p.enlarge,
            (0.0..=0.5).contains(&p.enlarge),
            "in [0, 0.5]",
        )?;
        check(
            "theta_max_rad",
            p.theta_max_rad,
            p.theta_max_rad > 0.0 && p.theta_max_rad < std::f64::consts::FRAC_PI_2,
            "in (0, π/2)",
        )?;
        check("margin_m", p.margin_m, p.margin_m >= 0.0, ">= 0")?;
        check(
            "max_curvature_per_m",
            p.max_curvature_per_m,
            p.max_curvature_per_m > 0.0,
            "> 0",
        )?;
        check(
            "max_yaw_rate_radps",
            p.max_yaw_rate_radps,
            p.max_yaw_rate_radps > 0.0,
            "> 0",
        )?;
        check("cruise_mps", p.cruise_mps, p.cruise_mps > 0.0, "> 0")?;
        check(
            "max_accel_mps2",
            p.max_accel_mps2,
            p.max_accel_mps2 > 0.0,
            "> 0",
        )?;
        check(
            "max_lat_accel_mps2",
            p.max_lat_accel_mps2,
            p.max_lat_accel_mps2 > 0.0,
            "> 0",
        )?;
        check(
            "slow_speed_mps",
            p.slow_speed_mps,
            p.slow_speed_mps >= 0.0 && p.slow_speed_mps <= p.cruise_mps,
            "in [0, cruise_mps]",
        )?;
        check(
            "slow_cost",
            f64::from(p.slow_cost),
            p.slow_cost < 253,
            "< 253 (the inscribed cost)",
        )?;
        check(
            "end_tolerance_m",
            p.end_tolerance_m,
            p.end_tolerance_m >= 0.0,
            ">= 0",
        )?;
        check(
            "probe_spacing_m",
            p.probe_spacing_m,
            p.probe_spacing_m > 0.0,
            "> 0",
        )?;
        check("probe_max_m", p.probe_max_m, p.probe_max_m > 0.0, "> 0")?;
        check(
            "ramp_tracking_s",
            p.ramp_tracking_s,
            p.ramp_tracking_s >= 0.0,
            ">= 0",
        )?;
        let fp = Footprint::new(p.front_m, p.rear_m, p.width_m);
        let up_to = fp.conservative_theta_max(p.enlarge, p.horizon_m);
        if up_to < p.theta_max_rad {
            return Err(ClmpcError::NotConservative {
                enlarge: p.enlarge,
                conservative_up_to_rad: up_to,
                theta_max_rad: p.theta_max_rad,
            });
        }
        Ok(())
    }
}
