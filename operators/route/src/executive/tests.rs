//! Unit tests of the executive: every stage and every refusal, on the hand-made map of
//! [`crate::testmap`] (see its picture), with the inputs built by hand and the actions checked
//! against values worked out on paper.

use msgs::{Direction, Frame, Mission, NavState, Point2};
use roadmap::orders::{Orders, Progress, Task};
use serde_json::json;

use super::{Action, Executive, ForksReport, FsmReport, Pose};
use crate::legs::{DOCK_MPS, DOCK_TOLERANCE_M, REVERSE_MPS};
use crate::params::RouteParams;
use crate::testmap::{assert_line, e, map, n, near};

/// Nanoseconds in a millisecond and in a second.
const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;

fn params(v: serde_json::Value) -> RouteParams {
    serde_json::from_value(v).expect("params")
}

fn route(from: &str, to: &str, v: serde_json::Value) -> Executive {
    Executive::for_route(map(), from, to, &params(v)).expect("a route")
}

fn fleet_at(at: &str) -> Executive {
    let m = map();
    let at = n(&m, at);
    Executive::for_fleet(m, at, &params(json!({}))).expect("a fleet forklift")
}

/// A pose at `t` ns, standing still.
fn pose(t: u64, x: f64, y: f64, yaw: f64) -> Pose {
    Pose {
        stamp_ns: t,
        position: Point2::new(x, y),
        yaw,
        speed_mps: 0.0,
    }
}

fn moving(p: Pose, speed_mps: f64) -> Pose {
    Pose { speed_mps, ..p }
}

fn fsm(t: u64, mission_id: u32, state: NavState) -> FsmReport {
    FsmReport {
        stamp_ns: t,
        mission_id,
        state,
    }
}

fn forks(lifted: bool, loaded: bool) -> ForksReport {
    ForksReport { lifted, loaded }
}

/// The FSM reports the mission in force arrived, at `t`.
fn arrive(x: &mut Executive, t: u64) -> Vec<Action> {
    let id = x.mission().expect("a mission in force").id;
    x.on_state(fsm(t, id, NavState::Arrived))
}

fn missions(a: &[Action]) -> Vec<Mission> {
    a.iter()
        .filter_map(|a| match a {
            Action::Mission(m) => Some(**m),
            _ => None,
        })
        .collect()
}

fn ids(a: &[Action]) -> Vec<u32> {
    missions(a).iter().map(|m| m.id).collect()
}

fn logs(a: &[Action]) -> Vec<String> {
    a.iter()
        .filter_map(|a| match a {
            Action::Log(l) => Some(l.clone()),
            _ => None,
        })
        .collect()
}

fn fork_cmds(a: &[Action]) -> Vec<msgs::Forks> {
    a.iter()
        .filter_map(|a| match a {
            Action::Forks(f) => Some(*f),
            _ => None,
        })
        .collect()
}

fn progress(a: &[Action]) -> Vec<Progress> {
    a.iter()
        .filter_map(|a| match a {
            Action::Progress { progress, .. } => Some(progress.clone()),
            _ => None,
        })
        .collect()
}

/// The one mission among `a`.
fn the_mission(a: &[Action]) -> Mission {
    let m = missions(a);
    assert_eq!(m.len(), 1, "{a:?}");
    m[0]
}

fn at(m: &Mission, x: f64, y: f64) -> bool {
    near(m.goal, Point2::new(x, y))
}

/// What each action is, in order: `M<id>` a mission, `F<lifted>` a fork command, `P` progress,
/// `L` a log line.
fn kinds(a: &[Action]) -> Vec<String> {
    a.iter()
        .map(|a| match a {
            Action::Mission(m) => format!("M{}", m.id),
            Action::Forks(f) => format!("F{}", f.lifted),
            Action::Progress { .. } => "P".into(),
            Action::Log(_) => "L".into(),
        })
        .collect()
}

// ---- a route, alone ----

