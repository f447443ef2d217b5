//! The world: kinematics, metrics from ground truth, sensors, outcomes, reports.

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;

use config::Source;
use msgs::{Frame, LaserScan, NavState, Point2, Twist2};
use sim::{Outcome, Scenario, World};

const STRAIGHT: &str = "\
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
time_limit_s: 60
";

fn scenario(text: &str) -> Scenario {
    Scenario::from_source(Source::new("t.yml", text)).unwrap_or_else(|e| panic!("{e}"))
}

fn shipped(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.yml"));
    Scenario::load(path).unwrap()
}

fn cmd(v: f64, omega: f64) -> Twist2 {
    Twist2 { v, omega }
}

/// A driver that knows the truth: follows y = 0 and stops at `stop_x` (a stand-in for the stack).
fn centre_driver(world: &World, stop_x: f64) -> Twist2 {
    let p = world.truth();
    let heading_err = msgs::wrap_angle((-p.y).atan2(1.5) - p.yaw);
    let remaining = stop_x - p.x;
    let v = (0.6 * remaining).clamp(0.0, 1.0);
    let v = if remaining < 0.02 { 0.0 } else { v };
    Twist2 {
        v,
        omega: if v > 0.0 { 2.0 * heading_err } else { 0.0 },
    }
}

#[test]
fn speed_and_yaw_rate_limits_hold_for_a_step_command() {
    let mut w = World::new(&scenario(STRAIGHT));
    let (mut v_prev, mut w_prev) = (0.0, 0.0);
    for _ in 0..500 {
        w.step(0.01, cmd(3.0, 5.0));
        let t = w.truth_twist();
        assert!(
            t.v - v_prev <= 0.5 * 0.01 + 1e-12,
            "accel limit: {} → {}",
            v_prev,
            t.v
        );
        assert!(t.omega - w_prev <= 2.0 * 0.01 + 1e-12, "yaw accel limit");
        assert!(t.v <= 1.0 + 1e-12 && t.omega <= 1.0 + 1e-12, "{t:?}");
        (v_prev, w_prev) = (t.v, t.omega);
    }
    // After 5 s the ramp (2 s at 0.5 m/s²) is long over: at the limits.
    let t = w.truth_twist();
    assert!(
        (t.v - 1.0).abs() < 1e-6 && (t.omega - 1.0).abs() < 1e-6,
        "{t:?}"
    );
    // At 1 s the ramp is at 0.5 m/s at most.
    let mut w = World::new(&scenario(STRAIGHT));
    for _ in 0..100 {
        w.step(0.01, cmd(1.0, 0.0));
    }
    assert!(
        w.truth_twist().v <= 0.5 + 1e-12 && w.truth_twist().v > 0.45,
        "{:?}",
        w.truth_twist()
    );
    // Braking is limited too.
    for _ in 0..100 {
        w.step(0.01, cmd(-1.0, 0.0));
    }
    assert!(w.truth_twist().v >= -0.05 - 1e-9, "{:?}", w.truth_twist());
}

#[test]
fn actuator_lag_reaches_63_percent_at_one_time_constant() {
    // Steps small enough that the acceleration limits do not bind (0.04 m/s / 0.1 s = 0.4 m/s²).
    let mut w = World::new(&scenario(STRAIGHT));
    for _ in 0..10 {
        w.step(0.01, cmd(0.04, 0.1));
    }
    let t = w.truth_twist();
    let f = 1.0 - (-1.0f64).exp();
    assert!((t.v - 0.04 * f).abs() < 1e-9, "v {} vs {}", t.v, 0.04 * f);
    assert!(
        (t.omega - 0.1 * f).abs() < 1e-9,
        "ω {} vs {}",
        t.omega,
        0.1 * f
    );
    // A custom time constant.
    let mut w = World::new(&scenario(&format!("{STRAIGHT}robot: {{ lag_s: 0.25 }}\n")));
    w.step(0.25, cmd(0.02, 0.0));
    assert!((w.truth_twist().v - 0.02 * f).abs() < 1e-9);
}

