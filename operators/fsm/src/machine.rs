//! The state machine itself: [`Fsm::step`].

use msgs::{
    DriveStatus, Frame, FsmState, Header, Mission, NavState, PlanStatus, Point2, Pose2, Text,
    wrap_angle,
};

use crate::cause::{Backout, Cause, Transition};
use crate::corridor;
use crate::input::{FsmInput, Stamped};
use crate::params::{FsmParams, ParamsError};
use forklift::STANDING_MPS;

/// The path the tracker follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reference {
    /// The corridor's centre line, with the static corridor walls as the CLMPC's tolerances
    /// (Move).
    CorridorCentre,
    /// The planner's smoothed A* path inside the dynamic corridor (Avoid, Figure 9).
    PlannerPath,
    /// The planner's back-out path (the driven path, from the forklift back along it), driven
    /// in reverse, forks first, inside the dynamic corridor (Recover).
    BackOut,
}

/// A turn in place, for the tracker or the drive (Rotate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotateCmd {
    /// Yaw rate to command, rad/s, counter-clockwise; forward speed is zero.
    pub omega_rps: f64,
    /// The heading being turned to, rad.
    pub target_yaw_rad: f64,
    /// `target − current` heading, wrapped to (−π, π], rad: its sign is the shorter way round.
    pub heading_error_rad: f64,
}

/// What the rest of the stack should do this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Stand still (Idle, Stop, Arrived, or an input that was refused).
    Hold,
    /// Turn in place.
    Rotate(RotateCmd),
    /// Drive along a reference.
    Track(Reference),
}

/// An input the machine refused: it changed nothing, and commands [`Command::Hold`] for this
/// step.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum InputError {
    /// The pose has a NaN or infinite component.
    #[error("pose is not finite: {0:?}")]
    NonFinitePose(Pose2),
    /// The stamp is earlier than the previous input's.
    #[error("time went back from {last_ns} ns to {got_ns} ns")]
    TimeWentBack {
        /// The previous stamp, ns.
        last_ns: u64,
        /// This input's stamp, ns.
        got_ns: u64,
    },
}

/// The result of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FsmOutput {
    /// The state after this step.
    pub state: NavState,
    /// The state before the last transition.
    pub previous: NavState,
    /// The transition this step made, if any.
    pub transition: Option<Transition>,
    /// Why the machine is in `state` (the cause of the last transition).
    pub cause: Cause,
    /// Stamp of the input that caused the last transition, ns.
    pub since_ns: u64,
    /// The mission being carried out (or the last one refused), if any.
    pub mission_id: Option<u32>,
    /// The mission has been given up (`state` is Stop and stays so until a new mission).
    pub gave_up: bool,
    /// What the tracker or drive should do.
    pub command: Command,
    /// Whether the planner must run (Avoid, and Stop to find when a path opens again).
    pub run_planner: bool,
    /// Set when this step's input was refused.
    pub input_error: Option<InputError>,
}

impl FsmOutput {
    /// The reference the tracker follows this step, if it drives along one.
    pub fn reference(&self) -> Option<Reference> {
        match self.command {
            Command::Track(r) => Some(r),
            _ => None,
        }
    }

    /// The [`FsmState`] message for this output: stamped with the input that caused the current
    /// state, sequence `seq`, in the map frame. `mission_id` is 0 when there is no mission;
    /// `rotate_rps` is the turn-in-place yaw rate in Rotate, 0 otherwise.
    pub fn to_msg(&self, seq: u64) -> FsmState {
        FsmState {
            header: Header::new(self.since_ns, seq, Frame::Map),
            state: self.state,
            previous: self.previous,
            cause: Text::new(&self.cause.to_string()),
            mission_id: self.mission_id.unwrap_or(0),
            rotate_rps: match self.command {
                Command::Rotate(r) => r.omega_rps,
                _ => 0.0,
            },
        }
    }
}

/// A stretch of time during which the centre line stayed clear.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Streak {
    since_ns: u64,
    travelled_m: f64,
}

/// Seconds between two stamps (0 if `to` is earlier).
fn secs(from_ns: u64, to_ns: u64) -> f64 {
    to_ns.saturating_sub(from_ns) as f64 * 1e-9
}

