//! Wheel odometry as the filter uses it: the increment between two poses in the body frame, and
//! the odometry pose at a scan's stamp from the messages around it.

use std::collections::VecDeque;

use msgs::{Odometry, Pose2, wrap_angle};

/// `b` seen from `a`: the pose `u` with `a ∘ u = b` (the body-frame increment from `a` to `b`).
pub fn between(a: Pose2, b: Pose2) -> Pose2 {
    let (s, c) = a.yaw.sin_cos();
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    Pose2::new(c * dx + s * dy, -s * dx + c * dy, wrap_angle(b.yaw - a.yaw))
}

/// Signed seconds from `from_ns` to `to_ns`.
pub fn dt_s(from_ns: u64, to_ns: u64) -> f64 {
    if to_ns >= from_ns {
        (to_ns - from_ns) as f64 * 1e-9
    } else {
        -((from_ns - to_ns) as f64 * 1e-9)
    }
}

/// The pose of `o` moved by `dt` seconds with its twist held (a unicycle's exact arc).
fn advance(o: &Odometry, dt: f64) -> Pose2 {
    let Pose2 { x, y, yaw } = o.pose;
    let (v, w) = (o.twist.v, o.twist.omega);
    if w.abs() < 1e-9 {
        return Pose2::new(x + v * dt * yaw.cos(), y + v * dt * yaw.sin(), yaw);
    }
    let yaw1 = yaw + w * dt;
    let r = v / w;
    Pose2::new(
        x + r * (yaw1.sin() - yaw.sin()),
        y - r * (yaw1.cos() - yaw.cos()),
        wrap_angle(yaw1),
    )
}

/// The recent odometry messages, oldest first.
#[derive(Debug, Clone, Default)]
pub struct OdometryBuffer {
    msgs: VecDeque<Odometry>,
}

/// How much odometry the buffer keeps, s of stamps.
const KEEP_S: f64 = 2.0;

impl OdometryBuffer {
    /// An empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `o`; returns `false` (and keeps nothing) if it is older than the newest one held.
    pub fn push(&mut self, o: Odometry) -> bool {
        if self
            .msgs
            .back()
            .is_some_and(|b| o.header.stamp_ns < b.header.stamp_ns)
        {
            return false;
        }
        self.msgs.push_back(o);
        while self.msgs.len() > 2
            && self
                .msgs
                .front()
                .is_some_and(|f| dt_s(f.header.stamp_ns, o.header.stamp_ns) > KEEP_S)
        {
            self.msgs.pop_front();
        }
        true
    }

    /// The newest message.
    pub fn latest(&self) -> Option<&Odometry> {
        self.msgs.back()
    }

    /// The odometry pose at `stamp_ns`: interpolated between the messages around it (linear in
    /// position, the shorter way in heading), or extrapolated with the nearest message's twist by
    /// at most `max_gap_s`; `None` beyond that or without messages.
    pub fn at(&self, stamp_ns: u64, max_gap_s: f64) -> Option<Pose2> {
        let first = self.msgs.front()?;
        let last = self.msgs.back()?;
        if stamp_ns >= last.header.stamp_ns {
            let dt = dt_s(last.header.stamp_ns, stamp_ns);
            return (dt <= max_gap_s).then(|| advance(last, dt));
        }
        if stamp_ns <= first.header.stamp_ns {
            let dt = dt_s(first.header.stamp_ns, stamp_ns);
            return (-dt <= max_gap_s).then(|| advance(first, dt));
        }
        // The first message after the stamp; the one before it is at or before the stamp.
        let i = self.msgs.partition_point(|m| m.header.stamp_ns <= stamp_ns);
        let (a, b) = (&self.msgs[i - 1], &self.msgs[i]);
        let span = dt_s(a.header.stamp_ns, b.header.stamp_ns);
        if span > max_gap_s.max(0.0) * 2.0 + 0.5 {
            // A hole in the odometry: do not bridge it by a straight line.
            return None;
        }
        let f = dt_s(a.header.stamp_ns, stamp_ns) / span;
        Some(a.pose.lerp(b.pose, f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Frame, Header, Twist2};
    use std::f64::consts::{FRAC_PI_2, PI};

    fn odom(stamp_ns: u64, pose: Pose2, v: f64, omega: f64) -> Odometry {
        Odometry {
            header: Header::new(stamp_ns, 0, Frame::Odom),
            pose,
            twist: Twist2 { v, omega },
        }
    }

    #[test]
    fn between_undoes_compose() {
        let a = Pose2::new(1.0, -2.0, 2.5);
        let u = Pose2::new(0.3, 0.1, -0.4);
        let b = a.compose(u);
        let got = between(a, b);
        assert!((got.x - u.x).abs() < 1e-12 && (got.y - u.y).abs() < 1e-12);
        assert!((got.yaw - u.yaw).abs() < 1e-12);
        // Heading wraps: from just under π to just over −π is a small left turn.
        let d = between(
            Pose2::new(0.0, 0.0, PI - 0.1),
            Pose2::new(0.0, 0.0, -PI + 0.1),
        );
        assert!((d.yaw - 0.2).abs() < 1e-12);
    }

    #[test]
    fn interpolates_inside_and_extrapolates_a_little_outside() {
        let mut b = OdometryBuffer::new();
        assert_eq!(b.at(0, 1.0), None);
        assert!(b.push(odom(1_000_000_000, Pose2::new(0.0, 0.0, 0.0), 1.0, 0.0)));
        assert!(b.push(odom(1_100_000_000, Pose2::new(0.1, 0.0, 0.2), 1.0, 0.0)));
        assert!(!b.push(odom(1_050_000_000, Pose2::default(), 0.0, 0.0)));
        let p = b.at(1_050_000_000, 0.1).unwrap();
        assert!((p.x - 0.05).abs() < 1e-12 && (p.yaw - 0.1).abs() < 1e-12);
        // 50 ms past the last at 1 m/s heading 0.2 rad.
        let p = b.at(1_150_000_000, 0.1).unwrap();
        assert!((p.x - (0.1 + 0.05 * 0.2f64.cos())).abs() < 1e-12);
        assert_eq!(b.at(1_300_000_000, 0.1), None);
        assert_eq!(b.at(800_000_000, 0.1), None);
        // A turn in place, a quarter turn in a second.
        let mut b = OdometryBuffer::new();
        b.push(odom(0, Pose2::new(2.0, 3.0, 0.0), 0.0, FRAC_PI_2));
        let p = b.at(100_000_000, 0.2).unwrap();
        assert!((p.x - 2.0).abs() < 1e-12 && (p.yaw - FRAC_PI_2 * 0.1).abs() < 1e-12);
    }
}
