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
        // The goals: within 5 cm at the 99th percentile and 1°; at the median within 2 cm where
        // boxes fix the pose along the corridor — in one with only its walls (lateral_offset,
        // misaligned) nothing does, and the wheel odometry's drift along it shows (0.023 m at
        // the median on these runs; under 3 cm asked).
        assert!(e.p99_m <= 0.05, "{name}: {e:?}");
        assert!(e.p99_deg <= 1.0, "{name}: {e:?}");
        let bare = matches!(name.as_str(), "lateral_offset" | "misaligned");
        assert!(e.p50_m <= if bare { 0.03 } else { 0.02 }, "{name}: {e:?}");
        rows.push((name, e));
    }
    for (name, e) in &rows {
        println!(
            "{name:<15} position p50 {:.3} p99 {:.3} max {:.3} m, heading p50 {:.2} p99 {:.2} max {:.2}°, {} poses",
            e.p50_m, e.p99_m, e.max_m, e.p50_deg, e.p99_deg, e.max_deg, e.poses
        );
    }
    // Where boxes fix the pose, most are within a centimetre at the median (the map's walls
    // through its cells' centres, the match refined between lattice points: before, 2–3 cm).
    let close = rows.iter().filter(|(_, e)| e.p50_m <= 0.01).count();
    assert!(close * 3 >= rows.len() * 2, "{rows:?}");
}

/// The truck drives off its map: localization on a site map that ends 6 m down the corridor.
/// Past it the scans stop matching, the node goes lost and sends no pose, and the FSM stops the
/// truck, saying why; the truth: it stands, touching nothing, short of the goal.
#[test]
fn off_its_map_localization_is_lost_and_the_fsm_stops_the_truck_saying_why() {
    use std::sync::{Arc, Mutex};

    let scenario = forkflow_tests::scenario("right_obstacle");
    let world = sim::World::new(&scenario);
    // The world's static segments cut at x = 6 m: the map of a site that ends there.
    const END_M: f64 = 6.0;
    let segs: Vec<(msgs::Point2, msgs::Point2)> = world
        .static_segments()
        .iter()
        .filter_map(|s| {
            let (mut a, mut b) = (s.a, s.b);
            if a.x > b.x {
                std::mem::swap(&mut a, &mut b);
            }
            if a.x > END_M {
                return None;
            }
            if b.x > END_M {
                let f = (END_M - a.x) / (b.x - a.x);
                b = msgs::Point2::new(END_M, a.y + f * (b.y - a.y));
            }
            Some((a, b))
        })
        .collect();
    let bounds = localization::map::Bounds::around(&segs, 1.0)
        .unwrap()
        .centred_on_multiples(0.05);
    let site = localization::map::rasterize(&segs, bounds, 0.05).unwrap();
    let st = scenario.start;
    let params: localization::operator::LocalizationParams = serde_json::from_value(
        serde_json::json!({ "filter": { "initial_pose": [st.x, st.y, st.yaw] } }),
    )
    .unwrap();

    let df = graph("localized");
    let slot: sim_bridge::WorldSlot = Arc::new(Mutex::new(None));
    let overrides: Vec<(String, Box<dyn flow::Operator>)> = vec![
        (
            "bridge".into(),
            Box::new(sim_bridge::SimBridge::new(&scenario, 50, 200).with_slot(slot.clone())),
        ),
        (
            "mission".into(),
            Box::new(sim_bridge::MissionSource::new(&scenario, 1.0)),
        ),
        (
            "localization".into(),
            localization::operator::for_map(&site, &params).unwrap(),
        ),
    ];
    let mut ex = flow::InProcess::with_overrides(&df, &stack::registry(), overrides).unwrap();
    let mut causes: Vec<(u64, String)> = Vec::new();
    let mut lost_at = None;
    let mut poses_after_lost = 0;
    let mut observe =
        |tick: u64, node: &str, output: &str, msg: &msgs::Msg| match (node, output, msg) {
            ("fsm", "state", msgs::Msg::FsmState(s)) => {
                let c = s.cause.as_str().to_string();
                if causes.last().is_none_or(|(_, l)| *l != c) {
                    causes.push((tick, c));
                }
            }
            ("localization", "status", msgs::Msg::Localization(l))
                if l.state == msgs::LocalizationState::Lost && lost_at.is_none() =>
            {
                lost_at = Some(tick);
            }
            ("localization", "pose", _) if lost_at.is_some_and(|t| tick > t) => {
                poses_after_lost += 1
            }
            _ => {}
        };
    // 30 s of sim time: long enough to reach the goal on a whole map.
    let _ = ex.run(600, &mut observe).unwrap();
    let world = slot.lock().unwrap().take();
    let world = world.unwrap_or_else(|| panic!("no world; causes {causes:?}"));
    let lost_at = lost_at.unwrap_or_else(|| panic!("never lost; causes {causes:?}"));
    assert_eq!(poses_after_lost, 0, "poses sent while lost");
    let said = causes
        .iter()
        .find(|(_, c)| c.starts_with("localization lost"))
        .unwrap_or_else(|| panic!("the FSM never said it: {causes:?}"));
    assert!(
        said.0 >= lost_at,
        "{said:?} before the loss at tick {lost_at}"
    );
    let truth = world.truth();
    let r = world.report(0.0);
    assert_eq!((r.collisions, r.corridor_violations), (0, 0), "{causes:?}");
    // It went past the map's end (that is what lost it) and stopped soon after, far short of the
    // goal at 19 m, and stands. (Before the regain had to pin the pose down, a wide match on the
    // featureless walls "regained" it at a wrong place and the truck drove on to x = 22.4 m.)
    assert!(
        truth.x > END_M - 1.0 && truth.x < END_M + 3.0,
        "stopped at {truth:?}; causes {causes:?}"
    );
    // And it stayed lost: no regain on walls that fix nothing along the corridor.
    assert!(
        !causes
            .iter()
            .any(|(t, c)| *t > said.0 && c.starts_with("localization regained")),
        "{causes:?}"
    );
    assert!(
        world.truth_twist().v.abs() < 0.05,
        "{:?}",
        world.truth_twist()
    );
    println!(
        "lost at tick {lost_at}, stood at x = {:.2} m: {said:?}",
        truth.x
    );
}

