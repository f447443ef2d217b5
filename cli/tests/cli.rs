//! The command-line contracts: exit codes, located errors, output.

mod common;

use std::path::Path;

use common::{forkflow, root, variant};

#[test]
fn check_accepts_the_default_graph_and_lists_it() {
    let (code, out, err) = forkflow(&["check", "dataflow.yml"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("robot `forklift-1`: 8 node(s) on 1 machine(s)"),
        "{out}"
    );
    assert!(
        out.contains("lidar/points -> costmap/points  [points]"),
        "{out}"
    );
    assert!(
        out.contains("safety/cmd -> bridge/cmd  [drive_cmd]  (delay 1)"),
        "{out}"
    );
    assert!(
        out.contains("clmpc/cmd -> safety/tracker  [drive_cmd]"),
        "{out}"
    );
    assert!(
        out.ends_with("ok: dataflow.yml is a valid graph\n"),
        "{out}"
    );
}

#[test]
fn check_json_names_every_node_and_link() {
    let (code, out, _) = forkflow(&["check", "--json", "dataflow.yml"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["robot"], "forklift-1");
    let ids: Vec<&str> = v["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["id"].as_str().unwrap())
        .collect();
    // Dependency order: the bridge and the mission first, the tracker, then the safety layer
    // last.
    assert_eq!(
        ids,
        [
            "bridge", "mission", "lidar", "costmap", "fsm", "planner", "clmpc", "safety"
        ]
    );
    // The 24 of the stack, the safety layer's 5 inputs and its status to the bridge.
    assert_eq!(v["links"].as_array().unwrap().len(), 30);
    // A process per node here; the truck's graph runs its stack in one.
    for n in v["nodes"].as_array().unwrap() {
        assert_eq!(n["process"], n["id"], "{n}");
    }
    let (code, out, _) = forkflow(&["check", "--json", "dataflows/truck.yml"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let process = |id: &str| {
        v["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["id"] == id)
            .map(|n| n["process"].clone())
    };
    assert_eq!(process("costmap"), Some("stack".into()));
    assert_eq!(process("clmpc"), Some("stack".into()));
    assert_eq!(process("safety"), Some("safety".into()));
}

/// Position (line, column) of `value` on the `nth` line (from 0) of `fixture` that contains
/// `line_token`.
fn locate(fixture: &str, line_token: &str, nth: usize, value: &str) -> (usize, usize) {
    let text = std::fs::read_to_string(root().join(fixture)).unwrap();
    let (i, l) = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains(line_token))
        .nth(nth)
        .unwrap();
    (i + 1, l[..l.find(value).unwrap()].chars().count() + 1)
}

/// Each bad fixture: exit 2, `file:line:col:` at the offending value, the expected words.
#[test]
fn check_refuses_every_bad_fixture_with_a_located_error() {
    // (fixture, a token on the offending line, which such line, the value the column points at,
    // expected words)
    #[rustfmt::skip]
    let cases: &[(&str, &str, usize, &str, &str)] = &[
        ("unknown_key.yml", "colour", 0, "colour", "unknown field `colour`"),
        ("missing_node.yml", "lidr/points", 0, "lidr", "no node `lidr` in this graph"),
        ("missing_output.yml", "lidar/pts", 0, "lidar", "node `lidar` has no output `pts`"),
        ("unknown_operator.yml", "astar", 0, "astar", "unknown operator `astar`"),
        ("duplicate_id.yml", "- id: fsm", 1, "fsm", "duplicate node id `fsm`"),
        ("cycle.yml", "state: fsm/state", 0, "fsm", "cycle without a declared delay: fsm → planner → fsm"),
        ("undeclared_machine.yml", "machine: offboard", 0, "offboard", "machine `offboard` is not declared"),
        ("wrong_type.yml", "scan: bridge/pose", 0, "bridge", "input `scan` takes `scan` messages but `bridge/pose` sends `odometry`"),
    ];
    for (file, line_token, nth, value, words) in cases {
        let fixture = format!("tests/fixtures/{file}");
        let (code, out, err) = forkflow(&["check", &fixture]);
        assert_eq!(code, 2, "{file}: {err}");
        assert!(out.is_empty(), "{file}: nothing on stdout, got {out}");
        let (line, col) = locate(&fixture, line_token, *nth, value);
        let want = format!("{fixture}:{line}:{col}: ");
        assert!(
            err.starts_with(&want),
            "{file}: expected `{want}…`, got:\n{err}"
        );
        assert!(err.contains(words), "{file}: expected `{words}` in:\n{err}");
        assert!(err.contains("nothing was started"), "{file}: {err}");
    }
}

#[test]
fn check_refuses_a_syntax_error_and_a_missing_file() {
    let (code, _, err) = forkflow(&["check", "tests/fixtures/syntax.yml"]);
    assert_eq!(code, 2);
    assert!(err.starts_with("tests/fixtures/syntax.yml:2:"), "{err}");
    let (code, _, err) = forkflow(&["check", "tests/fixtures/no_such_file.yml"]);
    assert_eq!(code, 2);
    assert!(
        err.starts_with("tests/fixtures/no_such_file.yml: cannot read:"),
        "{err}"
    );
}

/// `check` builds every node's operator as `run` and `sim` do (starting nothing): a parameter an
/// operator refuses is an error located at the node's `params:`, exit 2, every one listed.
#[test]
fn check_refuses_what_the_operators_refuse_located_and_lists_every_one() {
    // A 50 m margin: the safety layer's protective field at top speed would reach 51.65 m, beyond
    // the scanner's 5 m (`SafetyParams::validate`). And a tracker horizon that is not positive.
    let path = variant(
        "dataflow.yml",
        "check-params",
        &[
            (
                "    operator: safety\n",
                "    operator: safety\n    params: { margin_m: 50.0 }\n".into(),
            ),
            (
                "    operator: clmpc\n",
                "    operator: clmpc\n    params: { horizon_m: -1.0 }\n".into(),
            ),
        ],
    );
    let file = path.to_string_lossy().into_owned();
    let (code, out, err) = forkflow(&["check", &file]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(out.is_empty(), "nothing on stdout, got {out}");
    let at = |token: &str| {
        let (line, col) = locate(&file, token, 0, "{");
        format!("{file}:{line}:{col}: ")
    };
    // In the file's order: the tracker (above), then the safety layer.
    let (clmpc, safety) = (at("horizon_m: -1.0"), at("margin_m: 50.0"));
    assert!(
        err.starts_with(&format!(
            "{clmpc}node `clmpc`: parameter `horizon_m` = -1 is invalid"
        )),
        "expected `{clmpc}…`, got:\n{err}"
    );
    let refusal = format!(
        "\n{safety}node `safety`: the protective field at the empty top speed (1 m/s) reaches 51.65 m"
    );
    assert!(err.contains(&refusal), "expected `{refusal}…` in:\n{err}");
    assert!(err.contains("beyond `scanner_range_m` = 5 m"), "{err}");
    assert!(
        err.ends_with("error: 2 problems found; nothing was started\n"),
        "{err}"
    );
    // The same file with the margin alone fixed: only the tracker's problem is left.
    let fixed = std::fs::read_to_string(&path)
        .unwrap()
        .replace("params: { margin_m: 50.0 }", "params: { margin_m: 0.2 }");
    std::fs::write(&path, fixed).unwrap();
    let (code, _, err) = forkflow(&["check", &file]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("1 problem found"), "{err}");
    assert!(!err.contains("node `safety`"), "{err}");
    // `run` refuses it the same way before it starts a node (it used to start them all and
    // run on without the refused one).
    let started = std::time::Instant::now();
    let (code, _, err) = forkflow(&["run", &file]);
    assert_eq!(code, 2, "{err}");
    assert!(err.starts_with(&format!("{clmpc}node `clmpc`")), "{err}");
    assert!(started.elapsed() < std::time::Duration::from_secs(10));
    let _ = std::fs::remove_file(&path);
}

/// Every graph the project ships checks clean with its operators built: the default graph and
/// every file of `dataflows/` (the fleet file with each forklift's settings).
#[test]
fn check_accepts_every_shipped_graph() {
    let mut files = vec!["dataflow.yml".to_string()];
    let mut shipped: Vec<String> = std::fs::read_dir(root().join("dataflows"))
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".yml"))
        .map(|n| format!("dataflows/{n}"))
        .collect();
    shipped.sort();
    assert!(shipped.len() >= 6, "{shipped:?}");
    files.extend(shipped);
    for f in &files {
        let (code, out, err) = forkflow(&["check", f]);
        assert_eq!(code, 0, "{f}: {out}{err}");
        assert!(err.is_empty(), "{f}: {err}");
    }
}

#[test]
fn graph_prints_a_mermaid_flowchart() {
    let (code, out, _) = forkflow(&["graph", "dataflow.yml"]);
    assert_eq!(code, 0);
    assert!(
        out.starts_with("flowchart LR\n  subgraph m_robot[\"machine: robot\"]\n"),
        "{out}"
    );
    assert!(
        out.contains("  costmap -->|\"grid: grid\"| planner\n"),
        "{out}"
    );
    assert!(
        out.contains("  safety -.->|\"cmd: drive_cmd (delay 1)\"| bridge\n"),
        "{out}"
    );
    let (code, _, _) = forkflow(&["graph", "tests/fixtures/cycle.yml"]);
    assert_eq!(code, 2);
}

#[test]
fn operators_lists_typed_ports() {
    let (code, out, _) = forkflow(&["operators"]);
    assert_eq!(code, 0);
    for name in [
        "clmpc",
        "costmap",
        "fsm",
        "lidar",
        "planner",
        "sim_bridge",
        "mission_source",
    ] {
        assert!(out.lines().any(|l| l == name), "{name} missing:\n{out}");
    }
    assert!(out.contains("  out grid       grid\n"), "{out}");
}

#[test]
fn route_prints_the_legs_and_json_and_refuses_a_bad_map_with_exit_2() {
    let (code, out, err) = forkflow(&[
        "route",
        "maps/factory.geojson",
        "--from",
        "store_a",
        "--to",
        "press_1",
    ]);
    assert_eq!(code, 0, "{err}");
    // store_a → store_x → store_door → j_store → j_hall → j_press1 → h_press1 → press_1:
    // 4 + 5 + 6 + 15 + 15 + 6 + 5 m.
    assert!(out.starts_with("store_a → press_1: 56.0 m,"), "{out}");
    assert!(
        out.contains("door store_door") && out.contains("door hall_door"),
        "{out}"
    );

    let (code, out, err) = forkflow(&[
        "route",
        "maps/factory.geojson",
        "--from",
        "press_1",
        "--to",
        "press_2",
        "--avoid",
        "102",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let r = common::json_line(&out);
    for k in [
        "from", "to", "found", "nodes", "edges", "length_m", "drive_s", "cost_s", "legs",
    ] {
        assert!(r.get(k).is_some(), "no `{k}` in {r}");
    }
    // The aisle closed: up from press_1 to its holding point, the one-way lane, down to press_2.
    assert_eq!(r["edges"], serde_json::json!(["108'", "112", "110"]));
    assert_eq!(r["length_m"], 25.0);
    assert_eq!(r["legs"][1]["rotate"], true);

    // Back the other way the lane is one-way: no route, exit 1.
    let (code, out, _) = forkflow(&[
        "route",
        "maps/factory.geojson",
        "--from",
        "press_2",
        "--to",
        "press_1",
        "--avoid",
        "102",
        "--json",
    ]);
    assert_eq!(code, 1);
    assert_eq!(common::json_line(&out)["found"], false);

    // An unknown node, an unknown edge to avoid: exit 2, named.
    let (code, _, err) = forkflow(&[
        "route",
        "maps/factory.geojson",
        "--from",
        "x9",
        "--to",
        "press_1",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("no node `x9`"), "{err}");
    let (code, _, err) = forkflow(&[
        "route",
        "maps/factory.geojson",
        "--from",
        "store_a",
        "--to",
        "press_1",
        "--avoid",
        "999",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("no edge 999"), "{err}");

    // A bad map: located, exit 2, no route printed.
    let dir = std::env::temp_dir().join(format!("forkflow-route-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("narrow.geojson");
    let text = std::fs::read_to_string(root().join("maps/factory.geojson"))
        .unwrap()
        .replacen("\"width\": 1.6,", "\"width\": 1.2,", 1);
    std::fs::write(&bad, &text).unwrap();
    let (code, out, err) = forkflow(&[
        "route",
        bad.to_str().unwrap(),
        "--from",
        "store_a",
        "--to",
        "press_1",
    ]);
    assert_eq!(code, 2);
    assert!(out.is_empty(), "{out}");
    let line = text[..text.find("\"width\": 1.2,").unwrap()]
        .matches('\n')
        .count()
        + 1;
    assert!(
        err.contains(&format!(
            "narrow.geojson:{line}:20: edge 107: a corridor 1.20 m wide is narrower"
        )),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_fleet_quick_reports_a_safe_row_with_the_named_keys() {
    let (code, out, err) = forkflow(&["bench", "fleet", "--quick", "--json"]);
    assert_eq!(code, 0, "{err}");
    let r = common::json_line(&out);
    for k in [
        "nodes",
        "robots",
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
        assert!(r.get(k).is_some(), "no `{k}` in {r}");
    }
    assert_eq!(
        (r["conflicts"].as_u64(), r["deadlocks"].as_u64()),
        (Some(0), Some(0))
    );
    assert!(r["missions_per_hour"].as_f64().unwrap() > 0.0, "{r}");
    // The peer that ignores collisions does collide: the checker is not blind.
    assert!(r["ignored_conflicts"].as_u64().unwrap() > 0, "{r}");
}

#[test]
fn sim_with_a_map_runs_a_fleet_and_prints_a_line_per_forklift() {
    let (code, out, err) = forkflow(&[
        "sim",
        "--map",
        "maps/factory.geojson",
        "--fleet",
        "2",
        "--missions",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    assert_eq!(rows.len(), 2, "{out}");
    for (r, robot) in rows.iter().zip(["forklift-1", "forklift-2"]) {
        for k in [
            "scenario",
            "success",
            "collisions",
            "corridor_violations",
            "distance_m",
            "min_clearance_m",
            "sim_time_s",
            "pickups",
            "deliveries",
            "robot",
            "missions",
            "missions_done",
            "waited_s",
            "waits",
        ] {
            assert!(r.get(k).is_some(), "no `{k}` in {r}");
        }
        assert_eq!(r["robot"], robot);
        assert_eq!(r["missions_done"], 1, "{r}");
        assert_eq!(r["deliveries"], 1, "{r}");
        assert_eq!(r["collisions"], 0, "{r}");
        assert_eq!(r["success"], true, "{r}");
    }
    // More forklifts than parking places: refused before anything runs, exit 2.
    let (code, _, err) = forkflow(&["sim", "--map", "maps/factory.geojson", "--fleet", "4"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("factory.geojson:") && err.contains("3 parking places"),
        "{err}"
    );
    // A bad map: located, exit 2.
    let dir = std::env::temp_dir().join(format!("forkflow-fleet-map-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("bad.geojson");
    std::fs::write(
        &bad,
        "{ \"type\": \"FeatureCollection\", \"features\": [ 1 ] }\n",
    )
    .expect("write");
    let (code, _, err) = forkflow(&["sim", "--map", &bad.display().to_string()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("bad.geojson:1:"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn certs_make_a_ca_issue_list_and_refuse_what_is_wrong_with_exit_2() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("certs-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_string_lossy().into_owned();
    let (code, out, err) = forkflow(&["certs", "init", &d]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("made a site CA"), "{out}");
    // Again: refused, nothing changed.
    let ca = std::fs::read(dir.join("ca.pem")).unwrap();
    let (code, _, err) = forkflow(&["certs", "init", &d]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("already holds a certificate authority"),
        "{err}"
    );
    assert_eq!(std::fs::read(dir.join("ca.pem")).unwrap(), ca);
    let (code, out, err) = forkflow(&[
        "certs",
        "issue",
        &d,
        "forklift-1.robot",
        "--role",
        "robot",
        "--ip",
        "10.20.0.2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("issued `forklift-1.robot` (robot)"), "{out}");
    assert!(out.contains("10.20.0.2"), "{out}");
    for (args, says) in [
        (vec!["--role", "admin"], "unknown role `admin`"),
        (
            vec!["--role", "robot", "--ip", "ten"],
            "--ip ten: not an IP address",
        ),
    ] {
        let mut a = vec!["certs", "issue", &d, "x"];
        a.extend(args);
        let (code, _, err) = forkflow(&a);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(says), "{err}");
    }
    let (code, _, err) = forkflow(&["certs", "issue", &d, "../x", "--role", "robot"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = forkflow(&["certs", "issue", &d, "forklift-1.robot", "--role", "robot"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("already has a certificate"), "{err}");
    let none = format!("{d}-none");
    let (code, _, err) = forkflow(&["certs", "issue", &none, "a", "--role", "robot"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no certificate authority here"), "{err}");
    // Listed; a certificate planted from another CA is listed refused, exit 1.
    let (code, out, err) = forkflow(&["certs", "list", &d, "--json"]);
    assert_eq!(code, 0, "{err}");
    let v = common::json_line(&out);
    assert_eq!(v["name"], "forklift-1.robot");
    assert_eq!(v["role"], "robot");
    assert_eq!(v["ok"], true);
    let other = format!("{d}-other");
    let _ = std::fs::remove_dir_all(&other);
    assert_eq!(forkflow(&["certs", "init", &other]).0, 0);
    assert_eq!(
        forkflow(&["certs", "issue", &other, "planted", "--role", "robot"]).0,
        0
    );
    for f in ["planted.pem", "planted.key"] {
        std::fs::copy(Path::new(&other).join(f), dir.join(f)).unwrap();
    }
    let (code, out, _) = forkflow(&["certs", "list", &d]);
    assert_eq!(code, 1, "{out}");
    assert!(
        out.contains("planted")
            && out.contains("REFUSED: ")
            && out.contains("not signed by the CA"),
        "{out}"
    );

    // A graph naming this directory: a machine whose identity it holds runs; one it does not
    // hold is refused before anything starts, exit 2, saying which file.
    let (robot, _, dataflow) = common::default_graph("certs");
    let text = std::fs::read_to_string(&dataflow).unwrap();
    let named = text.replacen(
        "zenoh: { listen: [",
        &format!("zenoh: {{ certs: {d}, identity: nobody, listen: ["),
        1,
    );
    assert_ne!(named, text);
    let path = dataflow.with_file_name(format!("{robot}-named.yml"));
    std::fs::write(&path, named).unwrap();
    let (code, _, err) = forkflow(&["run", &path.to_string_lossy(), "--speed", "5"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no certificate for `nobody`"), "{err}");
    assert!(err.contains("nothing was started"), "{err}");
    // `check` says so too, naming the file and the machine.
    let (code, _, err) = forkflow(&["check", &path.to_string_lossy()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&format!("{}: machine `robot`: ", path.display()))
            && err.contains("no certificate for `nobody`"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&other);
}

#[test]
fn check_acl_prints_the_rules_generated_from_the_graph() {
    let (code, out, err) = forkflow(&["check", "dataflows/split.yml", "--acl", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v = common::json_line(&out);
    let acls = v["acl"].as_array().unwrap();
    assert_eq!(acls.len(), 2);
    let acl = &acls[0]["access_control"];
    assert_eq!(acl["default_permission"], "deny");
    // What the offboard machine's certificate may put on the robot's router: its own nodes'
    // outputs, their health and the report — not a command.
    let subject = acl["subjects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["cert_common_names"] == serde_json::json!(["forklift-1.offboard"]))
        .expect("a subject for the offboard certificate")["id"]
        .clone();
    let granted = |message: &str| -> Vec<String> {
        let rules: Vec<&serde_json::Value> = acl["policies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["subjects"].as_array().unwrap().contains(&subject))
            .flat_map(|p| p["rules"].as_array().unwrap().iter())
            .collect();
        acl["rules"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| rules.contains(&&r["id"]))
            .filter(|r| r["flows"] == serde_json::json!(["ingress"]))
            .filter(|r| {
                r["messages"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|m| m == message)
            })
            .flat_map(|r| r["key_exprs"].as_array().unwrap().iter())
            .map(|k| k.as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(
        granted("put"),
        [
            "forkflow/forklift-1/mission/mission",
            "forkflow/forklift-1/@health/mission",
            "forkflow/forklift-1/@health/monitor",
            "forkflow/forklift-1/@report",
        ]
    );
    assert_eq!(
        granted("liveliness_token"),
        [
            "forkflow/forklift-1/@health/mission",
            "forkflow/forklift-1/@health/monitor",
            "forkflow/forklift-1/@machine/offboard",
        ]
    );
    // The text form, and a graph set `insecure: true`, which has none.
    let (code, out, _) = forkflow(&["check", "dataflows/split.yml", "--acl"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("allow machine `offboard` (certificate `forklift-1.offboard`) to put:"),
        "{out}"
    );
    assert!(
        out.contains("deny everything else sent into the router"),
        "{out}"
    );
    let insecure = common::variant(
        "dataflows/fleet_robot.yml",
        "forklift-1",
        &[
            (
                "zenoh: { listen: [tls/127.0.0.1:7451] }",
                "zenoh: { listen: [tcp/127.0.0.1:7451], insecure: true }".into(),
            ),
            (
                "params: { connect: tls/127.0.0.1:7460 }",
                "params: { connect: tcp/127.0.0.1:7460 }".into(),
            ),
            (
                "../maps/factory.geojson",
                common::root()
                    .join("maps/factory.geojson")
                    .to_string_lossy()
                    .into_owned(),
            ),
        ],
    );
    let (code, out, _) = forkflow(&["check", &insecure.to_string_lossy(), "--acl"]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("machine `robot` is `insecure: true`: plain TCP, no access control"),
        "{out}"
    );
}

#[test]
fn bench_sim_gives_each_runs_real_time_factor_and_every_nodes_share() {
    let dir = std::env::temp_dir().join(format!("forkflow-bench-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(
        common::root().join("sim/scenarios/lateral_offset.yml"),
        dir.join("lateral_offset.yml"),
    )
    .unwrap();
    let d = dir.to_str().unwrap();
    let (code, out, err) = forkflow(&[
        "bench",
        "sim",
        "--scenarios",
        d,
        "--generated",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    assert_eq!(lines.len(), 3, "two runs and the summary:\n{out}");
    let order = [
        "bridge", "mission", "lidar", "costmap", "fsm", "planner", "clmpc", "safety",
    ];
    for (row, (name, generated)) in lines
        .iter()
        .zip([("lateral_offset", false), ("random_1_0", true)])
    {
        assert_eq!(row["scenario"], name, "{row}");
        assert_eq!(row["generated"], generated, "{row}");
        assert_eq!(row["success"], true, "{row}");
        let b = &row["budget"];
        let (sim_s, wall_s) = (
            b["sim_time_s"].as_f64().unwrap(),
            b["wall_s"].as_f64().unwrap(),
        );
        let rtf = b["real_time_factor"].as_f64().unwrap();
        assert!((rtf - sim_s / wall_s).abs() < 1e-6 * rtf, "{b}");
        // One tick per 50 ms of simulated time (the bridge's period), and the stop tick.
        let ticks = b["ticks"].as_f64().unwrap();
        assert!(
            ticks >= sim_s / 0.05 - 0.5 && ticks <= sim_s / 0.05 + 2.5,
            "{ticks} ticks for {sim_s} s"
        );
        let nodes = b["nodes"].as_array().unwrap();
        let ids: Vec<&str> = nodes.iter().map(|n| n["id"].as_str().unwrap()).collect();
        assert_eq!(ids, order);
        // The nodes' work is most of the wall time, and never more than all of it.
        let shares: f64 = nodes.iter().map(|n| n["share"].as_f64().unwrap()).sum();
        assert!(shares > 0.5 && shares <= 1.0, "{shares}: {b}");
        for n in nodes {
            let (p50, p99) = (n["p50_us"].as_f64().unwrap(), n["p99_us"].as_f64().unwrap());
            assert!(p50 <= p99, "{n}");
        }
        // A tick's p50 is at least the sum of no node's p50 above it: at least the costliest.
        let top = nodes
            .iter()
            .map(|n| n["p50_us"].as_f64().unwrap())
            .fold(0.0, f64::max);
        assert!(b["tick_p50_us"].as_f64().unwrap() >= top, "{b}");
    }
    let s = &lines[2]["summary"];
    assert_eq!(s["goal_rtf"], 200.0, "{s}");
    assert_eq!(s["nodes"].as_array().unwrap().len(), order.len(), "{s}");
    let (code, _, err) = forkflow(&[
        "bench",
        "sim",
        "--scenarios",
        "dataflows",
        "--generated",
        "0",
    ]);
    assert_eq!(
        code, 2,
        "a folder of dataflows is no folder of scenarios: {err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
