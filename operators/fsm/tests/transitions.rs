//! Every transition of the FSM from scripted inputs, with the causes asserted.

use std::f64::consts::{FRAC_PI_2, PI};

use fsm::{
    Cause, Command, Fsm, FsmInput, FsmOutput, FsmParams, InputError, Localization, PathAhead,
    Reference, Stamped,
};
use msgs::{
    Corridor, Direction, DriveStatus, FixedVec, Frame, Mission, NavState, PlanStatus, Point2, Pose2,
};
use proptest::prelude::*;

const TICK_NS: u64 = 50_000_000; // 20 Hz

fn mission(id: u32, centre: &[Point2], goal: Point2) -> Box<Mission> {
    let mut m: Box<Mission> = msgs::zeroed_box();
    m.id = id;
    m.corridor = Corridor {
        centre: FixedVec::from_slice(centre).unwrap(),
        width_m: 3.0,
    };
    m.goal = goal;
    m.cruise_mps = 1.0;
    m
}

/// The corridor of the paper's experiments: 20 m along +x, goal at 19 m.
fn straight(id: u32) -> Box<Mission> {
    mission(
        id,
        &[Point2::new(0.0, 0.0), Point2::new(20.0, 0.0)],
        Point2::new(19.0, 0.0),
    )
}

/// A scripted world: the test sets the fields, `tick` advances time by one period and steps.
struct World {
    fsm: Fsm,
    now_ns: u64,
    pose: Pose2,
    speed_mps: f64,
    mission: Option<Box<Mission>>,
    ahead: PathAhead,
    plan: Option<Stamped<PlanStatus>>,
    /// The turn in place the planner's path asks for, sent with every plan.
    turn: Option<f64>,
    drive: Option<Stamped<DriveStatus>>,
    /// The mission source's fork command, repeated every tick while set.
    forks: Option<bool>,
    /// The latest fork command sent, as the operator keeps it.
    forks_sent: Option<Stamped<bool>>,
    /// The localization node's word, sent every tick while set.
    localization: Option<Localization>,
    /// What the simulated planner answers, every tick, while the FSM asks it to run.
    answer: Option<PlanStatus>,
    asked: bool,
    log: Vec<String>,
}

impl World {
    fn new(pose: Pose2) -> Self {
        Self::with(FsmParams::default(), pose)
    }

    fn with(params: FsmParams, pose: Pose2) -> Self {
        World {
            fsm: Fsm::new(params).unwrap(),
            now_ns: 0,
            pose,
            speed_mps: 0.0,
            mission: None,
            ahead: PathAhead::CLEAR,
            plan: None,
            turn: None,
            drive: None,
            forks: None,
            forks_sent: None,
            localization: None,
            answer: None,
            asked: false,
            log: Vec::new(),
        }
    }

    /// One period: time advances, the robot moves `speed_mps` along its heading, the FSM steps.
    fn tick(&mut self) -> FsmOutput {
        self.now_ns += TICK_NS;
        if let (true, Some(a)) = (self.asked, self.answer) {
            self.plan = Some(Stamped::new(a, self.now_ns));
        }
        if let Some(f) = self.forks {
            self.forks_sent = Some(Stamped::new(f, self.now_ns));
        }
        let d = self.speed_mps * TICK_NS as f64 * 1e-9;
        self.pose.x += d * self.pose.yaw.cos();
        self.pose.y += d * self.pose.yaw.sin();
        let input = FsmInput {
            stamp_ns: self.now_ns,
            pose: self.pose,
            speed_mps: self.speed_mps,
            mission: self.mission.as_deref(),
            ahead: self.ahead,
            plan: self.plan,
            turn_first: self.turn,
            drive: self.drive,
            forks: self.forks_sent,
            localization: self.localization.map(|l| Stamped::new(l, self.now_ns)),
        };
        let out = self.fsm.step(&input);
        self.asked = out.run_planner;
        if let Some(t) = out.transition {
            self.log.push(t.to_string());
        }
        out
    }

    /// Ticks until a transition happens (panics after `max` ticks) and returns that output.
    fn until_transition(&mut self, max: usize) -> FsmOutput {
        for _ in 0..max {
            let out = self.tick();
            if out.transition.is_some() {
                return out;
            }
        }
        panic!(
            "no transition within {max} ticks; state {:?}, log {:?}",
            self.fsm.state(),
            self.log
        );
    }

    /// Ticks `n` times and asserts that none of them makes a transition.
    fn quiet(&mut self, n: usize) -> FsmOutput {
        let mut out = None;
        for _ in 0..n {
            let o = self.tick();
            assert_eq!(
                o.transition, None,
                "unexpected transition; log {:?}",
                self.log
            );
            out = Some(o);
        }
        out.unwrap()
    }

    /// From the next tick on, the planner answers `s` whenever it is asked to run.
    fn plan(&mut self, s: PlanStatus) {
        self.answer = Some(s);
        self.plan = Some(Stamped::new(s, self.now_ns + TICK_NS));
    }

    /// A tracker status stamped now.
    fn drive(&mut self, s: DriveStatus) {
        self.drive = Some(Stamped::new(s, self.now_ns + TICK_NS));
    }

    /// Mission 1 on the straight corridor, robot aligned at its start: one tick to Move.
    fn moving() -> Self {
        let mut w = World::new(Pose2::new(0.5, 0.0, 0.0));
        w.mission = Some(straight(1));
        let out = w.tick();
        assert_eq!(out.state, NavState::Move);
        w.speed_mps = 1.0;
        w
    }

    /// With `params`: mission 1 on the straight corridor from standstill, one tick to Move, then
    /// an obstacle 1.8 m ahead: Avoid, the planner answering `found` whenever asked.
    fn avoiding_with(params: FsmParams) -> Self {
        let mut w = World::with(params, Pose2::new(0.5, 0.0, 0.0));
        w.mission = Some(straight(1));
        w.tick();
        w.ahead = PathAhead::ahead(1.8);
        assert_eq!(w.tick().state, NavState::Avoid);
        w.answer = Some(PlanStatus::Found);
        w
    }