/// The navigation state machine of section 4.2.3: Idle, Rotate, Move, Avoid, Stop, Arrived; and
/// ours: Forks and Recover.
///
/// - **Idle** → a new mission: Rotate if the heading error to the corridor exceeds
///   [`FsmParams::rotate_above_rad`], else Move (Arrived if already at the goal).
/// - **Rotate**: turn in place ([`Command::Rotate`]); → Move within
///   [`FsmParams::aligned_within_rad`]. Also (not in the paper) from Avoid, or from Stop where it
///   would resume Avoid, when the planner's path starts with a turn in place and the forklift
///   stands ([`FsmParams::turn_first`]: a gap met at an angle, where no arc fits): turn to the
///   path's heading, then → Avoid along it; → Stop on a safety stop or after
///   [`FsmParams::turn_timeout_s`]. One such turn per place.
/// - **Move**: the tracker follows the corridor centre; → Avoid when the centre is blocked
///   within [`FsmParams::look_ahead_m`]; → Stop on the tracker's safety stop.
/// - **Avoid**: the planner runs, the tracker follows its path; → Move once the centre has been
///   clear (from [`FsmParams::look_behind_m`] behind to [`FsmParams::clear_look_ahead_m`] ahead)
///   for [`FsmParams::clear_hold_s`] or over [`FsmParams::clear_hold_m`]; → Stop when the planner
///   has no path, stays silent for [`FsmParams::plan_timeout_s`], or the tracker safety-stops.
/// - **Stop**: stand still, keep the planner running; → Move once the centre is clear (as
///   above), → Avoid once the planner has reported a path for [`FsmParams::resume_hold_s`]
///   (Figure 15); optionally gives up after [`FsmParams::give_up_after_s`].
/// - **Recover** (not in the paper): from Stop, once the tracker has safety-stopped
///   [`FsmParams::recover_after_stalls`] times in a row at one place (the planner has a path,
///   the QP has no solution from where the forklift stands), or the planner has said "start cell
///   blocked" for [`FsmParams::recover_after_s`]: the tracker backs out along the planner's
///   back-out path (the driven path, the other way round); → Stop when it reaches its end, the
///   tracker safety-stops, the planner has no driven path to back along, or
///   [`FsmParams::recover_timeout_s`] passes. At most [`FsmParams::max_recoveries`] per
///   mission; then the forklift stays in Stop, says it is still stuck, and waits for a path.
/// - **Arrived**: the control point within [`FsmParams::goal_tolerance_m`] of the goal, from
///   any moving state. Terminal: only a new mission (or fork work) leaves it.
/// - **Forks**: from any state, while the mission source's fork command is fresh
///   ([`FsmParams::forks_hold_s`]): the truck holds still while the forks lift or lower (the
///   mission steps at a station: dock, forks, back out). When the commands stop, back to Arrived
///   at the goal (else Rotate or Move, as for a new mission); a new mission ends it at once (the
///   mission source sends one only once the forks are done).
///
/// A mission with a new id pre-empts whatever runs; a withdrawn mission returns to Idle.
/// Planner and tracker statuses count only if stamped after the current state was entered, so
/// a stale report cannot throw the machine straight back.
#[derive(Debug, Clone)]
pub struct Fsm {
    params: FsmParams,
    state: NavState,
    previous: NavState,
    cause: Cause,
    since_ns: u64,
    mission_id: Option<u32>,
    gave_up: bool,
    last: Option<(u64, Point2)>,
    clear: Option<Streak>,
    found_since_ns: Option<u64>,
    /// Stamp of the step that took the current mission: fork commands from before it (the last
    /// of the previous leg's) do not count.
    mission_since_ns: u64,
    /// Safety stops in a row at one place, and where the first of them was.
    stalls: u32,
    stall_at: Option<Point2>,
    /// Whether the mission once stood short of its goal ([`Cause::ShortOfGoal`]): from then on
    /// it comes to the goal on the planner's path (to the goal itself), not the centre line.
    approach: bool,
    /// Back-outs of the current mission.
    recoveries: u32,
    /// Where the current back-out started.
    recover_from: Option<Point2>,
    /// Since when the planner has said "start cell blocked" (in Stop).
    wedged_since_ns: Option<u64>,
    /// The heading of the turn in place towards the planner's path, while Rotate is one.
    turn_to: Option<f64>,
    /// Where the last turn towards a path started: one turn per place.
    turned_at: Option<Point2>,
}

