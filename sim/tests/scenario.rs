//! Scenario files: the shipped ones load, every refusal is located.

use std::path::PathBuf;

use config::Source;
use sim::{Expect, Motion, Scenario};

const BASE: &str = "\
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
time_limit_s: 60
";

fn parse(text: &str) -> Result<Scenario, config::Diagnostics> {
    Scenario::from_source(Source::new("scenarios/t.yml", text))
}

/// The one diagnostic of `text`: its line, column and message.
fn refusal(text: &str) -> (u32, u32, String) {
    let d = parse(text).expect_err("should be refused");
    assert_eq!(d.0.len(), 1, "one diagnostic expected: {d}");
    let e = &d.0[0];
    assert!(
        d.to_string()
            .starts_with(&format!("scenarios/t.yml:{}:{}: ", e.line, e.column)),
        "{d}"
    );
    (e.line, e.column, e.message.clone())
}

fn shipped(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.yml"))
}

#[test]
fn minimal_scenario_takes_the_defaults() {
    let s = parse(BASE).unwrap();
    assert_eq!(s.name, "t", "the name defaults to the file's stem");
    assert_eq!(
        (s.robot.front_m, s.robot.rear_m, s.robot.width_m),
        (0.45, 0.92, 0.80)
    );
    assert_eq!((s.robot.mass_kg, s.robot.inertia_kgm2), (120.0, 25.0));
    assert_eq!(
        (
            s.robot.max_speed_mps,
            s.robot.max_accel_mps2,
            s.robot.max_yaw_rate_rps
        ),
        (1.0, 0.5, 1.0)
    );
    assert_eq!(
        (
            s.lidar.beams,
            s.lidar.fov_deg,
            s.lidar.rate_hz,
            s.lidar.range_m
        ),
        (1081, 270.0, 20.0, 20.0)
    );
    assert_eq!((s.lidar.noise_std_m, s.lidar.seed), (0.01, 7));
    assert!(s.walls);
    assert_eq!(s.expect, Expect::Success);
    assert!(s.obstacles.is_empty());
}

#[test]
fn loaded_forklift_is_bigger_unless_told_otherwise() {
    let s = parse(&format!("{BASE}robot: {{ loaded: true }}\n")).unwrap();
    assert_eq!(
        (s.robot.rear_m, s.robot.width_m),
        (
            forklift::Footprint::LOADED.rear_m,
            forklift::Footprint::LOADED.width_m
        )
    );
    assert!(s.robot.loaded && s.mission(msgs::Header::default()).loaded);
    let s = parse(&format!(
        "{BASE}robot: {{ loaded: true, rear: 1.3, mass: 300 }}\n"
    ))
    .unwrap();
    assert_eq!(
        (s.robot.rear_m, s.robot.width_m, s.robot.mass_kg),
        (1.3, 0.90, 300.0)
    );
}

