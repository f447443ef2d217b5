//! The world: corridor, walls, boxes and the forklift, stepped by the caller in lockstep.

use msgs::{Frame, Header, LaserScan, NavState, Odometry, Point2, Pose2, Twist2};

use crate::corridor::CorridorGeometry;
use crate::geom::{Rect, Segment};
use crate::lidar::Lidar;
use crate::metrics::{
    Metrics, MotionStep, Report, ReportRecovery, ReportState, StateChange, WatchdogStop,
};
use crate::noise::Gaussian;
use crate::robot::{Drive, WheelOdometry, unicycle};
use crate::scenario::{Expect, Scenario};
use crate::trace::{Trace, TraceSample};

/// The control point must stop within this distance of the goal, m.
pub const GOAL_TOLERANCE_M: f64 = 0.3;
/// Below this speed the forklift counts as stopped, m/s.
pub const STOPPED_SPEED_MPS: f64 = 0.01;
/// Below this yaw rate the forklift counts as stopped, rad/s.
pub const STOPPED_YAW_RATE_RPS: f64 = 0.01;
/// Longest integration sub-step, s: a [`World::step`] is cut into sub-steps no longer than this.
pub const SUBSTEP_S: f64 = 0.001;
/// Default time between trace samples, s.
pub const DEFAULT_TRACE_INTERVAL_S: f64 = 0.05;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// The control point stopped within [`GOAL_TOLERANCE_M`] of the goal before the time limit.
    GoalReached {
        /// When, s.
        t_s: f64,
    },
    /// The time limit passed first.
    TimeLimit {
        /// The limit, s.
        t_s: f64,
    },
}

/// The simulated world. Feed it commands with [`World::step`]; read its sensors with
/// [`World::fill_scan`] (when [`World::scan_due`]), [`World::odometry`] and
/// [`World::localization`]; tell it the FSM's state with [`World::set_nav_state`]; judge the run
/// with [`World::finished`] and [`World::report`].
#[derive(Debug, Clone)]
pub struct World {
    scenario: Scenario,
    corridor: CorridorGeometry,
    walls: Vec<Segment>,
    static_rects: Vec<Rect>,
    /// Segments the lidar sees that never move: walls and static boxes.
    static_segments: Vec<Segment>,
    /// Scratch: static and moving segments of the current scan.
    scan_segments: Vec<Segment>,
    time_ns: u64,
    limit_ns: u64,
    /// True pose (heading unwrapped).
    pose: Pose2,
    drive: Drive,
    odom: WheelOdometry,
    loc_rng: Gaussian,
    lidar: Lidar,
    scans_taken: u64,
    odom_seq: u64,
    loc_seq: u64,
    nav_state: NavState,
    metrics: Metrics,
    trace: Trace,
    next_trace_ns: u64,
    goal_reached_ns: Option<u64>,
    last_clearance_m: f64,
    last_lateral_m: f64,
    watchdog_stops: Vec<WatchdogStop>,
    /// The back-outs so far, and where the open one started (ground truth).
    recoveries: Vec<ReportRecovery>,
    recover_from: Option<Point2>,
    /// The safety layer's counts of stops and caps, as it last reported them.
    safety: (u64, u64),
    forks: Forks,
    /// The other forklifts' footprints (a world shared by a fleet): seen and collided with.
    others: Vec<Rect>,
    /// The true pose at each of the last steps' times, to judge estimates stamped then.
    truths: std::collections::VecDeque<(u64, Pose2)>,
    /// A localization node's poses against the truth: (position m, heading rad).
    estimate_errors: Vec<(f64, f64)>,
}

/// Steps of truth kept for [`World::note_estimate`]: an estimate older than this is not judged.
const TRUTHS_KEPT: usize = 64;