#[test]
fn the_legs_go_out_one_at_a_time_the_next_when_the_fsm_reports_arrival() {
    let mut x = route("home", "y", json!({}));
    assert!(x.take_actions().is_empty());
    let a = x.on_pose(pose(0, 0.0, 0.0, 0.0), None);
    let m = the_mission(&a);
    assert_eq!(m.id, 1);
    assert!(at(&m, 10.0, 0.0));
    assert_eq!(
        (m.header.stamp_ns, m.header.seq, m.header.frame),
        (0, 0, Frame::Map)
    );
    assert_line(&m.corridor.centre, &[(-1.5, 0.0), (10.6, 0.0)]);
    // A report on a mission not in force changes nothing.
    assert!(x.on_state(fsm(100 * MS, 2, NavState::Arrived)).is_empty());
    assert!(x.on_state(fsm(100 * MS, 0, NavState::Stop)).is_empty());
    // Moving on leg 1 is no arrival.
    assert!(x.on_state(fsm(200 * MS, 1, NavState::Move)).is_empty());
    // Leg 2 goes out as soon as leg 1 arrived, stamped with the newest pose's time.
    assert!(x.on_pose(pose(500 * MS, 9.9, 0.0, 0.0), None).is_empty());
    let m = the_mission(&x.on_state(fsm(600 * MS, 1, NavState::Arrived)));
    assert_eq!((m.id, m.header.stamp_ns, m.header.seq), (2, 500 * MS, 1));
    assert!(at(&m, 10.0, 10.0));
    assert_eq!(
        (m.direction, m.cruise_mps, m.corridor.width_m),
        (Direction::Forward, 1.0, 3.0)
    );
    // The last leg arrived: done, and the last mission is held (sent again at once, then once
    // a second); a second arrival changes nothing.
    let m = the_mission(&x.on_state(fsm(900 * MS, 2, NavState::Arrived)));
    assert_eq!((m.id, m.header.seq), (2, 2));
    assert!(x.on_state(fsm(950 * MS, 2, NavState::Arrived)).is_empty());
    assert_eq!(ids(&x.on_pose(pose(1500 * MS, 10.0, 10.0, 0.0), None)), [2]);
}

#[test]
fn the_mission_in_force_is_sent_again_once_per_repeat_s() {
    let mut x = route("home", "y", json!({ "repeat_s": 0.5 }));
    let mut sent = Vec::new();
    // Poses every 100 ms, then one from the past (time does not go back).
    for t in (0..=1100).step_by(100).chain([200, 1400, 1500]) {
        for m in missions(&x.on_pose(pose(t * MS, 0.0, 0.0, 0.0), None)) {
            sent.push((m.id, m.header.stamp_ns / MS, m.header.seq));
        }
    }
    assert_eq!(sent, [(1, 0, 0), (1, 500, 1), (1, 1000, 2), (1, 1500, 3)]);
}

#[test]
fn a_leg_stopped_on_for_blocked_after_s_is_backed_out_of_and_routed_around() {
    let m = map();
    let mut x = route("home", "y", json!({}));
    assert_eq!(ids(&x.on_pose(pose(0, 0.0, 0.0, 0.0), None)), [1]);
    assert_eq!(ids(&arrive(&mut x, S)), [2]);
    assert_eq!(ids(&x.on_pose(pose(2 * S, 10.0, 4.0, 1.57), None)), [2]);
    // Stopped, then moving again: the count starts over.
    assert!(x.on_state(fsm(10 * S, 2, NavState::Stop)).is_empty());
    assert!(x.on_state(fsm(12 * S, 2, NavState::Avoid)).is_empty());
    assert!(x.on_state(fsm(13 * S, 2, NavState::Stop)).is_empty());
    assert!(x.on_state(fsm(21 * S - MS, 2, NavState::Stop)).is_empty());
    // 8 s of Stop: the corridor is closed, both ways; back out to x in reverse.
    let a = x.on_state(fsm(21 * S, 2, NavState::Stop));
    assert_eq!(kinds(&a), ["L", "M3"]);
    assert_eq!(
        logs(&a),
        ["corridor 102 (x → y) is closed: backing out to x"]
    );
    let b = the_mission(&a);
    assert_line(&b.corridor.centre, &[(10.0, 11.5), (10.0, -0.6)]);
    assert!(at(&b, 10.0, 0.0));
    assert_eq!(
        (
            b.direction,
            b.cruise_mps,
            b.corridor.width_m,
            b.header.stamp_ns
        ),
        (Direction::Reverse, REVERSE_MPS, 3.0, 2 * S)
    );
    assert!(x.blocked[e(&m, "x", "y")] && x.blocked[e(&m, "y", "x")]);
    assert_eq!(x.blocked.iter().filter(|&&b| b).count(), 2);
    // The old leg's reports no longer count.
    assert!(x.on_state(fsm(22 * S, 2, NavState::Arrived)).is_empty());
    // Out at x: the route again without the corridor, by home and z (a turn at each).
    let a = arrive(&mut x, 30 * S);
    assert_eq!(logs(&a), ["rerouted: x → home → z → y"]);
    let r = the_mission(&a);
    assert_eq!((r.id, r.direction), (4, Direction::Forward));
    assert!(at(&r, 0.0, 0.0));
    assert_eq!(ids(&arrive(&mut x, 40 * S)), [5]);
    let last = the_mission(&arrive(&mut x, 50 * S));
    assert_eq!((last.id, last.cruise_mps), (6, 0.4));
    assert!(at(&last, 10.0, 10.0));
}

