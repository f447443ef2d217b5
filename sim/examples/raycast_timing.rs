//! Rough cost of the simulator's hot paths: a lidar scan (1081 beams by default) and a 10 ms
//! physics step, in each shipped scenario, from a pose in the middle of the corridor.
//!
//! ```text
//! cargo run --release -p sim --example raycast_timing [scenario.yml …]
//! ```

use std::path::PathBuf;
use std::time::Instant;

use msgs::{LaserScan, Twist2};
use sim::{Scenario, World};

fn main() {
    let mut paths: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    if paths.is_empty() {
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
            paths.push(dir.join(format!("{name}.yml")));
        }
    }
    println!(
        "{:<16} {:>9} {:>6} {:>11} {:>11} {:>12} {:>14}",
        "scenario", "segments", "hits", "scan (µs)", "cast (µs)", "step (µs)", "1 sim-s (ms)"
    );
    for path in paths {
        let scenario = match Scenario::load(&path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(2);
            }
        };
        let mut world = World::new(&scenario);
        // Drive to the middle of the corridor first, so the view holds walls and boxes.
        while world.time_s() < 6.0 {
            world.step(0.01, Twist2 { v: 1.0, omega: 0.0 });
        }
        let mut scan = msgs::zeroed_box::<LaserScan>();
        let scans = 2000;
        let t0 = Instant::now();
        for _ in 0..scans {
            world.fill_scan(&mut scan);
        }
        let per_scan = t0.elapsed().as_secs_f64() / scans as f64;
        // The casting alone, without the noise: the same segments, a noiseless lidar.
        let mut segments = if scenario.walls {
            world.corridor().wall_segments()
        } else {
            Vec::new()
        };
        segments.extend(world.obstacle_rects().iter().flat_map(|r| r.edges()));
        let mut lidar = sim::Lidar::new(&scenario.lidar);
        let sensor = world.truth().compose(scenario.lidar.mount);
        let t0 = Instant::now();
        let mut hits = 0;
        for _ in 0..scans {
            hits = lidar
                .cast(sensor, &segments)
                .iter()
                .filter(|r| r.is_finite())
                .count();
        }
        let per_cast = t0.elapsed().as_secs_f64() / scans as f64;
        let steps = 5000;
        let t0 = Instant::now();
        for k in 0..steps {
            let omega = if k % 200 < 100 { 0.1 } else { -0.1 };
            world.step(0.01, Twist2 { v: 0.3, omega });
        }
        let per_step = t0.elapsed().as_secs_f64() / steps as f64;
        // One second of sim time: 20 scans and 100 steps of 10 ms.
        let per_sim_s = 20.0 * per_scan + 100.0 * per_step;
        println!(
            "{:<16} {:>9} {:>6} {:>11.1} {:>11.1} {:>12.2} {:>14.3}",
            scenario.name,
            segments.len(),
            hits,
            per_scan * 1e6,
            per_cast * 1e6,
            per_step * 1e6,
            per_sim_s * 1e3
        );
    }
}
