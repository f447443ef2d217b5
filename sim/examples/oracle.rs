//! Drives the shipped scenarios with an oracle: a driver that reads the ground truth and the
//! scenario's boxes (not the stack, which sees only the lidar), to exercise the world, its
//! metrics and its pictures end to end. Writes `<name>.svg`, `<name>.csv` and `<name>.json` into
//! the directory given (default: `$TMPDIR/sim-oracle`).
//!
//! ```text
//! cargo run -p sim --example oracle [out_dir]
//! ```

use std::path::PathBuf;
use std::time::Instant;

use msgs::{NavState, Point2, Twist2};
use sim::geom::Rect;
use sim::{Scenario, World};

const DT_S: f64 = 0.01;
const LOOKAHEAD_M: f64 = 1.5;

/// A sideways shift of the reference line around one static box.
struct Bump {
    x0: f64,
    x1: f64,
    y: f64,
}

struct Oracle {
    bumps: Vec<Bump>,
    /// Where a box closes the corridor: stop before it.
    wall_x: Option<f64>,
}

impl Oracle {
    fn new(s: &Scenario) -> Self {
        let half = s.corridor.width_m / 2.0;
        let need = s.robot.width_m + 0.4;
        let mut bumps = Vec::new();
        let mut wall_x: Option<f64> = None;
        let statics: Vec<Rect> = s
            .obstacles
            .iter()
            .filter(|o| !o.is_dynamic())
            .map(|o| o.rect_at(0.0))
            .collect();
        for r in &statics {
            let c = r.corners();
            let (x0, x1) = c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.min(p.x), a.1.max(p.x))
            });
            // The union in y of every box overlapping this one in x.
            let mut spans: Vec<(f64, f64)> = statics
                .iter()
                .filter_map(|q| {
                    let qc = q.corners();
                    let (qx0, qx1) = qc.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                        (a.0.min(p.x), a.1.max(p.x))
                    });
                    (qx1 >= x0 && qx0 <= x1).then(|| {
                        qc.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                            (a.0.min(p.y), a.1.max(p.y))
                        })
                    })
                })
                .collect();
            spans.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (mut y, mut best) = (-half, (0.0, 0.0));
            for (lo, hi) in spans.iter().copied().chain([(half, half)]) {
                if lo - y > best.1 - best.0 {
                    best = (y, lo);
                }
                y = y.max(hi);
            }
            if best.1 - best.0 < need {
                wall_x = Some(wall_x.map_or(x0, |w| w.min(x0)));
            } else {
                let mid = (best.0 + best.1) / 2.0;
                let limit = half - s.robot.width_m / 2.0 - 0.2;
                bumps.push(Bump {
                    x0: x0 - s.robot.front_m - 0.3,
                    x1: x1 + s.robot.rear_m + 0.3,
                    y: mid.clamp(-limit, limit),
                });
            }
        }
        Self { bumps, wall_x }
    }

    /// The reference line's y at `x`: cosine ramps 2.5 m long into and out of each bump.
    fn y_ref(&self, x: f64) -> f64 {
        let ramp = 2.5;
        let mut best = (0.0f64, 0.0f64);
        for b in &self.bumps {
            let w = if x < b.x0 - ramp || x > b.x1 + ramp {
                0.0
            } else if x < b.x0 {
                0.5 - 0.5 * (std::f64::consts::PI * (x - (b.x0 - ramp)) / ramp).cos()
            } else if x > b.x1 {
                0.5 + 0.5 * (std::f64::consts::PI * (x - b.x1) / ramp).cos()
            } else {
                1.0
            };
            if w > best.0 {
                best = (w, w * b.y);
            }
        }
        best.1
    }

    fn in_avoid(&self, x: f64) -> bool {
        self.bumps.iter().any(|b| x > b.x0 - 2.5 && x < b.x1 + 1.0)
    }
}

/// The largest heading off the corridor's direction that keeps the swinging rear corners 0.05 m
/// inside the walls with the control point at lateral offset `y` (the forks hang 0.92 m behind).
fn max_heading(s: &Scenario, y: f64) -> f64 {
    let room = s.corridor.width_m / 2.0 - 0.05 - y.abs();
    let (rear, half_w) = (s.robot.rear_m.max(s.robot.front_m), s.robot.width_m / 2.0);
    let mut theta: f64 = 0.6;
    while theta > 0.02 && rear * theta.sin() + half_w * theta.cos() > room {
        theta -= 0.01;
    }
    theta
}

