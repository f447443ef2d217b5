//! `forkflow run --speed` above real time on a computer too slow for it: the simulated world
//! waits for the stack's answer before it steps, so a slow stage makes the run slower, never the
//! forklift's behaviour worse; at real time nothing waits and a stage slower than the watchdog
//! trips it, as on the truck.
//!
//! The slow stage is a `slow_relay` between the tracker and the safety layer: every command
//! reaches the bridge a fixed wall-clock delay late.

mod common;

use std::sync::Mutex;

use common::{forkflow, free_port, json_line, variant};

/// Two cores: the graphs of these tests run one at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// A copy of the shipped graph `src` under its own robot id and port, with a `slow_relay`
/// delaying every command of the tracker by `delay_ms` of wall time.
fn with_slow_tracker(src: &str, tag: &str, delay_ms: u64) -> String {
    let robot = format!("pace-{tag}-{}", std::process::id());
    let path = variant(
        src,
        &robot,
        &[
            (
                "tls/127.0.0.1:7457",
                format!("tls/127.0.0.1:{}", free_port()),
            ),
            (
                "      tracker: clmpc/cmd\n",
                "      tracker: relay/cmd\n".into(),
            ),
            (
                "  - id: clmpc\n",
                format!(
                    "  - id: relay\n    operator: slow_relay\n    params: {{ delay_ms: {delay_ms} }}\n    inputs:\n      cmd: clmpc/cmd\n\n  - id: clmpc\n"
                ),
            ),
        ],
    );
    path.to_string_lossy().into_owned()
}

/// At 20× a tick is 2.5 ms of wall time; each command comes 20 ms late — 400 ms of graph
/// time, twice the watchdog, had the world not waited for it.
fn a_slow_stage_at_20x_slows_the_run_and_nothing_else(src: &str, tag: &str) {
    let df = with_slow_tracker(src, tag, 20);
    let (code, out, err) = forkflow(&["run", &df, "--speed", "20", "--json"]);
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    let r = json_line(&out);
    assert_eq!(r["success"], true, "{r}");
    assert_eq!(
        (r["collisions"].as_u64(), r["corridor_violations"].as_u64()),
        (Some(0), Some(0)),
        "{r}"
    );
    // Ground truth from the simulated world: the drive never went without a fresh command.
    assert_eq!(r["watchdog_stops"].as_array().map(Vec::len), Some(0), "{r}");
    // The report says how the run was paced: most ticks waited, far below the pace asked
    // (a 20 ms answer allows at most 50/20 = 2.5×).
    let p = &r["pacing"];
    assert_eq!(p["asked"], 20.0, "{p}");
    let achieved = p["achieved"].as_f64().expect("a pace achieved");
    assert!(achieved > 0.5 && achieved < 3.0, "{p}");
    let (ticks, waited) = (
        p["ticks"].as_u64().unwrap(),
        p["ticks_waited"].as_u64().unwrap(),
    );
    assert!(waited * 10 >= ticks * 8, "{p}");
    assert!(
        p["waited_s"].as_f64().unwrap() >= 0.015 * waited as f64,
        "{p}"
    );
    // And the terminal heard of it while the run went on.
    assert!(err.contains("× of 20× asked over the last 5 s"), "{err}");
}

#[test]
fn the_default_graph_with_a_slow_stage_at_20x_succeeds_without_a_watchdog_stop() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    a_slow_stage_at_20x_slows_the_run_and_nothing_else("dataflow.yml", "sim");
}

#[test]
fn the_can_rehearsal_with_a_slow_stage_at_20x_succeeds_without_a_watchdog_stop() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    a_slow_stage_at_20x_slows_the_run_and_nothing_else("dataflows/hardware.yml", "can");
}

#[test]
fn at_real_time_nothing_waits_and_a_stage_slower_than_the_watchdog_trips_it() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    // 250 ms per command against a 200 ms watchdog, for 4 s of the scenario.
    let df = with_slow_tracker("dataflow.yml", "real", 250);
    let (code, out, err) = forkflow(&[
        "run",
        &df,
        "--speed",
        "1",
        "--json",
        "--set",
        "bridge.time_limit_s=4",
    ]);
    assert_eq!(code, 1, "the mission cannot end in 4 s:\n{out}\n{err}");
    let r = json_line(&out);
    assert_eq!(r["success"], false, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
    let stops = r["watchdog_stops"].as_array().expect("watchdog stops");
    assert!(!stops.is_empty(), "the watchdog never tripped: {r}");
    // Every stop zeroed the drive within the watchdog period and a tick of the last command.
    for w in stops {
        let gap = w["tripped_s"].as_f64().unwrap() - w["last_command_s"].as_f64().unwrap();
        assert!(gap <= 0.25 + 1e-6, "{w}");
    }
    let p = &r["pacing"];
    assert_eq!(
        (p["asked"].as_f64(), p["ticks_waited"].as_u64()),
        (Some(1.0), Some(0)),
        "{p}"
    );
    assert!(!err.contains("asked over the last"), "{err}");
}
