//! Runs one fleet simulation and prints its report as JSON:
//! `cargo run --release -p fleet --example sim_fleet -- NODES ROBOTS HOURS [ignored]`.

use std::process::ExitCode;

use fleet::sim::{Mode, SimConfig, run};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, d: f64| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let nodes = num(0, 1000.0) as usize;
    let cfg = SimConfig {
        robots: num(1, 10.0) as usize,
        hours: num(2, 1.0),
        ..SimConfig::default()
    };
    let mode = if args.get(3).is_some_and(|m| m == "ignored") {
        Mode::Ignored
    } else {
        Mode::Reserved
    };
    let map = roadmap::generate::factory_grid(nodes, 7);
    match run(&map, &cfg, mode) {
        Ok(out) => {
            match serde_json::to_string(&out.report) {
                Ok(s) => println!("{s}"),
                Err(e) => eprintln!("error: {e}"),
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
