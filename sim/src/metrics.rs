//! Ground-truth metrics, accumulated by the world from the true motion, and the run's report.

use msgs::NavState;

/// A change of the navigation state, as the caller reported it.
#[derive(Debug, Clone, PartialEq)]
pub struct StateChange {
    /// When, s of sim time.
    pub t_s: f64,
    /// The state entered.
    pub state: NavState,
    /// Why (the FSM's cause sentence); empty where nothing said.
    pub cause: String,
}

/// What the world has measured so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Steps at whose end the footprint intersected an obstacle or a wall.
    pub collisions: u64,
    /// Steps at whose end a footprint corner was outside the corridor band (its ends are open:
    /// only leaving it sideways counts).
    pub corridor_violations: u64,
    /// Distance driven by the control point, m.
    pub distance_m: f64,
    /// Distance driven in [`NavState::Avoid`], m.
    pub avoid_distance_m: f64,
    /// Time spent in [`NavState::Avoid`], s.
    pub avoid_time_s: f64,
    /// `∫ m·max(v·a, 0) + I·max(ω·β, 0) dt`, J.
    pub energy_j: f64,
    /// `Σ |Δyaw|`, rad.
    pub cumulative_yaw_rad: f64,
    /// Smallest distance from the footprint to an obstacle or a wall, m (infinite when there is
    /// nothing to measure against).
    pub min_clearance_m: f64,
    /// Largest distance from the control point to the corridor's centre line, m.
    pub max_lateral_error_m: f64,
    /// Every change of the navigation state.
    pub states: Vec<StateChange>,
}

impl Default for Metrics {
    fn default() -> Self {
        Self {
            collisions: 0,
            corridor_violations: 0,
            distance_m: 0.0,
            avoid_distance_m: 0.0,
            avoid_time_s: 0.0,
            energy_j: 0.0,
            cumulative_yaw_rad: 0.0,
            min_clearance_m: f64::INFINITY,
            max_lateral_error_m: 0.0,
            states: Vec::new(),
        }
    }
}

/// One interval of true motion: speeds at its start and end, and its length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionStep {
    /// Forward speed at the start, m/s.
    pub v0: f64,
    /// Forward speed at the end, m/s.
    pub v1: f64,
    /// Yaw rate at the start, rad/s.
    pub omega0: f64,
    /// Yaw rate at the end, rad/s.
    pub omega1: f64,
    /// Duration, s.
    pub dt_s: f64,
}

impl Metrics {
    /// Adds one interval of motion. Speeds change linearly within it, so `v·a·dt` is
    /// `v̄·Δv = Δ(v²)/2`: the energy is exact for any step length. `in_avoid`: the FSM was in
    /// Avoid during it.
    pub fn add_motion(&mut self, m: MotionStep, mass_kg: f64, inertia_kgm2: f64, in_avoid: bool) {
        let v_mid = (m.v0 + m.v1) / 2.0;
        let w_mid = (m.omega0 + m.omega1) / 2.0;
        let ds = v_mid.abs() * m.dt_s;
        self.distance_m += ds;
        self.cumulative_yaw_rad += w_mid.abs() * m.dt_s;
        self.energy_j += mass_kg * (v_mid * (m.v1 - m.v0)).max(0.0)
            + inertia_kgm2 * (w_mid * (m.omega1 - m.omega0)).max(0.0);
        if in_avoid {
            self.avoid_distance_m += ds;
            self.avoid_time_s += m.dt_s;
        }
    }
}

pub use msgs::report::{LocalizationError, Report, ReportRecovery, ReportState, WatchdogStop};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_is_kinetic_energy_gained() {
        // 0 → 1 m/s in 1000 linear steps: ½·120·1² = 60 J, whatever the step.
        let mut m = Metrics::default();
        for i in 0..1000 {
            let (v0, v1) = (i as f64 / 1000.0, (i + 1) as f64 / 1000.0);
            m.add_motion(
                MotionStep {
                    v0,
                    v1,
                    omega0: 0.0,
                    omega1: 0.0,
                    dt_s: 0.002,
                },
                120.0,
                25.0,
                false,
            );
        }
        assert!((m.energy_j - 60.0).abs() < 1e-9, "{}", m.energy_j);
        assert!((m.distance_m - 1.0).abs() < 1e-9);
        // Braking costs nothing.
        m.add_motion(
            MotionStep {
                v0: 1.0,
                v1: 0.0,
                omega0: 0.0,
                omega1: 0.0,
                dt_s: 2.0,
            },
            120.0,
            25.0,
            true,
        );
        assert!((m.energy_j - 60.0).abs() < 1e-9);
        assert!((m.avoid_distance_m - 1.0).abs() < 1e-12 && (m.avoid_time_s - 2.0).abs() < 1e-12);
    }
}