    /// As `moving`, then an obstacle 1.8 m ahead: Avoid, with a path found.
    fn avoiding() -> Self {
        let mut w = World::moving();
        w.tick();
        w.ahead = PathAhead::ahead(1.8);
        let out = w.tick();
        assert_eq!(out.state, NavState::Avoid);
        w.plan(PlanStatus::Found);
        w
    }
}

fn transition_of(out: &FsmOutput) -> (NavState, NavState, String) {
    let t = out.transition.expect("a transition");
    assert_eq!(t.to, out.state);
    assert_eq!(t.from, out.previous);
    assert_eq!(t.cause, out.cause);
    (t.from, t.to, t.cause.to_string())
}

#[test]
fn a_whole_mission_idle_rotate_move_avoid_move_arrived() {
    // Start at the corridor's beginning, facing +y: 90° off the corridor's direction.
    let mut w = World::new(Pose2::new(0.5, 0.0, FRAC_PI_2));
    let out = w.tick();
    assert_eq!(
        (out.state, out.transition, out.command),
        (NavState::Idle, None, Command::Hold)
    );
    assert_eq!(out.cause.to_string(), "waiting for a mission");

    w.mission = Some(straight(7));
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Idle,
            NavState::Rotate,
            "mission 7 received, heading error -1.57 rad".into()
        )
    );
    assert_eq!(out.mission_id, Some(7));
    let Command::Rotate(r) = out.command else {
        panic!("{:?}", out.command)
    };
    assert!(
        r.omega_rps < 0.0,
        "the shorter way from +90° to 0° is clockwise"
    );
    assert!(!out.run_planner);

    // Turn with the commanded rate until the machine hands over to Move.
    let mut out = out;
    while let Command::Rotate(r) = out.command {
        w.pose.yaw += r.omega_rps * TICK_NS as f64 * 1e-9;
        out = w.tick();
    }
    let (from, to, cause) = transition_of(&out);
    assert_eq!((from, to), (NavState::Rotate, NavState::Move));
    assert!(
        cause.starts_with("aligned with the corridor within 0.0"),
        "{cause}"
    );
    assert!(w.pose.yaw.abs() <= 0.05);
    assert_eq!(out.command, Command::Track(Reference::CorridorCentre));
    assert!(!out.run_planner);

    // Drive; an obstacle appears 1.8 m ahead on the centre line.
    w.pose.yaw = 0.0;
    w.speed_mps = 0.5;
    w.quiet(20);
    w.ahead = PathAhead::ahead(1.8);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Move,
            NavState::Avoid,
            "obstacle 1.8 m ahead on the centre line".into()
        )
    );
    assert_eq!(out.command, Command::Track(Reference::PlannerPath));
    assert!(out.run_planner);

    // The planner finds a way round; the obstacle slides past and ends up beside the forks.
    w.plan(PlanStatus::Found);
    for d in [1.5, 1.0, 0.5, 0.0] {
        w.ahead = PathAhead::ahead(d);
        w.quiet(5);
    }
    w.ahead = PathAhead::beside();
    w.quiet(20);
    // Clear from behind the forks to the look-ahead: Move after the hold time (0.5 m/s: 1 s is
    // only 0.5 m, so time decides).
    w.ahead = PathAhead::CLEAR;
    let t_clear = w.now_ns + TICK_NS;
    let out = w.until_transition(40);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Avoid,
            NavState::Move,
            "way clear for 1.0 s".into()
        )
    );
    assert_eq!(out.since_ns - t_clear, 1_000_000_000);
    assert_eq!(out.command, Command::Track(Reference::CorridorCentre));

    // On to the goal at 19 m.
    w.speed_mps = 1.0;
    let out = w.until_transition(1000);
    let (from, to, cause) = transition_of(&out);
    assert_eq!((from, to), (NavState::Move, NavState::Arrived));
    assert!(cause.starts_with("goal reached within "), "{cause}");
    assert!(w.pose.position().dist(Point2::new(19.0, 0.0)) <= 0.2);
    assert_eq!((out.command, out.run_planner), (Command::Hold, false));
    assert_eq!(
        w.log,
        [
            "idle -> rotate: mission 7 received, heading error -1.57 rad",
            "rotate -> move: aligned with the corridor within 0.049 rad",
            "move -> avoid: obstacle 1.8 m ahead on the centre line",
            "avoid -> move: way clear for 1.0 s",
            "move -> arrived: goal reached within 0.20 m",
        ]
    );
}

#[test]
fn avoid_stop_avoid_when_the_planner_loses_then_finds_a_path() {
    let mut w = World::avoiding();
    w.quiet(5);
    // The gap closes (Figure 15): the planner has no path.
    w.plan(PlanStatus::NoPath);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (NavState::Avoid, NavState::Stop, "planner: no path".into())
    );
    assert_eq!(out.command, Command::Hold);
    assert!(out.run_planner, "the planner keeps looking while stopped");
    w.speed_mps = 0.0;
    w.quiet(20);

    // A path again: held for 1 s before resuming.
    w.plan(PlanStatus::Found);
    let t_found = w.now_ns + TICK_NS;
    let out = w.until_transition(40);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Avoid,
            "planner: path found, held 1.0 s".into()
        )
    );
    assert_eq!(out.since_ns - t_found, 1_000_000_000);
    assert_eq!(out.command, Command::Track(Reference::PlannerPath));

    // The start cell blocked is a stop too; a sub-target resumes.
    w.plan(PlanStatus::StartBlocked);
    let out = w.tick();
    assert_eq!(transition_of(&out).2, "planner: start cell blocked");
    w.plan(PlanStatus::SubTarget);
    let out = w.until_transition(40);
    assert_eq!(
        transition_of(&out).2,
        "planner: path to a sub-target found, held 1.0 s"
    );
}

#[test]
fn a_path_that_flickers_while_stopped_does_not_resume() {
    let mut w = World::avoiding();
    w.plan(PlanStatus::NoPath);
    assert_eq!(w.tick().state, NavState::Stop);
    // Found for 0.5 s, no path for 0.1 s, over and over: never held for 1 s.
    for _ in 0..10 {
        w.plan(PlanStatus::Found);
        w.quiet(10);
        w.plan(PlanStatus::NoPath);
        w.quiet(2);
    }
}

