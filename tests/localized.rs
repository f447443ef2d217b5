//! `dataflows/localized.yml`: the pose from the `localization` node (the simulated scans matched
//! on the scenario's site map, fused with the drifting wheel odometry) instead of the
//! simulator's; the ground truth judges the runs and the node's poses.

use forkflow_tests::{graph, run_on, shipped};

#[test]
fn every_shipped_scenario_goes_as_with_the_simulators_pose_on_the_localized_pose() {
    let localized = graph("localized");
    let default = forkflow_tests::graph_variant("dataflow.yml", &[]);
    let mut rows = Vec::new();
    for name in shipped() {
        let with_truth = run_on(&default, &name).report;
        let run = run_on(&localized, &name);
        assert_eq!(run.error, None, "{name}");
        let r = &run.report;
        // The same outcome as with the simulator's pose, touching nothing.
        assert_eq!(
            r.success, with_truth.success,
            "{name}: {}\n{:?}",
            r.reason, r.states
        );
        assert_eq!((r.collisions, r.corridor_violations), (0, 0), "{name}");
        // The node's poses, judged at their stamps against the truth: every tick's, and close.
        let e = r
            .localization
            .unwrap_or_else(|| panic!("{name}: no localization poses judged"));
        assert!(
            e.poses as f64 >= 0.9 * r.sim_time_s / 0.05,
            "{name}: {} poses in {} s",
            e.poses,
            r.sim_time_s
        );
        // Where boxes fix the pose along the corridor it is within 5 cm at the 99th percentile;
        // in a corridor with only its walls (lateral_offset, misaligned) nothing does, and the
        // wheel odometry's drift along it shows (under 8 cm on these runs). The heading: 1°.
        assert!(e.p99_m <= 0.08, "{name}: {e:?}");
        assert!(e.p99_deg <= 1.0, "{name}: {e:?}");
        rows.push((name, e));
    }
    for (name, e) in &rows {
        println!(
            "{name:<15} position p50 {:.3} p99 {:.3} max {:.3} m, heading p50 {:.2} p99 {:.2} max {:.2}°, {} poses",
            e.p50_m, e.p99_m, e.max_m, e.p50_deg, e.p99_deg, e.max_deg, e.poses
        );
    }
    // Most of them meet the 5 cm.
    let within = rows.iter().filter(|(_, e)| e.p99_m <= 0.05).count();
    assert!(within * 3 >= rows.len() * 2, "{rows:?}");
}