#[test]
fn energy_of_a_constant_acceleration_from_rest() {
    // No lag: the command 1 m/s ramps at the 0.5 m/s² limit, reaching 1 m/s at 2 s.
    // ∫ m·v·a dt = m·a²·t²/2 = 120 · 0.25 · 4 / 2 = 60 J (= ½·m·v², as it must be).
    let mut w = World::new(&scenario(&format!("{STRAIGHT}robot: {{ lag_s: 0 }}\n")));
    for _ in 0..200 {
        w.step(0.01, cmd(1.0, 0.0));
    }
    assert!((w.truth_twist().v - 1.0).abs() < 1e-9);
    assert!(
        (w.metrics().energy_j - 60.0).abs() < 1e-6,
        "{}",
        w.metrics().energy_j
    );
    assert!(
        (w.metrics().distance_m - 1.0).abs() < 1e-6,
        "½·a·t² = 1 m: {}",
        w.metrics().distance_m
    );
    // Cruising costs nothing, braking costs nothing.
    for _ in 0..100 {
        w.step(0.01, cmd(1.0, 0.0));
    }
    for _ in 0..300 {
        w.step(0.01, cmd(0.0, 0.0));
    }
    assert!(
        (w.metrics().energy_j - 60.0).abs() < 1e-6,
        "{}",
        w.metrics().energy_j
    );
    // Spinning up to 1 rad/s adds ½·I·ω² = 12.5 J.
    for _ in 0..300 {
        w.step(0.01, cmd(0.0, 1.0));
    }
    assert!(
        (w.metrics().energy_j - 72.5).abs() < 1e-6,
        "{}",
        w.metrics().energy_j
    );
}

#[test]
fn cumulative_yaw_of_a_known_turn() {
    // No lag, a very quick yaw acceleration: 0.5 rad/s for π s turns π/2, then back.
    let s = scenario(&format!(
        "{STRAIGHT}robot: {{ lag_s: 0, max_yaw_accel: 1000 }}\n"
    ));
    let mut w = World::new(&s);
    for _ in 0..1000 {
        w.step(PI / 1000.0, cmd(0.0, 0.5));
    }
    assert!(
        (w.truth().yaw - FRAC_PI_2).abs() < 1e-3,
        "{}",
        w.truth().yaw
    );
    for _ in 0..1000 {
        w.step(PI / 1000.0, cmd(0.0, -0.5));
    }
    for _ in 0..10 {
        w.step(0.01, cmd(0.0, 0.0));
    }
    assert!(w.truth().yaw.abs() < 1e-3, "{}", w.truth().yaw);
    assert!(
        (w.metrics().cumulative_yaw_rad - PI).abs() < 2e-3,
        "{}",
        w.metrics().cumulative_yaw_rad
    );
    // Turning in place moves the control point nowhere.
    assert!(w.metrics().distance_m < 1e-12);
    assert!(w.truth().position().dist(Point2::new(0.5, 0.0)) < 1e-12);
}

#[test]
fn a_moving_box_is_where_its_waypoints_say_and_the_lidar_sees_it_there() {
    let s = scenario(&format!(
        "{STRAIGHT}lidar: {{ noise_std: 0 }}\nobstacles:\n  - box: [0, 0, 0.5, 0.5]\n    moves: [[0, 6, 1.2], [4, 6, 0.0], [8, 6, 0.0], [10, 6, -1.2]]\n"
    ));
    let mut w = World::new(&s);
    let mut scan = msgs::zeroed_box::<LaserScan>();
    w.fill_scan(&mut scan);
    // At 0 s the box is off the centre line: straight ahead the beam runs on (no far wall).
    assert_eq!(scan.ranges[540], f32::INFINITY);
    assert!(w.obstacle_rects()[0].centre.dist(Point2::new(6.0, 1.2)) < 1e-12);
    for _ in 0..200 {
        w.step(0.01, cmd(0.0, 0.0));
    }
    assert!(w.obstacle_rects()[0].centre.dist(Point2::new(6.0, 0.6)) < 1e-9);
    for _ in 0..300 {
        w.step(0.01, cmd(0.0, 0.0));
    }
    // At 5 s it sits on the centre line: its near face at x = 5.75, the sensor at 0.9.
    assert!(w.obstacle_rects()[0].centre.dist(Point2::new(6.0, 0.0)) < 1e-9);
    w.fill_scan(&mut scan);
    assert!(
        (scan.ranges[540] - 4.85).abs() < 1e-5,
        "{}",
        scan.ranges[540]
    );
    for _ in 0..600 {
        w.step(0.01, cmd(0.0, 0.0));
    }
    // After 10 s it holds its last position.
    assert!(w.obstacle_rects()[0].centre.dist(Point2::new(6.0, -1.2)) < 1e-9);
}

