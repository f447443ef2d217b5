//! The whole stack on the CAN path: `dataflows/hardware.yml` (the default graph with the
//! `can_bridge` on the virtual bus in place of the `sim_bridge`) completes `right_obstacle`,
//! judged by the simulator's ground truth, beside the same scenario through the default graph.

use std::path::{Path, PathBuf};

use flow::{Dataflow, InProcess, Outcome, Registry};
use sim::Report;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn registry() -> Registry {
    stack::registry()
}

fn hardware() -> Dataflow {
    Dataflow::load(&root().join("dataflows/hardware.yml"), &registry())
        .unwrap_or_else(|e| panic!("{e}"))
}

fn row(name: &str, a: String, b: String) {
    println!("{name:<28}{a:>14}{b:>14}");
}

#[test]
fn the_hardware_graph_is_the_default_graph_with_the_can_bridge() {
    let reg = registry();
    let hw = hardware();
    let default =
        Dataflow::load(&root().join("dataflow.yml"), &reg).unwrap_or_else(|e| panic!("{e}"));
    let ids = |d: &Dataflow| {
        d.nodes()
            .iter()
            .map(|n| n.id().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(ids(&hw), ids(&default));
    let b = hw.find("bridge").unwrap();
    assert_eq!(hw.node(b).operator(), Some("can_bridge"));
    let links = |d: &Dataflow| {
        let mut l: Vec<String> = d
            .links()
            .map(|(to, inp)| {
                format!(
                    "{}.{} <- {} (delay {})",
                    d.node(to).id(),
                    inp.name,
                    d.node(inp.from).id(),
                    inp.delay
                )
            })
            .collect();
        l.sort();
        l
    };
    assert_eq!(links(&hw), links(&default));
    // The registry's factory builds it (the CAN bridge makes its bus and simulated drive), and a
    // few ticks of the plain in-process executor run.
    let mut ex = InProcess::new(&hw, &reg).unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..10 {
        assert_eq!(
            ex.tick(&mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {}),
            Ok(None)
        );
    }
}

#[test]
fn right_obstacle_on_the_virtual_can_bus_arrives_with_no_collision() {
    let reg = registry();
    let hw = hardware();
    // The plain executor, everything from the registry: the run ends with the simulator's report.
    let mut ex = InProcess::new(&hw, &reg).unwrap_or_else(|e| panic!("{e}"));
    let started = std::time::Instant::now();
    let outcome = ex.run(
        60 * 20 + 10,
        &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
    );
    let wall = started.elapsed().as_secs_f64();
    let Ok(Outcome::Finished(f)) = outcome else {
        panic!("{outcome:?}")
    };
    let can: Report = *f.report.expect("the bridge ends the run with its report");
    assert!(f.success && can.success, "{}", can.reason);
    assert_eq!(can.collisions, 0, "{can:#?}");
    assert_eq!(can.corridor_violations, 0, "{can:#?}");
    let states: Vec<&str> = can.states.iter().map(|s| s.state.as_str()).collect();
    assert!(states.contains(&"avoid"), "{states:?}");
    assert_eq!(states.last(), Some(&"arrived"));

    // The same through the rehearsal helper, for the bridge's and the drive's counts.
    let run = stack::run_rehearsal(&hw, &reg, &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {})
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(run.error, None);
    assert_eq!(
        run.report.distance_m, can.distance_m,
        "two runs, the same bytes"
    );
    let s = run.stats;
    let d = run.drive;
    assert_eq!(s.dropped(), 0, "{s:?}");
    assert_eq!(
        (d.dropped_checksum, d.dropped_length, d.dropped_counter),
        (0, 0, 0)
    );
    assert_eq!(
        d.heartbeat_trips, 0,
        "the drive lost the bridge's heartbeat: {d:?}"
    );
    assert_eq!(s.stop_ticks.total(), 0, "{:?}", s.stop_ticks);
    assert_eq!(s.send_failures + s.error_frames + s.bus_off_events, 0);

    // Beside the default graph on the same scenario (the simulator bridge, no CAN).
    let default =
        Dataflow::load(&root().join("dataflow.yml"), &reg).unwrap_or_else(|e| panic!("{e}"));
    let scenario = sim::Scenario::load(root().join("sim/scenarios/right_obstacle.yml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let simr = stack::run_scenario(
        &default,
        &reg,
        &scenario,
        &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
    )
    .unwrap_or_else(|e| panic!("{e}"))
    .report;
    println!(
        "{:<28}{:>14}{:>14}",
        "right_obstacle", "can (virtual)", "sim_bridge"
    );
    let f3 = |x: f64| format!("{x:.3}");
    row("success", can.success.to_string(), simr.success.to_string());
    row(
        "distance traveled (m)",
        f3(can.distance_m),
        f3(simr.distance_m),
    );
    row(
        "energy expended (J)",
        format!("{:.1}", can.energy_j),
        format!("{:.1}", simr.energy_j),
    );
    row(
        "time in avoid state (s)",
        format!("{:.2}", can.avoid_time_s),
        format!("{:.2}", simr.avoid_time_s),
    );
    row(
        "distance in avoid (m)",
        f3(can.avoid_distance_m),
        f3(simr.avoid_distance_m),
    );
    row(
        "cumulative angle (rad)",
        f3(can.cumulative_yaw_rad),
        f3(simr.cumulative_yaw_rad),
    );
    row(
        "collisions (steps)",
        can.collisions.to_string(),
        simr.collisions.to_string(),
    );
    row(
        "corridor violations",
        can.corridor_violations.to_string(),
        simr.corridor_violations.to_string(),
    );
    row(
        "min clearance (m)",
        f3(can.min_clearance_m.unwrap_or(f64::NAN)),
        f3(simr.min_clearance_m.unwrap_or(f64::NAN)),
    );
    row(
        "max lateral error (m)",
        f3(can.max_lateral_error_m),
        f3(simr.max_lateral_error_m),
    );
    row(
        "sim time (s)",
        format!("{:.2}", can.sim_time_s),
        format!("{:.2}", simr.sim_time_s),
    );
    println!("can run wall time {wall:.1} s; bridge {s:?}");
    // The CAN path adds at most a tick of latency and 1 mm odometry steps: the run is the same
    // run, within a few percent.
    assert!(simr.success);
    assert!((can.distance_m - simr.distance_m).abs() < 0.05 * simr.distance_m);
    assert!((can.sim_time_s - simr.sim_time_s).abs() < 0.1 * simr.sim_time_s);
}