#[test]
fn the_corridor_closed_is_the_edge_of_the_leg_the_forklift_is_on() {
    // home → x → pick is one leg; stopped between x and pick, it is x → pick that is closed,
    // and the forklift backs out to x (not home).
    let mut x = route("home", "pick", json!({ "blocked_after_s": 2.0 }));
    assert_eq!(ids(&x.on_pose(pose(0, 15.0, 0.2, 0.0), None)), [1]);
    assert!(x.on_state(fsm(S, 1, NavState::Stop)).is_empty());
    let a = x.on_state(fsm(3 * S, 1, NavState::Stop));
    assert_eq!(
        logs(&a),
        ["corridor 101 (x → pick) is closed: backing out to x"]
    );
    let b = the_mission(&a);
    assert_eq!(
        (b.id, b.cruise_mps, b.corridor.width_m),
        (2, REVERSE_MPS, 2.5)
    );
    assert_line(&b.corridor.centre, &[(21.5, 0.0), (9.4, 0.0)]);
    assert!(at(&b, 10.0, 0.0));
}

#[test]
fn with_no_other_way_it_stays_stopped_at_the_node_backed_out_to_and_says_so() {
    let mut x = route("home", "pick", json!({ "blocked_after_s": 2.0 }));
    x.on_pose(pose(0, 15.0, 0.0, 0.0), None);
    x.on_state(fsm(S, 1, NavState::Stop));
    assert_eq!(ids(&x.on_state(fsm(3 * S, 1, NavState::Stop))), [2]);
    // Out at x, there is no other way to pick: the back-out mission is held.
    let a = arrive(&mut x, 10 * S);
    assert_eq!(
        logs(&a),
        ["stopped at x: to pick: no route: no chain of open corridors leads there"]
    );
    assert_eq!(ids(&a), [2]);
    assert_eq!(ids(&x.on_pose(pose(11 * S, 10.0, 0.0, 0.0), None)), [2]);
    // Nothing more happens: no more closing, no arrival.
    assert!(x.on_state(fsm(12 * S, 2, NavState::Stop)).is_empty());
    assert!(x.on_state(fsm(100 * S, 2, NavState::Stop)).is_empty());
    assert!(arrive(&mut x, 101 * S).is_empty());
}

#[test]
fn the_route_is_refused_at_the_start_when_it_cannot_be_driven() {
    let m = map();
    let refused = |from: &str, to: &str, v: serde_json::Value| {
        Executive::for_route(m.clone(), from, to, &params(v)).expect_err("accepted")
    };
    assert!(refused("home", "nowhere", json!({})).contains("no node `nowhere`"));
    assert!(refused("nowhere", "home", json!({})).contains("no node `nowhere`"));
    assert_eq!(
        refused("home", "island", json!({})),
        "home → island: no route: no chain of open corridors leads there"
    );
    assert_eq!(
        refused("home", "y", json!({ "pick": "pick" })),
        "a bin needs both `pick` and `drop`"
    );
    assert_eq!(
        refused("home", "y", json!({ "drop": "drop" })),
        "a bin needs both `pick` and `drop`"
    );
    assert_eq!(
        refused("home", "y", json!({ "pick": "drop", "drop": "drop" })),
        "node `drop` is not a Pick station"
    );
    assert_eq!(
        refused("home", "y", json!({ "pick": "pick", "drop": "x" })),
        "node `x` is not a Drop station"
    );
    assert!(refused("home", "y", json!({ "pick": "pick", "drop": "nowhere" })).contains("nowhere"));
    assert_eq!(
        refused("home", "y", json!({ "repeat_s": 0.0 })),
        "repeat_s must be positive"
    );
    assert_eq!(
        refused("home", "y", json!({ "blocked_after_s": -1.0 })),
        "blocked_after_s must be positive"
    );
    let mut p = params(json!({}));
    p.repeat_s = f64::INFINITY;
    assert!(Executive::for_route(m.clone(), "home", "y", &p).is_err());
    p.repeat_s = 1.0;
    p.blocked_after_s = f64::NAN;
    assert!(Executive::for_route(m.clone(), "home", "y", &p).is_err());
    // From a node to itself: nothing to drive, nothing sent.
    let mut x = route("home", "home", json!({}));
    assert!(x.on_pose(pose(0, 0.0, 0.0, 0.0), None).is_empty());
}

// ---- a bin: dock, forks, undock ----

