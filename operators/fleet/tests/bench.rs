//! The benchmark's entry point: the quick configuration gives a row with the keys the CLI
//! prints, no conflicts, no deadlocks, and a collisions-ignored peer that does conflict.
//! The full table runs with `cargo test --release -p fleet -- --ignored --nocapture`.

use fleet::{BenchConfig, bench};

#[test]
fn quick_bench_row_is_safe_and_complete() {
    let rows = bench(&BenchConfig::quick()).expect("runs");
    assert_eq!(rows.len(), 1);
    let row = &rows[0];
    assert_eq!(row.robots, 10);
    assert!(row.nodes >= 1000);
    assert_eq!(row.conflicts, 0, "{row:?}");
    assert_eq!(row.deadlocks, 0, "{row:?}");
    assert!(row.missions_per_hour > 0.0);
    assert!(row.ignored_conflicts > 0, "{row:?}");
    let ratio = row.missions_per_hour / row.ignored_missions_per_hour;
    assert!((row.throughput_ratio - ratio).abs() < 1e-12);
    assert!((row.safety_cost - (1.0 - ratio)).abs() < 1e-12);
    assert!(row.decision_p50_ms <= row.decision_p99_ms);
    eprintln!("{row:?}");
    // Ten robots on one map wait for each other, and the reserved fleet keeps at least three
    // times the share of the blind fleet's missions one robot at a time would (1/10).
    assert!(
        row.mean_wait_s > 0.0 && row.p99_wait_s >= row.mean_wait_s,
        "{row:?}"
    );
    assert!(row.throughput_ratio >= 3.0 / row.robots as f64, "{row:?}");
    let json = serde_json::to_value(row).expect("serialises");
    for key in [
        "nodes",
        "robots",
        "hours",
        "missions_per_hour",
        "mean_wait_s",
        "p99_wait_s",
        "conflicts",
        "deadlocks",
        "decision_p50_ms",
        "decision_p99_ms",
        "ignored_missions_per_hour",
        "safety_cost",
    ] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
}

#[test]
#[ignore = "the full table: minutes, run in release"]
fn full_bench_table() {
    let rows = bench(&BenchConfig::full()).expect("runs");
    for row in &rows {
        println!("{}", serde_json::to_string(row).expect("serialises"));
    }
    for row in &rows {
        assert_eq!(row.conflicts, 0, "{row:?}");
        assert_eq!(row.deadlocks, 0, "{row:?}");
    }
}