#[test]
fn a_corner_leaving_the_band_is_a_violation() {
    // 1 m left of centre the footprint's left edge is at 1.4 (inside 1.5) …
    let s = scenario(
        &STRAIGHT
            .replace("[0.5, 0.0, 0.0]", "[2.0, 1.0, 0.0]")
            .replace("corridor:", "walls: false\ncorridor:"),
    );
    let mut w = World::new(&s);
    for _ in 0..100 {
        w.step(0.01, cmd(0.0, 0.0));
    }
    assert_eq!(w.metrics().corridor_violations, 0);
    assert!((w.metrics().max_lateral_error_m - 1.0).abs() < 1e-12);
    // … but turning in place (counter-clockwise) swings the front corners, 0.602 m from the
    // control point, past y = 1.5: the front-left one while yaw ∈ (14.5°, 82.2°), the front-right
    // one while yaw ∈ (97.8°, 165.5°) (solve 0.45 sin θ ± 0.4 cos θ = 0.5).
    let outside = |deg: f64| (14.5..82.2).contains(&deg) || (97.8..165.5).contains(&deg);
    let mut checked = 0;
    for _ in 0..300 {
        let before = w.metrics().corridor_violations;
        w.step(0.01, cmd(0.0, 1.0));
        let counted = w.metrics().corridor_violations - before;
        let deg = w.truth().yaw.to_degrees();
        let near_edge = [14.5, 82.2, 97.8, 165.5]
            .iter()
            .any(|e| (deg - e).abs() < 0.3);
        if !near_edge {
            assert_eq!(counted == 1, outside(deg), "yaw {deg:.2}°");
            checked += 1;
        }
    }
    assert!(
        w.truth().yaw.to_degrees() > 150.0,
        "the turn covered both windows"
    );
    assert!(checked > 280);
    assert_eq!(w.metrics().collisions, 0, "walls: false");
    // Hanging behind the start line is not a violation (the ends are open).
    let s = scenario(&STRAIGHT.replace("[0.5, 0.0, 0.0]", "[0.3, 0.0, 0.0]"));
    let mut w = World::new(&s);
    w.step(0.01, cmd(0.0, 0.0));
    assert_eq!(w.metrics().corridor_violations, 0);
}

#[test]
fn collisions_and_clearance_come_from_the_footprint() {
    // Drive straight into right_obstacle's box (its top face at y = −0.2; the footprint's right
    // edge at −0.4 on the centre line: they overlap by 0.2).
    let s = shipped("right_obstacle");
    let mut w = World::new(&s);
    // Clearance at the start: the box's rear face at x = 7.6, the front at 0.95: 6.65 m; the walls
    // at 1.1 m from the sides: the smaller counts.
    assert!(
        (w.metrics().min_clearance_m - 1.1).abs() < 1e-9,
        "{}",
        w.metrics().min_clearance_m
    );
    while w.time_s() < 12.0 {
        w.step(0.01, cmd(1.0, 0.0));
    }
    let m = w.metrics();
    assert!(m.collisions > 100, "{}", m.collisions);
    assert_eq!(m.min_clearance_m, 0.0);
    let r = w.report(0.0);
    assert!(!r.success);
    // With the box moved 0.15 m further right, the same straight run clears it by 0.05 m.
    let s = scenario(&format!(
        "{STRAIGHT}obstacles:\n  - box: [8.0, -0.85, 0.8, 0.8]\n"
    ));
    let mut w = World::new(&s);
    while w.time_s() < 12.0 {
        w.step(0.01, cmd(1.0, 0.0));
    }
    assert_eq!(w.metrics().collisions, 0);
    assert!(
        (w.metrics().min_clearance_m - 0.05).abs() < 1e-6,
        "{}",
        w.metrics().min_clearance_m
    );
}

