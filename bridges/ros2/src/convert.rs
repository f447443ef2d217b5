//! The stack's messages as ROS 2 messages, and a ROS 2 scan as the stack's: field conventions
//! only (frames, angles, the costmap's cost scale), no I/O.

use msgs::{Frame, LaserScan, MAX_BEAMS, Pose2};

use crate::cdr;

/// The ROS frame ids the bridge writes: the stack's frames by their REP 105 names (the node's
/// `frames` parameter, each field optional).
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Frames {
    /// The fixed frame poses, paths and the costmap are in. Default `map`.
    pub map: String,
    /// The drifting odometry frame. Default `odom`.
    pub odom: String,
    /// The body at the control point. Default `base_link`.
    pub base: String,
    /// The lidar. Default `laser`.
    pub laser: String,
}

impl Default for Frames {
    fn default() -> Self {
        Self {
            map: "map".into(),
            odom: "odom".into(),
            base: "base_link".into(),
            laser: "laser".into(),
        }
    }
}

impl Frames {
    /// The ROS frame id of one of the stack's frames.
    pub fn of(&self, f: Frame) -> &str {
        match f {
            Frame::Map => &self.map,
            Frame::Odom => &self.odom,
            Frame::Base => &self.base,
            Frame::Laser => &self.laser,
        }
    }

    fn header(&self, stamp_ns: u64, f: Frame) -> cdr::Header {
        cdr::Header {
            stamp: cdr::Time::from_ns(stamp_ns),
            frame_id: self.of(f).to_string(),
        }
    }
}

/// A scan as `sensor_msgs/LaserScan` in the laser frame (no-return beams stay `inf`, as REP 117
/// has them; the stack's scans carry no intensities).
pub fn scan(s: &LaserScan, frames: &Frames) -> cdr::LaserScan {
    let n = s.ranges.len();
    cdr::LaserScan {
        header: frames.header(s.header.stamp_ns, Frame::Laser),
        angle_min: s.angle_min,
        angle_max: (f64::from(s.angle_min)
            + f64::from(s.angle_increment) * n.saturating_sub(1) as f64) as f32,
        angle_increment: s.angle_increment,
        time_increment: 0.0,
        scan_time: 0.0,
        range_min: s.range_min,
        range_max: s.range_max,
        ranges: s.ranges.to_vec(),
        intensities: Vec::new(),
    }
}

/// The transform base → laser that a scan's mount says.
pub fn mount_tf(s: &LaserScan, frames: &Frames) -> cdr::TransformStamped {
    transform(s.header.stamp_ns, &frames.base, &frames.laser, s.mount)
}

/// `child` placed in `parent` by `pose` at `stamp_ns`.
pub fn transform(stamp_ns: u64, parent: &str, child: &str, pose: Pose2) -> cdr::TransformStamped {
    let p = cdr::Pose::planar(pose.x, pose.y, pose.yaw);
    cdr::TransformStamped {
        header: cdr::Header {
            stamp: cdr::Time::from_ns(stamp_ns),
            frame_id: parent.to_string(),
        },
        child_frame_id: child.to_string(),
        transform: cdr::Transform {
            translation: p.position,
            rotation: p.orientation,
        },
    }
}

/// A pose as `nav_msgs/Odometry`: the pose in its frame (map or odom), the twist in the body
/// frame; covariances unknown (zero).
pub fn odometry(o: &msgs::Odometry, frames: &Frames) -> cdr::Odometry {
    cdr::Odometry {
        header: frames.header(o.header.stamp_ns, o.header.frame),
        child_frame_id: frames.base.clone(),
        pose: cdr::PoseWithCovariance {
            pose: cdr::Pose::planar(o.pose.x, o.pose.y, o.pose.yaw),
            covariance: cdr::Covariance::default(),
        },
        twist: cdr::TwistWithCovariance {
            twist: cdr::Twist::planar(o.twist.v, o.twist.omega),
            covariance: cdr::Covariance::default(),
        },
    }
}

/// A path as `nav_msgs/Path`: each pose faces the next point (the last one the one before it).
pub fn path(p: &msgs::Path, frames: &Frames) -> cdr::PathMsg {
    let pts: &[msgs::Point2] = &p.points;
    let header = frames.header(p.header.stamp_ns, p.header.frame);
    let poses = pts
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let (a, b) = match (i.checked_sub(1), pts.get(i + 1)) {
                (_, Some(next)) => (*q, *next),
                (Some(prev), None) => (pts[prev], *q),
                (None, None) => (*q, *q),
            };
            let yaw = (b.y - a.y).atan2(b.x - a.x);
            cdr::PoseStamped {
                header: header.clone(),
                pose: cdr::Pose::planar(q.x, q.y, yaw),
            }
        })
        .collect();
    cdr::PathMsg { header, poses }
}

