//! What the machine reads each step: plain values the adapter takes from the latest messages.

use msgs::{DriveStatus, Mission, PlanStatus, Pose2};

/// A value with the stamp of the message it came from, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamped<T> {
    /// The value.
    pub value: T,
    /// The message's stamp, ns.
    pub stamp_ns: u64,
}

impl<T> Stamped<T> {
    /// `value` stamped `stamp_ns`.
    pub fn new(value: T, stamp_ns: u64) -> Self {
        Self { value, stamp_ns }
    }
}

/// What the costmap shows along the corridor's centre line around the robot: the blocked/clear
/// measure that moves the machine between Move and Avoid (section 4.2.3).
///
/// Distances are along the centre line, from the control point's projection onto it. A cell
/// blocks when its cost is at least [`crate::FsmParams::blocking_cost`]. [`crate::path_ahead`]
/// computes this from a [`msgs::CostGrid`]; any other source fills the same three fields.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathAhead {
    /// Whether a costmap covered the stretch at all. `false`: nothing can be said (no grid yet,
    /// or the line lies outside it), which never counts as clear.
    pub observed: bool,
    /// The nearest blocking point at or ahead of the control point, m (≥ 0), if any within the
    /// stretch looked at (at least [`crate::FsmParams::clear_look_ahead_m`]).
    pub obstacle_ahead_m: Option<f64>,
    /// A blocking point lies beside the body: on the centre line within
    /// [`crate::FsmParams::look_behind_m`] behind the control point.
    pub obstacle_beside: bool,
}

impl PathAhead {
    /// Nothing known (the default).
    pub const UNKNOWN: PathAhead = PathAhead {
        observed: false,
        obstacle_ahead_m: None,
        obstacle_beside: false,
    };
    /// Observed, nothing blocks.
    pub const CLEAR: PathAhead = PathAhead {
        observed: true,
        obstacle_ahead_m: None,
        obstacle_beside: false,
    };

    /// Observed, the nearest blocking point is `distance_m` ahead.
    pub fn ahead(distance_m: f64) -> Self {
        Self {
            obstacle_ahead_m: Some(distance_m),
            ..Self::CLEAR
        }
    }

    /// Observed, a blocking point beside the body, none ahead.
    pub fn beside() -> Self {
        Self {
            obstacle_beside: true,
            ..Self::CLEAR
        }
    }

    /// The distance to a blocking point at most `look_ahead_m` ahead, if there is one.
    pub fn blocked_within(&self, look_ahead_m: f64) -> Option<f64> {
        self.obstacle_ahead_m.filter(|d| *d <= look_ahead_m)
    }

    /// Whether the line is observed and free from beside the body to `look_ahead_m` ahead.
    pub fn clear_within(&self, look_ahead_m: f64) -> bool {
        self.observed && !self.obstacle_beside && self.blocked_within(look_ahead_m).is_none()
    }
}

/// One step's input. Everything is a plain value from the latest messages; time is
/// `stamp_ns`, never a clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FsmInput<'a> {
    /// Stamp of the input that triggers this step (the localized pose's), ns. Must not go
    /// backwards.
    pub stamp_ns: u64,
    /// Pose of the control point in the map frame.
    pub pose: Pose2,
    /// Forward speed, m/s (from odometry; the sign of reverse driving does not matter).
    pub speed_mps: f64,
    /// The latest mission, if the source has sent one. A different id starts a new mission;
    /// the same id continues the current one.
    pub mission: Option<&'a Mission>,
    /// The blocked/clear measure along the corridor centre.
    pub ahead: PathAhead,
    /// The planner's latest status (from [`msgs::Path::status`]) with that message's stamp.
    /// Only a status stamped after the current state was entered counts.
    pub plan: Option<Stamped<PlanStatus>>,
    /// The heading the same plan asks to turn to in place before it is followed, rad
    /// ([`msgs::Path::turn_first`]); `None` when it is followed as it is.
    pub turn_first: Option<f64>,
    /// The tracker's latest status (from [`msgs::DriveCmd::status`]) with that message's
    /// stamp. Only a status stamped after the current state was entered counts.
    pub drive: Option<Stamped<DriveStatus>>,
    /// The mission source's latest fork command (`true`: lift, `false`: lower) with that
    /// message's stamp. While one is fresh ([`crate::FsmParams::forks_hold_s`]) the machine is
    /// in Forks and holds the truck still.
    pub forks: Option<Stamped<bool>>,
    /// The localization node's latest word, with that message's stamp; `None` where the pose
    /// does not come from a localization node (the simulator's). While it says lost, the
    /// machine holds in Stop.
    pub localization: Option<Stamped<Localization>>,
}

/// What the localization node said of its estimate ([`msgs::LocalizationStatus`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Localization {
    /// The scans have stopped matching the map: the pose is not valid.
    pub lost: bool,
    /// Match quality of the last scan, in [0, 1].
    pub quality: f64,
    /// For how long the quality has been under the node's threshold, s.
    pub poor_for_s: f64,
}

impl<'a> FsmInput<'a> {
    /// An input at `stamp_ns` with the robot at `pose`, standing still, with nothing else known.
    pub fn new(stamp_ns: u64, pose: Pose2) -> Self {
        Self {
            stamp_ns,
            pose,
            speed_mps: 0.0,
            mission: None,
            ahead: PathAhead::UNKNOWN,
            plan: None,
            turn_first: None,
            drive: None,
            forks: None,
            localization: None,
        }
    }
}
