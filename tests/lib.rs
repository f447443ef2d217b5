//! Helpers for the end-to-end tests: the repository's paths and one scenario through the
//! default graph.

use std::path::{Path, PathBuf};

use flow::Dataflow;
use sim::Scenario;
use stack::{ScenarioRun, run_scenario};

/// The repository's root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The default graph, validated.
pub fn default_graph() -> Dataflow {
    Dataflow::load(&root().join("dataflow.yml"), &stack::registry())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A shipped scenario.
pub fn scenario(name: &str) -> Scenario {
    Scenario::load(root().join("sim/scenarios").join(format!("{name}.yml")))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A graph of the repository (`file`, relative to its root) with each `(from, to)` replaced in
/// its text (each `from` must be there), validated.
pub fn graph_variant(file: &str, replace: &[(&str, String)]) -> Dataflow {
    let path = root().join(file);
    let mut text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    for (from, to) in replace {
        assert!(text.contains(from), "`{from}` is not in {file}");
        text = text.replace(from, to);
    }
    Dataflow::from_source(
        config::Source::new(format!("{file} (a variant)"), text),
        path.parent().map(Path::to_path_buf).unwrap_or_else(root),
        &stack::registry(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// The default graph with the bridge's commands `ticks` ticks late instead of one: the
/// actuation lag of a slow computer, a loaded bus or a slow drive.
pub fn graph_with_command_lag(ticks: u32) -> Dataflow {
    graph_variant(
        "dataflow.yml",
        &[(
            "cmd: { from: safety/cmd, delay: 1 }",
            format!("cmd: {{ from: safety/cmd, delay: {ticks} }}"),
        )],
    )
}

/// Runs a shipped scenario through the default graph in process.
pub fn run(name: &str) -> ScenarioRun {
    run_on(&default_graph(), name)
}

/// Runs a shipped scenario through `df` in process.
pub fn run_on(df: &Dataflow, name: &str) -> ScenarioRun {
    run_scenario(
        df,
        &stack::registry(),
        &scenario(name),
        &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// The names of every shipped scenario (the files of `sim/scenarios`; the routes on road maps
/// under `sim/scenarios/routes` need the `route` graph and are not among them).
pub fn shipped() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join("sim/scenarios"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "yml"))
        .filter_map(|e| {
            e.path()
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .collect();
    v.sort();
    v
}

/// A graph of the repository (`dataflows/<name>.yml`), validated.
pub fn graph(name: &str) -> Dataflow {
    Dataflow::load(
        &root().join("dataflows").join(format!("{name}.yml")),
        &stack::registry(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}