#[test]
fn all_seven_shipped_scenarios_load() {
    for name in [
        "right_obstacle",
        "chicane",
        "double_right",
        "dynamic_block",
        "lateral_offset",
        "misaligned",
        "blocked",
    ] {
        let s = Scenario::load(shipped(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, name);
        assert_eq!(s.corridor.points.len(), 2);
        assert_eq!(s.corridor.width_m, 3.0);
        assert_eq!(s.speed_mps, 1.0);
    }
    let blocked = Scenario::load(shipped("blocked")).unwrap();
    assert_eq!(blocked.expect, Expect::Failure);
    let dynamic = Scenario::load(shipped("dynamic_block")).unwrap();
    assert_eq!(
        dynamic.obstacles.iter().filter(|o| o.is_dynamic()).count(),
        1
    );
    let misaligned = Scenario::load(shipped("misaligned")).unwrap();
    assert!((misaligned.start.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-4);
    assert_eq!(
        Scenario::load(shipped("lateral_offset")).unwrap().start.y,
        1.0
    );
}

#[test]
fn shipped_scenarios_leave_a_gap_for_the_forklift() {
    // Sweep the corridor in x; at each x the widest free interval in y across the 3 m (boxes at
    // their positions at every 0.5 s) must be ≥ 1.2 m, except in `blocked`, which has none, and
    // `dynamic_block` while its moving box sits in the gap.
    for name in [
        "right_obstacle",
        "chicane",
        "double_right",
        "dynamic_block",
        "lateral_offset",
        "misaligned",
        "blocked",
    ] {
        let s = Scenario::load(shipped(name)).unwrap();
        let times: Vec<f64> = if name == "dynamic_block" {
            vec![0.0, 3.0, 15.0, 20.0, 30.0]
        } else {
            vec![0.0]
        };
        let mut narrowest = f64::INFINITY;
        for &t in &times {
            for k in 0..=200 {
                let x = k as f64 * 0.1;
                let mut blocked: Vec<(f64, f64)> = s
                    .obstacles
                    .iter()
                    .map(|o| o.rect_at(t))
                    .filter_map(|r| {
                        let c = r.corners();
                        let (x0, x1) = c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                            (a.0.min(p.x), a.1.max(p.x))
                        });
                        (x >= x0 && x <= x1).then(|| {
                            c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                                (a.0.min(p.y), a.1.max(p.y))
                            })
                        })
                    })
                    .collect();
                blocked.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (mut y, mut widest) = (-1.5f64, 0.0f64);
                for (lo, hi) in blocked {
                    widest = widest.max(lo - y);
                    y = y.max(hi);
                }
                widest = widest.max(1.5 - y);
                narrowest = narrowest.min(widest);
            }
        }
        if name == "blocked" {
            assert!(narrowest < 1e-9, "{name}: {narrowest}");
        } else {
            assert!(narrowest >= 1.2, "{name}: narrowest gap {narrowest}");
        }
    }
    // While the moving box sits beside the static one, the gap is closed.
    let s = Scenario::load(shipped("dynamic_block")).unwrap();
    let r = s.obstacles[1].rect_at(10.0);
    assert!((r.centre.x - 9.0).abs() < 1e-12 && (r.centre.y + 0.6).abs() < 1e-12);
}

#[test]
fn unknown_keys_are_refused_where_they_are() {
    let (l, c, m) = refusal(&format!("{BASE}bogus: 1\n"));
    assert_eq!((l, c), (6, 1));
    assert!(m.contains("unknown field `bogus`"), "{m}");
    let (l, c, m) = refusal(&format!("{BASE}robot: {{ front: 0.45, wheels: 4 }}\n"));
    assert_eq!((l, c), (6, 23));
    assert!(m.contains("unknown field `wheels`"), "{m}");
    let (l, c, m) = refusal(&format!("{BASE}lidar:\n  range: 10\n  colour: red\n"));
    assert_eq!((l, c), (8, 3));
    assert!(m.contains("unknown field `colour`"), "{m}");
    let (l, c, m) = refusal(&format!(
        "{BASE}obstacles:\n  - box: [8, 0, 1, 1]\n    speed: 2\n"
    ));
    assert_eq!((l, c), (8, 5));
    assert!(m.contains("unknown field `speed`"), "{m}");
}

#[test]
fn start_or_goal_outside_the_corridor_is_refused() {
    let (l, c, m) = refusal(&BASE.replace("[0.5, 0.0, 0.0]", "[0.5, 2.0, 0.0]"));
    assert_eq!((l, c), (2, 8));
    assert!(
        m.contains("start") && m.contains("outside the corridor"),
        "{m}"
    );
    let (l, c, m) = refusal(&BASE.replace("[19.0, 0.0]", "[25.0, 0.0]"));
    assert_eq!((l, c), (3, 7));
    assert!(
        m.contains("goal") && m.contains("outside the corridor"),
        "{m}"
    );
}