/// The route home → pick → drop → home with a bin, docked at the pick station: the forks work
/// from now on (the forklift still moving at 0.2 m/s), the last pose at 2 s.
fn docked_at_pick() -> Executive {
    let mut x = route("home", "home", json!({ "pick": "pick", "drop": "drop" }));
    assert!(x.take_actions().is_empty());
    let leg = the_mission(&x.on_pose(pose(0, 0.0, 0.0, 0.0), None));
    assert_eq!(
        (leg.id, leg.cruise_mps, leg.corridor.width_m, leg.loaded),
        (1, 0.8, 2.5, false)
    );
    assert_line(
        &leg.corridor.centre,
        &[(-1.5, 0.0), (10.0, 0.0), (20.6, 0.0)],
    );
    let a = arrive(&mut x, S);
    assert_eq!(logs(&a), ["docking at pick to pick up a bin"]);
    let d = the_mission(&a);
    assert_eq!(d.id, 2);
    assert_line(&d.corridor.centre, &[(18.5, 0.0), (21.0, 0.0)]);
    assert!(at(&d, 21.0, 0.0));
    assert_eq!(
        (
            d.cruise_mps,
            d.goal_tolerance_m,
            d.direction,
            d.corridor.width_m
        ),
        (DOCK_MPS, DOCK_TOLERANCE_M, Direction::Forward, 2.5)
    );
    // Docking is no fork work yet: no fork command, not even standing still.
    assert!(fork_cmds(&x.on_pose(pose(S + 500 * MS, 20.9, 0.0, 0.0), None)).is_empty());
    assert!(x.on_forks(forks(true, true)).is_empty());
    x.on_pose(moving(pose(2 * S, 21.0, 0.0, 0.0), 0.2), None);
    // Docked: the docking mission is held, and sent on every pose while the forks work.
    assert_eq!(kinds(&arrive(&mut x, 2 * S)), ["M2"]);
    x
}

#[test]
fn the_forks_are_told_only_once_the_forklift_stands_still() {
    let mut x = docked_at_pick();
    assert_eq!(
        kinds(&x.on_pose(moving(pose(2 * S + MS, 21.0, 0.0, 0.0), 0.01), None)),
        ["M2"]
    );
    assert_eq!(
        kinds(&x.on_pose(moving(pose(2 * S + 2 * MS, 21.0, 0.0, 0.0), -0.01), None)),
        ["M2"]
    );
    let a = x.on_pose(moving(pose(2 * S + 3 * MS, 21.0, 0.0, 0.0), 0.004), None);
    assert_eq!(kinds(&a), ["M2", "F1"]);
    let (m, f) = (the_mission(&a), fork_cmds(&a)[0]);
    // The command is stamped like the mission, on the next sequence number, in the base frame.
    assert_eq!(
        (f.header.stamp_ns, f.header.seq, f.header.frame, f.loaded),
        (m.header.stamp_ns, m.header.seq + 1, Frame::Base, 0)
    );
    assert_eq!(
        kinds(&x.on_pose(pose(2 * S + 4 * MS, 21.0, 0.0, 0.0), None)),
        ["M2", "F1"]
    );
}

#[test]
fn a_bin_is_picked_up_carried_set_down_and_the_route_goes_on_home() {
    let mut x = docked_at_pick();
    x.on_pose(pose(3 * S, 21.0, 0.0, 0.0), None);
    // Not yet: lifted but empty, or loaded but down.
    assert!(x.on_forks(forks(false, false)).is_empty());
    assert!(x.on_forks(forks(true, false)).is_empty());
    assert!(x.on_forks(forks(false, true)).is_empty());
    // The bin is up: back out, loaded, in reverse from the station's pose to x.
    let a = x.on_forks(forks(true, true));
    assert_eq!(logs(&a), ["bin picked up at pick"]);
    let u = the_mission(&a);
    assert_eq!(
        (
            u.id,
            u.direction,
            u.cruise_mps,
            u.goal_tolerance_m,
            u.loaded
        ),
        (3, Direction::Reverse, DOCK_MPS, DOCK_TOLERANCE_M, true)
    );
    assert_line(&u.corridor.centre, &[(22.5, 0.0), (20.0, 0.0), (10.0, 0.0)]);
    assert!(at(&u, 10.0, 0.0));
    // The forks are done: their reports count no more, no more commands.
    assert!(x.on_forks(forks(true, true)).is_empty());
    assert!(fork_cmds(&x.on_pose(pose(4 * S, 21.0, 0.0, 0.0), None)).is_empty());
    // At x: on to the drop station, loaded (x → y → drop runs straight on: one leg).
    let c = the_mission(&arrive(&mut x, 5 * S));
    assert_eq!((c.id, c.loaded, c.corridor.width_m), (4, true, 2.5));
    assert_line(
        &c.corridor.centre,
        &[(10.0, -1.5), (10.0, 10.0), (10.0, 20.6)],
    );
    assert!(at(&c, 10.0, 20.0));
    let a = arrive(&mut x, 6 * S);
    assert_eq!(logs(&a), ["docking at drop to set down a bin"]);
    let d = the_mission(&a);
    assert_eq!((d.id, d.loaded), (5, true));
    assert_line(&d.corridor.centre, &[(10.0, 18.5), (10.0, 21.0)]);
    assert_eq!(ids(&arrive(&mut x, 7 * S)), [5]);
    // Lowered: the command says so.
    assert_eq!(
        kinds(&x.on_pose(pose(8 * S, 10.0, 21.0, 1.57), None)),
        ["M5", "F0"]
    );
    assert!(x.on_forks(forks(true, false)).is_empty());
    let a = x.on_forks(forks(false, false));
    assert_eq!(logs(&a), ["bin set down at drop"]);
    let u = the_mission(&a);
    assert_eq!(
        (u.id, u.direction, u.loaded),
        (6, Direction::Reverse, false)
    );
    assert_line(
        &u.corridor.centre,
        &[(10.0, 22.5), (10.0, 20.0), (10.0, 10.0)],
    );
    assert!(at(&u, 10.0, 10.0));
    // From y home, empty: y → x, a turn, x → home.
    let a = the_mission(&arrive(&mut x, 9 * S));
    assert_eq!((a.id, a.loaded), (7, false));
    assert!(at(&a, 10.0, 0.0));
    assert_eq!(ids(&arrive(&mut x, 10 * S)), [8]);
    let done = arrive(&mut x, 11 * S);
    assert_eq!(ids(&done), [8]);
    assert!(logs(&done).is_empty());
    assert!(at(&the_mission(&done), 0.0, 0.0));
}