impl Fsm {
    /// A machine in Idle with `params`, checked first.
    pub fn new(params: FsmParams) -> Result<Self, ParamsError> {
        params.validate()?;
        Ok(Self {
            params,
            state: NavState::Idle,
            previous: NavState::Idle,
            cause: Cause::Start,
            since_ns: 0,
            mission_id: None,
            gave_up: false,
            last: None,
            clear: None,
            found_since_ns: None,
            mission_since_ns: 0,
            stalls: 0,
            approach: false,
            stall_at: None,
            recoveries: 0,
            recover_from: None,
            wedged_since_ns: None,
            turn_to: None,
            turned_at: None,
        })
    }

    /// The parameters in force.
    pub fn params(&self) -> &FsmParams {
        &self.params
    }

    /// The current state.
    pub fn state(&self) -> NavState {
        self.state
    }

    /// Why the machine is in its current state.
    pub fn cause(&self) -> Cause {
        self.cause
    }

    /// Advances the machine by one input: at most one transition, then the command for the
    /// state it is in.
    pub fn step(&mut self, input: &FsmInput) -> FsmOutput {
        if let Err(e) = self.check(input) {
            return self.output(None, Command::Hold, Some(e));
        }
        let now = input.stamp_ns;
        let position = input.pose.position();
        let moved_m = self.last.map_or(0.0, |(_, p)| p.dist(position));
        self.last = Some((now, position));
        self.track_clear(input, moved_m);

        let transition = self.decide(input).map(|(to, cause)| {
            self.count_stall(to, cause, position);
            self.approach |= matches!(cause, Cause::ShortOfGoal { .. });
            self.enter(to, cause, now)
        });
        if self.state == NavState::Recover && self.recover_from.is_none() {
            self.recover_from = Some(position);
        }
        if let Some(Transition {
            cause: Cause::TurnFirst { .. },
            ..
        }) = transition
        {
            self.turned_at = Some(position);
        }
        let command = match (self.state, input.mission) {
            (NavState::Rotate, Some(m)) => Command::Rotate(self.rotate_cmd(m, input.pose)),
            (NavState::Move, _) => Command::Track(Reference::CorridorCentre),
            (NavState::Avoid, _) => Command::Track(Reference::PlannerPath),
            (NavState::Recover, _) => Command::Track(Reference::BackOut),
            _ => Command::Hold,
        };
        self.output(transition, command, None)
    }

    fn check(&self, input: &FsmInput) -> Result<(), InputError> {
        let p = input.pose;
        if !(p.x.is_finite() && p.y.is_finite() && p.yaw.is_finite()) {
            return Err(InputError::NonFinitePose(p));
        }
        match self.last {
            Some((last_ns, _)) if input.stamp_ns < last_ns => Err(InputError::TimeWentBack {
                last_ns,
                got_ns: input.stamp_ns,
            }),
            _ => Ok(()),
        }
    }

    fn output(
        &self,
        transition: Option<Transition>,
        command: Command,
        input_error: Option<InputError>,
    ) -> FsmOutput {
        FsmOutput {
            state: self.state,
            previous: self.previous,
            transition,
            cause: self.cause,
            since_ns: self.since_ns,
            mission_id: self.mission_id,
            gave_up: self.gave_up,
            command,
            run_planner: matches!(self.state, NavState::Avoid | NavState::Recover)
                || (self.state == NavState::Stop && !self.gave_up),
            input_error,
        }
    }

    fn enter(&mut self, to: NavState, cause: Cause, now: u64) -> Transition {
        let t = Transition {
            from: self.state,
            to,
            cause,
            at_ns: now,
        };
        self.previous = self.state;
        self.state = to;
        self.cause = cause;
        self.since_ns = now;
        self.gave_up = matches!(cause, Cause::GaveUp { .. });
        self.clear = None;
        self.found_since_ns = None;
        self.wedged_since_ns = None;
        self.turn_to = match cause {
            Cause::TurnFirst { target_yaw_rad, .. } => Some(target_yaw_rad),
            _ => None,
        };
        if t.from == NavState::Recover && to != NavState::Recover {
            // A fresh start from where the back-out ended.
            self.recover_from = None;
            self.stalls = 0;
            self.stall_at = None;
            self.turned_at = None;
        }
        t
    }

