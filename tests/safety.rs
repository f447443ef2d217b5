//! The safety layer against a tracker that cannot be trusted (`dataflows/rogue.yml`: 1 m/s
//! straight ahead, blind), side by side with the layer off, and against a tracker that dies or
//! stamps its commands in the future. Ground truth from the simulator.

use flow::Dataflow;
use forkflow_tests::{graph, graph_variant, root, scenario, shipped};
use msgs::{Msg, MsgRef, SafetyAction, SafetyReason};
use sim::{Report, Scenario};

/// The rogue graph with the bridge driven by the rogue command itself: no safety layer.
fn without_the_layer() -> Dataflow {
    graph_variant(
        "dataflows/rogue.yml",
        &[(
            "cmd: { from: safety/cmd, delay: 1 }",
            "cmd: { from: rogue/cmd, delay: 1 }".into(),
        )],
    )
}

fn run(df: &Dataflow, s: &Scenario) -> Report {
    stack::run_scenario(
        df,
        &stack::registry(),
        s,
        &mut |_: u64, _: &str, _: &str, _: &Msg| {},
    )
    .unwrap_or_else(|e| panic!("{e}"))
    .report
}

fn shortened(name: &str) -> Scenario {
    let mut s = scenario(name);
    // Every shipped scenario's obstacles (or walls) are met within 20 s at 1 m/s.
    s.time_limit_s = 20.0;
    s
}

#[test]
fn a_rogue_tracker_touches_nothing_with_the_layer_and_hits_obstacles_without_it() {
    let (rogue, off) = (graph("rogue"), without_the_layer());
    let mut hit_without = Vec::new();
    for name in shipped() {
        let s = shortened(&name);
        let with = run(&rogue, &s);
        eprintln!(
            "{name}: with the layer {} collision steps, {} stops, {} caps, {:.2} m driven",
            with.collisions, with.safety_stops, with.safety_caps, with.distance_m
        );
        assert_eq!(with.collisions, 0, "{name}: {with:#?}");
        let without = run(&off, &s);
        eprintln!(
            "{name}: without {} collision steps, {:.2} m driven",
            without.collisions, without.distance_m
        );
        if without.collisions > 0 {
            // Where it hits without the layer, the layer stopped it, and kept it stopped: the
            // rogue's next command (full speed at the obstacle) keeps the stop, instead of
            // creeping on in short steps to the margin (0.12 m when the hold simply timed out).
            assert!(with.safety_stops > 0, "{name}: the layer never stopped it");
            let closest = with.min_clearance_m.unwrap_or(f64::INFINITY);
            assert!(closest >= 0.15, "{name}: crept to {closest:.3} m");
            hit_without.push(name);
        }
    }
    // The rogue drives into something in every scenario but the free corridor.
    assert!(hit_without.len() >= 6, "{hit_without:?}");
}

/// The person's outline at `t_s`, every 2 cm.
fn outline(person: &sim::Obstacle, t_s: f64) -> Vec<msgs::Point2> {
    person
        .rect_at(t_s)
        .edges()
        .iter()
        .flat_map(|e| {
            let n = (e.length() / 0.02).ceil() as usize;
            (0..=n).map(move |i| {
                let u = i as f64 / n.max(1) as f64;
                msgs::Point2::new(e.a.x + u * (e.b.x - e.a.x), e.a.y + u * (e.b.y - e.a.y))
            })
        })
        .collect()
}