#[test]
fn forks_not_done_within_forks_timeout_s_stop_the_forklift_at_the_station() {
    let mut x = docked_at_pick();
    // The timeout counts from docking (at 2 s), in the poses' time.
    x.on_pose(pose(3 * S, 21.0, 0.0, 0.0), None);
    assert!(x.on_forks(forks(false, false)).is_empty());
    x.on_pose(pose(12 * S - MS, 21.0, 0.0, 0.0), None);
    assert!(x.on_forks(forks(true, false)).is_empty());
    let a = x.on_pose(pose(12 * S, 21.0, 0.0, 0.0), None);
    assert_eq!(
        logs(&a),
        ["stopped at pick: no bin picked up within 10 s (forks up, empty)"]
    );
    assert!(missions(&a).is_empty());
    // Stopped there for good: the docking mission held, no fork command, nothing counts.
    assert_eq!(
        kinds(&x.on_pose(pose(14 * S, 21.0, 0.0, 0.0), None)),
        ["M2"]
    );
    assert!(x.on_forks(forks(true, true)).is_empty());
    assert!(arrive(&mut x, 15 * S).is_empty());
    assert!(x.stages.is_empty());
}

/// Forks that never report: the forklift does not wait at the station for ever.
#[test]
fn forks_that_never_report_stop_the_forklift_after_forks_timeout_s_too() {
    let mut x = docked_at_pick();
    assert!(logs(&x.on_pose(pose(12 * S - MS, 21.0, 0.0, 0.0), None)).is_empty());
    let a = x.on_pose(pose(12 * S, 21.0, 0.0, 0.0), None);
    assert_eq!(
        logs(&a),
        ["stopped at pick: no bin picked up within 10 s (no forks state came)"]
    );
    assert!(x.stages.is_empty());
}

#[test]
fn a_later_stage_with_no_way_stops_the_forklift_where_it_is_and_says_so() {
    // Only the first way is checked at the start; home → island is found out at the end.
    let mut x = route("home", "island", json!({ "pick": "pick", "drop": "drop" }));
    x.on_pose(pose(0, 0.0, 0.0, 0.0), None);
    arrive(&mut x, S);
    arrive(&mut x, 2 * S);
    x.on_forks(forks(true, true));
    arrive(&mut x, 3 * S);
    arrive(&mut x, 4 * S);
    arrive(&mut x, 5 * S);
    assert_eq!(ids(&x.on_forks(forks(false, false))), [6]);
    let a = arrive(&mut x, 6 * S);
    assert_eq!(
        logs(&a),
        ["stopped at y: to island: no route: no chain of open corridors leads there"]
    );
    // The undocking mission is held: it stays at y.
    assert_eq!(ids(&a), [6]);
}

