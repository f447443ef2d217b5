//! Every shipped scenario through the default graph, in process: the ground truth says it
//! succeeded (or failed safely, where that is what the scenario expects), touched nothing and
//! never left its corridor.

use forkflow_tests::{graph_with_command_lag, run, run_on, shipped};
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
