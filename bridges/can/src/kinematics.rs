//! Differential-drive kinematics: body velocity ↔ wheel speeds, and odometry from encoder ticks
//! integrated as exact arcs.

use msgs::{Pose2, Twist2};

/// The drive's geometry and encoders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDrive {
    /// Radius of the drive wheels, m. Default 0.10.
    pub wheel_radius_m: f64,
    /// Distance between the drive wheels' contact points, m. Default 0.60 (the simulator's
    /// `track`).
    pub track_m: f64,
    /// Encoder ticks per wheel revolution. Default 4096.
    pub ticks_per_rev: u32,
}

impl Default for DiffDrive {
    fn default() -> Self {
        Self {
            wheel_radius_m: 0.10,
            track_m: 0.60,
            ticks_per_rev: 4096,
        }
    }
}

/// Angular speeds of the two drive wheels, rad/s, positive when the truck moves forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelRates {
    /// Left wheel, rad/s.
    pub left_radps: f64,
    /// Right wheel, rad/s.
    pub right_radps: f64,
}

impl WheelRates {
    /// Both wheels scaled down together so that neither exceeds `max_radps` in magnitude: the
    /// path's curvature is kept, only the speed along it drops. Non-finite rates give zero.
    pub fn limited(self, max_radps: f64) -> WheelRates {
        if !(self.left_radps.is_finite() && self.right_radps.is_finite()) {
            return WheelRates::default();
        }
        let peak = self.left_radps.abs().max(self.right_radps.abs());
        if peak <= max_radps || peak == 0.0 {
            return self;
        }
        let k = max_radps.max(0.0) / peak;
        WheelRates {
            left_radps: self.left_radps * k,
            right_radps: self.right_radps * k,
        }
    }
}

impl DiffDrive {
    /// The wheel speeds that give body velocity `twist` (v forward, ω counter-clockwise):
    /// left = (v − ω·track/2) / r, right = (v + ω·track/2) / r.
    pub fn wheel_rates(&self, twist: Twist2) -> WheelRates {
        let half = twist.omega * self.track_m / 2.0;
        WheelRates {
            left_radps: (twist.v - half) / self.wheel_radius_m,
            right_radps: (twist.v + half) / self.wheel_radius_m,
        }
    }

    /// The body velocity the wheel speeds give: v = r·(left + right)/2, ω = r·(right − left)/track.
    pub fn twist(&self, w: WheelRates) -> Twist2 {
        let (l, r) = (
            w.left_radps * self.wheel_radius_m,
            w.right_radps * self.wheel_radius_m,
        );
        Twist2 {
            v: (l + r) / 2.0,
            omega: (r - l) / self.track_m,
        }
    }

    /// The distance a wheel rolls over `ticks`, m.
    pub fn ticks_to_m(&self, ticks: f64) -> f64 {
        ticks * std::f64::consts::TAU * self.wheel_radius_m / self.ticks_per_rev as f64
    }

    /// The ticks a wheel counts over `m` metres (fractional).
    pub fn m_to_ticks(&self, m: f64) -> f64 {
        m * self.ticks_per_rev as f64 / (std::f64::consts::TAU * self.wheel_radius_m)
    }
}

/// The pose after the control point moved `ds` metres along an arc that turned it by `dyaw`
/// radians (constant curvature), exactly; the heading is not wrapped.
pub fn arc(pose: Pose2, ds: f64, dyaw: f64) -> Pose2 {
    let yaw1 = pose.yaw + dyaw;
    if dyaw.abs() < 1e-9 {
        // A straight line (the chord's heading is the mean heading).
        let mid = pose.yaw + dyaw / 2.0;
        Pose2::new(pose.x + ds * mid.cos(), pose.y + ds * mid.sin(), yaw1)
    } else {
        let r = ds / dyaw;
        Pose2::new(
            pose.x + r * (yaw1.sin() - pose.yaw.sin()),
            pose.y - r * (yaw1.cos() - pose.yaw.cos()),
            yaw1,
        )
    }
}

/// Odometry from the two wheels' running encoder counts.
///
/// Each [`TickOdometry::update`] takes both wheels' counts (which wrap at 2³²), turns the change
/// since the last update into the distance each wheel rolled, and moves the pose along the arc of
/// constant curvature those distances describe. The first update only sets the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOdometry {
    drive: DiffDrive,
    pose: Pose2,
    last: Option<(u32, u32)>,
    distance_m: f64,
}

impl TickOdometry {
    /// Odometry at `start`, waiting for its first counts.
    pub fn new(drive: DiffDrive, start: Pose2) -> Self {
        Self {
            drive,
            pose: start,
            last: None,
            distance_m: 0.0,
        }
    }

    /// The integrated pose (heading unwrapped).
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The path length the control point travelled, m (signed: reversing subtracts).
    pub fn distance_m(&self) -> f64 {
        self.distance_m
    }

    /// Forgets the reference counts: the next update sets them again without moving.
    pub fn reset_reference(&mut self) {
        self.last = None;
    }

    /// The counts' change since the last update, as signed steps (across the counter's wrap);
    /// `None` before the first counts.
    pub fn steps(&self, left: u32, right: u32) -> Option<(i64, i64)> {
        self.last.map(|(l0, r0)| {
            (
                i64::from(left.wrapping_sub(l0) as i32),
                i64::from(right.wrapping_sub(r0) as i32),
            )
        })
    }

    /// Integrates the counts `left`, `right`; returns the new pose.
    pub fn update(&mut self, left: u32, right: u32) -> Pose2 {
        if let Some((l0, r0)) = self.last {
            // The change as a signed 32-bit step: correct across the counter's wrap.
            let dl = self.drive.ticks_to_m(left.wrapping_sub(l0) as i32 as f64);
            let dr = self.drive.ticks_to_m(right.wrapping_sub(r0) as i32 as f64);
            let ds = (dl + dr) / 2.0;
            let dyaw = (dr - dl) / self.drive.track_m;
            self.pose = arc(self.pose, ds, dyaw);
            self.distance_m += ds;
        }
        self.last = Some((left, right));
        self.pose
    }
}
