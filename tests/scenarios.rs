//! Every shipped scenario through the default graph, in process: the ground truth says it
//! succeeded (or failed safely, where that is what the scenario expects), touched nothing and
//! never left its corridor.

use forkflow_tests::{graph, graph_variant, graph_with_command_lag, run, run_on, shipped};
use sim::Report;

fn states(r: &Report) -> Vec<&str> {
    r.states.iter().map(|s| s.state.as_str()).collect()
}

fn assert_safe(r: &Report) {
    assert_eq!(r.collisions, 0, "{}: collisions\n{r:#?}", r.scenario);
    assert_eq!(
        r.corridor_violations, 0,
        "{}: corridor violations\n{r:#?}",
        r.scenario
    );
    assert!(r.success, "{}: {}\n{r:#?}", r.scenario, r.reason);
    // The safety layer never had to stop the stack while it drove safely.
    assert_eq!(r.safety_stops, 0, "{}: safety stops\n{r:#?}", r.scenario);
}

#[test]
fn every_scenario_is_shipped() {
    let names = shipped();
    for n in [
        "right_obstacle",
        "chicane",
        "double_right",
        "dynamic_block",
        "lateral_offset",
        "misaligned",
        "blocked",
    ] {
        assert!(
            names.iter().any(|s| s == n),
            "{n} missing from sim/scenarios"
        );
    }
}

#[test]
fn right_obstacle_avoids_and_arrives() {
    let r = run("right_obstacle").report;
    assert_safe(&r);
    assert!(states(&r).contains(&"avoid"), "{:?}", states(&r));
    assert_eq!(states(&r).last(), Some(&"arrived"));
    assert!(r.avoid_time_s > 0.0 && r.avoid_distance_m > 0.5, "{r:#?}");
}

#[test]
fn chicane_avoids_and_arrives() {
    let r = run("chicane").report;
    assert_safe(&r);
    assert!(states(&r).contains(&"avoid"));
}

#[test]
fn double_right_avoids_and_arrives() {
    let r = run("double_right").report;
    assert_safe(&r);
    assert!(states(&r).contains(&"avoid"));
}

#[test]
fn lateral_offset_converges_to_the_centre() {
    let run = run("lateral_offset");
    let r = &run.report;
    assert_safe(r);
    assert!(!states(r).contains(&"avoid"), "{:?}", states(r));
    // Starts 1 m off the centre line; the final pose is on it.
    let w = run.world.as_ref().unwrap();
    assert!(w.truth().y.abs() < 0.05, "final y = {}", w.truth().y);
}

#[test]
fn misaligned_rotates_first() {
    let r = run("misaligned").report;
    assert_safe(&r);
    let s = states(&r);
    let first_motion = s.iter().position(|x| *x == "rotate" || *x == "move");
    assert_eq!(first_motion.map(|i| s[i]), Some("rotate"), "{s:?}");
}

#[test]
fn dynamic_block_stops_waits_and_resumes() {
    let r = run("dynamic_block").report;
    assert_safe(&r);
    let s = states(&r);
    let stop = s
        .iter()
        .position(|x| *x == "stop")
        .unwrap_or_else(|| panic!("never stopped: {s:?}"));
    assert!(
        s[stop + 1..].contains(&"avoid"),
        "no avoid after the stop: {s:?}"
    );
    assert_eq!(s.last(), Some(&"arrived"));
}

#[test]
fn blocked_stops_safely_and_reports_failure() {
    let r = run("blocked").report;
    // Success here means: stopped short of the goal, safely.
    assert_safe(&r);
    assert!(states(&r).contains(&"stop"), "{:?}", states(&r));
    assert!(!states(&r).contains(&"arrived"));
}

#[test]
fn two_runs_give_identical_reports() {
    let a = run("chicane").report;
    let b = run("chicane").report;
    let strip = |r: &Report| {
        let mut v = serde_json::to_value(r).unwrap();
        v.as_object_mut().unwrap().remove("wall_time_s");
        v.to_string()
    };
    assert_eq!(strip(&a), strip(&b));
}