/// `dataflows/route_localized.yml`: the routes on the factory's road map with every stage placed
/// by the `localization` node on the factory's site map — the aisle and the press spur, a bin
/// picked up and set down, a closed aisle backed out of and routed around — go as with the
/// simulator's pose (`dataflows/route.yml`), touching nothing, the pose judged at every tick.
#[test]
fn the_routes_go_on_the_localized_pose_as_on_the_simulators() {
    let localized = graph("route_localized");
    let truth = graph("route");
    for name in [
        "routes/hall_to_press",
        "routes/pick_and_drop",
        "routes/closed_aisle",
    ] {
        let with_truth = run_on(&truth, name).report;
        let run = run_on(&localized, name);
        assert_eq!(run.error, None, "{name}");
        let r = &run.report;
        assert!(
            r.success && with_truth.success,
            "{name}: {}\n{:?}",
            r.reason,
            r.states
        );
        assert_eq!(r.deliveries, with_truth.deliveries, "{name}");
        assert_eq!((r.collisions, r.corridor_violations), (0, 0), "{name}");
        let e = r
            .localization
            .unwrap_or_else(|| panic!("{name}: no localization poses judged"));
        assert!(e.poses as f64 >= 0.9 * r.sim_time_s / 0.05, "{name}: {e:?}");
        assert!(e.p99_m <= 0.05 && e.p99_deg <= 1.0, "{name}: {e:?}");
        assert!(e.p50_m <= 0.02, "{name}: {e:?}");
        println!(
            "{name:<22} position p50 {:.3} p99 {:.3} max {:.3} m, heading p50 {:.2} p99 {:.2} max {:.2}°, {} poses",
            e.p50_m, e.p99_m, e.max_m, e.p50_deg, e.p99_deg, e.max_deg, e.poses
        );
    }
}

/// `dataflows/truck.yml`, the graph for a real truck, holds nothing simulated: the drive on
/// SocketCAN without a scenario, the scans from the SICK driver (not an emulator, not a
/// simulated world), the pose from localization, the mission from the road map; and every stage
/// that reads a pose reads the localized one.
#[test]
fn the_truck_graph_holds_nothing_simulated() {
    let df = graph("truck");
    let op = |id: &str| {
        df.node(df.find(id).unwrap())
            .operator()
            .unwrap()
            .to_string()
    };
    let params = |id: &str| {
        df.node(df.find(id).unwrap())
            .params
            .clone()
            .unwrap_or_default()
    };
    for n in df.nodes() {
        let o = n.operator().unwrap_or("");
        assert!(
            !["sim_bridge", "sick_emulator", "mission_source"].contains(&o),
            "`{}` is simulated ({o})",
            n.id()
        );
    }
    assert_eq!(op("bridge"), "can_bridge");
    assert_eq!(params("bridge")["bus"], "socketcan");
    assert!(params("bridge").get("scenario").is_none());
    assert_eq!(op("scanner"), "sick_scanner");
    assert_eq!(op("localization"), "localization");
    assert_eq!(op("mission"), "route");
    // The stack shares a process; the drivers and the safety layer have their own.
    let procs: Vec<(String, Vec<&str>)> = df
        .processes_on(flow::MachineIndex(0))
        .into_iter()
        .map(|p| {
            let ids = p.nodes.iter().map(|&i| df.node(i).id()).collect();
            (p.name, ids)
        })
        .collect();
    assert!(
        procs.contains(&("bridge".into(), vec!["bridge"])),
        "{procs:?}"
    );
    assert!(
        procs.contains(&("scanner".into(), vec!["scanner"])),
        "{procs:?}"
    );
    assert!(
        procs.contains(&("safety".into(), vec!["safety"])),
        "{procs:?}"
    );
    let stack = procs
        .iter()
        .find(|p| p.0 == "stack")
        .expect("a stack process");
    for id in [
        "localization",
        "mission",
        "lidar",
        "costmap",
        "fsm",
        "planner",
        "clmpc",
    ] {
        assert!(stack.1.contains(&id), "{id} not in {stack:?}");
    }
    assert_eq!(procs.len(), 4, "{procs:?}");
    for n in df.nodes() {
        for i in n.inputs.iter().filter(|i| i.name == "pose") {
            assert_eq!(df.node(i.from).id(), "localization", "`{}`'s pose", n.id());
        }
        for i in n.inputs.iter().filter(|i| i.name == "scan") {
            assert_eq!(df.node(i.from).id(), "scanner", "`{}`'s scan", n.id());
        }
    }
}