#[test]
fn a_route_that_starts_at_its_pick_station_docks_at_once() {
    let mut x = route("pick", "home", json!({ "pick": "pick", "drop": "drop" }));
    // Building logs the docking; come by no edge, its corridor is the narrowest there is.
    let a = x.take_actions();
    assert_eq!(logs(&a), ["docking at pick to pick up a bin"]);
    assert!(missions(&a).is_empty());
    let d = the_mission(&x.on_pose(pose(0, 20.0, 0.0, 0.0), None));
    assert_eq!(
        (d.id, d.corridor.width_m),
        (1, roadmap::min_corridor_width_m())
    );
    arrive(&mut x, S);
    // With no edge come in by there is no backing out: straight on to the drop station, from
    // the pick node (pick → x, a turn, x → y → drop).
    let a = x.on_forks(forks(true, true));
    assert_eq!(logs(&a), ["bin picked up at pick"]);
    let c = the_mission(&a);
    assert_eq!((c.id, c.direction, c.loaded), (2, Direction::Forward, true));
    assert!(at(&c, 10.0, 0.0));
    assert_eq!(ids(&arrive(&mut x, 2 * S)), [3]);
}

// ---- under a fleet manager ----

/// Orders for the path through the nodes called `path`.
fn orders(grant: u64, path: &[&str], tasks: &[(usize, Task)], limit_m: f64) -> Orders {
    let m = map();
    Orders {
        grant,
        nodes: path.iter().map(|p| n(&m, p)).collect(),
        edges: path.windows(2).map(|w| e(&m, w[0], w[1])).collect(),
        tasks: tasks.to_vec(),
        limit_m,
    }
}

#[test]
fn before_a_grant_nothing_goes_out_and_empty_orders_are_no_grant() {
    let mut x = fleet_at("home");
    assert!(x.take_actions().is_empty());
    let p = pose(0, 0.0, 0.0, 0.0);
    assert!(x.on_pose(p, None).is_empty());
    assert!(x.on_pose(p, Some(&Orders::default())).is_empty());
    // Grant 0 is none; a grant without edges is no path.
    assert!(
        x.on_pose(p, Some(&orders(0, &["home", "x"], &[], 10.0)))
            .is_empty()
    );
    assert!(
        x.on_pose(p, Some(&orders(1, &["home"], &[], 10.0)))
            .is_empty()
    );
    let m = map();
    assert_eq!(
        Executive::for_fleet(m.clone(), 99, &params(json!({}))).err(),
        Some("no node 99".to_string())
    );
}

#[test]
fn a_grant_is_followed_up_to_its_limit_the_goal_cut_there() {
    let mut x = fleet_at("home");
    let o = orders(1, &["home", "x", "y"], &[], 5.0);
    let a = x.on_pose(pose(0, 0.0, 0.0, 0.0), Some(&o));
    // The grant logged, the progress, then the first leg cut at 5 m (a new id: legs 1 and 2
    // were planned, the cut one is 3).
    assert_eq!(kinds(&a), ["L", "P", "M3"]);
    assert_eq!(logs(&a), ["grant 1: home → x → y"]);
    let Action::Progress {
        progress: p,
        header,
    } = &a[1]
    else {
        panic!("{a:?}")
    };
    assert_eq!(
        *p,
        Progress {
            grant: 1,
            along_m: 0.0,
            done: false,
            tasks_done: 0,
            failed: None
        }
    );
    assert_eq!(
        (header.stamp_ns, header.seq, header.frame),
        (0, 0, Frame::Map)
    );
    let m = the_mission(&a);
    assert!(at(&m, 5.0, 0.0));
    assert_eq!(m.header.seq, 0);
    assert_line(&m.corridor.centre, &[(-1.5, 0.0), (10.6, 0.0)]);
    // Arrived at the cut: it waits there. Stopped long: no corridor is closed.
    assert!(arrive(&mut x, 500 * MS).is_empty());
    assert!(x.on_state(fsm(S, 3, NavState::Stop)).is_empty());
    assert!(x.on_state(fsm(60 * S, 3, NavState::Stop)).is_empty());
    // The progress is the arc length along the path; sent with every pose.
    let a = x.on_pose(pose(S, 4.9, 0.1, 0.0), Some(&o));
    assert_eq!(kinds(&a), ["P", "M3"]);
    assert!((progress(&a)[0].along_m - 4.9).abs() < 1e-9);
    // It never goes back.
    let a = x.on_pose(pose(S + 100 * MS, 3.0, 0.0, 0.0), Some(&o));
    assert!((progress(&a)[0].along_m - 4.9).abs() < 1e-9);
    // 15 m granted: the whole first leg (a new id at once), then the second cut at 15 m.
    let o = orders(1, &["home", "x", "y"], &[], 15.0);
    let a = x.on_pose(pose(S + 200 * MS, 5.0, 0.0, 0.0), Some(&o));
    assert_eq!(kinds(&a), ["P", "M4"]);
    assert!(at(&the_mission(&a), 10.0, 0.0));
    let c = the_mission(&arrive(&mut x, 2 * S));
    assert_eq!(c.id, 5);
    assert!(at(&c, 10.0, 5.0));
    assert_line(&c.corridor.centre, &[(10.0, -1.5), (10.0, 10.6)]);
    let a = x.on_pose(pose(3 * S, 10.0, 2.0, 1.57), Some(&o));
    assert!((progress(&a)[0].along_m - 12.0).abs() < 1e-9);
    // All of it: the goal is y again; arrived there the grant is done.
    let o = orders(1, &["home", "x", "y"], &[], 20.0);
    let a = x.on_pose(pose(3 * S + 100 * MS, 10.0, 5.0, 1.57), Some(&o));
    assert_eq!(kinds(&a), ["P", "M6"]);
    assert!(at(&the_mission(&a), 10.0, 10.0));
    assert_eq!(ids(&arrive(&mut x, 4 * S)), [6]);
    let a = x.on_pose(pose(4 * S + 100 * MS, 10.0, 10.0, 1.57), Some(&o));
    let p = &progress(&a)[0];
    assert!(p.done && (p.along_m - 15.0).abs() < 1e-9, "{p:?}");
}

