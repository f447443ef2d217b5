//! The longitudinal speed law ("a separate algorithm taking into account factors such as path
//! curvature and environmental risk", section 3).
//!
//! Target: the smallest of
//! - the cruise speed;
//! - for each step k of the horizon, the speed from which the robot can still brake (at 0.8 of
//!   `max_accel_mps2`) to `sqrt(a_lat / |c_k|)` over the `kΔs` metres before it;
//! - the speed from which it can brake to a stop at the end of the path;
//! - the cost law: cruise up to `slow_cost`, then linearly down to `slow_speed_mps` at 253.
//!
//! Then ramped within `max_accel_mps2 · dt` from the previous command, itself held within
//! `max_accel_mps2 · ramp_tracking_s` of the measured speed.

use crate::{ClmpcParams, Direction};

/// Fraction of the acceleration limit the braking profiles plan with, so that the ramp (which
/// allows the full limit) can follow them from one discrete cycle to the next.
const BRAKE_FRACTION: f64 = 0.8;

/// Speed target before the ramp, m/s (≥ 0, along the direction of travel).
pub(crate) fn target(p: &ClmpcParams, curv: &[f64], remaining_m: f64, cost_ahead: u8) -> f64 {
    let brake = BRAKE_FRACTION * p.max_accel_mps2;
    let mut v2 = p.cruise_mps * p.cruise_mps;
    for (k, c) in curv.iter().enumerate() {
        let c = c.abs();
        if c > 1e-9 {
            v2 = v2.min(p.max_lat_accel_mps2 / c + 2.0 * brake * (k as f64) * p.step_m);
        }
    }
    // Stop at the end; aim a little inside the end tolerance so that the robot gets there.
    let to_end = (remaining_m - 0.5 * p.end_tolerance_m).max(0.0);
    v2 = v2.min(2.0 * brake * to_end);
    let mut v = v2.sqrt();
    if cost_ahead > p.slow_cost {
        let span = f64::from(253 - p.slow_cost);
        let frac = (f64::from(cost_ahead.min(253) - p.slow_cost) / span).clamp(0.0, 1.0);
        v = v.min(p.cruise_mps + frac * (p.slow_speed_mps - p.cruise_mps));
    }
    v
}

/// Commanded speed magnitude, m/s, after the ramp.
#[allow(clippy::too_many_arguments)]
pub(crate) fn speed(
    p: &ClmpcParams,
    curv: &[f64],
    remaining_m: f64,
    cost_ahead: u8,
    last_cmd: Option<f64>,
    direction: Direction,
    measured_mps: f64,
    dt_s: f64,
) -> f64 {
    let along = match direction {
        Direction::Forward => measured_mps,
        Direction::Reverse => -measured_mps,
    };
    let slack = p.max_accel_mps2 * p.ramp_tracking_s;
    let base = match last_cmd {
        Some(v) => v.clamp(along - slack, along + slack),
        None => along,
    }
    .max(0.0);
    let step = p.max_accel_mps2 * dt_s;
    target(p, curv, remaining_m, cost_ahead)
        .clamp(base - step, base + step)
        .max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_obeys_curvature_end_and_cost() {
        let p = ClmpcParams::default();
        let straight = [0.0; 20];
        assert_eq!(target(&p, &straight, 10.0, 0), 1.0);
        // curvature 2 1/m right away: sqrt(0.5 / 2) = 0.5
        let mut sharp = [0.0; 20];
        sharp[0] = 2.0;
        assert!((target(&p, &sharp, 10.0, 0) - 0.5).abs() < 1e-12);
        // the same curve 1 m ahead: sqrt(0.25 + 2·0.4·1.0) = 1.0247 → cruise
        let mut later = [0.0; 20];
        later[10] = 2.0;
        assert_eq!(target(&p, &later, 10.0, 0), 1.0);
        later[10] = 8.0;
        let want = (0.5f64 / 8.0 + 2.0 * 0.4 * 1.0).sqrt();
        assert!((target(&p, &later, 10.0, 0) - want).abs() < 1e-12);
        // end of path 0.2 m away: sqrt(2·0.4·0.19)
        assert!((target(&p, &straight, 0.2, 0) - (0.8f64 * 0.19).sqrt()).abs() < 1e-12);
        // cost: none up to 100, slow at 253 and 254, halfway in between
        assert_eq!(target(&p, &straight, 10.0, 100), 1.0);
        assert!((target(&p, &straight, 10.0, 253) - 0.3).abs() < 1e-12);
        assert!((target(&p, &straight, 10.0, 254) - 0.3).abs() < 1e-12);
        let mid = 100 + (253 - 100) / 2;
        let v = target(&p, &straight, 10.0, mid as u8);
        assert!((v - 0.65).abs() < 0.01, "{v}");
    }

    #[test]
    fn ramp_limits_acceleration_and_follows_the_measurement() {
        let p = ClmpcParams::default();
        let c = [0.0; 20];
        let f = Direction::Forward;
        // from rest: 0.5 m/s² × 0.05 s
        assert!((speed(&p, &c, 10.0, 0, None, f, 0.0, 0.05) - 0.025).abs() < 1e-12);
        // continues from the previous command, not the lagging measurement
        assert!((speed(&p, &c, 10.0, 0, Some(0.5), f, 0.4, 0.05) - 0.525).abs() < 1e-12);
        // a stale command far from the measurement is not trusted
        assert!((speed(&p, &c, 10.0, 0, Some(1.0), f, 0.0, 0.05) - 0.275).abs() < 1e-12);
        // in reverse the measured speed is negative
        let r = Direction::Reverse;
        assert!((speed(&p, &c, 10.0, 0, None, r, -0.5, 0.05) - 0.525).abs() < 1e-12);
        // braking is ramped too
        assert!((speed(&p, &c, 0.1, 0, Some(1.0), f, 1.0, 0.05) - 0.975).abs() < 1e-12);
    }
}