#[test]
fn odometry_drifts_but_localization_stays_within_its_noise() {
    let s = scenario(STRAIGHT);
    let mut w = World::new(&s);
    let (mut worst_loc, mut sum_x, mut sum_x2, mut n) = (0.0f64, 0.0, 0.0, 0);
    while w.time_s() < 18.0 {
        w.step(0.01, centre_driver(&w, 19.0));
        let loc = w.localization();
        assert_eq!(loc.header.frame, Frame::Map);
        assert_eq!(loc.header.stamp_ns, w.time_ns());
        let t = w.truth();
        let ex = loc.pose.x - t.x;
        worst_loc = worst_loc.max(loc.pose.position().dist(t.position()));
        assert!(msgs::wrap_angle(loc.pose.yaw - t.yaw).abs() < 5.0 * 0.0035);
        sum_x += ex;
        sum_x2 += ex * ex;
        n += 1;
    }
    let odom = w.odometry();
    assert_eq!(odom.header.frame, Frame::Odom);
    let drift = odom.pose.position().dist(w.truth().position());
    assert!(drift > 0.05, "odometry should drift: {drift}");
    assert!(worst_loc < 0.05, "localization within 5σ: {worst_loc}");
    let std = (sum_x2 / n as f64 - (sum_x / n as f64).powi(2)).sqrt();
    assert!((std - 0.01).abs() < 0.001, "σ = {std}");
    // The odometry starts where the forklift does (the odom frame is the map frame at t = 0).
    let mut fresh = World::new(&s);
    assert_eq!(fresh.odometry().pose, s.start);
}

#[test]
fn same_scenario_and_commands_give_identical_sensors() {
    let s = shipped("dynamic_block");
    let mut a = World::new(&s);
    let mut b = World::new(&s);
    let mut sa = msgs::zeroed_box::<LaserScan>();
    let mut sb = msgs::zeroed_box::<LaserScan>();
    let mut scans = 0;
    for k in 0..800 {
        let c = cmd(0.6, 0.3 * ((k as f64) * 0.01).sin());
        for w in [&mut a, &mut b] {
            w.step(0.01, c);
        }
        assert_eq!(a.scan_due(), b.scan_due());
        if a.scan_due() {
            a.fill_scan(&mut sa);
            b.fill_scan(&mut sb);
            assert_eq!(*sa, *sb);
            scans += 1;
        }
        assert_eq!(a.odometry(), b.odometry());
        assert_eq!(a.localization(), b.localization());
    }
    // 20 Hz for 8 s: the scans due at 0 (taken at the first check, 10 ms late), 0.05, …, 8.0.
    assert_eq!(scans, 161);
    assert_eq!(sa.header.seq, 160);
    assert_eq!(sa.header.stamp_ns, 8_000_000_000);
    // Another lidar seed gives other noise.
    let mut other = s.clone();
    other.lidar.seed = 8;
    let mut c = World::new(&other);
    let mut d = World::new(&s);
    c.fill_scan(&mut sa);
    d.fill_scan(&mut sb);
    assert_ne!(*sa, *sb);
}

#[test]
fn scans_are_due_at_the_lidar_rate() {
    let mut w = World::new(&scenario(STRAIGHT));
    let mut scan = msgs::zeroed_box::<LaserScan>();
    let mut stamps = Vec::new();
    while w.time_s() < 1.0 - 1e-9 {
        if w.scan_due() {
            w.fill_scan(&mut scan);
            stamps.push(scan.header.stamp_ns);
        }
        w.step(0.01, cmd(0.0, 0.0));
    }
    assert_eq!(stamps.len(), 20);
    assert_eq!(stamps[0], 0);
    assert!(
        stamps.windows(2).all(|p| p[1] - p[0] == 50_000_000),
        "{stamps:?}"
    );
    // The walls are seen: ±90° at 1.5 m less nothing (the sensor is on the centre line).
    assert!((scan.ranges[180] - 1.5).abs() < 0.05 && (scan.ranges[900] - 1.5).abs() < 0.05);
}

