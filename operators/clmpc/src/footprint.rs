//! The footprint's four corners as the tracker sees them (paper, Figure 7 and the system before
//! eq. 4): the rectangle itself is [`forklift::Footprint`].

use crate::Direction;
use forklift::Footprint;

/// Lever arms of the footprint as the controller sees it for one driving direction: `lead_m`
/// is the end ahead in the direction of travel (D_f of the paper), `trail_m` the end behind
/// (D_r), both already enlarged, and `half_width_m` is the enlarged W/2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arms {
    /// Enlarged distance to the leading end (D_f), metres.
    pub lead_m: f64,
    /// Enlarged distance to the trailing end (D_r), metres.
    pub trail_m: f64,
    /// Enlarged half width (W/2), metres.
    pub half_width_m: f64,
}

/// Lateral positions of the four corners (left of the path positive), metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Corners {
    /// Leading end, left side.
    pub lead_left_m: f64,
    /// Leading end, right side.
    pub lead_right_m: f64,
    /// Trailing end, left side.
    pub trail_left_m: f64,
    /// Trailing end, right side.
    pub trail_right_m: f64,
}

impl Corners {
    /// The leftmost corner's lateral position.
    pub fn max_left_m(&self) -> f64 {
        self.lead_left_m.max(self.trail_left_m)
    }
    /// The rightmost corner's lateral position (most negative).
    pub fn min_right_m(&self) -> f64 {
        self.lead_right_m.min(self.trail_right_m)
    }
}

/// The corner geometry of the tracker's footprint rows (eq. 4–5), for [`forklift::Footprint`].
pub trait FootprintCorners {
    /// The lever arms for `direction`, enlarged by `enlarge` (0.04 = 4 %). Driving in reverse
    /// swaps the roles of the ends (D_f ↔ D_r): the forks lead.
    fn arms(&self, direction: Direction, enlarge: f64) -> Arms;

    /// Exact corner positions `y + ℓ sin θ ± (W/2) cos θ` (the system before eq. 4), with
    /// `ℓ = lead` or `−trail` (not enlarged) for `direction`.
    fn exact_corners(&self, direction: Direction, y_m: f64, theta_rad: f64) -> Corners;

    /// The largest `θ_max` (rad, ≤ π/2) for which the linearised, enlarged corners bound the
    /// exact ones over a drift of `drift_m` (see the implementation for [`Footprint`]).
    fn conservative_theta_max(&self, enlarge: f64, drift_m: f64) -> f64;
}

impl FootprintCorners for Footprint {
    /// The lever arms for `direction`, enlarged by `enlarge` (0.04 = 4 %). Driving in reverse
    /// swaps the roles of the ends (D_f ↔ D_r): the forks lead.
    fn arms(&self, direction: Direction, enlarge: f64) -> Arms {
        let k = 1.0 + enlarge;
        let (lead, trail) = match direction {
            Direction::Forward => (self.front_m, self.rear_m),
            Direction::Reverse => (self.rear_m, self.front_m),
        };
        Arms {
            lead_m: k * lead,
            trail_m: k * trail,
            half_width_m: k * 0.5 * self.width_m,
        }
    }

    /// Exact corner positions `y + ℓ sin θ ± (W/2) cos θ` (the system before eq. 4), with
    /// `ℓ = lead` or `−trail` (not enlarged) for `direction`.
    fn exact_corners(&self, direction: Direction, y_m: f64, theta_rad: f64) -> Corners {
        let a = self.arms(direction, 0.0);
        let (s, c) = theta_rad.sin_cos();
        let hw = a.half_width_m * c;
        Corners {
            lead_left_m: y_m + a.lead_m * s + hw,
            lead_right_m: y_m + a.lead_m * s - hw,
            trail_left_m: y_m - a.trail_m * s + hw,
            trail_right_m: y_m - a.trail_m * s - hw,
        }
    }