    /// Counts a safety stop towards being stuck: one more in a row if it is within
    /// [`FsmParams::stall_radius_m`] of the first of the row, else the first of a new row.
    fn count_stall(&mut self, to: NavState, cause: Cause, at: Point2) {
        if to != NavState::Stop || cause != Cause::SafetyStop {
            return;
        }
        match self.stall_at {
            Some(first) if first.dist(at) <= self.params.stall_radius_m => self.stalls += 1,
            _ => {
                self.stalls = 1;
                self.stall_at = Some(at);
            }
        }
    }

    /// Extends or breaks the clear streak with this input's measure.
    fn track_clear(&mut self, input: &FsmInput, moved_m: f64) {
        if !input.ahead.clear_within(self.params.clear_look_ahead_m) {
            self.clear = None;
            return;
        }
        match &mut self.clear {
            Some(s) => s.travelled_m += moved_m,
            None => {
                self.clear = Some(Streak {
                    since_ns: input.stamp_ns,
                    travelled_m: 0.0,
                })
            }
        }
    }

    /// The cause to leave for Move, once the clear streak is long enough.
    fn clear_held(&self, now: u64) -> Option<Cause> {
        let s = self.clear?;
        let held_s = secs(s.since_ns, now);
        if held_s >= self.params.clear_hold_s {
            Some(Cause::ClearFor { held_s })
        } else if s.travelled_m >= self.params.clear_hold_m {
            Some(Cause::ClearOver {
                held_m: s.travelled_m,
            })
        } else {
            None
        }
    }

    /// A status from a message stamped after the current state was entered.
    fn fresh<T: Copy>(&self, report: Option<Stamped<T>>) -> Option<Stamped<T>> {
        report.filter(|r| r.stamp_ns > self.since_ns)
    }

    fn safety_stop(&self, input: &FsmInput) -> bool {
        self.fresh(input.drive)
            .is_some_and(|d| d.value == DriveStatus::SafetyStop)
    }

    fn at_goal(&self, mission: &Mission, input: &FsmInput) -> Option<f64> {
        let d = input.pose.position().dist(mission.goal);
        let slow = self
            .params
            .arrival_max_speed_mps
            .is_none_or(|v| input.speed_mps.abs() <= v);
        (d <= self.goal_tolerance(mission) && slow).then_some(d)
    }

    /// The arrival tolerance: the mission's if it asks for one (docking at a station), else the
    /// parameter's.
    fn goal_tolerance(&self, mission: &Mission) -> f64 {
        if mission.goal_tolerance_m > 0.0 {
            mission.goal_tolerance_m
        } else {
            self.params.goal_tolerance_m
        }
    }

    fn heading_error(mission: &Mission, pose: Pose2) -> (f64, f64) {
        let target = corridor::desired_heading(mission, pose.position()).unwrap_or(pose.yaw);
        (target, wrap_angle(target - pose.yaw))
    }

    /// The heading Rotate turns to and the error to it: the planner's path's in a turn towards
    /// it, else the corridor's.
    fn rotate_error(&self, mission: &Mission, pose: Pose2) -> (f64, f64) {
        match self.turn_to {
            Some(t) => (t, wrap_angle(t - pose.yaw)),
            None => Self::heading_error(mission, pose),
        }
    }

    /// Rotate towards the fresh plan's path, if it asks for a turn in place
    /// ([`FsmInput::turn_first`]), the forklift stands, it is more than
    /// [`FsmParams::aligned_within_rad`] off, and it has not turned towards a path here before
    /// (within [`FsmParams::stall_radius_m`]).
    fn turn_towards_path(&self, input: &FsmInput) -> Option<(NavState, Cause)> {
        let p = &self.params;
        let target = input.turn_first.filter(|_| p.turn_first)?;
        self.fresh(input.plan)?;
        let here = input.pose.position();
        let e = wrap_angle(target - input.pose.yaw);
        let again = self
            .turned_at
            .is_some_and(|at| at.dist(here) <= p.stall_radius_m);
        (input.speed_mps.abs() < STANDING_MPS && e.abs() > p.aligned_within_rad && !again)
            .then_some((
                NavState::Rotate,
                Cause::TurnFirst {
                    target_yaw_rad: target,
                    heading_error_rad: e,
                },
            ))
    }