#[test]
fn a_new_grant_is_taken_only_once_the_last_one_is_done() {
    let mut x = fleet_at("home");
    let first = orders(1, &["home", "x"], &[], 10.0);
    // Granted to its end: no cut, the planned leg goes out as it is.
    assert_eq!(
        kinds(&x.on_pose(pose(0, 0.0, 0.0, 0.0), Some(&first))),
        ["L", "P", "M1"]
    );
    // Grant 2 comes while grant 1 is driven: not taken, nor its limit.
    let second = orders(2, &["x", "y"], &[], 3.0);
    let a = x.on_pose(pose(100 * MS, 5.0, 0.0, 0.0), Some(&second));
    assert_eq!(kinds(&a), ["P"]);
    assert_eq!(progress(&a)[0].grant, 1);
    assert_eq!(ids(&arrive(&mut x, 200 * MS)), [1]);
    let a = x.on_pose(pose(300 * MS, 10.0, 0.0, 0.0), Some(&second));
    assert_eq!(kinds(&a), ["L", "P", "M3"]);
    assert_eq!(logs(&a), ["grant 2: x → y"]);
    assert_eq!(
        progress(&a)[0],
        Progress {
            grant: 2,
            along_m: 0.0,
            done: false,
            tasks_done: 0,
            failed: None
        }
    );
    assert!(at(&the_mission(&a), 10.0, 3.0));
}

#[test]
fn a_grant_that_does_not_start_where_the_forklift_is_is_driven_anyway() {
    // Nothing checks the grant's first node against where the forklift stands (the orders
    // are checked against the map only): standing at home, it is sent up x → y.
    let mut x = fleet_at("home");
    let o = orders(1, &["x", "y"], &[], 10.0);
    let a = x.on_pose(pose(0, 0.0, 0.0, 0.0), Some(&o));
    assert_eq!(kinds(&a), ["L", "P", "M1"]);
    assert!(at(&the_mission(&a), 10.0, 10.0));
}