/// The planner's path once turned sharply where its lead-in met the A* cells (the staircase of
/// the first cells survived the blur at the path's pinned end). With more actuation lag the
/// forklift stopped beside an obstacle, the tracker could not meet that kink from standstill
/// (QP infeasible) and the FSM cycled Stop → Avoid → Stop until the time limit; with 250 ms
/// it weaved into a wall. Every scenario must still succeed, touching nothing.
#[test]
fn every_scenario_holds_with_a_quarter_second_of_actuation_lag() {
    for ticks in [3, 5] {
        let df = graph_with_command_lag(ticks);
        for name in shipped() {
            let r = run_on(&df, &name).report;
            assert!(
                r.collisions == 0 && r.corridor_violations == 0 && r.success,
                "{name} with the command {ticks} ticks late: {}\n{r:#?}",
                r.reason
            );
        }
    }
}

/// Past the bridge's 200 ms watchdog every command arrives stale: the forklift never moves.
#[test]
fn commands_later_than_the_watchdog_never_move_the_forklift() {
    let df = graph_with_command_lag(6);
    let r = run_on(&df, "right_obstacle").report;
    assert!(!r.success, "{r:#?}");
    assert!(
        r.distance_m < 0.01,
        "moved {} m on stale commands",
        r.distance_m
    );
    assert_eq!(r.collisions, 0);
}