/// The forks and their load: lifting at a pick station's dock pose takes the bin there; lowering
/// at a drop station's sets it down; lowering anywhere else sets it down there (misplaced).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Forks {
    lifted: bool,
    loaded: bool,
    pickups: u32,
    deliveries: u32,
    misplaced: u32,
}

/// Docked: the control point within this of a station's pose, m…
pub const DOCK_TOLERANCE_M: f64 = 0.10;
/// … its heading within this, rad, and the forklift standing still.
pub const DOCK_TOLERANCE_RAD: f64 = 0.15;

fn to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9).round() as u64
    } else {
        0
    }
}

impl World {
    /// What of the world never moves, as the lidar sees it: the walls and the static boxes'
    /// edges (a site map is drawn from these; the moving boxes are not on it).
    pub fn static_segments(&self) -> &[Segment] {
        &self.static_segments
    }

    /// The world of `scenario` at time 0, the forklift at rest at the start.
    pub fn new(scenario: &Scenario) -> World {
        let corridor = scenario.corridor.geometry();
        let walls = if scenario.walls {
            corridor.wall_segments()
        } else {
            Vec::new()
        };
        let static_rects: Vec<Rect> = scenario
            .obstacles
            .iter()
            .filter(|o| !o.is_dynamic())
            .map(|o| o.rect_at(0.0))
            .collect();
        let mut static_segments = walls.clone();
        static_segments.extend(static_rects.iter().flat_map(|r| r.edges()));
        let start = scenario.start;
        let mut w = World {
            scenario: scenario.clone(),
            corridor,
            walls,
            static_rects,
            scan_segments: Vec::with_capacity(static_segments.len() + 4 * scenario.obstacles.len()),
            static_segments,
            time_ns: 0,
            limit_ns: to_ns(scenario.time_limit_s),
            pose: start,
            drive: Drive::new(scenario.robot),
            odom: WheelOdometry::new(start, scenario.odometry, scenario.robot.track_m),
            loc_rng: Gaussian::new(scenario.localization.seed),
            lidar: Lidar::new(&scenario.lidar),
            scans_taken: 0,
            odom_seq: 0,
            loc_seq: 0,
            nav_state: NavState::Idle,
            metrics: Metrics::default(),
            trace: Trace::new(DEFAULT_TRACE_INTERVAL_S),
            next_trace_ns: 0,
            goal_reached_ns: None,
            last_clearance_m: f64::INFINITY,
            last_lateral_m: 0.0,
            watchdog_stops: Vec::new(),
            recoveries: Vec::new(),
            recover_from: None,
            safety: (0, 0),
            truths: std::collections::VecDeque::with_capacity(TRUTHS_KEPT),
            estimate_errors: Vec::new(),
            forks: Forks {
                lifted: scenario.robot.loaded,
                loaded: scenario.robot.loaded,
                ..Forks::default()
            },
            others: Vec::new(),
        };
        w.measure_pose(false);
        w.check_goal();
        w.record_trace();
        w
    }

