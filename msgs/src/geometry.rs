//! Plain 2D geometry shared by every message.

use serde::{Deserialize, Serialize};

/// A point in the plane, m.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Default,
    Serialize,
    Deserialize,
    bytemuck::Pod,
    bytemuck::Zeroable,
)]
pub struct Point2 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
}

impl Point2 {
    /// The point `(x, y)`.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Euclidean distance to `other`.
    pub fn dist(self, other: Point2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// Whether `dx.hypot(dy) >= d`, the same answer for every input, without the cost of `hypot`
/// where the squared length is clearly on one side (it is off by a few units in the last place
/// at most, far inside the relative margin of 10⁻⁹ taken here); `hypot` decides the rest.
#[inline]
pub fn hypot_at_least(dx: f64, dy: f64, d: f64) -> bool {
    const MARGIN: f64 = 1e-9;
    if d > 0.0 && d.is_finite() {
        let (q, d2) = (dx * dx + dy * dy, d * d);
        if q < d2 * (1.0 - MARGIN) {
            return false;
        }
        if q > d2 * (1.0 + MARGIN) {
            return true;
        }
    }
    dx.hypot(dy) >= d
}

/// A pose in the plane: position, m, and heading, rad (counter-clockwise from x).
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Default,
    Serialize,
    Deserialize,
    bytemuck::Pod,
    bytemuck::Zeroable,
)]
pub struct Pose2 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    pub yaw: f64,
}

impl Pose2 {
    /// The pose `(x, y, yaw)`.
    pub const fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }

    /// The position.
    pub fn position(self) -> Point2 {
        Point2::new(self.x, self.y)
    }

    /// `local`, given in this pose's frame, expressed in the parent frame.
    pub fn transform(self, local: Point2) -> Point2 {
        let (s, c) = self.yaw.sin_cos();
        Point2::new(
            self.x + c * local.x - s * local.y,
            self.y + s * local.x + c * local.y,
        )
    }

    /// The pose `child` (given in this pose's frame) expressed in the parent frame.
    pub fn compose(self, child: Pose2) -> Pose2 {
        let p = self.transform(child.position());
        Pose2::new(p.x, p.y, wrap_angle(self.yaw + child.yaw))
    }

    /// The pose a fraction `f` of the way from this one to `to`: the position on the straight
    /// line, the heading turned the short way round (what two odometry samples say of a time
    /// between them).
    pub fn lerp(self, to: Pose2, f: f64) -> Pose2 {
        Pose2::new(
            self.x + f * (to.x - self.x),
            self.y + f * (to.y - self.y),
            wrap_angle(self.yaw + f * wrap_angle(to.yaw - self.yaw)),
        )
    }
}

/// A planar velocity in the body frame.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Default,
    Serialize,
    Deserialize,
    bytemuck::Pod,
    bytemuck::Zeroable,
)]
pub struct Twist2 {
    /// Forward speed, m/s.
    pub v: f64,
    /// Yaw rate, rad/s.
    pub omega: f64,
}

/// `a` wrapped to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn wrap_angle_lands_in_half_open_interval() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-FRAC_PI_2) + FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_angle(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn transform_by_hand() {
        // A point 1 m ahead of a robot at (2, 3) heading +90° is at (2, 4).
        let p = Pose2::new(2.0, 3.0, FRAC_PI_2).transform(Point2::new(1.0, 0.0));
        assert!((p.x - 2.0).abs() < 1e-12 && (p.y - 4.0).abs() < 1e-12);
        let q = Pose2::new(1.0, 0.0, PI).compose(Pose2::new(1.0, 1.0, FRAC_PI_2));
        assert!((q.x - 0.0).abs() < 1e-12 && (q.y + 1.0).abs() < 1e-12);
        assert!((q.yaw + FRAC_PI_2).abs() < 1e-12);
    }

    /// The fast answer is `hypot`'s: on lengths just either side of `d` (a few units in the last
    /// place off, where only `hypot` can tell), far from it, and on zeros, negatives,
    /// infinities, NaNs and subnormals.
    #[test]
    fn hypot_at_least_is_hypots_answer() {
        let check = |dx: f64, dy: f64, d: f64| {
            assert_eq!(
                hypot_at_least(dx, dy, d),
                dx.hypot(dy) >= d,
                "({dx:e}, {dy:e}) against {d:e}"
            );
        };
        let specials = [
            0.0,
            -0.0,
            1e-310,
            -3e-200,
            0.02,
            -1.5,
            1e200,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for &dx in &specials {
            for &dy in &specials {
                for &d in &specials {
                    check(dx, dy, d);
                }
            }
        }
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200_000 {
            let (a, d) = (uniform() * std::f64::consts::TAU, 0.001 + uniform() * 3.0);
            // A length of d, then nudged by −4..=4 units in the last place.
            let (mut dx, dy) = (d * a.cos(), d * a.sin());
            let nudge = (uniform() * 9.0) as i64 - 4;
            dx = f64::from_bits((dx.to_bits() as i64 + nudge) as u64);
            check(dx, dy, d);
            check(dx * (1.0 + uniform()), dy, d);
            check(dx * uniform(), dy * uniform(), d);
        }
    }
}