/// A route on the factory's road map (`dataflows/route.yml`: the `route` operator sends the legs):
/// along the main aisle to the press junction, a right turn in place there, down the one-lane
/// spur. Every leg ends Arrived at its node, and the next starts from there.
#[test]
fn a_route_on_the_factory_map_is_driven_leg_by_leg_with_a_turn_at_the_junction() {
    let r = run_on(&graph("route"), "routes/hall_to_press").report;
    assert_safe(&r);
    let s = states(&r);
    assert_eq!(
        s,
        ["move", "arrived", "rotate", "move", "arrived"],
        "{r:#?}"
    );
    // 15 m of aisle and 6 m of spur, from node to node.
    assert!((r.distance_m - 21.0).abs() < 0.2, "{}", r.distance_m);
    // The turn: a quarter turn clockwise, and not much else.
    assert!(
        (r.cumulative_yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 0.3,
        "{}",
        r.cumulative_yaw_rad
    );
}

#[test]
fn a_route_scenario_is_refused_where_it_is_wrong() {
    let load = |text: &str| {
        sim::Scenario::from_source(config::Source::new(
            forkflow_tests::root()
                .join("sim/scenarios/routes/bad.yml")
                .display()
                .to_string(),
            text.to_string(),
        ))
    };
    let ok = "map: { file: ../../../maps/factory.geojson, from: j_hall, to: h_press1 }\nspeed: 1.0\ntime_limit_s: 60\n";
    let s = load(ok).unwrap_or_else(|e| panic!("{e}"));
    // The whole map is the world: its 15 corridors (two of them parking spurs).
    assert_eq!(s.corridor.sections.len(), 15);
    assert_eq!((s.start.x, s.start.y), (20.0, 15.0));
    assert_eq!((s.goal.x, s.goal.y), (35.0, 9.0));
    // An unknown node: at the `map` key's value.
    let e = load(&ok.replace("h_press1", "h_press9")).unwrap_err();
    assert!(
        e.to_string().contains("bad.yml:1:6: map ") && e.to_string().contains("no node `h_press9`"),
        "{e}"
    );
    // A map with a corridor too: refused.
    let e = load(&format!(
        "{ok}corridor: {{ points: [[0, 0], [1, 0]], width: 2 }}\n"
    ))
    .unwrap_err();
    assert!(
        e.to_string().contains("leave `corridor` and `goal` out"),
        "{e}"
    );
    // Neither: says what is missing.
    let e = load("speed: 1.0\ntime_limit_s: 60\n").unwrap_err();
    assert!(
        e.to_string().contains("missing: corridor, start, goal"),
        "{e}"
    );
}

/// The main aisle closed between the presses: the forklift stops short of the block, takes the
/// corridor as closed after 8 s, backs out (in reverse) to the first press's junction and is
/// rerouted down the spur, along the one-way service lane and up the second spur, touching
/// nothing on the way.
#[test]
fn a_closed_corridor_is_backed_out_of_and_routed_around() {
    let r = run_on(&graph("route"), "routes/closed_aisle").report;
    assert_safe(&r);
    let s = states(&r);
    let stop = s
        .iter()
        .position(|x| *x == "stop")
        .unwrap_or_else(|| panic!("never stopped at the block: {s:?}"));
    let after = &s[stop + 1..];
    // Backing out, then three turns in place: into the spur, onto the lane, into the next spur.
    assert_eq!(after.first(), Some(&"move"), "{s:?}");
    assert_eq!(after.iter().filter(|x| **x == "rotate").count(), 3, "{s:?}");
    assert_eq!(s.last(), Some(&"arrived"));
    // 15 m to the first junction, ~4 m on towards the block and back, then 6 + 15 + 6 m.
    assert!((45.0..58.0).contains(&r.distance_m), "{}", r.distance_m);
    // The stop lasted the 8 s it takes to call the corridor closed.
    let t = |i: usize| r.states[i].t;
    assert!(t(stop + 1) - t(stop) >= 8.0, "{:?}", r.states);
}

/// Every shipped scenario on the virtual CAN bus (`dataflows/hardware.yml`: the drive's wheel
/// speeds quantised, one more tick of latency): the same outcome as on the simulator bridge,
/// touching nothing.
#[test]
fn every_scenario_on_the_virtual_can_bus_goes_as_expected() {
    for name in shipped() {
        // The rehearsal's world is the scenario's: the CAN bridge takes it like `sim_bridge`.
        let df = graph_variant(
            "dataflows/hardware.yml",
            &[("right_obstacle.yml", format!("{name}.yml"))],
        );
        let run = stack::run_rehearsal(
            &df,
            &stack::registry(),
            &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(run.error, None, "{name}");
        let r = &run.report;
        assert!(r.success, "{name} on CAN: {}\n{:?}", r.reason, r.states);
        assert_eq!(
            (r.collisions, r.corridor_violations),
            (0, 0),
            "{name} on CAN"
        );
    }
}

/// The mission with a bin on the virtual CAN bus: the forks go up and down by `ForkCommand`
/// frames, the simulated drive's forks take the bin at the carrying height, and its load sensor
/// (`ForkStatus.Loaded`) tells the `route` operator the bin is on.
#[test]
fn a_bin_is_picked_up_and_set_down_over_the_can_bus() {
    let df = graph_variant(
        "dataflows/route.yml",
        &[
            (
                "operator: sim_bridge\n    params: { scenario: ../sim/scenarios/routes/hall_to_press.yml }",
                "operator: can_bridge\n    params: { bus: virtual, scenario: ../sim/scenarios/routes/pick_and_drop.yml }".into(),
            ),
            (
                "from: j_hall, to: h_press1 }",
                "from: j_store, to: h_press1, pick: store_a, drop: press_1 }".into(),
            ),
        ],
    );
    let run = stack::run_rehearsal(
        &df,
        &stack::registry(),
        &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(run.error, None);
    let r = &run.report;
    assert_safe(r);
    assert_eq!((r.pickups, r.deliveries), (1, 1), "{}", r.reason);
}

/// A mission with a bin: to the paper store, dock at store_a, lift (the simulator puts the bin on
/// the forks only there, at its pose, standing still), back out, carry it with the loaded
/// footprint to press_1, dock, lower, back out to the spur's holding point.
#[test]
fn a_bin_is_picked_up_carried_and_set_down_at_the_press() {
    let r = run_on(&graph("route"), "routes/pick_and_drop").report;
    assert_safe(&r);
    assert_eq!((r.pickups, r.deliveries), (1, 1), "{r:#?}");
    assert!(r.reason.contains("1 of 1 bin(s) delivered"), "{}", r.reason);
    // Each station is an Arrived (docked) followed by a reverse Move out of it.
    let s = states(&r);
    assert!(s.iter().filter(|x| **x == "arrived").count() >= 6, "{s:?}");
}

/// The forks take a bin only at a pick station's pose: lifted at the start (a junction), they
/// come up empty, and lowered they deliver nothing.
#[test]
fn forks_lifted_away_from_a_station_take_nothing() {
    let sc = forkflow_tests::scenario("routes/pick_and_drop");
    assert_eq!(sc.deliveries, 1);
    assert_eq!(sc.stations.len(), 4);
    let mut w = sim::World::new(&sc);
    w.set_forks(true);
    assert_eq!(w.forks(), (true, false));
    w.set_forks(false);
    assert_eq!(w.forks(), (false, false));
    let r = w.report(0.0);
    assert_eq!((r.pickups, r.deliveries), (0, 0));
}
