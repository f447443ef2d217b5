//! The crates' arrows, read from `cargo metadata`: the never-arrows of the design hold, and
//! ARCHITECTURE.md's table of crates and their dependencies is the one cargo sees.
//!
//! Layers (by folder): the model crates (`msgs`, `config`, `forklift`, `roadmap`) depend on model
//! crates only; `flow` on the model; an operator (`operators/*`) on the model and `flow` alone —
//! no other operator, bridge, transport, runtime, simulator or cli; the simulator (`sim`) on the
//! model only (it judges the stack and never links what it judges); the CAN bridge never links
//! the simulator or the simulated bridge; nothing depends on the cli crate (the binary).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A workspace crate: its name, its folder relative to the workspace root, and the workspace
/// crates it depends on (normal and build dependencies; dev-dependencies are tests' business).
#[derive(Debug, Clone)]
struct Krate {
    name: String,
    folder: String,
    deps: BTreeSet<String>,
}

/// Arrows that break a rule today, each with what removes it. The test fails on any arrow that
/// breaks a rule and is not here, and on any entry here that no longer breaks one (delete it).
const NOT_YET: &[(&str, &str, &str)] = &[];

const MODEL: &[&str] = &["msgs", "config", "forklift", "roadmap"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate sits in the workspace")
        .to_path_buf()
}

fn metadata() -> serde_json::Value {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON")
}

fn crates(m: &serde_json::Value) -> Vec<Krate> {
    let root = PathBuf::from(m["workspace_root"].as_str().expect("workspace_root"));
    let packages = m["packages"].as_array().expect("packages");
    let names: BTreeSet<&str> = packages
        .iter()
        .map(|p| p["name"].as_str().expect("name"))
        .collect();
    let mut out: Vec<Krate> = packages
        .iter()
        .map(|p| {
            let manifest = PathBuf::from(p["manifest_path"].as_str().expect("manifest_path"));
            let folder = manifest
                .parent()
                .and_then(|d| d.strip_prefix(&root).ok())
                .map(|d| d.to_string_lossy().into_owned())
                .expect("a package inside the workspace");
            let deps = p["dependencies"]
                .as_array()
                .expect("dependencies")
                .iter()
                .filter(|d| d["kind"].as_str() != Some("dev"))
                .filter_map(|d| d["name"].as_str())
                .filter(|n| names.contains(n))
                .map(str::to_string)
                .collect();
            Krate {
                name: p["name"].as_str().expect("name").to_string(),
                folder,
                deps,
            }
        })
        .collect();
    out.sort_by(|a, b| a.folder.cmp(&b.folder));
    out
}

/// Every arrow `from → to` that breaks a rule, with the rule.
fn violations(crates: &[Krate]) -> BTreeMap<(String, String), &'static str> {
    let folder: BTreeMap<&str, &str> = crates
        .iter()
        .map(|k| (k.name.as_str(), k.folder.as_str()))
        .collect();
    let top = |f: &str| f.split('/').next().unwrap_or("").to_string();
    let mut bad = BTreeMap::new();
    for k in crates {
        for d in &k.deps {
            let to = folder.get(d.as_str()).copied().unwrap_or("");
            let model = MODEL.contains(&d.as_str());
            let rule = if to == "cli" {
                Some("nothing depends on the cli crate")
            } else if MODEL.contains(&k.name.as_str()) && !model {
                Some("a model crate depends on model crates only")
            } else if k.folder == "flow" && !model {
                Some("flow depends on the model crates only")
            } else if k.folder == "sim" && !model {
                Some("the simulator depends on the model crates only")
            } else if top(&k.folder) == "operators" && !(model || to == "flow") {
                Some("an operator depends on the model crates and flow only")
            } else if k.folder == "bridges/can" && (to == "sim" || to == "bridges/sim") {
                Some("the CAN bridge never links the simulator")
            } else {
                None
            };
            if let Some(rule) = rule {
                bad.insert((k.name.clone(), d.clone()), rule);
            }
        }
    }
    bad
}

#[test]
fn the_never_arrows_hold() {
    let crates = crates(&metadata());
    assert!(crates.len() >= 15, "{} crates read", crates.len());
    let found = violations(&crates);
    let known: BTreeSet<(String, String)> = NOT_YET
        .iter()
        .map(|(a, b, _)| (a.to_string(), b.to_string()))
        .collect();
    let new: Vec<String> = found
        .iter()
        .filter(|(k, _)| !known.contains(*k))
        .map(|((a, b), rule)| format!("{a} → {b}: {rule}"))
        .collect();
    assert!(
        new.is_empty(),
        "arrows against the design:\n{}",
        new.join("\n")
    );
    let gone: Vec<String> = known
        .iter()
        .filter(|k| !found.contains_key(*k))
        .map(|(a, b)| format!("{a} → {b}"))
        .collect();
    assert!(
        gone.is_empty(),
        "no longer there, delete from NOT_YET: {}",
        gone.join(", ")
    );
}

/// The checker itself can fail: the arrows that the design forbids, planted in a copy of the
/// real graph, are each found.
#[test]
fn a_planted_wrong_arrow_is_found() {
    let mut crates = crates(&metadata());
    let before = violations(&crates).len();
    let plant = [
        (
            "sim",
            "route",
            "the simulator depends on the model crates only",
        ),
        (
            "planner",
            "costmap",
            "an operator depends on the model crates and flow only",
        ),
        (
            "route",
            "lidar",
            "an operator depends on the model crates and flow only",
        ),
        (
            "fleet",
            "transport",
            "an operator depends on the model crates and flow only",
        ),
        ("msgs", "flow", "a model crate depends on model crates only"),
        (
            "can-bridge",
            "sim",
            "the CAN bridge never links the simulator",
        ),
        ("runtime", "forkflow", "nothing depends on the cli crate"),
    ];
    for (from, to, _) in plant {
        crates
            .iter_mut()
            .find(|k| k.name == from)
            .unwrap_or_else(|| panic!("no crate {from}"))
            .deps
            .insert(to.to_string());
    }
    let found = violations(&crates);
    for (from, to, rule) in plant {
        assert_eq!(
            found.get(&(from.to_string(), to.to_string())),
            Some(&rule),
            "{from} → {to}"
        );
    }
    assert_eq!(found.len(), before + plant.len());
}

/// ARCHITECTURE.md's table of crates, as cargo metadata gives it.
fn table(crates: &[Krate]) -> String {
    let mut s = String::from("| crate | folder | depends on |\n|---|---|---|\n");
    for k in crates {
        let deps = if k.deps.is_empty() {
            "—".to_string()
        } else {
            k.deps
                .iter()
                .map(|d| format!("`{d}`"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        s.push_str(&format!("| `{}` | `{}/` | {deps} |\n", k.name, k.folder));
    }
    s
}

#[test]
fn architecture_md_lists_the_arrows_cargo_sees() {
    let want = table(&crates(&metadata()));
    let path = root().join("ARCHITECTURE.md");
    let text = std::fs::read_to_string(&path).expect("ARCHITECTURE.md");
    const BEGIN: &str = "<!-- crates: begin -->\n";
    const END: &str = "<!-- crates: end -->";
    let got = text
        .split_once(BEGIN)
        .and_then(|(_, rest)| rest.split_once(END))
        .map(|(t, _)| t)
        .unwrap_or_else(|| panic!("ARCHITECTURE.md has no {BEGIN:?} … {END:?} block"));
    assert_eq!(
        got, want,
        "ARCHITECTURE.md's crate table differs from cargo metadata; it should read:\n{want}"
    );
}