    fn rotate_cmd(&self, mission: &Mission, pose: Pose2) -> RotateCmd {
        let p = &self.params;
        let (target, e) = self.rotate_error(mission, pose);
        let mut omega = (p.rotate_gain_per_s * e).clamp(-p.rotate_max_rps, p.rotate_max_rps);
        if omega.abs() < p.rotate_min_rps {
            omega = p.rotate_min_rps.copysign(e);
        }
        RotateCmd {
            omega_rps: omega,
            target_yaw_rad: target,
            heading_error_rad: e,
        }
    }

    /// The transition this input calls for, if any.
    fn decide(&mut self, input: &FsmInput) -> Option<(NavState, Cause)> {
        let working = input
            .forks
            .filter(|f| {
                secs(f.stamp_ns, input.stamp_ns) <= self.params.forks_hold_s
                    && (f.stamp_ns > self.mission_since_ns || self.mission_id.is_none())
            })
            .map(|f| f.value);
        let new_mission = input.mission.is_some_and(|m| self.mission_id != Some(m.id));
        if self.state == NavState::Forks {
            if working.is_some() && !new_mission {
                return None;
            }
            let lift = match self.cause {
                Cause::ForksWorking { lift } => lift,
                _ => false,
            };
            return Some(match input.mission {
                Some(m) if new_mission => self.start(m, input),
                Some(m) => self.resume(m, input, Cause::ForksDone { lift }),
                None => (NavState::Idle, Cause::ForksDone { lift }),
            });
        }
        if let Some(lift) = working
            && !new_mission
        {
            return Some((NavState::Forks, Cause::ForksWorking { lift }));
        }
        let Some(mission) = input.mission else {
            let id = self.mission_id?;
            if matches!(self.state, NavState::Idle | NavState::Arrived) {
                return None;
            }
            self.mission_id = None;
            return Some((NavState::Idle, Cause::MissionWithdrawn { id }));
        };
        if self.mission_id != Some(mission.id) {
            return Some(self.start(mission, input));
        }
        let active = match self.state {
            NavState::Idle | NavState::Arrived | NavState::Forks => false,
            NavState::Stop => !self.gave_up,
            NavState::Rotate | NavState::Move | NavState::Avoid | NavState::Recover => true,
        };
        if !active {
            return None;
        }
        // Without a valid pose nothing below can be decided: hold in Stop, and say why.
        let held_lost =
            self.state == NavState::Stop && matches!(self.cause, Cause::LocalizationLost { .. });
        match input.localization.map(|l| l.value) {
            Some(l) if l.lost => {
                return (!held_lost).then_some((
                    NavState::Stop,
                    Cause::LocalizationLost {
                        quality: l.quality,
                        poor_for_s: l.poor_for_s,
                    },
                ));
            }
            Some(l) if held_lost => {
                let cause = Cause::LocalizationRegained { quality: l.quality };
                return Some(self.resume(mission, input, cause));
            }
            _ => {}
        }
        if let Some(distance_m) = self.at_goal(mission, input) {
            return Some((NavState::Arrived, Cause::GoalReached { distance_m }));
        }
        match self.state {
            NavState::Rotate => self.rotating(mission, input),
            NavState::Move => self.moving(mission, input),
            NavState::Avoid => self.avoiding(mission, input),
            NavState::Stop => self.stopped(input),
            NavState::Recover => self.recovering(input),
            NavState::Idle | NavState::Arrived | NavState::Forks => None,
        }
    }

