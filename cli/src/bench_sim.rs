//! `forkflow bench sim`: every shipped scenario and a fixed set of generated corridors through
//! the graph in process, one at a time: each run's real-time factor and the per-node share of
//! its tick (`stack::bench::sim`), then every node's compute time per tick over all runs.

use std::path::{Path, PathBuf};

use config::Diagnostics;
use flow::Dataflow;
use sim::Scenario;
use stack::bench::sim::{Budget, budget, median, pooled};

use crate::exit;

/// The real-time factor every shipped scenario should reach in process (issue's goal).
const GOAL_RTF: f64 = 200.0;

/// The scenario files of `dir` (`*.yml`), sorted by name.
fn shipped(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let rd = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut files: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "yml" || x == "yaml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("{}: no scenario file (*.yml) in it", dir.display()));
    }
    Ok(files)
}

/// `forkflow bench sim`: 0 when every run ended without a node failing, 1 otherwise.
pub fn run(dataflow: &Path, scenarios: &Path, generated: usize, seed: u64, json: bool) -> u8 {
    let registry = crate::registry();
    let mut errors = Vec::new();
    let df = match Dataflow::load(dataflow, &registry) {
        Ok(df) => Some(df),
        Err(Diagnostics(d)) => {
            errors.extend(d);
            None
        }
    };
    let files = match shipped(scenarios) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return exit::BAD_INPUT;
        }
    };
    let mut jobs: Vec<(Scenario, bool)> = Vec::new();
    for p in &files {
        match Scenario::load(p) {
            Ok(s) => jobs.push((s, false)),
            Err(Diagnostics(d)) => errors.extend(d),
        }
    }
    let (Some(df), true) = (df, errors.is_empty()) else {
        return exit::report(&Diagnostics(errors));
    };
    let family = sim::generate::Family {
        seed,
        ..sim::generate::Family::default()
    };
    for k in 0..generated as u64 {
        jobs.push((family.case(k).scenario(), true));
    }
    let nodes: Vec<String> = df
        .order()
        .iter()
        .map(|&n| df.node(n).id().to_string())
        .collect();
    if !json {
        println!(
            "bench sim: {} ({} shipped scenarios from {}, {generated} generated corridors of seed {seed}), in process, one at a time; each node's share of the wall time",
            dataflow.display(),
            files.len(),
            scenarios.display(),
        );
        let mut head = format!(
            "{:<22} {:>7} {:>8} {:>6} {:>9} {:>9}",
            "scenario", "sim s", "wall ms", "RTF", "tick p50", "tick p99"
        );
        for n in &nodes {
            head.push_str(&format!(" {:>8}", cut(n, 8)));
        }
        head.push_str(&format!(" {:>8}", "other"));
        println!("{head}");
    }
    let mut ok = true;
    let mut runs = Vec::new();
    for (s, generated) in &jobs {
        let run = match stack::run_scenario(
            &df,
            &registry,
            s,
            &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
        ) {
            Ok(r) => r,
            Err(e) => return exit::report(&e),
        };
        if let Some(e) = &run.error {
            eprintln!("error: {}: {e}", s.name);
            ok = false;
        }
        let b = budget(&run);
        if json {
            let line = serde_json::json!({
                "scenario": s.name,
                "generated": generated,
                "success": run.report.success,
                "budget": b,
            });
            println!("{line}");
        } else {
            println!("{}", row(&s.name, &b));
        }
        runs.push((*generated, run));
    }
    let rtf = |generated: bool| -> Vec<f64> {
        runs.iter()
            .filter(|r| r.0 == generated)
            .map(|r| r.1.real_time_factor())
            .collect()
    };
    let (shipped_rtf, generated_rtf) = (rtf(false), rtf(true));
    let slowest = shipped_rtf.iter().copied().fold(f64::INFINITY, f64::min);
    let all: Vec<(f64, &[stack::NodeTimes])> = runs
        .iter()
        .map(|r| (r.1.report.wall_time_s, r.1.compute.as_slice()))
        .collect();
    let per_node = pooled(&all);
    let below = shipped_rtf.iter().filter(|&&r| r < GOAL_RTF).count();
    if json {
        let line = serde_json::json!({
            "summary": {
                "shipped_median_rtf": median(&shipped_rtf),
                "shipped_slowest_rtf": slowest,
                "generated_median_rtf": median(&generated_rtf),
                "goal_rtf": GOAL_RTF,
                "shipped_below_goal": below,
                "nodes": per_node,
            }
        });
        println!("{line}");
    } else {
        println!();
        println!(
            "per node over all {} runs: compute per tick (p50 / p99 / mean, µs) and share of the wall time",
            runs.len()
        );
        for n in &per_node {
            println!(
                "  {:<12} {:>9.1} {:>9.1} {:>9.1} {:>6.1} %",
                n.id,
                n.p50_us,
                n.p99_us,
                n.mean_us,
                100.0 * n.share
            );
        }
        let fmt = |m: Option<f64>| m.map_or("-".into(), |m| format!("{m:.0}x"));
        println!(
            "real-time factor: shipped median {}, slowest {:.0}x; generated median {}",
            fmt(median(&shipped_rtf)),
            slowest,
            fmt(median(&generated_rtf))
        );
        println!(
            "goal: >= {GOAL_RTF:.0}x for every shipped scenario: {}",
            if below == 0 {
                "met".to_string()
            } else {
                format!("not met ({below} of {} below)", shipped_rtf.len())
            }
        );
    }
    if ok { exit::OK } else { exit::FAILED }
}

/// `s` cut to a column's `width`.
fn cut(s: &str, width: usize) -> String {
    s.chars().take(width).collect()
}

fn row(name: &str, b: &Budget) -> String {
    let mut line = format!(
        "{:<22} {:>7.2} {:>8.1} {:>5.0}x {:>7.0}µs {:>7.0}µs",
        cut(name, 22),
        b.sim_time_s,
        b.wall_s * 1e3,
        b.real_time_factor,
        b.tick_p50_us,
        b.tick_p99_us
    );
    let mut rest = 1.0;
    for n in &b.nodes {
        line.push_str(&format!(" {:>7.1}%", 100.0 * n.share));
        rest -= n.share;
    }
    line.push_str(&format!(" {:>7.1}%", 100.0 * rest.max(0.0)));
    line
}