#[test]
fn move_stop_on_a_safety_stop_then_resume_when_the_way_is_clear() {
    let mut w = World::moving();
    w.quiet(10);
    w.drive(DriveStatus::SafetyStop);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Move,
            NavState::Stop,
            "safety stop: tracker QP infeasible over its horizon".into()
        )
    );
    assert_eq!(out.command, Command::Hold);
    w.speed_mps = 0.0;

    // The tracker's last word stays "safety stop" (stamped before Stop): no effect. The centre is
    // clear, so after the hold time the machine drives on along it.
    let out = w.until_transition(40);
    assert_eq!(
        transition_of(&out),
        (NavState::Stop, NavState::Move, "way clear for 1.0 s".into())
    );
    assert_eq!(out.command, Command::Track(Reference::CorridorCentre));
    // The stale report, stamped before Move was re-entered, does not stop it again. (It drives
    // on 0.5 m: the next safety stop is at another place, not a second one in a row here.)
    w.speed_mps = 1.0;
    w.quiet(10);
    w.speed_mps = 0.0;
    // A fresh one does.
    w.drive(DriveStatus::SafetyStop);
    assert_eq!(w.tick().state, NavState::Stop);

    // This time something blocks the centre; the planner finds a way round: Avoid.
    w.ahead = PathAhead::ahead(1.0);
    w.plan(PlanStatus::Found);
    let out = w.until_transition(40);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Avoid,
            "planner: path found, held 1.0 s".into()
        )
    );
}

#[test]
fn lost_localization_holds_in_stop_and_says_why_until_it_is_regained() {
    let mut w = World::moving();
    let tracking = Localization {
        lost: false,
        quality: 0.9,
        poor_for_s: 0.0,
    };
    w.localization = Some(tracking);
    w.quiet(10);
    w.localization = Some(Localization {
        lost: true,
        quality: 0.21,
        poor_for_s: 1.5,
    });
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Move,
            NavState::Stop,
            "localization lost: no match to the map for 1.5 s (quality 0.21)".into()
        )
    );
    assert_eq!(out.command, Command::Hold);
    w.speed_mps = 0.0;
    // A clear way does not end the stop while the pose is not valid, and the machine does not
    // give up or back out on its own: it waits.
    let out = w.quiet(200);
    assert_eq!(out.state, NavState::Stop);
    assert_eq!(out.command, Command::Hold);
    // Regained: the mission goes on from where the truck stands.
    w.localization = Some(Localization {
        quality: 0.85,
        ..tracking
    });
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Move,
            "localization regained (quality 0.85)".into()
        )
    );
    assert_eq!(out.command, Command::Track(Reference::CorridorCentre));
    // Lost again while avoiding: Stop too.
    w.ahead = PathAhead::ahead(1.0);
    assert_eq!(w.until_transition(40).state, NavState::Avoid);
    w.localization = Some(Localization {
        lost: true,
        quality: 0.1,
        poor_for_s: 2.0,
    });
    let out = w.tick();
    assert_eq!(out.state, NavState::Stop);
    assert!(matches!(out.cause, Cause::LocalizationLost { .. }));
}

#[test]
fn a_safety_stop_in_avoid_stops_too() {
    let mut w = World::avoiding();
    w.tick();
    w.drive(DriveStatus::SafetyStop);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Avoid,
            NavState::Stop,
            "safety stop: tracker QP infeasible over its horizon".into()
        )
    );
}

#[test]
fn a_blocked_clear_flicker_faster_than_the_hold_does_not_chatter() {
    let mut w = World::avoiding();
    w.speed_mps = 0.5;
    // Clear for 0.4 s (0.2 m), blocked for 0.1 s, for 10 s.
    w.plan(PlanStatus::Found);
    for i in 0..20 {
        w.ahead = PathAhead::CLEAR;
        w.quiet(8);
        w.ahead = if i % 2 == 0 {
            PathAhead::beside()
        } else {
            PathAhead::ahead(2.0)
        };
        w.quiet(2);
    }
    // Unknown (no costmap) is not clear either.
    w.ahead = PathAhead::UNKNOWN;
    w.quiet(40);
    assert_eq!(w.fsm.state(), NavState::Avoid);
}

#[test]
fn the_hold_distance_ends_avoid_sooner_at_speed() {
    let mut w = World::avoiding();
    w.speed_mps = 2.0; // 0.1 m per tick: 1 m after 10 ticks, before the 1 s (20 ticks)
    w.ahead = PathAhead::CLEAR;
    let out = w.until_transition(30);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Avoid,
            NavState::Move,
            "way clear over 1.0 m".into()
        )
    );
}

#[test]
fn look_ahead_hysteresis_between_move_and_avoid() {
    // 3.5 m ahead: beyond the 3 m look-ahead, so Move carries on…
    let mut w = World::moving();
    w.ahead = PathAhead::ahead(3.5);
    w.quiet(20);
    w.ahead = PathAhead::ahead(3.0);
    assert_eq!(transition_of(&w.tick()).1, NavState::Avoid);
    // …but inside the 4 m clear look-ahead, so Avoid does not end.
    w.plan(PlanStatus::Found);
    w.ahead = PathAhead::ahead(3.5);
    w.quiet(60);
    w.ahead = PathAhead::ahead(4.5);
    assert_eq!(transition_of(&w.until_transition(30)).1, NavState::Move);
}

#[test]
fn a_stale_planner_failure_does_not_stop_a_new_avoid() {
    let mut w = World::moving();
    // A "no path" from some earlier episode, stamped before this Avoid begins; the planner is
    // silent from then on.
    w.plan = Some(Stamped::new(PlanStatus::NoPath, w.now_ns));
    w.tick();
    w.ahead = PathAhead::ahead(2.0);
    assert_eq!(w.tick().state, NavState::Avoid);
    w.quiet(20);
    // Nothing new from the planner for 2 s: that is a stop of its own.
    let out = w.until_transition(40);
    let (from, to, cause) = transition_of(&out);
    assert_eq!((from, to), (NavState::Avoid, NavState::Stop));
    assert_eq!(cause, "planner: no answer for 2.0 s");
}

