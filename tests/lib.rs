//! Helpers for the end-to-end tests: the repository's paths and one scenario through the
//! default graph.

use std::path::{Path, PathBuf};

use flow::Dataflow;
use sim::Scenario;
use sim_bridge::{ScenarioRun, run_scenario};

/// The repository's root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The default graph, validated.
pub fn default_graph() -> Dataflow {
    Dataflow::load(&root().join("dataflow.yml"), &forkflow::registry())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A shipped scenario.
pub fn scenario(name: &str) -> Scenario {
    Scenario::load(root().join("sim/scenarios").join(format!("{name}.yml")))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Runs a shipped scenario through the default graph in process.
pub fn run(name: &str) -> ScenarioRun {
    let df = default_graph();
    run_scenario(
        &df,
        &forkflow::registry(),
        &scenario(name),
        &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// The names of every shipped scenario.
pub fn shipped() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join("sim/scenarios"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            e.path()
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .collect();
    v.sort();
    v
}