#[test]
fn a_task_on_the_path_docks_picks_up_backs_out_under_the_limit_and_goes_on() {
    let mut x = fleet_at("home");
    let path = ["home", "x", "pick", "x", "y"];
    // Pass 0 home → x, 1 x → pick, 2 pick → x (the way out of the station), 3 x → y; the pick
    // at path node 2; 25 m granted: 5 m into the way out.
    let o = orders(1, &path, &[(2, Task::Pick)], 25.0);
    let a = x.on_pose(pose(0, 0.0, 0.0, 0.0), Some(&o));
    assert_eq!(logs(&a), ["grant 1: home → x → pick → x → y"]);
    let leg = the_mission(&a);
    assert_eq!(leg.id, 1);
    assert!(at(&leg, 20.0, 0.0));
    let a = arrive(&mut x, S);
    assert_eq!(logs(&a), ["docking at pick to pick up a bin"]);
    assert_eq!(the_mission(&a).corridor.width_m, 2.5);
    assert_eq!(ids(&arrive(&mut x, 2 * S)), [2]);
    let a = x.on_pose(pose(3 * S, 21.0, 0.0, 0.0), Some(&o));
    assert_eq!(kinds(&a), ["P", "M2", "F1"]);
    assert_eq!(progress(&a)[0].tasks_done, 0);
    // Picked up: the way out, cut at 25 m (5 m along pick → x: a new id).
    let a = x.on_forks(forks(true, true));
    assert_eq!(logs(&a), ["bin picked up at pick"]);
    let u = the_mission(&a);
    assert_eq!((u.id, u.direction, u.loaded), (4, Direction::Reverse, true));
    assert!(at(&u, 15.0, 0.0));
    assert_line(&u.corridor.centre, &[(22.5, 0.0), (20.0, 0.0), (10.0, 0.0)]);
    let a = x.on_pose(pose(4 * S, 17.0, 0.0, 0.0), Some(&o));
    let p = &progress(&a)[0];
    assert_eq!(p.tasks_done, 1);
    assert!((p.along_m - 23.0).abs() < 1e-9, "{p:?}");
    // At the cut: waits.
    assert!(arrive(&mut x, 5 * S).is_empty());
    // Granted to the end: out to x, then on x → y, forward, still loaded.
    let o = orders(1, &path, &[(2, Task::Pick)], 40.0);
    let u = the_mission(&x.on_pose(pose(6 * S, 15.0, 0.0, 0.0), Some(&o)));
    assert_eq!(u.id, 5);
    assert!(at(&u, 10.0, 0.0));
    let c = the_mission(&arrive(&mut x, 7 * S));
    assert_eq!((c.id, c.direction, c.loaded), (6, Direction::Forward, true));
    assert!(at(&c, 10.0, 10.0));
    let p = &progress(&x.on_pose(pose(7 * S + 500 * MS, 10.0, 10.0, 1.57), Some(&o)))[0];
    assert!(!p.done && (p.along_m - 40.0).abs() < 1e-9, "{p:?}");
    arrive(&mut x, 8 * S);
    let p = &progress(&x.on_pose(pose(9 * S, 10.0, 10.0, 1.57), Some(&o)))[0];
    assert!(
        p.done && p.tasks_done == 1 && (p.along_m - 40.0).abs() < 1e-9,
        "{p:?}"
    );
}

#[test]
fn tasks_outside_the_path_are_left_out() {
    let mut x = fleet_at("home");
    let o = orders(1, &["home", "x"], &[(5, Task::Drop)], 10.0);
    let a = x.on_pose(pose(0, 0.0, 0.0, 0.0), Some(&o));
    assert!(at(&the_mission(&a), 10.0, 0.0));
    assert_eq!(ids(&arrive(&mut x, S)), [1]);
    assert!(progress(&x.on_pose(pose(2 * S, 10.0, 0.0, 0.0), Some(&o)))[0].done);
}

#[test]
fn out_of_a_dead_end_it_faces_the_first_pass_is_driven_in_reverse() {
    let path = ["park", "home", "x"];
    let o = orders(1, &path, &[], 15.0);
    // At park (1.6 m wide: no room to turn), facing away from home: park → home in reverse,
    // no faster than REVERSE_MPS, then a leg of its own on to x.
    let mut x = fleet_at("park");
    let a = x.on_pose(pose(0, -5.0, 0.0, std::f64::consts::PI), Some(&o));
    let r = the_mission(&a);
    assert_eq!(
        (r.id, r.direction, r.cruise_mps),
        (1, Direction::Reverse, REVERSE_MPS)
    );
    assert!(at(&r, 0.0, 0.0));
    assert_line(&r.corridor.centre, &[(-6.5, 0.0), (0.6, 0.0)]);
    let f = the_mission(&arrive(&mut x, S));
    assert_eq!(
        (f.id, f.direction, f.cruise_mps),
        (2, Direction::Forward, 1.0)
    );
    assert!(at(&f, 10.0, 0.0));
    // Facing home: one leg, forward.
    let mut x = fleet_at("park");
    let a = x.on_pose(pose(0, -5.0, 0.0, 0.0), Some(&o));
    let m = the_mission(&a);
    assert_eq!((m.id, m.direction), (1, Direction::Forward));
    assert!(at(&m, 10.0, 0.0));
    // At home, with room to turn: forward whatever the heading.
    let mut x = fleet_at("home");
    let o = orders(1, &["home", "x"], &[], 10.0);
    let m = the_mission(&x.on_pose(pose(0, 0.0, 0.0, std::f64::consts::PI), Some(&o)));
    assert_eq!(m.direction, Direction::Forward);
}

#[test]
fn under_a_fleet_manager_a_route_closes_no_corridor() {
    let mut x = route("home", "y", json!({}));
    x.under_manager();
    x.on_pose(pose(0, 5.0, 0.0, 0.0), None);
    assert!(x.on_state(fsm(S, 1, NavState::Stop)).is_empty());
    assert!(x.on_state(fsm(100 * S, 1, NavState::Stop)).is_empty());
    assert_eq!(ids(&arrive(&mut x, 101 * S)), [2]);
}