    /// The largest `θ_max` (rad, ≤ π/2) such that for every |θ| ≤ θ_max the linearised,
    /// enlarged corners ([`Arms::linear_corners`]) bound the exact ones — every left corner at
    /// least as far left, every right corner at least as far right — for a state reached by
    /// holding the heading error θ over any distance `s ∈ [0, drift_m]` from the same start:
    /// the linear model (eq. 3) predicts a lateral drift `s·θ` where the robot drifts
    /// `s·tan θ`. Found by a sweep of 5·10⁻⁴ rad.
    ///
    /// With `drift_m = 0` this is the geometry alone. There an outward-swinging corner is the
    /// tangent at θ = 0 of a concave function, conservative without any enlargement; the limit
    /// comes from the corner that swings *inward*, which the enlarged lever arm moves inward
    /// faster than the true one. For the default footprint (0.45 / 0.92 / 0.80 m):
    ///
    /// | enlarge | drift 0 | drift 1 m | drift 2 m |
    /// |---|---|---|---|
    /// | 0 % | 1.238 rad | 0.389 rad | 0.238 rad |
    /// | 4 % | 1.111 rad | 0.402 rad | 0.300 rad |
    ///
    /// so the paper's ≈ 4 % is what covers the model's drift error over a 2 m horizon up to
    /// |θ| = 0.30 rad — about the heading the 1 m lateral-offset manoeuvre needs.
    fn conservative_theta_max(&self, enlarge: f64, drift_m: f64) -> f64 {
        const STEP: f64 = 5e-4;
        let lin = self.arms(Direction::Forward, enlarge);
        let mut last_ok = 0.0;
        for i in 0..=(std::f64::consts::FRAC_PI_2 / STEP) as usize {
            let theta = i as f64 * STEP;
            for t in [theta, -theta] {
                // The error is affine in s: checking both ends of [0, drift_m] covers it.
                for s in [0.0, drift_m] {
                    let ex = self.exact_corners(Direction::Forward, s * t.tan(), t);
                    let li = lin.linear_corners(s * t, t);
                    let tol = 1e-12;
                    if li.lead_left_m < ex.lead_left_m - tol
                        || li.trail_left_m < ex.trail_left_m - tol
                        || li.lead_right_m > ex.lead_right_m + tol
                        || li.trail_right_m > ex.trail_right_m + tol
                    {
                        return last_ok;
                    }
                }
            }
            last_ok = theta;
        }
        std::f64::consts::FRAC_PI_2
    }
}

impl Arms {
    /// Linearised corners `y + ℓ θ ± W/2` (sin θ ≈ θ, cos θ ≈ 1; eq. 4) with the enlarged sizes.
    pub fn linear_corners(&self, y_m: f64, theta_rad: f64) -> Corners {
        Corners {
            lead_left_m: y_m + self.lead_m * theta_rad + self.half_width_m,
            lead_right_m: y_m + self.lead_m * theta_rad - self.half_width_m,
            trail_left_m: y_m - self.trail_m * theta_rad + self.half_width_m,
            trail_right_m: y_m - self.trail_m * theta_rad - self.half_width_m,
        }
    }

    /// The rows of eq. (4) for one state, `D x + d ≥ 0` with `x = [y, θ]`: per side (left edge
    /// then right edge) the leading corner, the trailing corner and the control point's
    /// cross-section (`y ± W/2`). The paper's four rows per side reduce to the two corners
    /// against the near edge (a corner against the far edge is implied while W > 0); the third
    /// is ours: each end is checked against the free space along its own half of the footprint,
    /// and the cross-section at the control point against the narrowest of both, which, the
    /// sides being straight, keeps every point of them inside (see [`crate::Tolerances`]).
    pub fn d_rows(&self) -> [[f64; 2]; 6] {
        [
            [-1.0, -self.lead_m],
            [-1.0, self.trail_m],
            [-1.0, 0.0],
            [1.0, self.lead_m],
            [1.0, -self.trail_m],
            [1.0, 0.0],
        ]
    }
}