fn rotate_cmd(
    yaw: f64,
    centre: &[Point2],
    direction: Direction,
) -> (NavState, Option<fsm::RotateCmd>) {
    let mut w = World::new(Pose2::new(0.0, 0.0, yaw));
    let mut m = mission(1, centre, Point2::new(10.0, 10.0));
    m.direction = direction;
    w.mission = Some(m);
    let out = w.tick();
    let cmd = match out.command {
        Command::Rotate(r) => Some(r),
        _ => None,
    };
    (out.state, cmd)
}

#[test]
fn the_turn_in_place_takes_the_shorter_way() {
    let east = [Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)];
    let (s, r) = rotate_cmd(100f64.to_radians(), &east, Direction::Forward);
    assert_eq!(s, NavState::Rotate);
    let r = r.unwrap();
    assert!((r.heading_error_rad + 100f64.to_radians()).abs() < 1e-12);
    assert_eq!(r.omega_rps, -0.5, "clockwise, at the limit");
    let (_, r) = rotate_cmd(-100f64.to_radians(), &east, Direction::Forward);
    assert_eq!(r.unwrap().omega_rps, 0.5);

    // Across ±π: facing 170°, corridor towards −170°: 20° counter-clockwise, not 340° clockwise.
    let a = (-170f64).to_radians();
    let wsw = [
        Point2::new(0.0, 0.0),
        Point2::new(10.0 * a.cos(), 10.0 * a.sin()),
    ];
    let (s, r) = rotate_cmd(170f64.to_radians(), &wsw, Direction::Forward);
    assert_eq!(s, NavState::Rotate);
    let r = r.unwrap();
    assert!((r.heading_error_rad - 20f64.to_radians()).abs() < 1e-9);
    assert!(r.omega_rps > 0.0);

    // A small error: proportional, 1.5 · 0.25 rad.
    let (_, r) = rotate_cmd(-0.25, &east, Direction::Forward);
    assert!((r.unwrap().omega_rps - 0.375).abs() < 1e-12);

    // Within the 0.2 rad rotate threshold: straight to Move.
    assert_eq!(
        rotate_cmd(0.15, &east, Direction::Forward),
        (NavState::Move, None)
    );

    // Forks first: the robot must face against the direction of travel.
    assert_eq!(
        rotate_cmd(PI, &east, Direction::Reverse),
        (NavState::Move, None)
    );
    let (s, r) = rotate_cmd(0.0, &east, Direction::Reverse);
    assert_eq!(s, NavState::Rotate);
    assert!((r.unwrap().heading_error_rad.abs() - PI).abs() < 1e-12);
}

#[test]
fn the_turn_stops_at_the_tolerance_from_either_side() {
    for start in [FRAC_PI_2, -FRAC_PI_2, 3.0, -2.0, 0.3] {
        let mut w = World::new(Pose2::new(0.5, 0.0, start));
        w.mission = Some(straight(1));
        let mut out = w.tick();
        assert_eq!(out.state, NavState::Rotate, "start {start}");
        let sign = -start.signum();
        let mut ticks = 0;
        while let Command::Rotate(r) = out.command {
            assert_eq!(
                r.omega_rps.signum(),
                sign,
                "always the shorter way, never overshooting"
            );
            assert!(r.omega_rps.abs() <= 0.5 && r.omega_rps.abs() >= 0.05);
            w.pose.yaw += r.omega_rps * TICK_NS as f64 * 1e-9;
            out = w.tick();
            ticks += 1;
            assert!(ticks < 400);
        }
        assert_eq!(transition_of(&out).1, NavState::Move);
        assert!(
            w.pose.yaw.abs() <= 0.05,
            "start {start}: stopped at {}",
            w.pose.yaw
        );
        assert_eq!(out.command, Command::Track(Reference::CorridorCentre));
        assert_eq!(out.to_msg(0).rotate_rps, 0.0);
    }
}

#[test]
fn arrived_is_terminal_until_a_new_mission() {
    let mut w = World::moving();
    w.pose = Pose2::new(18.9, 0.05, 0.0);
    w.speed_mps = 0.0;
    let out = w.tick();
    let (from, to, cause) = transition_of(&out);
    assert_eq!(
        (from, to, cause.as_str()),
        (
            NavState::Move,
            NavState::Arrived,
            "goal reached within 0.11 m"
        )
    );

    // Whatever happens next, nothing moves.
    w.ahead = PathAhead::ahead(0.5);
    w.plan(PlanStatus::NoPath);
    w.drive(DriveStatus::SafetyStop);
    w.pose = Pose2::new(15.0, 1.0, 2.0);
    let out = w.quiet(100);
    assert_eq!(
        (out.state, out.command, out.run_planner),
        (NavState::Arrived, Command::Hold, false)
    );
    w.mission = None;
    assert_eq!(w.quiet(5).state, NavState::Arrived);

    // The next mission starts afresh.
    let mut m = straight(2);
    m.goal = Point2::new(5.0, 0.0);
    w.mission = Some(m);
    w.pose = Pose2::new(18.9, 0.0, PI);
    let out = w.tick();
    let (from, to, cause) = transition_of(&out);
    assert_eq!((from, to), (NavState::Arrived, NavState::Rotate));
    assert!(cause.starts_with("mission 2 received"), "{cause}");
}

#[test]
fn the_goal_counts_from_avoid_and_stop_and_can_require_a_slow_robot() {
    let mut w = World::avoiding();
    w.pose = Pose2::new(19.1, -0.1, 0.0);
    assert_eq!(transition_of(&w.tick()).1, NavState::Arrived);

    let mut w = World::avoiding();
    w.plan(PlanStatus::NoPath);
    assert_eq!(w.tick().state, NavState::Stop);
    w.pose = Pose2::new(19.0, 0.0, 0.0);
    assert_eq!(transition_of(&w.tick()).1, NavState::Arrived);

    let params = FsmParams {
        arrival_max_speed_mps: Some(0.1),
        ..FsmParams::default()
    };
    let mut w = World::with(params, Pose2::new(18.9, 0.0, 0.0));
    w.mission = Some(straight(1));
    w.speed_mps = 0.5;
    assert_eq!(
        w.tick().state,
        NavState::Move,
        "in the goal circle, but too fast"
    );
    w.speed_mps = 0.05;
    w.pose = Pose2::new(18.9, 0.0, 0.0);
    assert_eq!(transition_of(&w.tick()).1, NavState::Arrived);
}