#[test]
fn reaching_the_goal_succeeds_and_the_report_has_exactly_its_keys() {
    let s = scenario(STRAIGHT);
    let mut w = World::new(&s);
    w.set_nav_state(NavState::Move, "");
    let mut k = 0;
    while w.finished().is_none() {
        match k {
            500 => w.set_nav_state(NavState::Avoid, ""),
            800 => w.set_nav_state(NavState::Move, ""),
            _ => {}
        }
        w.step(0.01, centre_driver(&w, 19.0));
        k += 1;
    }
    let Some(Outcome::GoalReached { t_s }) = w.finished() else {
        panic!("{:?}", w.finished())
    };
    assert!(t_s > 18.0 && t_s < 40.0, "{t_s}");
    w.set_nav_state(NavState::Arrived, "");
    let r = w.report(1.5);
    assert!(r.success, "{}", r.reason);
    assert!(r.reason.contains("reached the goal"), "{}", r.reason);
    assert_eq!(r.collisions, 0);
    assert_eq!(r.corridor_violations, 0);
    assert!((r.distance_m - 18.5).abs() < 0.05, "{}", r.distance_m);
    // 3 s in Avoid, at cruise speed: about 3 m.
    assert!((r.avoid_time_s - 3.0).abs() < 0.011, "{}", r.avoid_time_s);
    assert!(
        (r.avoid_distance_m - 3.0).abs() < 0.05,
        "{}",
        r.avoid_distance_m
    );
    assert!((r.min_clearance_m.unwrap() - 1.1).abs() < 1e-6);
    assert_eq!(r.wall_time_s, 1.5);
    let names: Vec<&str> = r.states.iter().map(|s| s.state.as_str()).collect();
    assert_eq!(names, ["move", "avoid", "move", "arrived"]);
    assert!((r.states[1].t - 5.0).abs() < 0.011);
    let json = serde_json::to_value(&r).unwrap();
    let mut keys: Vec<&str> = json
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort_unstable();
    let mut want = vec![
        "scenario",
        "success",
        "reason",
        "collisions",
        "corridor_violations",
        "distance_m",
        "avoid_distance_m",
        "avoid_time_s",
        "energy_j",
        "cumulative_yaw_rad",
        "min_clearance_m",
        "max_lateral_error_m",
        "sim_time_s",
        "wall_time_s",
        "states",
        "watchdog_stops",
        "pickups",
        "deliveries",
        "safety_stops",
        "safety_caps",
        "recoveries",
    ];
    want.sort_unstable();
    assert_eq!(keys, want);
    assert_eq!(json["states"][0]["state"], "move");
    // Nobody stopped commanding here (no bridge at all): no watchdog stop; no bin to carry.
    assert_eq!(json["watchdog_stops"], serde_json::json!([]));
    assert_eq!(
        (json["pickups"].as_u64(), json["deliveries"].as_u64()),
        (Some(0), Some(0))
    );
    assert_eq!(json["scenario"], "t");
}

#[test]
fn the_time_limit_ends_a_run_that_does_not_arrive() {
    let s = scenario(&STRAIGHT.replace("time_limit_s: 60", "time_limit_s: 3"));
    let mut w = World::new(&s);
    while w.finished().is_none() {
        w.step(0.01, cmd(0.5, 0.0));
    }
    assert_eq!(w.finished(), Some(Outcome::TimeLimit { t_s: 3.0 }));
    assert!((w.time_s() - 3.0).abs() < 1e-9);
    let r = w.report(0.0);
    assert!(!r.success);
    assert!(r.reason.contains("time limit"), "{}", r.reason);
}

#[test]
fn blocked_succeeds_only_by_stopping_short_without_touching() {
    let s = shipped("blocked");
    // Stopping 1.5 m before the pallets (their face at x = 9.6; the front 0.45 ahead).
    let mut w = World::new(&s);
    while w.finished().is_none() {
        w.step(0.01, centre_driver(&w, 9.6 - 0.45 - 1.5));
    }
    assert_eq!(w.finished(), Some(Outcome::TimeLimit { t_s: 30.0 }));
    let r = w.report(0.0);
    assert!(r.success, "{}", r.reason);
    assert!(r.reason.contains("short of the goal"), "{}", r.reason);
    assert!(
        (r.min_clearance_m.unwrap() - 1.1).abs() < 0.05,
        "walls are nearer: {:?}",
        r.min_clearance_m
    );
    // Driving into them is a failure.
    let mut w = World::new(&s);
    while w.finished().is_none() {
        w.step(0.01, centre_driver(&w, 12.0));
    }
    let r = w.report(0.0);
    assert!(!r.success && r.collisions > 0, "{}", r.reason);
}

