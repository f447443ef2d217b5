//! Why the machine changed state: every transition carries one of these.

use std::fmt;

use msgs::{NavState, PlanStatus};

/// Why a mission was refused. The machine stays (or goes) Idle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MissionError {
    /// The corridor's centre line needs two vertices at least.
    #[error("corridor centre has {0} point(s), needs 2")]
    TooFewPoints(usize),
    /// A vertex or the goal is NaN or infinite.
    #[error("corridor or goal is not finite")]
    NonFinite,
    /// All the vertices coincide.
    #[error("corridor centre has zero length")]
    ZeroLength,
}

/// Why the machine is in its current state. `Display` gives the sentence published in
/// [`msgs::FsmState::cause`] (kept under its 96 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cause {
    /// The machine has just been made.
    Start,
    /// A new mission was taken on; the heading error to the corridor decided Rotate or Move.
    MissionReceived {
        /// The mission's id.
        id: u32,
        /// Heading error to the corridor at that moment, rad (signed, counter-clockwise).
        heading_error_rad: f64,
    },
    /// A new mission could not be carried out.
    MissionRejected {
        /// The mission's id.
        id: u32,
        /// What is wrong with it.
        reason: MissionError,
    },
    /// The mission source no longer gives a mission.
    MissionWithdrawn {
        /// The id of the mission that was running.
        id: u32,
    },
    /// Rotate ended: the robot faces the corridor.
    Aligned {
        /// Remaining heading error, rad.
        heading_error_rad: f64,
    },
    /// The planner's path starts with a turn in place (a gap met at an angle, where no arc
    /// fits): Rotate to its heading, then Avoid along it.
    TurnFirst {
        /// The heading turned to, rad.
        target_yaw_rad: f64,
        /// How far it was from the forklift's heading, rad (signed, counter-clockwise).
        heading_error_rad: f64,
    },
    /// A turn in place towards the planner's path ended: the forklift faces the path.
    FacingPath {
        /// Remaining heading error, rad.
        heading_error_rad: f64,
    },
    /// A turn in place towards the planner's path did not end within
    /// [`crate::FsmParams::turn_timeout_s`].
    TurnTimedOut {
        /// How long it turned, s.
        waited_s: f64,
    },
    /// Move ended: something blocks the corridor centre ahead (section 4.2.3).
    ObstacleAhead {
        /// Distance along the centre line from the control point, m.
        distance_m: f64,
    },
    /// The planner found nothing to follow ([`PlanStatus::NoPath`] or
    /// [`PlanStatus::StartBlocked`]).
    PlannerFailed {
        /// What it reported.
        status: PlanStatus,
    },
    /// The planner has said nothing new for too long.
    PlannerSilent {
        /// How long, s.
        waited_s: f64,
    },
    /// The tracker's predictive safety stop (section 3): no command keeps the footprint inside
    /// the corridor over its horizon.
    SafetyStop,
    /// Move came to the end of the corridor's centre line and stands there, the goal farther
    /// than its tolerance (beside the robot: an avoidance left it too far off the line to come
    /// back before the end); or Avoid at the end of a path to the goal, still not there. Backs
    /// out for a run-up ([`Cause::RunUp`]) and comes again on the planner's path.
    ShortOfGoal {
        /// At the end of the planner's path (Avoid), not of the centre line (Move).
        planner_path: bool,
        /// Distance to the goal, m.
        distance_m: f64,
        /// The arrival tolerance, m.
        tolerance_m: f64,
    },
    /// Stop ended: the planner has a path again (Figure 15).
    PathFound {
        /// What it reported ([`PlanStatus::Found`] or [`PlanStatus::SubTarget`]).
        status: PlanStatus,
        /// For how long it has reported one, s.
        held_s: f64,
    },
    /// Avoid or Stop ended: the centre line has been clear for the hold time.
    ClearFor {
        /// How long, s.
        held_s: f64,
    },
    /// Avoid or Stop ended: the centre line has stayed clear over the hold distance.
    ClearOver {
        /// How far the robot travelled meanwhile, m.
        held_m: f64,
    },
    /// The control point is within the goal tolerance.
    GoalReached {
        /// Its distance to the goal, m.
        distance_m: f64,
    },
    /// The mission source is working the forks (a fork command is fresh): the truck holds
    /// still.
    ForksWorking {
        /// Lifting (`true`) or lowering.
        lift: bool,
    },
    /// The fork commands have stopped: the fork work is done.
    ForksDone {
        /// They were lifted (`true`) or lowered.
        lift: bool,
    },
    /// The machine waited in Stop longer than allowed; the mission failed.
    GaveUp {
        /// How long it waited, s.
        waited_s: f64,
    },
    /// The tracker safety-stopped again and again at one place: backing out (Recover).
    Stuck {
        /// Safety stops in a row there.
        stalls: u32,
        /// Which back-out of the mission this is (from 1).
        attempt: u32,
    },
    /// Standing short of the goal ([`Cause::ShortOfGoal`]): backing out (Recover) for a run-up,
    /// to come to the goal on the planner's path from farther back.
    RunUp {
        /// Which back-out of the mission this is (from 1).
        attempt: u32,
    },
    /// The planner could not plan from where the forklift stands: backing out (Recover).
    Wedged {
        /// How long it said "start cell blocked", s.
        waited_s: f64,
        /// Which back-out of the mission this is (from 1).
        attempt: u32,
    },
    /// A back-out ended (Recover → Stop); the planner is asked again from here.
    BackedOut {
        /// Which back-out of the mission it was.
        attempt: u32,
        /// How far the forklift came back, m.
        backed_m: f64,
        /// How it ended.
        outcome: Backout,
    },
    /// Stuck again with every back-out used: the forklift stays stopped and keeps asking the
    /// planner (a way may open: something moves); [`crate::FsmParams::give_up_after_s`] gives
    /// the mission up.
    StillStuck {
        /// Back-outs tried.
        attempts: u32,
    },
    /// The localization node lost the truck's place on the map: no valid pose, so the truck
    /// holds still until the scans match the map again.
    LocalizationLost {
        /// Match quality of the last scan, in [0, 1].
        quality: f64,
        /// For how long the quality had been poor, s.
        poor_for_s: f64,
    },
    /// The scans match the map again after a loss: the mission goes on.
    LocalizationRegained {
        /// Match quality of the scan that regained it.
        quality: f64,
    },
}