#[test]
fn bad_boxes_and_moves_are_refused() {
    let (l, c, m) = refusal(&format!(
        "{BASE}obstacles:\n  - box: [8.0, -0.9, 0.6, -0.6]\n"
    ));
    assert_eq!((l, c), (7, 10));
    assert!(m.contains("size must be positive"), "{m}");
    let (l, c, _) = refusal(&format!("{BASE}obstacles:\n  - box: [8.0, -0.9, 0, 0.6]\n"));
    assert_eq!((l, c), (7, 10));
    let (l, c, m) = refusal(&format!(
        "{BASE}obstacles:\n  - box: [8.0, -0.9, 0.6, 0.6]\n    moves: [[0, 12, 1.2], [4, 12, 0.4], [3, 12, 0.4]]\n"
    ));
    assert_eq!((l, c), (8, 41));
    assert!(m.contains("must increase"), "{m}");
    // Equal times would teleport the box: refused too.
    let (l, c, _) = refusal(&format!(
        "{BASE}obstacles:\n  - box: [8.0, -0.9, 0.6, 0.6]\n    moves:\n      - [0, 12, 1.2]\n      - [0, 12, 0.4]\n"
    ));
    assert_eq!((l, c), (10, 9));
}

#[test]
fn bad_numbers_are_refused() {
    let (l, c, m) = refusal(&BASE.replace("[[0, 0], [20, 0]]", "[[0, 0]]"));
    assert_eq!((l, c), (1, 21));
    assert!(m.contains("at least 2 points"), "{m}");
    let (l, c, m) = refusal(&BASE.replace("width: 3.0", "width: 0"));
    assert_eq!((l, c), (1, 47));
    assert!(m.contains("corridor.width"), "{m}");
    let (l, c, m) = refusal(&BASE.replace("speed: 1.0", "speed: -1"));
    assert_eq!((l, c), (4, 8));
    assert!(m.contains("`speed` must be a positive number"), "{m}");
    let (l, c, m) = refusal(&BASE.replace("time_limit_s: 60", "time_limit_s: 0"));
    assert_eq!((l, c), (5, 15));
    assert!(m.contains("time_limit_s"), "{m}");
    let (l, c, m) = refusal(&format!("{BASE}lidar: {{ beams: 5000 }}\n"));
    assert_eq!((l, c), (6, 17));
    assert!(m.contains("2048"), "{m}");
    let (l, c, m) = refusal(&format!("{BASE}robot: {{ width: -0.8 }}\n"));
    assert_eq!((l, c), (6, 17));
    assert!(m.contains("robot.width"), "{m}");
    let (l, c, m) = refusal(&format!("{BASE}expect: maybe\n"));
    assert_eq!((l, c), (6, 9));
    assert!(m.contains("`success` or `failure`"), "{m}");
}

#[test]
fn all_problems_are_reported_at_once() {
    let text = BASE
        .replace("speed: 1.0", "speed: 0")
        .replace("time_limit_s: 60", "time_limit_s: -5")
        + "obstacles:\n  - box: [8, 0, -1, 1]\n";
    let d = parse(&text).unwrap_err();
    let lines: Vec<u32> = d.0.iter().map(|e| e.line).collect();
    assert_eq!(lines, vec![4, 5, 7], "{d}");
}

#[test]
fn a_missing_file_is_a_diagnostic() {
    let d = Scenario::load("/nonexistent/nowhere.yml").unwrap_err();
    assert_eq!(d.0[0].line, 0);
    assert!(d.to_string().contains("cannot read"), "{d}");
}

#[test]
fn moves_hold_outside_their_time_range() {
    let s = parse(&format!(
        "{BASE}obstacles:\n  - box: [12.0, 1.2, 0.5, 0.5]\n    moves: [[0, 12, 1.2], [4, 12, 0.4], [10, 12, 0.4], [12, 12, 1.2]]\n"
    ))
    .unwrap();
    let o = &s.obstacles[0];
    assert!(matches!(o.motion, Motion::Waypoints(ref w) if w.len() == 4));
    assert!(o.centre_at(2.0).dist(msgs::Point2::new(12.0, 0.8)) < 1e-12);
    assert!(o.centre_at(11.0).dist(msgs::Point2::new(12.0, 0.8)) < 1e-12);
    assert_eq!(o.centre_at(-3.0), msgs::Point2::new(12.0, 1.2));
    assert_eq!(o.centre_at(99.0), msgs::Point2::new(12.0, 1.2));
}