#[test]
fn giving_up_keeps_stop_and_only_a_new_mission_leaves_it() {
    let params = FsmParams {
        give_up_after_s: Some(5.0),
        ..FsmParams::default()
    };
    let mut w = World::with(params, Pose2::new(0.5, 0.0, 0.0));
    w.mission = Some(straight(1));
    w.tick();
    w.ahead = PathAhead::ahead(1.0);
    w.tick();
    w.plan(PlanStatus::NoPath);
    assert_eq!(w.tick().state, NavState::Stop);
    w.quiet(99);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Stop,
            "gave up after 5.0 s stopped".into()
        )
    );
    assert!(out.gave_up);
    assert!(!out.run_planner);
    // A path and a clear way no longer matter.
    w.plan(PlanStatus::Found);
    w.ahead = PathAhead::CLEAR;
    let out = w.quiet(100);
    assert_eq!(
        (out.state, out.gave_up, out.command),
        (NavState::Stop, true, Command::Hold)
    );
    // A new mission does.
    w.mission = Some(straight(2));
    let out = w.tick();
    assert_eq!((out.state, out.gave_up), (NavState::Move, false));
}

#[test]
fn refused_and_withdrawn_missions() {
    let mut w = World::new(Pose2::default());
    w.mission = Some(mission(4, &[Point2::new(1.0, 1.0)], Point2::new(5.0, 0.0)));
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Idle,
            NavState::Idle,
            "mission 4 rejected: corridor centre has 1 point(s), needs 2".into()
        )
    );
    w.quiet(5); // refused once, not on every step
    w.mission = Some(mission(
        5,
        &[Point2::new(1.0, 1.0), Point2::new(1.0, 1.0)],
        Point2::new(5.0, 0.0),
    ));
    assert_eq!(
        transition_of(&w.tick()).2,
        "mission 5 rejected: corridor centre has zero length"
    );
    w.mission = Some(mission(
        6,
        &[Point2::new(0.0, 0.0), Point2::new(9.0, 0.0)],
        Point2::new(f64::NAN, 0.0),
    ));
    assert_eq!(
        transition_of(&w.tick()).2,
        "mission 6 rejected: corridor or goal is not finite"
    );

    let mut w = World::moving();
    w.mission = None;
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (NavState::Move, NavState::Idle, "mission 1 withdrawn".into())
    );
    assert_eq!((out.command, out.mission_id), (Command::Hold, None));
}

#[test]
fn a_new_mission_pre_empts_the_running_one() {
    let mut w = World::avoiding();
    let mut m = straight(9);
    m.goal = Point2::new(12.0, 0.0);
    w.mission = Some(m);
    let out = w.tick();
    let (from, to, cause) = transition_of(&out);
    assert_eq!((from, to), (NavState::Avoid, NavState::Move));
    assert!(cause.starts_with("mission 9 received"));
    assert_eq!(out.mission_id, Some(9));
}

#[test]
fn bad_inputs_change_nothing() {
    let mut w = World::moving();
    let before = w.tick();
    w.pose.x = f64::NAN;
    let out = w.tick();
    assert!(matches!(
        out.input_error,
        Some(InputError::NonFinitePose(_))
    ));
    assert_eq!(
        (out.state, out.transition, out.command),
        (NavState::Move, None, Command::Hold)
    );
    w.pose = Pose2::new(2.0, 0.0, 0.0);
    w.tick();
    w.now_ns -= 3 * TICK_NS;
    let out = w.tick();
    assert!(matches!(
        out.input_error,
        Some(InputError::TimeWentBack { .. })
    ));
    assert_eq!(out.since_ns, before.since_ns);
    w.now_ns += 3 * TICK_NS;
    assert_eq!(w.tick().command, Command::Track(Reference::CorridorCentre));
}

#[test]
fn the_published_state_message() {
    let mut w = World::new(Pose2::new(0.5, 0.0, FRAC_PI_2));
    w.mission = Some(straight(3));
    let out = w.tick();
    let msg = out.to_msg(42);
    assert_eq!(msg.header.stamp_ns, TICK_NS);
    assert_eq!((msg.header.seq, msg.header.frame), (42, Frame::Map));
    assert_eq!(
        (msg.state, msg.previous, msg.mission_id),
        (NavState::Rotate, NavState::Idle, 3)
    );
    assert_eq!(
        msg.cause.as_str(),
        "mission 3 received, heading error -1.57 rad"
    );
    assert_eq!(msg.rotate_rps, -0.5);
}

#[test]
fn every_cause_fits_the_message() {
    let long = [
        Cause::MissionRejected {
            id: u32::MAX,
            reason: fsm::MissionError::TooFewPoints(usize::MAX),
        },
        Cause::MissionReceived {
            id: u32::MAX,
            heading_error_rad: -PI,
        },
        Cause::PathFound {
            status: PlanStatus::SubTarget,
            held_s: 1e6,
        },
        Cause::SafetyStop,
        Cause::TurnFirst {
            target_yaw_rad: -PI,
            heading_error_rad: -PI,
        },
        Cause::TurnTimedOut { waited_s: 1e6 },
    ];
    for c in long {
        assert!(c.to_string().len() <= 96, "{c}");
    }
}

/// One random step: what the scripted world may see.
#[derive(Debug, Clone)]
struct Event {
    dt_ticks: u64,
    mission: Option<u32>,
    ahead: u8,
    plan: Option<u8>,
    drive: Option<u8>,
    forks: Option<bool>,
    x: f64,
    yaw: f64,
}

fn event() -> impl Strategy<Value = Event> {
    (
        0u64..30,
        prop_oneof![1 => Just(None), 8 => Just(Some(1u32)), 1 => Just(Some(2u32))],
        0u8..5,
        proptest::option::of(0u8..5),
        proptest::option::of(0u8..5),
        prop_oneof![6 => Just(None), 1 => Just(Some(true)), 1 => Just(Some(false))],
        0.0f64..20.0,
        -4.0f64..4.0,
    )
        .prop_map(
            |(dt_ticks, mission, ahead, plan, drive, forks, x, yaw)| Event {
                dt_ticks,
                mission,
                ahead,
                plan,
                drive,
                forks,
                x,
                yaw,
            },
        )
}

