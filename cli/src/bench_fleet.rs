//! `forkflow bench fleet`: the fleet manager at fleet scale. A graph-level simulation (robots
//! drive the edges at their speed limits, no lidar) on generated factory maps, 1k and 10k
//! nodes, 10 / 50 / 100 robots, 8 simulated hours of random pick → drop missions: once through
//! the fleet manager's reservations, once with collisions ignored (the throughput peer). Each
//! row: missions per hour, waiting times, conflicts and deadlocks (both must be 0), reservation
//! decision times, and what safety costs in throughput.

use crate::exit;

/// `forkflow bench fleet [--json]`: the table (or one JSON line per row); `quick` runs one
/// small case (1k nodes, 10 robots, 1 h) instead. 0 when every row has no conflict and no
/// deadlock, 1 otherwise.
pub fn run(json: bool, quick: bool) -> u8 {
    let cfg = if quick {
        fleet::BenchConfig::quick()
    } else {
        fleet::BenchConfig::full()
    };
    if !json {
        println!(
            "fleet benchmark: {} case(s), {} simulated hour(s) each, seed {}",
            cfg.cases.len(),
            cfg.hours,
            cfg.seed
        );
        println!(
            "{:>6} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7}",
            "nodes",
            "robots",
            "miss/h",
            "wait s",
            "p99 s",
            "conflict",
            "deadlock",
            "dec p50",
            "dec p99",
            "free m/h",
            "ratio"
        );
    }
    let mut ok = true;
    for &(nodes, robots) in &cfg.cases {
        let row = match fleet::bench_case(nodes, robots, cfg.hours, cfg.seed) {
            Ok(row) => row,
            Err(e) => {
                eprintln!("error: {nodes} nodes, {robots} robots: {e}");
                ok = false;
                continue;
            }
        };
        ok &= row.conflicts == 0 && row.deadlocks == 0;
        if json {
            match serde_json::to_string(&row) {
                Ok(s) => println!("{s}"),
                Err(e) => {
                    eprintln!("error: {e}");
                    ok = false;
                }
            }
        } else {
            println!(
                "{:>6} {:>6} {:>9.1} {:>9.1} {:>9.1} {:>9} {:>9} {:>7.3}ms {:>7.3}ms {:>9.1} {:>7.2}",
                row.nodes,
                row.robots,
                row.missions_per_hour,
                row.mean_wait_s,
                row.p99_wait_s,
                row.conflicts,
                row.deadlocks,
                row.decision_p50_ms,
                row.decision_p99_ms,
                row.ignored_missions_per_hour,
                row.throughput_ratio
            );
        }
    }
    if ok { exit::OK } else { exit::FAILED }
}
