//! The differential-drive forklift: actuator dynamics, exact unicycle motion, wheel odometry.

use msgs::{Pose2, Twist2};

use crate::noise::Gaussian;
use crate::scenario::{OdometryNoise, RobotParams};

/// The drive's actual speeds and how they follow commands.
///
/// A command is first clamped to the speed and yaw-rate limits; the actual speed then follows it
/// through a first-order lag (time constant [`RobotParams::lag_s`]) whose rate of change is in
/// turn clamped to the acceleration limits. So a small step reaches 63 % at one time constant; a
/// large one ramps at the acceleration limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    params: RobotParams,
    /// Actual forward speed, m/s.
    pub v: f64,
    /// Actual yaw rate, rad/s.
    pub omega: f64,
}

impl Drive {
    /// A drive at rest.
    pub fn new(params: RobotParams) -> Self {
        Self {
            params,
            v: 0.0,
            omega: 0.0,
        }
    }

    /// Advances the speeds by `dt_s` under command `cmd` (non-finite values command zero).
    pub fn advance(&mut self, cmd: Twist2, dt_s: f64) {
        let p = &self.params;
        let finite_or_zero = |x: f64| if x.is_finite() { x } else { 0.0 };
        let v_c = finite_or_zero(cmd.v).clamp(-p.max_speed_mps, p.max_speed_mps);
        let w_c = finite_or_zero(cmd.omega).clamp(-p.max_yaw_rate_rps, p.max_yaw_rate_rps);
        // Exact response of the lag over dt (a constant target), then the rate limit.
        let k = if p.lag_s > 0.0 {
            1.0 - (-dt_s / p.lag_s).exp()
        } else {
            1.0
        };
        let dv = ((v_c - self.v) * k).clamp(-p.max_accel_mps2 * dt_s, p.max_accel_mps2 * dt_s);
        let dw = ((w_c - self.omega) * k)
            .clamp(-p.max_yaw_accel_rps2 * dt_s, p.max_yaw_accel_rps2 * dt_s);
        self.v += dv;
        self.omega += dw;
    }
}

/// The pose after moving at constant `v` and `omega` for `dt_s` from `pose`, exactly (an arc);
/// the heading is not wrapped.
pub fn unicycle(pose: Pose2, v: f64, omega: f64, dt_s: f64) -> Pose2 {
    let dyaw = omega * dt_s;
    let yaw1 = pose.yaw + dyaw;
    if dyaw.abs() < 1e-9 {
        let mid = pose.yaw + dyaw / 2.0;
        let s = v * dt_s;
        Pose2::new(pose.x + s * mid.cos(), pose.y + s * mid.sin(), yaw1)
    } else {
        let r = v / omega;
        Pose2::new(
            pose.x + r * (yaw1.sin() - pose.yaw.sin()),
            pose.y - r * (yaw1.cos() - pose.yaw.cos()),
            yaw1,
        )
    }
}

/// Wheel odometry: integrates the wheel speeds as the encoders read them (calibration error and
/// white noise), so the pose drifts away from the truth.
#[derive(Debug, Clone)]
pub struct WheelOdometry {
    noise: OdometryNoise,
    track_m: f64,
    rng: Gaussian,
    /// Current noise factors of the left and right wheels (drawn once per step).
    factors: (f64, f64),
    /// Integrated pose (odometry frame, heading unwrapped).
    pub pose: Pose2,
    /// The last measured body velocity.
    pub twist: Twist2,
}

impl WheelOdometry {
    /// Odometry starting at `pose`.
    pub fn new(pose: Pose2, noise: OdometryNoise, track_m: f64) -> Self {
        Self {
            noise,
            track_m,
            rng: Gaussian::new(noise.seed),
            factors: (1.0 + noise.scale_error, 1.0 - noise.scale_error),
            pose,
            twist: Twist2::default(),
        }
    }

    /// Draws the wheels' noise for the next step.
    pub fn draw(&mut self) {
        let n = self.noise;
        let l = 1.0 + n.scale_error + n.noise_std * self.rng.sample();
        let r = 1.0 - n.scale_error + n.noise_std * self.rng.sample();
        self.factors = (l, r);
    }

    /// Integrates a sub-step during which the body moved at `v`, `omega` for `dt_s`.
    pub fn integrate(&mut self, v: f64, omega: f64, dt_s: f64) {
        let half = omega * self.track_m / 2.0;
        let (vl, vr) = ((v - half) * self.factors.0, (v + half) * self.factors.1);
        let vm = (vl + vr) / 2.0;
        let wm = (vr - vl) / self.track_m;
        self.pose = unicycle(self.pose, vm, wm, dt_s);
        self.twist = Twist2 { v: vm, omega: wm };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unicycle_quarter_circle() {
        // 1 m/s at 1 rad/s for π/2 s: a quarter of a unit circle, from (0,0) heading +x to (1,1).
        let p = unicycle(Pose2::default(), 1.0, 1.0, std::f64::consts::FRAC_PI_2);
        assert!(
            (p.x - 1.0).abs() < 1e-12 && (p.y - 1.0).abs() < 1e-12,
            "{p:?}"
        );
        assert!((p.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let q = unicycle(Pose2::new(1.0, 2.0, std::f64::consts::PI), 0.5, 0.0, 2.0);
        assert!(
            (q.x - 0.0).abs() < 1e-12 && (q.y - 2.0).abs() < 1e-12,
            "{q:?}"
        );
    }
}
