//! The in-process executor: expected outputs, determinism, delays, errors named.

mod common;

use std::path::PathBuf;

use config::Source;
use flow::{Dataflow, InProcess, Outcome, RunError};
use msgs::{Msg, MsgRef};

fn graph(text: &str) -> Dataflow {
    Dataflow::from_source(
        Source::new("t.yml", text),
        PathBuf::from("."),
        &common::registry(),
    )
    .unwrap()
}

/// What a test run returns: the outcome, every odometry message sent as (tick, node, output, x),
/// and the encoded bytes of every message.
type RunLog = (
    Result<Outcome, RunError>,
    Vec<(u64, String, String, f64)>,
    Vec<u8>,
);

/// Runs a graph to its end.
fn run(text: &str) -> RunLog {
    let df = graph(text);
    let mut ex = InProcess::new(&df, &common::registry()).unwrap_or_else(|e| panic!("{e}"));
    let mut seen = Vec::new();
    let mut bytes = Vec::new();
    let mut obs = |t: u64, node: &str, out: &str, m: &Msg| {
        if let MsgRef::Odometry(o) = m.as_ref() {
            seen.push((t, node.to_string(), out.to_string(), o.pose.x));
        }
        bytes.extend(msgs::codec::encode(m).unwrap());
    };
    let r = ex.run(100, &mut obs);
    (r, seen, bytes)
}

#[test]
fn source_transform_sink_gives_the_expected_outputs() {
    let (r, seen, _) = run(common::GOOD);
    match r.unwrap() {
        Outcome::Finished(f) => {
            assert!(f.success);
            assert_eq!(f.reason, "5 ticks");
        }
        other => panic!("{other:?}"),
    }
    let totals: Vec<(u64, f64)> = seen
        .iter()
        .filter(|s| s.1 == "sum")
        .map(|s| (s.0, s.3))
        .collect();
    // x = 0..4 doubled, summed: 0, 2, 6, 12, 20 — each in the tick its source sent it.
    assert_eq!(totals, [(0, 0.0), (1, 2.0), (2, 6.0), (3, 12.0), (4, 20.0)]);
    let doubled: Vec<f64> = seen
        .iter()
        .filter(|s| s.1 == "double")
        .map(|s| s.3)
        .collect();
    assert_eq!(doubled, [0.0, 2.0, 4.0, 6.0, 8.0]);
}

#[test]
fn two_runs_give_identical_bytes() {
    let (_, _, a) = run(common::GOOD);
    let (_, _, b) = run(common::GOOD);
    assert!(!a.is_empty());
    assert_eq!(a, b);
}

#[test]
fn a_delayed_link_arrives_one_tick_later() {
    // sum's total feeds back into its own feedback input one tick later.
    let text = common::GOOD.replace(
        "      odom: double/odom\n",
        "      odom: double/odom\n      feedback: { from: sum/total, delay: 1 }\n",
    );
    let (r, seen, _) = run(&text);
    assert!(matches!(r.unwrap(), Outcome::Finished(_)));
    let totals: Vec<f64> = seen.iter().filter(|s| s.1 == "sum").map(|s| s.3).collect();
    // t0: 0 + 0 = 0; t1: 0 + (2 + fb 0) = 2; t2: 2 + (4 + fb 2) = 8; t3: 8 + (6 + 8) = 22; t4: 22 + (8 + 22) = 52.
    // The feedback sent in tick k is seen in tick k + 1, before that tick's odom.
    assert_eq!(totals, [0.0, 2.0, 8.0, 22.0, 52.0]);
}

#[test]
fn an_operator_error_stops_the_run_and_is_named() {
    let text = common::GOOD.replace(
        "params: { gain: 2.0 }",
        "params: { gain: 2.0, fail_at: 3.0 }",
    );
    let (r, seen, _) = run(&text);
    let e = r.unwrap_err();
    assert_eq!(
        e,
        RunError::Operator {
            node: "double".into(),
            error: flow::OpError::new("x reached 3")
        }
    );
    assert_eq!(e.to_string(), "node `double` failed: x reached 3");
    // Nothing after the failing tick.
    assert!(seen.iter().all(|s| s.0 <= 3));
    assert!(!seen.iter().any(|s| s.1 == "sum" && s.0 == 3));
}

#[test]
fn a_panicking_operator_is_named_not_propagated() {
    let text = common::GOOD.replace(
        "params: { gain: 2.0 }",
        "params: { gain: 2.0, panic_at: 2.0 }",
    );
    let (r, _, _) = run(&text);
    match r.unwrap_err() {
        RunError::Panic { node, message } => {
            assert_eq!(node, "double");
            assert_eq!(message, "boom at 2");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_tick_limit_ends_a_run_that_never_finishes() {
    let text = common::GOOD.replace("ticks: 5", "ticks: 1000");
    let df = graph(&text);
    let mut ex = InProcess::new(&df, &common::registry()).unwrap_or_else(|e| panic!("{e}"));
    let r = ex
        .run(10, &mut |_: u64, _: &str, _: &str, _: &Msg| {})
        .unwrap();
    assert_eq!(r, Outcome::TickLimit(10));
    assert_eq!(ex.ticks(), 10);
}

#[test]
fn each_node_has_one_compute_time_per_tick_in_the_graphs_order() {
    let text = common::GOOD.replace("ticks: 5", "ticks: 1000");
    let df = graph(&text);
    let mut ex = InProcess::new(&df, &common::registry()).unwrap_or_else(|e| panic!("{e}"));
    ex.run(7, &mut |_: u64, _: &str, _: &str, _: &Msg| {})
        .unwrap();
    let times: Vec<(String, usize)> = ex
        .compute_times()
        .map(|(id, ns)| (id.to_string(), ns.len()))
        .collect();
    let order: Vec<(String, usize)> = df
        .order()
        .iter()
        .map(|&n| (df.node(n).id().to_string(), 7))
        .collect();
    assert_eq!(times, order);
}