proptest! {
    #[test]
    fn outputs_are_consistent_whatever_the_inputs(events in proptest::collection::vec(event(), 1..200)) {
        let plans = [PlanStatus::Idle, PlanStatus::Found, PlanStatus::SubTarget, PlanStatus::NoPath, PlanStatus::StartBlocked];
        let drives = [DriveStatus::Idle, DriveStatus::Tracking, DriveStatus::Rotating, DriveStatus::SafetyStop, DriveStatus::Stopped];
        let params = FsmParams { give_up_after_s: Some(3.0), ..FsmParams::default() };
        let mut fsm = Fsm::new(params).unwrap();
        let missions = [straight(1), straight(2)];
        let mut now = 0u64;
        let mut prev = NavState::Idle;
        let mut prev_id = None;
        for e in events {
            now += e.dt_ticks * TICK_NS;
            let ahead = [PathAhead::CLEAR, PathAhead::UNKNOWN, PathAhead::beside(), PathAhead::ahead(1.0), PathAhead::ahead(5.0)][e.ahead as usize];
            let input = FsmInput {
                stamp_ns: now,
                pose: Pose2::new(e.x, 0.0, e.yaw),
                speed_mps: if e.dt_ticks % 2 == 0 { 0.0 } else { 0.5 },
                mission: e.mission.map(|id| &*missions[id as usize - 1]),
                ahead,
                plan: e.plan.map(|p| Stamped::new(plans[p as usize], now)),
                turn_first: e.plan.filter(|p| *p == 1).map(|_| e.yaw + 0.8),
                drive: e.drive.map(|d| Stamped::new(drives[d as usize], now)),
                forks: e.forks.map(|f| Stamped::new(f, now)),
                localization: None,
            };
            let out = fsm.step(&input);
            match out.transition {
                Some(t) => {
                    prop_assert_eq!(t.from, prev);
                    prop_assert_eq!(t.to, out.state);
                    prop_assert_eq!(t.cause, out.cause);
                    prop_assert_eq!(t.at_ns, now);
                    prop_assert!(t.cause.to_string().len() <= 96);
                    if prev == NavState::Arrived && t.to != NavState::Forks {
                        let new_mission = matches!(t.cause, Cause::MissionReceived { .. } | Cause::GoalReached { .. });
                        prop_assert!(new_mission, "left Arrived: {}", t);
                        prop_assert_ne!(out.mission_id, prev_id);
                    }
                    // Forks comes only with a fresh fork command, and leaves only without one
                    // (or for a new mission).
                    if t.to == NavState::Forks {
                        prop_assert!(e.forks.is_some(), "{}", t);
                    }
                    if prev == NavState::Forks && out.mission_id == prev_id {
                        prop_assert!(e.forks.is_none(), "{}", t);
                    }
                }
                None => prop_assert_eq!(out.state, prev),
            }
            let expected = match out.state {
                NavState::Move => Some(Reference::CorridorCentre),
                NavState::Avoid => Some(Reference::PlannerPath),
                NavState::Recover => Some(Reference::BackOut),
                _ => None,
            };
            prop_assert_eq!(out.reference(), expected);
            prop_assert_eq!(matches!(out.command, Command::Rotate(_)), out.state == NavState::Rotate);
            if out.state == NavState::Forks {
                prop_assert_eq!(out.command, Command::Hold);
            }
            prop_assert_eq!(out.run_planner, matches!(out.state, NavState::Avoid | NavState::Recover) || (out.state == NavState::Stop && !out.gave_up));
            prev = out.state;
            prev_id = out.mission_id;
        }
    }
}

#[test]
fn the_forks_hold_the_truck_still_and_then_the_mission_goes_on() {
    // Docked at the goal: Arrived, then the mission source lifts the forks.
    let mut w = World::new(Pose2::new(19.0, 0.0, 0.0));
    w.mission = Some(straight(3));
    let out = w.tick();
    assert_eq!(out.state, NavState::Arrived);
    w.forks = Some(true);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Arrived,
            NavState::Forks,
            "lifting the forks".into()
        )
    );
    assert_eq!(out.command, Command::Hold);
    assert!(!out.run_planner);
    // As long as the commands come, it stays: nothing drives.
    let out = w.quiet(20);
    assert_eq!((out.state, out.command), (NavState::Forks, Command::Hold));
    // The commands stop: once the last is more than forks_hold_s (0.25 s = 5 ticks) old, the
    // machine is back at its goal.
    w.forks = None;
    let out = w.quiet(5);
    assert_eq!(out.state, NavState::Forks);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (NavState::Forks, NavState::Arrived, "forks lifted".into())
    );
    // The next leg (back out of the station) starts at once.
    w.mission = Some(mission(
        4,
        &[Point2::new(19.0, 0.0), Point2::new(10.0, 0.0)],
        Point2::new(12.0, 0.0),
    ));
    let out = w.tick();
    assert_eq!(out.previous, NavState::Arrived);
    assert!(
        matches!(out.cause, Cause::MissionReceived { id: 4, .. }),
        "{:?}",
        out.cause
    );
}

#[test]
fn a_fork_command_while_driving_stops_the_truck_until_the_forks_are_done() {
    let mut w = World::moving();
    w.quiet(3);
    w.forks = Some(false);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (NavState::Move, NavState::Forks, "lowering the forks".into())
    );
    assert_eq!(out.command, Command::Hold);
    w.speed_mps = 0.0;
    w.quiet(10);
    w.forks = None;
    // Not at the goal: on along the corridor, as for a new mission (aligned: Move).
    let out = w.until_transition(10);
    assert_eq!(
        transition_of(&out),
        (NavState::Forks, NavState::Move, "forks lowered".into())
    );
    assert_eq!(out.mission_id, Some(1));
    assert_eq!(out.reference(), Some(Reference::CorridorCentre));
}