    fn start(&mut self, mission: &Mission, input: &FsmInput) -> (NavState, Cause) {
        let id = mission.id;
        self.mission_id = Some(id);
        self.mission_since_ns = input.stamp_ns;
        self.approach = false;
        self.recoveries = 0;
        self.stalls = 0;
        self.stall_at = None;
        if let Err(reason) = corridor::validate(mission) {
            return (NavState::Idle, Cause::MissionRejected { id, reason });
        }
        if let Some(distance_m) = self.at_goal(mission, input) {
            return (NavState::Arrived, Cause::GoalReached { distance_m });
        }
        let (_, e) = Self::heading_error(mission, input.pose);
        let to = if e.abs() > self.params.rotate_above_rad {
            NavState::Rotate
        } else {
            NavState::Move
        };
        (
            to,
            Cause::MissionReceived {
                id,
                heading_error_rad: e,
            },
        )
    }

    /// After the forks: Arrived at the goal, else Rotate or Move as the heading calls for.
    fn resume(&self, mission: &Mission, input: &FsmInput, cause: Cause) -> (NavState, Cause) {
        if self.at_goal(mission, input).is_some() {
            return (NavState::Arrived, cause);
        }
        let (_, e) = Self::heading_error(mission, input.pose);
        let to = if e.abs() > self.params.rotate_above_rad {
            NavState::Rotate
        } else {
            NavState::Move
        };
        (to, cause)
    }

    fn rotating(&self, mission: &Mission, input: &FsmInput) -> Option<(NavState, Cause)> {
        let (_, e) = self.rotate_error(mission, input.pose);
        if self.turn_to.is_some() {
            let waited_s = secs(self.since_ns, input.stamp_ns);
            return if self.safety_stop(input) {
                Some((NavState::Stop, Cause::SafetyStop))
            } else if e.abs() <= self.params.aligned_within_rad {
                Some((
                    NavState::Avoid,
                    Cause::FacingPath {
                        heading_error_rad: e,
                    },
                ))
            } else if waited_s >= self.params.turn_timeout_s {
                Some((NavState::Stop, Cause::TurnTimedOut { waited_s }))
            } else {
                None
            };
        }
        (e.abs() <= self.params.aligned_within_rad).then_some((
            NavState::Move,
            Cause::Aligned {
                heading_error_rad: e,
            },
        ))
    }

    fn moving(&self, mission: &Mission, input: &FsmInput) -> Option<(NavState, Cause)> {
        if self.safety_stop(input) {
            return Some((NavState::Stop, Cause::SafetyStop));
        }
        if let Some(short) = self.short_of_goal(mission, input) {
            return Some((NavState::Stop, short));
        }
        let d = input.ahead.blocked_within(self.params.look_ahead_m)?;
        Some((NavState::Avoid, Cause::ObstacleAhead { distance_m: d }))
    }

    /// The tracker at the end of its reference (it reports Idle there) with the robot standing,
    /// not at the goal (`decide` tried that first): nothing more would come of it.
    fn short_of_goal(&self, mission: &Mission, input: &FsmInput) -> Option<Cause> {
        let ended = self
            .fresh(input.drive)
            .is_some_and(|d| d.value == DriveStatus::Idle);
        (ended && input.speed_mps.abs() < STANDING_MPS).then(|| Cause::ShortOfGoal {
            planner_path: self.state == NavState::Avoid,
            distance_m: input.pose.position().dist(mission.goal),
            tolerance_m: self.goal_tolerance(mission),
        })
    }

    fn avoiding(&self, mission: &Mission, input: &FsmInput) -> Option<(NavState, Cause)> {
        let now = input.stamp_ns;
        if self.safety_stop(input) {
            return Some((NavState::Stop, Cause::SafetyStop));
        }
        let plan = self.fresh(input.plan);
        if let Some(p) = plan
            && matches!(p.value, PlanStatus::NoPath | PlanStatus::StartBlocked)
        {
            return Some((NavState::Stop, Cause::PlannerFailed { status: p.value }));
        }
        // At the end of a path to the goal itself (not of one to a sub-target short of a
        // blockage, where standing is waiting) and still not there.
        if plan.is_some_and(|p| p.value == PlanStatus::Found)
            && let Some(short) = self.short_of_goal(mission, input)
        {
            return Some((NavState::Stop, short));
        }
        if let Some(turn) = self.turn_towards_path(input) {
            return Some(turn);
        }
        let heard_ns = plan.map_or(self.since_ns, |p| p.stamp_ns.max(self.since_ns));
        let waited_s = secs(heard_ns, now);
        if waited_s >= self.params.plan_timeout_s {
            return Some((NavState::Stop, Cause::PlannerSilent { waited_s }));
        }
        if self.approach {
            return None;
        }
        self.clear_held(now).map(|cause| (NavState::Move, cause))
    }