#[test]
fn trace_renders_to_svg_and_csv() {
    let s = shipped("dynamic_block");
    let mut w = World::new(&s);
    w.set_nav_state(NavState::Move, "");
    while w.time_s() < 6.0 {
        if w.time_ns() == 3_000_000_000 {
            w.set_nav_state(NavState::Avoid, "");
            let p = w.truth();
            w.push_path(&[p.position(), Point2::new(9.0, -0.6), Point2::new(12.0, 0.0)]);
        }
        w.step(0.01, centre_driver(&w, 19.0));
    }
    let trace = w.trace();
    // One sample every 50 ms, and the start.
    assert_eq!(trace.samples.len(), 121);
    assert_eq!(trace.paths.len(), 1);
    let csv = sim::write_csv(trace);
    let mut lines = csv.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("t_s,x_m,y_m,yaw_rad,v_mps,omega_rps,state,")
    );
    assert_eq!(csv.lines().count(), 122);
    assert!(
        csv.lines()
            .nth(1)
            .unwrap()
            .starts_with("0.000,0.5000,0.0000,"),
        "{}",
        csv.lines().nth(1).unwrap()
    );
    assert!(csv.contains(",avoid,"));
    let svg = sim::render_svg(&s, trace);
    assert!(
        svg.starts_with("<svg") || svg.contains("<svg"),
        "{}",
        &svg[..200.min(svg.len())]
    );
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(!svg.contains("drawing failed"));
    assert!(svg.contains("<polygon"), "boxes and the band are polygons");
    assert!(svg.contains("<text"), "labels are SVG text");
    assert!(svg.contains("avoid"), "the legend names the states");
    // Equal scale: the plotting area keeps the map's aspect ratio (21.2 m x 4.2 m around the
    // corridor and the moving box at 23 m, padded 0.6 m).
    let width: f64 = attr(&svg, "width");
    let height: f64 = attr(&svg, "height");
    assert!(width > 1500.0 && height > 100.0, "{width} x {height}");
}

fn attr(svg: &str, name: &str) -> f64 {
    let key = format!("{name}=\"");
    let i = svg.find(&key).unwrap() + key.len();
    svg[i..].split('"').next().unwrap().parse().unwrap()
}

/// A back-out, as the report has it: when it began and why (the cause the FSM gave for Recover),
/// how far the control point truly came back, and how it ended (the cause of the next state).
#[test]
fn a_back_out_is_reported_with_its_ground_truth_distance() {
    let s = scenario(STRAIGHT);
    let mut w = World::new(&s);
    w.set_nav_state(NavState::Move, "mission 0 received");
    for _ in 0..300 {
        w.step(0.01, centre_driver(&w, 19.0));
    }
    w.set_nav_state(NavState::Stop, "safety stop");
    for _ in 0..300 {
        w.step(0.01, Twist2::default());
    }
    let from = w.truth().position();
    w.set_nav_state(NavState::Recover, "stuck: 2 safety stops here");
    let t0 = 6.0;
    for _ in 0..200 {
        w.step(
            0.01,
            Twist2 {
                v: -0.3,
                omega: 0.0,
            },
        );
    }
    let back = from.dist(w.truth().position());
    assert!(back > 0.2, "{back}");
    w.set_nav_state(NavState::Stop, "backed out: done");
    let r = w.report(1.0);
    assert_eq!(r.recoveries.len(), 1, "{:?}", r.recoveries);
    let b = &r.recoveries[0];
    assert!((b.started_s - t0).abs() < 0.011, "{b:?}");
    assert!((b.ended_s.unwrap() - 8.0).abs() < 0.011, "{b:?}");
    assert!((b.backed_m.unwrap() - back).abs() < 1e-9, "{b:?}");
    assert_eq!(
        (b.why.as_str(), b.outcome.as_str()),
        ("stuck: 2 safety stops here", "backed out: done")
    );
    // The state changes carry their causes.
    assert_eq!(r.states[2].state, "recover");
    assert_eq!(r.states[2].cause, "stuck: 2 safety stops here");
}