fn main() {
    let out = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("sim-oracle"));
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("{}: {e}", out.display());
        std::process::exit(2);
    }
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for name in [
        "right_obstacle",
        "chicane",
        "double_right",
        "dynamic_block",
        "lateral_offset",
        "misaligned",
        "blocked",
    ] {
        let scenario = match Scenario::load(dir.join(format!("{name}.yml"))) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(2);
            }
        };
        let oracle = Oracle::new(&scenario);
        let mut world = World::new(&scenario);
        let wall = Instant::now();
        let mut scan = msgs::zeroed_box::<msgs::LaserScan>();
        // The corridor here runs along +x: turn in place first if the start is across it.
        let mut rotating = msgs::wrap_angle(scenario.start.yaw).abs() > 0.3;
        let mut k = 0u64;
        while world.finished().is_none() {
            if world.scan_due() {
                world.fill_scan(&mut scan);
            }
            let p = world.truth();
            let remaining = scenario.goal.x - p.x;
            let target = Point2::new(p.x + LOOKAHEAD_M, oracle.y_ref(p.x + LOOKAHEAD_M));
            let heading = if rotating {
                0.0
            } else {
                let h = (target.y - p.y).atan2(target.x - p.x);
                let max = max_heading(&scenario, p.y);
                h.clamp(-max, max)
            };
            let err = msgs::wrap_angle(heading - p.yaw);
            if rotating && err.abs() < 0.05 {
                rotating = false;
            }
            // A moving box in the way, within 1.2 m ahead of the front: wait.
            let ahead = scenario
                .robot
                .footprint(msgs::Pose2::new(p.x + 1.2, p.y, p.yaw));
            let grown = Rect {
                half_y: ahead.half_y + 0.15,
                ..ahead
            };
            let dynamic_block = world
                .obstacle_rects()
                .iter()
                .zip(&scenario.obstacles)
                .any(|(r, o)| o.is_dynamic() && r.intersects(&grown));
            let wall_block = oracle
                .wall_x
                .is_some_and(|x| p.x + scenario.robot.front_m > x - 1.5);
            let (state, c) = if remaining < 0.03 {
                (NavState::Arrived, Twist2::default())
            } else if rotating {
                (
                    NavState::Rotate,
                    Twist2 {
                        v: 0.0,
                        omega: (2.0 * err).clamp(-0.8, 0.8),
                    },
                )
            } else if dynamic_block || wall_block {
                (NavState::Stop, Twist2::default())
            } else {
                let v =
                    (0.8 * remaining).min(scenario.speed_mps) * (1.0 - 0.6 * err.abs().min(1.0));
                let state = if oracle.in_avoid(p.x) {
                    NavState::Avoid
                } else {
                    NavState::Move
                };
                (
                    state,
                    Twist2 {
                        v,
                        omega: 2.0 * err,
                    },
                )
            };
            world.set_nav_state(state, "oracle");
            if state == NavState::Avoid && k.is_multiple_of(50) {
                let path: Vec<Point2> = (0..=20)
                    .map(|i| p.x + 0.25 * i as f64)
                    .map(|x| Point2::new(x, oracle.y_ref(x)))
                    .collect();
                world.push_path(&path);
            }
            world.step(DT_S, c);
            k += 1;
        }
        let report = world.report(wall.elapsed().as_secs_f64());
        let files = [
            (
                format!("{name}.svg"),
                sim::render_svg(&scenario, world.trace()),
            ),
            (format!("{name}.csv"), sim::write_csv(world.trace())),
            (
                format!("{name}.json"),
                serde_json::to_string_pretty(&report).unwrap_or_default(),
            ),
        ];
        for (file, text) in files {
            if let Err(e) = std::fs::write(out.join(&file), text) {
                eprintln!("{}: {e}", out.join(&file).display());
                std::process::exit(2);
            }
        }
        println!(
            "{name:<15} success {:<5} {:>6.2} s  dist {:>6.2} m  avoid {:>5.2} s {:>5.2} m  energy {:>6.1} J  yaw {:>5.2} rad  clear {:>5.2} m  coll {}  viol {}  {:.0}× real time",
            report.success,
            report.sim_time_s,
            report.distance_m,
            report.avoid_time_s,
            report.avoid_distance_m,
            report.energy_j,
            report.cumulative_yaw_rad,
            report.min_clearance_m.unwrap_or(f64::NAN),
            report.collisions,
            report.corridor_violations,
            report.sim_time_s / report.wall_time_s.max(1e-9),
        );
        if !report.success {
            println!("    {}", report.reason);
        }
    }
    println!("wrote {}", out.display());
}