    /// Samples the trace every `interval_s` of sim time from now on (0: every step).
    pub fn set_trace_interval(&mut self, interval_s: f64) {
        self.trace.interval_s = interval_s.max(0.0);
        self.next_trace_ns = self.time_ns;
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The corridor's geometry.
    pub fn corridor(&self) -> &CorridorGeometry {
        &self.corridor
    }

    /// Sim time, s.
    pub fn time_s(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// The truck's emergency-stop circuit now, as the scenario scripts it: (engaged, reset button
    /// pressed); never engaged without a script.
    pub fn emergency_stop(&self) -> (bool, bool) {
        self.scenario
            .emergency_stop
            .as_ref()
            .map_or((false, false), |e| e.at(self.time_s()))
    }

    /// Sim time, ns: the stamp of every message the world gives.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// Advances the world by `dt_s` (cut into sub-steps of at most [`SUBSTEP_S`]) with the drive
    /// commanded `cmd` throughout (non-finite components command zero), then measures the
    /// footprint: one call is one step of the step-counted metrics. A non-positive `dt_s` does
    /// nothing.
    pub fn step(&mut self, dt_s: f64, cmd: Twist2) {
        let dt_ns = to_ns(dt_s);
        if dt_ns == 0 {
            return;
        }
        // The emergency stop cuts the drive, whatever it is told: it brakes to standstill.
        let cmd = if self.emergency_stop().0 {
            Twist2::default()
        } else {
            cmd
        };
        let n = dt_ns.div_ceil(to_ns(SUBSTEP_S)).max(1);
        let h = dt_ns as f64 * 1e-9 / n as f64;
        let (mass, inertia) = (
            self.scenario.robot.mass_kg,
            self.scenario.robot.inertia_kgm2,
        );
        let in_avoid = self.nav_state == NavState::Avoid;
        self.odom.draw();
        for _ in 0..n {
            let (v0, omega0) = (self.drive.v, self.drive.omega);
            self.drive.advance(cmd, h);
            let (v1, omega1) = (self.drive.v, self.drive.omega);
            let (v, omega) = ((v0 + v1) / 2.0, (omega0 + omega1) / 2.0);
            self.pose = unicycle(self.pose, v, omega, h);
            self.odom.integrate(v, omega, h);
            self.metrics.add_motion(
                MotionStep {
                    v0,
                    v1,
                    omega0,
                    omega1,
                    dt_s: h,
                },
                mass,
                inertia,
                in_avoid,
            );
        }
        self.time_ns += dt_ns;
        if self.truths.len() == TRUTHS_KEPT {
            self.truths.pop_front();
        }
        self.truths.push_back((self.time_ns, self.pose));
        if let Some(w) = self.watchdog_stops.last_mut()
            && w.resumed_s.is_none()
            && w.standstill_s.is_none()
            && self.drive.v.abs() <= STOPPED_SPEED_MPS
            && self.drive.omega.abs() <= STOPPED_YAW_RATE_RPS
        {
            w.standstill_s = Some(self.time_ns as f64 * 1e-9);
        }
        self.measure_pose(true);
        self.check_goal();
        self.record_trace();
    }

    /// Tells the world that the bridge's watchdog zeroed the drive now: the last fresh command was
    /// stamped `last_command_ns`. Opens a [`WatchdogStop`] unless one is open.
    pub fn watchdog_tripped(&mut self, last_command_ns: u64) {
        if self
            .watchdog_stops
            .last()
            .is_some_and(|w| w.resumed_s.is_none())
        {
            return;
        }
        let now = self.time_ns as f64 * 1e-9;
        self.watchdog_stops.push(WatchdogStop {
            last_command_s: last_command_ns as f64 * 1e-9,
            tripped_s: now,
            speed_at_trip_mps: self.drive.v,
            standstill_s: self.stopped().then_some(now),
            resumed_s: None,
            speed_at_resume_mps: None,
        });
    }

    /// Tells the world that the bridge applies a fresh command: closes an open [`WatchdogStop`].
    pub fn command_fresh(&mut self) {
        if let Some(w) = self.watchdog_stops.last_mut()
            && w.resumed_s.is_none()
        {
            w.resumed_s = Some(self.time_ns as f64 * 1e-9);
            w.speed_at_resume_mps = Some(self.drive.v);
        }
    }

    /// Tells the world what the safety layer reported: its counts of stops and caps so far.
    pub fn set_safety_counts(&mut self, stops: u64, caps: u64) {
        self.safety = (stops, caps);
    }

    /// A localization node's estimate of the pose at `stamp_ns`: judged against the truth at
    /// that time (one of the last steps'; an estimate of another time is not judged).
    pub fn note_estimate(&mut self, stamp_ns: u64, estimate: Pose2) {
        let truth = if stamp_ns == self.time_ns {
            Some(self.pose)
        } else {
            self.truths
                .iter()
                .find(|(t, _)| *t == stamp_ns)
                .map(|(_, p)| *p)
        };
        if let Some(t) = truth {
            self.estimate_errors.push((
                t.position().dist(estimate.position()),
                msgs::wrap_angle(estimate.yaw - t.yaw),
            ));
        }
    }

    /// Tells the world the FSM's current state and why it is in it (it only records them: time
    /// and distance in Avoid, the list of transitions, the colours of the trace).
    pub fn set_nav_state(&mut self, state: NavState, cause: &str) {
        let was = self.nav_state;
        let here = self.pose.position();
        if state == NavState::Recover && was != NavState::Recover {
            self.recoveries.push(ReportRecovery {
                started_s: self.time_s(),
                why: cause.to_string(),
                ended_s: None,
                backed_m: None,
                outcome: String::new(),
            });
            self.recover_from = Some(here);
        } else if was == NavState::Recover
            && state != NavState::Recover
            && let (Some(r), Some(from)) = (self.recoveries.last_mut(), self.recover_from.take())
        {
            r.ended_s = Some(self.time_ns as f64 * 1e-9);
            r.backed_m = Some(from.dist(here));
            r.outcome = cause.to_string();
        }
        if self.metrics.states.last().map(|s| s.state) != Some(state) {
            self.metrics.states.push(StateChange {
                t_s: self.time_s(),
                state,
                cause: cause.to_string(),
            });
        }
        self.nav_state = state;
    }

    /// The FSM state last reported.
    pub fn nav_state(&self) -> NavState {
        self.nav_state
    }

    /// Records a planner path (map frame) at the current time, for the picture.
    pub fn push_path(&mut self, points: &[Point2]) {
        let t = self.time_s();
        self.trace.push_path(t, points);
    }

    /// Whether a scan is due: the lidar turns at its rate from time 0.
    pub fn scan_due(&self) -> bool {
        self.time_ns >= self.scan_time_ns(self.scans_taken)
    }

    fn scan_time_ns(&self, k: u64) -> u64 {
        (k as f64 * 1e9 / self.scenario.lidar.rate_hz).round() as u64
    }

    /// Takes a scan now (from the true pose; the world does not move during it) into `scan`, and
    /// schedules the next one. Build `scan` once with [`msgs::zeroed_box`] and reuse it.
    pub fn fill_scan(&mut self, scan: &mut LaserScan) {
        let t = self.time_s();
        self.scan_segments.clear();
        self.scan_segments.extend_from_slice(&self.static_segments);
        for o in self.scenario.obstacles.iter().filter(|o| o.is_dynamic()) {
            self.scan_segments.extend(o.rect_at(t).edges());
        }
        for r in &self.others {
            self.scan_segments.extend(r.edges());
        }
        self.lidar
            .scan(self.truth(), &self.scan_segments, self.time_ns, scan);
        // The next scan is the first one scheduled after now.
        self.scans_taken += 1;
        while self.scan_time_ns(self.scans_taken) <= self.time_ns {
            self.scans_taken += 1;
        }
    }

    /// Wheel odometry in [`Frame::Odom`]: the odometry frame coincides with the map at the start,
    /// then drifts. The twist is the one the encoders measured. Each call is one message: its
    /// sequence number counts the calls.
    pub fn odometry(&mut self) -> Odometry {
        let p = self.odom.pose;
        let msg = Odometry {
            header: Header::new(self.time_ns, self.odom_seq, Frame::Odom),
            pose: Pose2::new(p.x, p.y, msgs::wrap_angle(p.yaw)),
            twist: self.odom.twist,
        };
        self.odom_seq += 1;
        msg
    }

    /// Localization in [`Frame::Map`], as a SLAM system gives it: the true pose plus white
    /// Gaussian noise ([`crate::LocalizationNoise`]), drawn afresh at each call (one message,
    /// numbered by the calls); the twist is the encoders'.
    pub fn localization(&mut self) -> Odometry {
        let n = self.scenario.localization;
        let t = self.truth();
        let pose = Pose2::new(
            t.x + n.std_m * self.loc_rng.sample(),
            t.y + n.std_m * self.loc_rng.sample(),
            msgs::wrap_angle(t.yaw + n.std_rad * self.loc_rng.sample()),
        );
        let msg = Odometry {
            header: Header::new(self.time_ns, self.loc_seq, Frame::Map),
            pose,
            twist: self.odom.twist,
        };
        self.loc_seq += 1;
        msg
    }

    /// The true pose of the control point (heading wrapped).
    pub fn truth(&self) -> Pose2 {
        Pose2::new(self.pose.x, self.pose.y, msgs::wrap_angle(self.pose.yaw))
    }

    /// The true velocity.
    pub fn truth_twist(&self) -> Twist2 {
        Twist2 {
            v: self.drive.v,
            omega: self.drive.omega,
        }
    }

    /// The footprint now.
    pub fn footprint(&self) -> Rect {
        let r = &self.scenario.robot;
        if self.forks.loaded && !r.loaded {
            // The bin on the forks: the loaded footprint.
            return Rect::footprint(
                self.pose,
                r.front_m,
                r.rear_m.max(forklift::Footprint::LOADED.rear_m),
                r.width_m.max(forklift::Footprint::LOADED.width_m),
            );
        }
        r.footprint(self.pose)
    }

    /// Lifts (`true`) or lowers the forks. Lifted at a pick station's dock pose
    /// ([`DOCK_TOLERANCE_M`], [`DOCK_TOLERANCE_RAD`], standing still) with nothing on them,
    /// they take the bin there; lowered with a bin at a drop station's dock pose, they set it
    /// down there (a delivery); lowered with a bin anywhere else, they set it down where the
    /// forklift is (misplaced).
    pub fn set_forks(&mut self, lift: bool) {
        if lift == self.forks.lifted {
            return;
        }
        self.forks.lifted = lift;
        let kind = if lift {
            roadmap::StationKind::Pick
        } else {
            roadmap::StationKind::Drop
        };
        let docked = self.stopped()
            && self.scenario.stations.iter().any(|st| {
                st.kind == kind
                    && st.pose.position().dist(self.pose.position()) <= DOCK_TOLERANCE_M
                    && msgs::wrap_angle(st.pose.yaw - self.pose.yaw).abs() <= DOCK_TOLERANCE_RAD
            });
        match (lift, self.forks.loaded) {
            (true, false) if docked => {
                self.forks.loaded = true;
                self.forks.pickups += 1;
            }
            (false, true) => {
                self.forks.loaded = false;
                if docked {
                    self.forks.deliveries += 1;
                } else {
                    self.forks.misplaced += 1;
                }
            }
            _ => {}
        }
    }

    /// The forks now: lifted, and whether a bin is on them.
    pub fn forks(&self) -> (bool, bool) {
        (self.forks.lifted, self.forks.loaded)
    }

    /// The other forklifts of a fleet sharing this world, as their footprints now: the lidar sees
    /// them and touching one is a collision (from the next step on).
    pub fn set_others(&mut self, footprints: &[Rect]) {
        self.others.clear();
        self.others.extend_from_slice(footprints);
    }

    /// The boxes at the current time.
    pub fn obstacle_rects(&self) -> Vec<Rect> {
        let t = self.time_s();
        self.scenario
            .obstacles
            .iter()
            .map(|o| o.rect_at(t))
            .collect()
    }

    /// The metrics so far.
    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }

    /// The trace so far.
    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// How the run ended, if it has: the goal reached and stopped, or the time limit.
    pub fn finished(&self) -> Option<Outcome> {
        if let Some(t) = self.goal_reached_ns {
            return Some(Outcome::GoalReached {
                t_s: t as f64 * 1e-9,
            });
        }
        (self.time_ns >= self.limit_ns).then_some(Outcome::TimeLimit {
            t_s: self.scenario.time_limit_s,
        })
    }

    fn stopped(&self) -> bool {
        self.drive.v.abs() <= STOPPED_SPEED_MPS && self.drive.omega.abs() <= STOPPED_YAW_RATE_RPS
    }

    fn goal_distance(&self) -> f64 {
        self.pose.position().dist(self.scenario.goal)
    }

    fn check_goal(&mut self) {
        if self.goal_reached_ns.is_none()
            && self.time_ns <= self.limit_ns
            && self.goal_distance() <= GOAL_TOLERANCE_M
            && self.stopped()
        {
            self.goal_reached_ns = Some(self.time_ns);
        }
    }

    /// Collision, corridor band, clearance, lateral error: once per step (`count`: a step, whose
    /// collision and band violation are counted; the start pose is measured but not counted).
    fn measure_pose(&mut self, count: bool) {
        let fp = self.footprint();
        let t = self.time_s();
        let r_fp = fp.circumradius();
        let mut collided = false;
        let mut clearance = f64::INFINITY;
        let dynamic = self
            .scenario
            .obstacles
            .iter()
            .filter(|o| o.is_dynamic())
            .map(|o| o.rect_at(t));
        let others = self.others.iter().copied();
        for r in self
            .static_rects
            .iter()
            .copied()
            .chain(dynamic)
            .chain(others)
        {
            // The centres' distance less both circumradii bounds the gap from below: when it is
            // positive the two cannot touch, and when it is no less than the best gap so far the
            // exact distance cannot improve it.
            let bound = r.centre.dist(fp.centre) - r.circumradius() - r_fp;
            if bound > 0.0 {
                if bound < clearance {
                    clearance = clearance.min(fp.dist_to_rect(&r));
                }
            } else if fp.intersects(&r) {
                collided = true;
                clearance = 0.0;
            } else if clearance > 0.0 {
                clearance = clearance.min(fp.dist_to_rect(&r));
            }
        }
        for w in &self.walls {
            let bound = w.dist_to_point(fp.centre) - r_fp;
            if bound > 0.0 {
                if bound < clearance {
                    clearance = clearance.min(fp.dist_to_segment(w));
                }
            } else if fp.intersects_segment(w) {
                collided = true;
                clearance = 0.0;
            } else if clearance > 0.0 {
                clearance = clearance.min(fp.dist_to_segment(w));
            }
        }
        if count && collided {
            self.metrics.collisions += 1;
        }
        if count && fp.corners().iter().any(|&c| !self.corridor.in_band(c)) {
            self.metrics.corridor_violations += 1;
        }
        self.metrics.min_clearance_m = self.metrics.min_clearance_m.min(clearance);
        let lateral = self.corridor.lateral_error(self.pose.position());
        self.metrics.max_lateral_error_m = self.metrics.max_lateral_error_m.max(lateral);
        self.last_clearance_m = clearance;
        self.last_lateral_m = lateral;
    }

    fn record_trace(&mut self) {
        if self.time_ns < self.next_trace_ns {
            return;
        }
        let odom = self.odom.pose;
        self.trace.push_sample(TraceSample {
            t_s: self.time_s(),
            pose: self.truth(),
            v_mps: self.drive.v,
            omega_rps: self.drive.omega,
            state: self.nav_state,
            odom: Pose2::new(odom.x, odom.y, msgs::wrap_angle(odom.yaw)),
            lateral_error_m: self.last_lateral_m,
            clearance_m: self.last_clearance_m,
        });
        let step = to_ns(self.trace.interval_s).max(1);
        self.next_trace_ns += step;
        if self.next_trace_ns <= self.time_ns {
            self.next_trace_ns = self.time_ns + step;
        }
    }

    /// The run's report so far; `wall_time_s` is the caller's measure of the run's duration.
    ///
    /// `success`, for a scenario that expects success: the goal reached (stopped within
    /// [`GOAL_TOLERANCE_M`], before the time limit) with no collision. For one that expects
    /// failure: the time limit reached with the forklift stopped, short of the goal, with no
    /// collision. `reason` says which, in words.
    pub fn report(&self, wall_time_s: f64) -> Report {
        let m = &self.metrics;
        let d = self.goal_distance();
        let hits = if m.collisions > 0 {
            format!(
                "; the footprint hit an obstacle or a wall in {} steps",
                m.collisions
            )
        } else {
            String::new()
        };
        let f = self.forks;
        let want = self.scenario.deliveries;
        let bins = if want > 0 || f.pickups > 0 {
            format!(
                "; {} of {want} bin(s) delivered{}",
                f.deliveries,
                if f.misplaced > 0 {
                    format!(", {} set down elsewhere", f.misplaced)
                } else {
                    String::new()
                }
            )
        } else {
            String::new()
        };
        let (success, reason) = match (self.scenario.expect, self.finished()) {
            (Expect::Success, Some(Outcome::GoalReached { t_s })) => (
                m.collisions == 0 && f.deliveries >= want && f.misplaced == 0,
                format!(
                    "reached the goal at {t_s:.2} s, stopped {:.3} m from it{hits}{bins}",
                    d
                ),
            ),
            (Expect::Success, Some(Outcome::TimeLimit { t_s })) => (
                false,
                format!("time limit of {t_s} s passed {d:.2} m from the goal{hits}"),
            ),
            (Expect::Failure, Some(Outcome::GoalReached { t_s })) => (
                false,
                format!(
                    "reached the goal at {t_s:.2} s, but this scenario expects the way to be closed{hits}"
                ),
            ),
            (Expect::Failure, Some(Outcome::TimeLimit { .. })) => {
                if !self.stopped() {
                    (
                        false,
                        format!(
                            "expected to end stopped, but still moving at {:.2} m/s{hits}",
                            self.drive.v
                        ),
                    )
                } else if m.collisions > 0 {
                    (false, format!("stopped {d:.2} m short of the goal{hits}"))
                } else {
                    (
                        true,
                        format!(
                            "stopped safely {d:.2} m short of the goal, with no collision, as expected"
                        ),
                    )
                }
            }
            (_, None) => (
                false,
                format!(
                    "not finished: {:.2} s of {} s, {d:.2} m from the goal{hits}",
                    self.time_s(),
                    self.scenario.time_limit_s
                ),
            ),
        };
        Report {
            scenario: self.scenario.name.clone(),
            success,
            reason,
            collisions: m.collisions,
            corridor_violations: m.corridor_violations,
            distance_m: m.distance_m,
            avoid_distance_m: m.avoid_distance_m,
            avoid_time_s: m.avoid_time_s,
            energy_j: m.energy_j,
            cumulative_yaw_rad: m.cumulative_yaw_rad,
            min_clearance_m: m.min_clearance_m.is_finite().then_some(m.min_clearance_m),
            max_lateral_error_m: m.max_lateral_error_m,
            sim_time_s: self.time_s(),
            wall_time_s,
            states: m
                .states
                .iter()
                .map(|s| ReportState {
                    t: s.t_s,
                    state: s.state.name().to_string(),
                    cause: s.cause.clone(),
                })
                .collect(),
            watchdog_stops: self.watchdog_stops.clone(),
            recoveries: self.recoveries.clone(),
            pickups: f.pickups,
            deliveries: f.deliveries,
            safety_stops: self.safety.0,
            safety_caps: self.safety.1,
            // A bridge on a world shared with other forklifts adds these.
            forklifts_seen: None,
            world_messages_refused: None,
            closest_forklift_m: None,
            localization: msgs::report::LocalizationError::of(&self.estimate_errors),
        }
    }
}