/// How a back-out ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backout {
    /// It reached the end of its path.
    Done,
    /// The tracker safety-stopped: something behind.
    Blocked,
    /// The planner had no driven path to back along.
    NoWayBack,
    /// It took longer than [`crate::FsmParams::recover_timeout_s`].
    TimedOut,
}

impl Backout {
    /// The outcome in words, as in the cause and the reports.
    pub fn name(self) -> &'static str {
        match self {
            Backout::Done => "done",
            Backout::Blocked => "way back blocked",
            Backout::NoWayBack => "no driven path to back along",
            Backout::TimedOut => "timed out",
        }
    }
}

impl fmt::Display for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Cause::Start => write!(f, "waiting for a mission"),
            Cause::MissionReceived {
                id,
                heading_error_rad,
            } => {
                write!(
                    f,
                    "mission {id} received, heading error {heading_error_rad:.2} rad"
                )
            }
            Cause::MissionRejected { id, reason } => write!(f, "mission {id} rejected: {reason}"),
            Cause::MissionWithdrawn { id } => write!(f, "mission {id} withdrawn"),
            Cause::Aligned { heading_error_rad } => {
                write!(
                    f,
                    "aligned with the corridor within {:.3} rad",
                    heading_error_rad.abs()
                )
            }
            Cause::TurnFirst {
                heading_error_rad, ..
            } => write!(
                f,
                "turning in place first: the way through leaves {heading_error_rad:.2} rad off the heading"
            ),
            Cause::FacingPath { heading_error_rad } => write!(
                f,
                "facing the planner's path within {:.3} rad",
                heading_error_rad.abs()
            ),
            Cause::TurnTimedOut { waited_s } => {
                write!(f, "turn in place not done after {waited_s:.1} s")
            }
            Cause::ObstacleAhead { distance_m } => {
                write!(f, "obstacle {distance_m:.1} m ahead on the centre line")
            }
            Cause::PlannerFailed { status } => match status {
                PlanStatus::NoPath => write!(f, "planner: no path"),
                PlanStatus::StartBlocked => write!(f, "planner: start cell blocked"),
                other => write!(f, "planner: {other:?}"),
            },
            Cause::PlannerSilent { waited_s } => {
                write!(f, "planner: no answer for {waited_s:.1} s")
            }
            Cause::SafetyStop => write!(f, "safety stop: tracker QP infeasible over its horizon"),
            Cause::ShortOfGoal {
                planner_path,
                distance_m,
                tolerance_m,
            } => write!(
                f,
                "end of the {} {distance_m:.2} m from the goal (arrival within {tolerance_m:.2} m)",
                if planner_path {
                    "planner's path"
                } else {
                    "centre line"
                }
            ),
            Cause::PathFound { status, held_s } => {
                let what = if status == PlanStatus::SubTarget {
                    "path to a sub-target"
                } else {
                    "path"
                };
                write!(f, "planner: {what} found, held {held_s:.1} s")
            }
            Cause::ClearFor { held_s } => write!(f, "way clear for {held_s:.1} s"),
            Cause::ClearOver { held_m } => write!(f, "way clear over {held_m:.1} m"),
            Cause::GoalReached { distance_m } => write!(f, "goal reached within {distance_m:.2} m"),
            Cause::ForksWorking { lift } => {
                write!(f, "{} the forks", if lift { "lifting" } else { "lowering" })
            }
            Cause::ForksDone { lift } => {
                write!(f, "forks {}", if lift { "lifted" } else { "lowered" })
            }
            Cause::GaveUp { waited_s } => write!(f, "gave up after {waited_s:.1} s stopped"),
            Cause::Stuck { stalls, attempt } => write!(
                f,
                "stuck: {stalls} safety stops here; backing out (attempt {attempt})"
            ),
            Cause::RunUp { attempt } => write!(
                f,
                "short of the goal; backing out for a run-up (attempt {attempt})"
            ),
            Cause::Wedged { waited_s, attempt } => write!(
                f,
                "start blocked for {waited_s:.1} s; backing out (attempt {attempt})"
            ),
            Cause::BackedOut {
                attempt,
                backed_m,
                outcome,
            } => write!(
                f,
                "backed out {backed_m:.2} m (attempt {attempt}): {}",
                outcome.name()
            ),
            Cause::StillStuck { attempts } => {
                write!(
                    f,
                    "still stuck after {attempts} back-outs; waiting for a way"
                )
            }
            Cause::LocalizationLost {
                quality,
                poor_for_s,
            } => write!(
                f,
                "localization lost: no match to the map for {poor_for_s:.1} s (quality {quality:.2})"
            ),
            Cause::LocalizationRegained { quality } => {
                write!(f, "localization regained (quality {quality:.2})")
            }
        }
    }
}

/// One change of state (or, when `from == to`, of cause alone: a refused mission while Idle, or
/// giving up while stopped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// The state left.
    pub from: NavState,
    /// The state entered.
    pub to: NavState,
    /// Why.
    pub cause: Cause,
    /// Stamp of the input that caused it, ns.
    pub at_ns: u64,
}

impl fmt::Display for Transition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} -> {}: {}",
            self.from.name(),
            self.to.name(),
            self.cause
        )
    }
}
