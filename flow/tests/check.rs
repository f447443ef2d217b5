//! `Registry::check_operators` (what `forkflow check` runs): a pure operator is built, one whose
//! factory does I/O has only its checker run, and every refusal comes back located, in the
//! file's order.

use std::path::PathBuf;

use config::Source;
use flow::{
    Check, Dataflow, Diagnostics, NodeContext, OpError, Operator, OperatorSpec, Outputs, Port,
    Registry,
};
use msgs::{MsgKind, MsgRef};
use serde::Deserialize;

/// A stage that does nothing.
struct Idle;

impl Operator for Idle {
    fn on_input(&mut self, _: flow::In, _: MsgRef<'_>, _: &mut Outputs) -> Result<(), OpError> {
        Ok(())
    }
}

const PURE: OperatorSpec = OperatorSpec {
    name: "pure",
    summary: "built from a positive gain",
    inputs: &[],
    outputs: &[Port::required("odom", MsgKind::Odometry)],
};
const LINK: OperatorSpec = OperatorSpec {
    name: "link",
    summary: "opens a connection when built",
    inputs: &[Port::required("odom", MsgKind::Odometry)],
    outputs: &[],
};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Gain {
    #[serde(default = "one")]
    gain: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Endpoint {
    #[serde(default)]
    to: String,
}

fn build_pure(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: Gain = ctx.params()?;
    if p.gain <= 0.0 {
        return Err(ctx.error(format!("node `{}`: gain must be positive", ctx.id())));
    }
    Ok(Box::new(Idle))
}

/// Stands for a factory that opens a session: a check must never call it.
fn build_link(_: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    panic!("the link was built: a check must not open anything");
}

fn check_link(ctx: &NodeContext<'_>) -> Result<(), flow::Diagnostic> {
    let p: Endpoint = ctx.params()?;
    if !p.to.starts_with("tcp/") {
        return Err(ctx.error(format!("node `{}`: `to` must be tcp/…", ctx.id())));
    }
    Ok(())
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.register(PURE, build_pure);
    r.register_io(LINK, build_link, check_link);
    r
}

fn load(text: &str) -> Dataflow {
    Dataflow::from_source(Source::new("t.yml", text), PathBuf::from("."), &registry())
        .unwrap_or_else(|e| panic!("the graph itself should be valid: {e}"))
}

fn graph(gain: &str, to: &str) -> String {
    format!(
        "robot: test-bot
nodes:
  - id: link
    operator: link
    params: {{ to: {to} }}
    inputs:
      odom: src/odom
  - id: src
    operator: pure
    params: {{ gain: {gain} }}
  - id: ext
    executable: /bin/true
    params: {{ anything: 1 }}
    inputs:
      odom: src/odom
"
    )
}

#[test]
fn a_good_graph_checks_clean_without_building_what_does_io() {
    let r = registry();
    assert!(matches!(r.check("pure"), Some(Check::Build)));
    assert!(matches!(r.check("link"), Some(Check::Params(_))));
    // (`build_link` panics if called.) The external program is not tried.
    r.check_operators(&load(&graph("2.0", "tcp/127.0.0.1:1")))
        .unwrap();
}

#[test]
fn every_refusal_is_listed_located_in_the_files_order() {
    let df = load(&graph("-1.0", "udp/x"));
    let Diagnostics(e) = registry().check_operators(&df).unwrap_err();
    let got: Vec<(u32, u32, &str)> = e
        .iter()
        .map(|d| (d.line, d.column, d.message.as_str()))
        .collect();
    assert_eq!(
        got,
        [
            (5, 13, "node `link`: `to` must be tcp/…"),
            (10, 13, "node `src`: gain must be positive"),
        ]
    );
    // A parameter the operator does not know is refused at its key, by either path.
    let df = load(&graph("2.0 , gian: 3", "tcp/127.0.0.1:1 , tx: 1"));
    let Diagnostics(e) = registry().check_operators(&df).unwrap_err();
    assert_eq!(e.len(), 2, "{}", Diagnostics(e.clone()));
    assert!(e[0].message.contains("unknown field `tx`"), "{}", e[0]);
    assert!(e[1].message.contains("unknown field `gian`"), "{}", e[1]);
}

#[test]
fn an_operator_the_registry_does_not_know_is_refused_where_it_is_named() {
    let mut r = Registry::new();
    r.register_io(LINK, build_link, check_link);
    let df = Dataflow::from_source(
        Source::new("t.yml", graph("2.0", "tcp/127.0.0.1:1")),
        PathBuf::from("."),
        &registry(),
    )
    .unwrap();
    // `pure` is unknown to this registry: refused, located, not a panic.
    let Diagnostics(e) = r.check_operators(&df).unwrap_err();
    assert_eq!(e.len(), 1);
    assert!(e[0].message.contains("unknown operator `pure`"), "{}", e[0]);
}