#[test]
fn a_new_mission_ends_the_fork_work_at_once() {
    let mut w = World::new(Pose2::new(19.0, 0.0, 0.0));
    w.mission = Some(straight(3));
    w.tick();
    w.forks = Some(true);
    assert_eq!(w.tick().state, NavState::Forks);
    // The source sends the next leg in the tick its forks are done; its last command is still
    // fresh, but the new mission wins.
    w.mission = Some(mission(
        5,
        &[Point2::new(19.0, 0.0), Point2::new(30.0, 0.0)],
        Point2::new(29.0, 0.0),
    ));
    let out = w.tick();
    assert_eq!(out.previous, NavState::Forks);
    assert!(
        matches!(out.cause, Cause::MissionReceived { id: 5, .. }),
        "{:?}",
        out.cause
    );
    assert_eq!(out.state, NavState::Move);
    // The old leg's last command, still fresh for a few ticks, does not bring Forks back.
    w.forks = None;
    let out = w.quiet(8);
    assert_eq!(out.state, NavState::Move);
}

/// Stuck in front of a gap: the planner keeps finding a path and the tracker keeps
/// safety-stopping from standstill. The second stop at the same place backs out (Recover, the
/// back-out path driven in reverse); the back-out ends at its path's end (the tracker goes
/// idle), and the planner is asked again from there. With every back-out used, the forklift
/// stays stopped, says so once, and still resumes when a path holds.
#[test]
fn stuck_twice_at_one_place_backs_out_a_bounded_number_of_times() {
    let params = FsmParams {
        max_recoveries: 2,
        ..FsmParams::default()
    };
    let mut w = World::avoiding_with(params);
    // One stall: Avoid → Stop → (a path held 1 s) → Avoid, from standstill.
    let stall = |w: &mut World| {
        w.speed_mps = 0.0;
        w.drive(DriveStatus::SafetyStop);
        let out = w.tick();
        assert_eq!(
            transition_of(&out),
            (
                NavState::Avoid,
                NavState::Stop,
                "safety stop: tracker QP infeasible over its horizon".into()
            )
        );
        w.until_transition(40)
    };
    let out = stall(&mut w);
    assert_eq!(out.state, NavState::Avoid, "{:?}", w.log);
    let out = stall(&mut w);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Recover,
            "stuck: 2 safety stops here; backing out (attempt 1)".into()
        )
    );
    assert_eq!(out.command, Command::Track(Reference::BackOut));
    assert!(out.run_planner, "the planner sends the back-out path");
    assert_eq!(w.fsm.recoveries(), 1);
    // Backing out at 0.3 m/s, forks first (the world moves the pose along −heading).
    w.speed_mps = -0.3;
    w.quiet(20);
    w.drive(DriveStatus::Idle);
    let out = w.tick();
    let (from, to, cause) = transition_of(&out);
    assert_eq!((from, to), (NavState::Recover, NavState::Stop));
    // 21 ticks at 0.3 m/s: 0.315 m back.
    assert_eq!(cause, "backed out 0.32 m (attempt 1): done");
    w.speed_mps = 0.0;
    // From there: a path again, and the count of stalls starts afresh.
    assert_eq!(w.until_transition(40).state, NavState::Avoid);
    let out = stall(&mut w);
    assert_eq!(out.state, NavState::Avoid);
    let out = stall(&mut w);
    assert_eq!(out.state, NavState::Recover);
    // The way back is blocked: the tracker safety-stops in reverse.
    w.drive(DriveStatus::SafetyStop);
    let out = w.tick();
    assert_eq!(
        transition_of(&out).2,
        "backed out 0.00 m (attempt 2): way back blocked"
    );
    assert_eq!(w.until_transition(40).state, NavState::Avoid);
    stall(&mut w);
    let out = stall(&mut w);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Stop,
            "still stuck after 2 back-outs; waiting for a way".into()
        )
    );
    assert!(!out.gave_up && out.run_planner);
    // Said once: the planner's path held for 1 s still resumes Avoid.
    let out = w.until_transition(40);
    assert_eq!(out.state, NavState::Avoid, "{:?}", w.log);
    assert_eq!(w.fsm.recoveries(), 2);
}

/// Too close to something to plan from ("start cell blocked" for 2 s in Stop): back out; the
/// planner has no driven path to back along (status no_path in Recover): the back-out ends at
/// once and says so. A planner that finds no way ahead is waited out, never backed out of.
#[test]
fn a_blocked_start_backs_out_and_a_closed_way_is_waited_out() {
    let mut w = World::avoiding();
    w.speed_mps = 0.0;
    w.answer = Some(PlanStatus::NoPath);
    assert_eq!(w.tick().state, NavState::Stop);
    // No path for 10 s: still waiting.
    w.quiet(200);
    w.answer = Some(PlanStatus::StartBlocked);
    let out = w.until_transition(60);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Recover,
            "start blocked for 2.0 s; backing out (attempt 1)".into()
        )
    );
    w.answer = Some(PlanStatus::NoPath);
    let out = w.until_transition(5);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Recover,
            NavState::Stop,
            "backed out 0.00 m (attempt 1): no driven path to back along".into()
        )
    );
}