    fn stopped(&mut self, input: &FsmInput) -> Option<(NavState, Cause)> {
        let now = input.stamp_ns;
        let waited_s = secs(self.since_ns, now);
        if self.params.give_up_after_s.is_some_and(|g| waited_s >= g) {
            return Some((NavState::Stop, Cause::GaveUp { waited_s }));
        }
        if !self.approach
            && let Some(cause) = self.clear_held(now)
        {
            return Some((NavState::Move, cause));
        }
        let p = &self.params;
        // Once every back-out is used, being stuck is said once per stop, and waited out.
        let standing =
            input.speed_mps.abs() < STANDING_MPS && !matches!(self.cause, Cause::StillStuck { .. });
        if standing && matches!(self.cause, Cause::ShortOfGoal { .. }) {
            return Some(self.back_out(Cause::RunUp {
                attempt: self.recoveries + 1,
            }));
        }
        if self.stalls >= p.recover_after_stalls && standing {
            let stalls = self.stalls;
            return Some(self.back_out(Cause::Stuck {
                stalls,
                attempt: self.recoveries + 1,
            }));
        }
        let plan = self.fresh(input.plan)?;
        if plan.value == PlanStatus::StartBlocked {
            let since = *self.wedged_since_ns.get_or_insert(plan.stamp_ns);
            let waited_s = secs(since, now);
            if waited_s >= p.recover_after_s && standing {
                return Some(self.back_out(Cause::Wedged {
                    waited_s,
                    attempt: self.recoveries + 1,
                }));
            }
        } else {
            self.wedged_since_ns = None;
        }
        match plan.value {
            PlanStatus::Found | PlanStatus::SubTarget => {
                let since = *self.found_since_ns.get_or_insert(now);
                let held_s = secs(since, now);
                if held_s < self.params.resume_hold_s {
                    return None;
                }
                Some(self.turn_towards_path(input).unwrap_or((
                    NavState::Avoid,
                    Cause::PathFound {
                        status: plan.value,
                        held_s,
                    },
                )))
            }
            PlanStatus::NoPath | PlanStatus::StartBlocked => {
                self.found_since_ns = None;
                None
            }
            PlanStatus::Idle => None,
        }
    }

    /// Recover for `cause` if a back-out is left, else stay stopped and say so.
    fn back_out(&mut self, cause: Cause) -> (NavState, Cause) {
        if self.recoveries >= self.params.max_recoveries {
            return (
                NavState::Stop,
                Cause::StillStuck {
                    attempts: self.recoveries,
                },
            );
        }
        self.recoveries += 1;
        (NavState::Recover, cause)
    }

    /// Recover: back out until the tracker reaches the end of the back-out path, or it
    /// safety-stops, or the planner has no path to back along, or it takes too long; then Stop,
    /// and the planner is asked again from there.
    fn recovering(&self, input: &FsmInput) -> Option<(NavState, Cause)> {
        let outcome = if self.safety_stop(input) {
            Backout::Blocked
        } else if self
            .fresh(input.plan)
            .is_some_and(|p| matches!(p.value, PlanStatus::NoPath | PlanStatus::StartBlocked))
        {
            Backout::NoWayBack
        } else if self
            .fresh(input.drive)
            .is_some_and(|d| d.value == DriveStatus::Idle)
        {
            Backout::Done
        } else if secs(self.since_ns, input.stamp_ns) >= self.params.recover_timeout_s {
            Backout::TimedOut
        } else {
            return None;
        };
        let backed_m = self
            .recover_from
            .map_or(0.0, |from| from.dist(input.pose.position()));
        Some((
            NavState::Stop,
            Cause::BackedOut {
                attempt: self.recoveries,
                backed_m,
                outcome,
            },
        ))
    }

    /// Back-outs of the current mission so far.
    pub fn recoveries(&self) -> u32 {
        self.recoveries
    }
}