/// A drive command as `geometry_msgs/Twist`.
pub fn twist(c: &msgs::DriveCmd) -> cdr::Twist {
    cdr::Twist::planar(c.v_mps, c.omega_rps)
}

/// A costmap as `nav_msgs/OccupancyGrid`, its costs on ROS's occupancy scale
/// ([`msgs::cost::occupancy`], Nav2's own translation).
pub fn occupancy(g: &msgs::CostGrid, frames: &Frames) -> cdr::OccupancyGrid {
    let header = frames.header(g.header.stamp_ns, g.header.frame);
    cdr::OccupancyGrid {
        info: cdr::MapMetaData {
            map_load_time: header.stamp,
            resolution: g.resolution_m as f32,
            width: g.width,
            height: g.height,
            origin: cdr::Pose::planar(g.origin.x, g.origin.y, 0.0),
        },
        header,
        data: g.cells.iter().map(|&c| msgs::cost::occupancy(c)).collect(),
    }
}

/// The FSM's state as `std_msgs/String`: its name, and why it was entered (`stop: blocked ahead`).
pub fn state(s: &msgs::FsmState) -> cdr::StringMsg {
    let cause = s.cause.as_str();
    cdr::StringMsg {
        data: if cause.is_empty() {
            s.state.name().to_string()
        } else {
            format!("{}: {cause}", s.state.name())
        },
    }
}

/// Why a ROS 2 scan cannot be the stack's.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// No beams, or more than a [`LaserScan`] holds.
    #[error("{0} beams (the stack takes 1 to {MAX_BEAMS})")]
    Beams(usize),
    /// An angle, an increment or a range limit that is not a finite number, or a zero increment.
    #[error(
        "angle_min {angle_min}, angle_increment {angle_increment}, range {range_min}..{range_max}: not a scan's geometry"
    )]
    Geometry {
        /// `angle_min`.
        angle_min: f32,
        /// `angle_increment`.
        angle_increment: f32,
        /// `range_min`.
        range_min: f32,
        /// `range_max`.
        range_max: f32,
    },
    /// The stamp is before 0 or its nanoseconds are not within a second.
    #[error("stamp {sec} s {nanosec} ns is not a time")]
    Stamp {
        /// Seconds.
        sec: i32,
        /// Nanoseconds.
        nanosec: u32,
    },
}

/// A ROS 2 scan as the stack's, mounted at `mount` on the body, stamped `stamp_ns` (the ROS
/// stamp when `None`), numbered `seq`. NaN ranges (REP 117: no measurement) become `inf`, which
/// the stack reads as "no return".
pub fn from_ros_scan(
    s: &cdr::LaserScan,
    mount: Pose2,
    stamp_ns: Option<u64>,
    seq: u64,
) -> Result<Box<LaserScan>, ScanError> {
    let n = s.ranges.len();
    if n == 0 || n > MAX_BEAMS {
        return Err(ScanError::Beams(n));
    }
    let geometry_ok = s.angle_min.is_finite()
        && s.angle_increment.is_finite()
        && s.angle_increment != 0.0
        && s.range_min.is_finite()
        && s.range_max.is_finite()
        && s.range_min >= 0.0
        && s.range_max > s.range_min;
    if !geometry_ok {
        return Err(ScanError::Geometry {
            angle_min: s.angle_min,
            angle_increment: s.angle_increment,
            range_min: s.range_min,
            range_max: s.range_max,
        });
    }
    let stamp_ns = match stamp_ns {
        Some(ns) => ns,
        None => s.header.stamp.to_ns().ok_or(ScanError::Stamp {
            sec: s.header.stamp.sec,
            nanosec: s.header.stamp.nanosec,
        })?,
    };
    let mut out: Box<LaserScan> = msgs::zeroed_box();
    out.header = msgs::Header::new(stamp_ns, seq, Frame::Laser);
    out.mount = mount;
    out.angle_min = s.angle_min;
    out.angle_increment = s.angle_increment;
    out.range_min = s.range_min;
    out.range_max = s.range_max;
    for &r in &s.ranges {
        // n <= MAX_BEAMS was checked above.
        let _ = out.ranges.push(if r.is_nan() { f32::INFINITY } else { r });
    }
    Ok(out)
}
