//! Runs the fleet benchmark and prints one JSON line per row:
//! `cargo run --release -p fleet --example bench_fleet [quick | full | NODES ROBOTS HOURS]`.

use std::process::ExitCode;

use fleet::{BenchConfig, bench};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cfg = match args.as_slice() {
        [] => BenchConfig::full(),
        [q] if q == "quick" => BenchConfig::quick(),
        [f] if f == "full" => BenchConfig::full(),
        [n, r, h] => match (n.parse(), r.parse(), h.parse()) {
            (Ok(n), Ok(r), Ok(h)) => BenchConfig {
                cases: vec![(n, r)],
                hours: h,
                seed: 7,
            },
            _ => {
                eprintln!("usage: bench_fleet [quick | full | NODES ROBOTS HOURS]");
                return ExitCode::from(2);
            }
        },
        _ => {
            eprintln!("usage: bench_fleet [quick | full | NODES ROBOTS HOURS]");
            return ExitCode::from(2);
        }
    };
    match bench(&cfg) {
        Ok(rows) => {
            let mut ok = true;
            for row in &rows {
                ok &= row.conflicts == 0 && row.deadlocks == 0;
                match serde_json::to_string(row) {
                    Ok(s) => println!("{s}"),
                    Err(e) => eprintln!("error: {e}"),
                }
            }
            if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
