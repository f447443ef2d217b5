//! The robot's pose at a scan's stamp, from the odometry messages around it.
//!
//! A scan and the pose messages are stamped by the same source clock but not at the same
//! instants; at 1 m/s a 50 ms mismatch puts every point 5 cm off. These helpers bring a pose to
//! the scan's stamp. They work in whatever frame the odometry is in (map for the costmap).

use msgs::{Odometry, Pose2, wrap_angle};

/// Below this yaw rate, rad/s, motion is integrated as a straight line.
const STRAIGHT_RPS: f64 = 1e-9;

/// Signed seconds from `from_ns` to `to_ns`.
fn dt_s(from_ns: u64, to_ns: u64) -> f64 {
    if to_ns >= from_ns {
        (to_ns - from_ns) as f64 * 1e-9
    } else {
        -((from_ns - to_ns) as f64 * 1e-9)
    }
}

/// The pose of `odom` moved to `stamp_ns` (earlier or later) with its own twist held constant:
/// the exact arc of a unicycle at speed `v` and yaw rate `ω`.
pub fn pose_at(odom: &Odometry, stamp_ns: u64) -> Pose2 {
    let dt = dt_s(odom.header.stamp_ns, stamp_ns);
    let Pose2 { x, y, yaw } = odom.pose;
    let (v, w) = (odom.twist.v, odom.twist.omega);
    if w.abs() < STRAIGHT_RPS {
        let d = v * dt;
        return Pose2::new(x + d * yaw.cos(), y + d * yaw.sin(), yaw);
    }
    let yaw1 = yaw + w * dt;
    let r = v / w;
    Pose2::new(
        x + r * (yaw1.sin() - yaw.sin()),
        y - r * (yaw1.cos() - yaw.cos()),
        wrap_angle(yaw1),
    )
}

/// The pose at `stamp_ns` between two odometry messages: linear in position, along the shorter
/// arc in heading. Outside `[a, b]` (or if both carry the same stamp) it extrapolates from the
/// nearer one with [`pose_at`]. The order of `a` and `b` does not matter.
pub fn interpolate_pose(a: &Odometry, b: &Odometry, stamp_ns: u64) -> Pose2 {
    let (a, b) = if a.header.stamp_ns <= b.header.stamp_ns {
        (a, b)
    } else {
        (b, a)
    };
    let (ta, tb) = (a.header.stamp_ns, b.header.stamp_ns);
    if stamp_ns <= ta || ta == tb {
        return pose_at(a, stamp_ns);
    }
    if stamp_ns >= tb {
        return pose_at(b, stamp_ns);
    }
    a.pose.lerp(b.pose, dt_s(ta, stamp_ns) / dt_s(ta, tb))
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Frame, Header, Twist2};
    use std::f64::consts::{FRAC_PI_2, PI};

    fn odom(stamp_ns: u64, pose: Pose2, v: f64, omega: f64) -> Odometry {
        Odometry {
            header: Header::new(stamp_ns, 0, Frame::Map),
            pose,
            twist: Twist2 { v, omega },
        }
    }

    fn close(a: Pose2, b: Pose2) -> bool {
        (a.x - b.x).abs() < 1e-9
            && (a.y - b.y).abs() < 1e-9
            && wrap_angle(a.yaw - b.yaw).abs() < 1e-9
    }

    #[test]
    fn straight_extrapolation_forward_and_back() {
        let o = odom(1_000_000_000, Pose2::new(1.0, 2.0, FRAC_PI_2), 1.0, 0.0);
        // 50 ms later at 1 m/s heading +y: 5 cm further along y.
        assert!(close(
            pose_at(&o, 1_050_000_000),
            Pose2::new(1.0, 2.05, FRAC_PI_2)
        ));
        assert!(close(
            pose_at(&o, 950_000_000),
            Pose2::new(1.0, 1.95, FRAC_PI_2)
        ));
    }

    #[test]
    fn arc_extrapolation_is_exact() {
        // v = 1, ω = π/2: a quarter circle of radius 2/π in one second, from heading 0.
        let o = odom(0, Pose2::new(0.0, 0.0, 0.0), 1.0, FRAC_PI_2);
        let r = 2.0 / PI;
        assert!(close(
            pose_at(&o, 1_000_000_000),
            Pose2::new(r, r, FRAC_PI_2)
        ));
        // Turning in place stays in place.
        let o = odom(0, Pose2::new(3.0, 4.0, 0.0), 0.0, 1.0);
        assert!(close(pose_at(&o, 500_000_000), Pose2::new(3.0, 4.0, 0.5)));
    }

    #[test]
    fn interpolation_takes_the_short_way_round() {
        let a = odom(0, Pose2::new(0.0, 0.0, PI - 0.1), 0.0, 0.0);
        let b = odom(100, Pose2::new(1.0, 2.0, -PI + 0.1), 0.0, 0.0);
        let p = interpolate_pose(&a, &b, 50);
        assert!(close(p, Pose2::new(0.5, 1.0, PI)));
        // Swapped arguments, same answer; outside the interval: extrapolation from the end.
        assert!(close(interpolate_pose(&b, &a, 50), p));
        assert!(close(interpolate_pose(&a, &b, 200), b.pose));
    }
}