/// In front of a gap met at an angle the planner's path starts with a turn in place: from
/// standing, Stop turns (Rotate) to the path's heading instead of resuming Avoid, and Avoid
/// follows once the forklift faces it. One such turn per place; never while moving; never with
/// `turn_first` off. A turn that is safety-stopped or takes too long ends in Stop.
#[test]
fn a_path_that_starts_with_a_turn_is_turned_into_from_standing_once_per_place() {
    let stopped_with_turn = |params: FsmParams, speed: f64| {
        let mut w = World::avoiding_with(params);
        w.speed_mps = 0.0;
        w.drive(DriveStatus::SafetyStop);
        assert_eq!(w.tick().state, NavState::Stop);
        w.speed_mps = speed;
        w.turn = Some(-0.4);
        w
    };
    let mut w = stopped_with_turn(FsmParams::default(), 0.0);
    let out = w.until_transition(40);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Rotate,
            "turning in place first: the way through leaves -0.40 rad off the heading".into()
        )
    );
    assert!(!out.run_planner);
    // Clockwise (the shorter way) at the gain's rate, capped: 1.5 · 0.4 = 0.6 → 0.5 rad/s.
    let Command::Rotate(r) = out.command else {
        panic!("{:?}", out.command)
    };
    assert_eq!((r.omega_rps, r.target_yaw_rad), (-0.5, -0.4));
    // The world turns the forklift; the planner's path is the same the whole time.
    let mut facing = None;
    for _ in 0..40 {
        w.pose.yaw -= 0.025;
        let out = w.tick();
        if out.transition.is_some() {
            facing = Some(out);
            break;
        }
    }
    let out = facing.expect("the turn ends");
    let (from, to, cause) = transition_of(&out);
    assert_eq!((from, to), (NavState::Rotate, NavState::Avoid));
    assert!(
        cause.starts_with("facing the planner's path within 0.0"),
        "{cause}"
    );
    assert!((w.pose.yaw + 0.4).abs() <= 0.05);
    assert_eq!(out.command, Command::Track(Reference::PlannerPath));
    // Stopped again here, the path still asking for a turn (say the heading drifted back): the
    // second stall at this place backs out; it does not turn again.
    w.pose.yaw = 0.0;
    w.drive(DriveStatus::SafetyStop);
    assert_eq!(w.tick().state, NavState::Stop);
    let out = w.until_transition(40);
    assert_eq!(
        transition_of(&out).2,
        "stuck: 2 safety stops here; backing out (attempt 1)"
    );
    // With more stalls allowed before a back-out, Avoid resumes on the path as it is.
    let patient = FsmParams {
        recover_after_stalls: 3,
        ..FsmParams::default()
    };
    let mut w = stopped_with_turn(patient, 0.0);
    assert_eq!(w.until_transition(40).state, NavState::Rotate);
    w.pose.yaw = -0.4;
    assert_eq!(w.tick().state, NavState::Avoid);
    w.pose.yaw = 0.0;
    w.drive(DriveStatus::SafetyStop);
    assert_eq!(w.tick().state, NavState::Stop);
    assert_eq!(w.until_transition(40).state, NavState::Avoid, "{:?}", w.log);

    // Moving, or with the turn off: Avoid resumes on the path as it is.
    let mut w = stopped_with_turn(FsmParams::default(), 0.2);
    assert_eq!(w.until_transition(40).state, NavState::Avoid);
    let off = FsmParams {
        turn_first: false,
        ..FsmParams::default()
    };
    let mut w = stopped_with_turn(off, 0.0);
    assert_eq!(w.until_transition(40).state, NavState::Avoid);

    // A turn the safety layer holds (nothing turns): Stop after the timeout, and why.
    let mut w = stopped_with_turn(FsmParams::default(), 0.0);
    assert_eq!(w.until_transition(40).state, NavState::Rotate);
    let out = w.until_transition(400);
    assert_eq!(
        transition_of(&out),
        (
            NavState::Rotate,
            NavState::Stop,
            "turn in place not done after 15.0 s".into()
        )
    );
    // A safety stop during the turn: Stop at once.
    let mut w = stopped_with_turn(FsmParams::default(), 0.0);
    assert_eq!(w.until_transition(40).state, NavState::Rotate);
    w.drive(DriveStatus::SafetyStop);
    let out = w.tick();
    assert_eq!((out.state, out.cause), (NavState::Stop, Cause::SafetyStop));
}

/// Move at the end of the centre line, standing 0.35 m beside the goal (the tracker reports
/// Idle there): it says so, backs out for a run-up, and then comes to the goal on the planner's
/// path — the centre line clear for a second no longer sends it back to Move. Standing at the
/// end of a path to a sub-target (short of a blockage) is waiting, not short of the goal.
#[test]
fn standing_short_of_the_goal_backs_out_and_comes_again_on_the_planners_path() {
    let mut w = World::moving();
    w.quiet(5);
    // Still moving at the end: not yet.
    w.pose = Pose2::new(19.0, 0.35, 0.0);
    w.drive(DriveStatus::Idle);
    w.speed_mps = 0.2;
    w.quiet(3);
    w.speed_mps = 0.0;
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Move,
            NavState::Stop,
            "end of the centre line 0.35 m from the goal (arrival within 0.20 m)".into()
        )
    );
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Stop,
            NavState::Recover,
            "short of the goal; backing out for a run-up (attempt 1)".into()
        )
    );
    assert_eq!(out.command, Command::Track(Reference::BackOut));
    assert_eq!(w.fsm.recoveries(), 1);
    w.speed_mps = -0.3;
    w.quiet(20);
    w.drive(DriveStatus::Idle);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Recover,
            NavState::Stop,
            "backed out 0.32 m (attempt 1): done".into()
        )
    );
    w.speed_mps = 0.0;
    // The centre line is clear, but it waits for the planner's path, and then follows it.
    w.quiet(30);
    w.plan(PlanStatus::Found);
    let out = w.until_transition(40);
    assert_eq!(out.state, NavState::Avoid, "{:?}", w.log);
    assert_eq!(out.command, Command::Track(Reference::PlannerPath));
    w.speed_mps = 0.5;
    w.drive(DriveStatus::Tracking);
    w.quiet(30);
    // There (within 0.20 m): arrived.
    w.pose = Pose2::new(19.0, 0.1, 0.0);
    w.speed_mps = 0.0;
    let out = w.tick();
    assert_eq!(out.state, NavState::Arrived, "{:?}", w.log);

    // In Avoid on a path to a sub-target: standing at its end is waiting.
    let mut w = World::avoiding();
    w.plan(PlanStatus::SubTarget);
    w.speed_mps = 0.0;
    w.drive(DriveStatus::Idle);
    w.quiet(40);
    // On a path to the goal itself, standing at its end beside the goal is short of it.
    w.pose = Pose2::new(19.0, -0.3, 0.0);
    w.plan(PlanStatus::Found);
    w.drive(DriveStatus::Idle);
    let out = w.tick();
    assert_eq!(
        transition_of(&out),
        (
            NavState::Avoid,
            NavState::Stop,
            "end of the planner's path 0.30 m from the goal (arrival within 0.20 m)".into()
        )
    );
}