/// The person enters the protective field of the truck's motion (ground truth: the world's
/// trace of the true pose and speed, every tick, and the command last passed on) and the first
/// protective stop follows within one scan period.
#[test]
fn a_person_stepping_out_ahead_is_not_touched_and_the_stop_comes_within_a_scan_period() {
    let s = Scenario::load(root().join("sim/scenarios/safety/person_steps_out.yml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let person = s.obstacles[0].clone();
    let p = safety::SafetyParams::default();
    // The command passed on, by stamp; the first protective stop.
    let mut passed: Vec<(u64, msgs::Twist2)> = Vec::new();
    let mut stop = None::<f64>;
    let mut seen = |_: u64, node: &str, output: &str, m: &Msg| match (node, output, m.as_ref()) {
        ("safety", "cmd", MsgRef::DriveCmd(c)) => passed.push((
            c.header.stamp_ns,
            msgs::Twist2 {
                v: c.v_mps,
                omega: c.omega_rps,
            },
        )),
        ("safety", "status", MsgRef::Safety(st))
            if st.action == SafetyAction::Stopped
                && st.reason == SafetyReason::ProtectiveField
                && stop.is_none() =>
        {
            stop = Some(st.header.stamp_ns as f64 * 1e-9);
        }
        _ => {}
    };
    let done = stack::run_scenario(&graph("rogue"), &stack::registry(), &s, &mut seen)
        .unwrap_or_else(|e| panic!("{e}"));
    let world = done.world.expect("the world");
    // When the person first lies in the field of the truck's motion, exactly and within the 3 cm
    // the scan's range noise (1 cm, 3σ) may show it early.
    let first_inside = |grow: f64| -> Option<f64> {
        let p = safety::SafetyParams {
            margin_m: p.margin_m + grow,
            side_margin_m: p.side_margin_m + grow,
            ..p
        };
        for q in &world.trace().samples {
            let ns = (q.t_s * 1e9).round() as u64;
            let cmd = passed
                .iter()
                .rev()
                .find(|(t, _)| *t <= ns)
                .map(|(_, c)| *c)
                .unwrap_or_default();
            let truth = msgs::Twist2 {
                v: q.v_mps,
                omega: q.omega_rps,
            };
            let fields = [truth, cmd]
                .map(|m| safety::Field::protective(p.footprint(true), m.v, m.omega, &p));
            let (sn, cs) = q.pose.yaw.sin_cos();
            let inside = outline(&person, q.t_s).iter().any(|w| {
                let (dx, dy) = (w.x - q.pose.x, w.y - q.pose.y);
                let b = msgs::Point2::new(cs * dx + sn * dy, -sn * dx + cs * dy);
                fields.iter().any(|f| f.contains(b))
            });
            if inside {
                return Some(q.t_s);
            }
        }
        None
    };
    let r = done.report;
    let (exact, near) = (first_inside(0.0), first_inside(0.03));
    let stop = stop.expect("no protective stop");
    eprintln!(
        "in the field at {exact:?} s (within 3 cm at {near:?} s), stopped at {stop:.3} s; {r:#?}"
    );
    assert_eq!(r.collisions, 0);
    // Not before the person came within the noise of the field, and within a scan period (50 ms)
    // of its entering it, if the stop did not keep it out altogether.
    let near = near.expect("the person never came near the field");
    assert!(
        stop + 0.06 >= near,
        "stopped at {stop}, the person near the field only at {near}"
    );
    if let Some(t) = exact {
        assert!(stop <= t + 0.06, "in the field at {t}, stopped at {stop}");
    }
    let without = run(&without_the_layer(), &s);
    assert!(
        without.collisions > 0,
        "the test's person is never hit: {without:#?}"
    );
}

#[test]
fn a_tracker_that_dies_leaves_the_truck_stopped_and_one_stamping_ahead_never_moves_it() {
    let dies = graph_variant(
        "dataflows/rogue.yml",
        &[(
            "params: { v_mps: 1.0, omega_rps: 0.0 }",
            "params: { v_mps: 0.5, omega_rps: 0.0, silent_after_s: 3.0 }".into(),
        )],
    );
    // The bridge's watchdog zeroes the drive 0.2 s after the last command; the layer says why
    // (`stale`) on every scan from `stale_s` after it.
    let mut stale = Vec::new();
    let mut seen = |_: u64, node: &str, output: &str, m: &Msg| {
        if let ("safety", "status", MsgRef::Safety(st)) = (node, output, m.as_ref())
            && st.reason == SafetyReason::Stale
        {
            stale.push(st.header.stamp_ns as f64 * 1e-9);
        }
    };
    let done = stack::run_scenario(
        &dies,
        &stack::registry(),
        &shortened("right_obstacle"),
        &mut seen,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let r = done.report;
    assert_eq!(r.collisions, 0);
    assert_eq!(r.watchdog_stops.len(), 1, "{r:#?}");
    assert!(r.watchdog_stops[0].tripped_s <= 3.0 + 0.25, "{r:#?}");
    let first = stale.first().copied().expect("no stale stop");
    // Silent after 3.0 s: its last command at 3.0 s at the latest, stale 0.2 s later, seen at
    // the next scan.
    assert!(
        (3.2..=3.3).contains(&first),
        "first stale stop at {first:.2} s"
    );
    assert!(
        stale.len() >= 300,
        "{} stale stops in 17 s of silence",
        stale.len()
    );
    let trace = done.world.expect("the world");
    let moving_after = trace
        .trace()
        .samples
        .iter()
        .filter(|q| q.t_s > first + 1.5)
        .map(|q| q.v_mps.abs())
        .fold(0.0, f64::max);
    // 0.5 m/s braked at 0.5 m/s² (and the drive's lag): standing within 1.5 s.
    assert!(moving_after < 0.01, "still moving at {moving_after:.3} m/s");
    // Stamped a second ahead of the pose: the safety layer finds every input a second old and
    // passes zero; the bridge refuses the stamp anyway.
    let ahead = graph_variant(
        "dataflows/rogue.yml",
        &[(
            "params: { v_mps: 1.0, omega_rps: 0.0 }",
            "params: { v_mps: 1.0, omega_rps: 0.0, stamp_ahead_s: 1.0 }".into(),
        )],
    );
    let r = run(&ahead, &shortened("right_obstacle"));
    assert!(r.distance_m < 0.01, "{r:#?}");
    assert_eq!(r.collisions, 0);
}

/// The normal stack on generated corridors (`sim::generate`): the safety layer (almost) never
/// stops a stack that drives safely — at most 0.5 % of the commands, and nothing touched.
/// `FORKFLOW_GENERATED=N` runs N of them (default 20: seed 16, a 2.67 m corridor passed with 9 cm
/// to spare, stopped a layer with 5 cm side margins), from seed `FORKFLOW_GENERATED_FROM` (0).
#[test]
fn the_safety_layer_does_not_stop_the_stack_on_generated_corridors() {
    let env = |k: &str, d: u64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let (from, n) = (
        env("FORKFLOW_GENERATED_FROM", 0),
        env("FORKFLOW_GENERATED", 20),
    );
    let df = forkflow_tests::default_graph();
    let (mut stops, mut caps, mut commands, mut arrived) = (0, 0, 0.0, 0);
    let mut stopped_in = Vec::new();
    for seed in from..from + n {
        let r = run(&df, &sim::generate::corridor(seed));
        eprintln!(
            "corridor_{seed}: {} — {} collision steps, {} safety stops, {} caps",
            if r.success {
                "arrived"
            } else {
                "did not arrive"
            },
            r.collisions,
            r.safety_stops,
            r.safety_caps
        );
        assert_eq!(r.collisions, 0, "corridor_{seed}: {r:#?}");
        stops += r.safety_stops;
        caps += r.safety_caps;
        // One command decided per 50 ms tick.
        commands += r.sim_time_s / 0.05;
        arrived += u64::from(r.success);
        if r.safety_stops > 0 {
            stopped_in.push(seed);
        }
    }
    eprintln!(
        "{n} corridors: {arrived} arrived; {stops} of {commands:.0} commands stopped (in {stopped_in:?}), {caps} capped"
    );
    assert!(
        stops as f64 <= 0.005 * commands,
        "{stops} stops of {commands} commands, in {stopped_in:?}"
    );
}

/// A safety layer whose protective field at the top speed would not fit what the scanner covers
/// is refused when the graph's nodes are built (before anything starts), at its parameters.
#[test]
fn a_field_that_does_not_fit_the_scanner_is_refused_where_it_is_written() {
    let path = root().join("dataflow.yml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    let bad = text.replace(
        "  - id: safety\n    operator: safety\n",
        "  - id: safety\n    operator: safety\n    params: { brake_mps2: 0.1 }\n",
    );
    assert_ne!(
        bad, text,
        "the safety node is not where the test expects it"
    );
    let line = bad
        .lines()
        .position(|l| l.contains("brake_mps2: 0.1"))
        .expect("the line")
        + 1;
    let df = Dataflow::from_source(
        config::Source::new("dataflow.yml", bad),
        root(),
        &stack::registry(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let Err(e) = flow::InProcess::new(&df, &stack::registry()) else {
        panic!("built");
    };
    let text = e.to_string();
    assert!(text.contains(&format!("dataflow.yml:{line}:")), "{text}");
    assert!(text.contains("scanner_range_m"), "{text}");
    // 1 m/s: the 0.45 m front, 0.2 m of reaction, 1² / (2 · 0.1) = 5 m of braking, 0.1 m.
    assert!(text.contains("reaches 5.75 m"), "{text}");
}

/// The emergency stop (`sim/scenarios/safety/emergency_stop.yml`: pressed at 4 s, the reset
/// button pressed at 6 s while still engaged, released at 8 s, reset at 14 s), normal stack:
/// the truck stands from the press until the reset after the release — not at the release, not
/// at the press during the stop — then drives on to the goal. Ground truth: the world's true
/// speed every tick. Without the bridge's `estop` wired to the layer, it drives on at the release.
#[test]
fn an_emergency_stop_holds_until_the_reset_after_its_release_then_the_truck_drives_on() {
    let s = Scenario::load(root().join("sim/scenarios/safety/emergency_stop.yml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut reasons: Vec<(f64, SafetyReason)> = Vec::new();
    let mut seen = |_: u64, node: &str, output: &str, m: &Msg| {
        if let ("safety", "status", MsgRef::Safety(st)) = (node, output, m.as_ref()) {
            reasons.push((st.header.stamp_ns as f64 * 1e-9, st.reason));
        }
    };
    let done = stack::run_scenario(
        &graph_variant("dataflow.yml", &[]),
        &stack::registry(),
        &s,
        &mut seen,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let world = done.world.expect("the world");
    let report = done.report;
    assert!(report.success, "{report:#?}");
    assert_eq!(report.collisions, 0);
    let speed_between = |a: f64, b: f64| {
        world
            .trace()
            .samples
            .iter()
            .filter(|q| q.t_s >= a && q.t_s < b)
            .map(|q| q.v_mps.abs())
            .fold(0.0, f64::max)
    };
    // Cruising at the press; braked at 0.5 m/s² within 2.5 s; standing through the release and
    // until the reset.
    assert!(speed_between(3.5, 4.0) > 0.9, "not cruising at the press");
    assert!(speed_between(6.5, 14.0) < 0.01, "moved before the reset");
    assert!(
        speed_between(14.0, 17.0) > 0.3,
        "did not drive on after the reset"
    );
    // The layer said why, every time, from the press to the reset.
    let during: Vec<_> = reasons
        .iter()
        .filter(|(t, _)| (4.1..14.0).contains(t))
        .collect();
    assert!(during.len() >= 190, "{} statuses", during.len());
    assert!(
        during
            .iter()
            .all(|(_, r)| *r == SafetyReason::EmergencyStop),
        "{during:?}"
    );
    // The layer's latch is what holds it: unwired, the truck goes at the release.
    let unwired = graph_variant(
        "dataflow.yml",
        &[(
            "      estop: bridge/estop   # the drive's emergency-stop circuit: a stop holds until reset\n",
            String::new(),
        )],
    );
    let done = stack::run_scenario(
        &unwired,
        &stack::registry(),
        &s,
        &mut |_: u64, _: &str, _: &str, _: &Msg| {},
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let w = done.world.expect("the world");
    let moved = w
        .trace()
        .samples
        .iter()
        .filter(|q| q.t_s >= 8.0 && q.t_s < 14.0)
        .any(|q| q.v_mps.abs() > 0.1);
    assert!(moved, "unwired, the truck should drive on at the release");
}
