//! Every refusal of the descriptor, with its message and its line and column.

mod common;

use std::path::PathBuf;

use config::Source;
use flow::{Dataflow, Diagnostics, NodeKind, Overrides, Restart, Security};

fn load(text: &str) -> Result<Dataflow, Diagnostics> {
    Dataflow::from_source(
        Source::new("t.yml", text),
        PathBuf::from("."),
        &common::registry(),
    )
}

/// The single error of a bad file: (line, column, message).
fn refusal(text: &str) -> (u32, u32, String) {
    let e = load(text).expect_err("should be refused");
    assert_eq!(e.0.len(), 1, "expected one error, got: {e}");
    let d = &e.0[0];
    assert!(
        d.to_string()
            .starts_with(&format!("t.yml:{}:{}: ", d.line, d.column)),
        "{d}"
    );
    (d.line, d.column, d.message.clone())
}

#[test]
fn a_good_graph_is_accepted_with_its_links_and_order() {
    let df = load(common::GOOD).unwrap();
    assert_eq!(df.robot(), "test-bot");
    assert_eq!(df.machines().len(), 1);
    assert_eq!(df.machines()[0].name, "local");
    assert_eq!(
        df.machines()[0].listen,
        vec!["tls/127.0.0.1:7457".to_string()]
    );
    let ids: Vec<&str> = df.order().iter().map(|&i| df.node(i).id()).collect();
    assert_eq!(ids, ["src", "double", "sum"]);
    let links: Vec<(String, String)> = df
        .links()
        .map(|(to, i)| {
            (
                df.node(i.from).id().to_string(),
                df.node(to).id().to_string(),
            )
        })
        .collect();
    assert_eq!(
        links,
        [
            ("src".into(), "double".into()),
            ("double".into(), "sum".into())
        ]
    );
    // Default outputs of a built-in: all of its outputs.
    assert_eq!(df.node(df.find("sum").unwrap()).outputs.len(), 1);
}

#[test]
fn a_good_graph_round_trips_through_its_summary_and_mermaid() {
    let df = load(common::GOOD).unwrap();
    let m = df.to_mermaid();
    assert!(m.starts_with("flowchart LR\n"));
    assert!(m.contains("src -->|\"odom: odometry\"| double"), "{m}");
    assert!(m.contains("double -->|\"odom: odometry\"| sum"), "{m}");
    let s = df.summary();
    assert!(s.contains("src/odom -> double/odom  [odometry]"), "{s}");
    // Loading the same text twice gives the same graph.
    let again = load(common::GOOD).unwrap();
    assert_eq!(again.nodes(), df.nodes());
}

#[test]
fn unknown_key() {
    let (l, c, m) = refusal(&format!("{}    colour: red\n", common::GOOD));
    assert_eq!((l, c), (15, 5));
    assert!(m.contains("unknown field `colour`"), "{m}");
    let (l, c, m) = refusal(&format!("{}extra: 1\n", common::GOOD));
    assert_eq!((l, c), (15, 1));
    assert!(m.contains("unknown field `extra`"), "{m}");
}

#[test]
fn syntax_error() {
    let (l, _, _) = refusal("nodes: [\n  - id: a\n");
    assert_eq!(l, 2);
}

#[test]
fn duplicate_ids() {
    let text = common::GOOD.replace("  - id: sum", "  - id: double");
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (11, 9));
    assert!(
        m.contains("duplicate node id `double` (first declared on line 6)"),
        "{m}"
    );
}

#[test]
fn input_naming_a_missing_node() {
    let text = common::GOOD.replace("odom: double/odom", "odom: dubble/odom");
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (14, 13));
    assert_eq!(m, "input `odom`: no node `dubble` in this graph");
}

#[test]
fn input_naming_a_missing_output() {
    let text = common::GOOD.replace("odom: double/odom", "odom: double/pose");
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (14, 13));
    assert_eq!(
        m,
        "input `odom`: node `double` has no output `pose` (its outputs: odom)"
    );
}

#[test]
fn input_the_operator_does_not_have() {
    let text = common::GOOD.replace(
        "      odom: double/odom",
        "      odom: double/odom\n      lidar: src/odom",
    );
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (15, 14));
    assert!(m.starts_with("operator `sink` has no input `lidar`"), "{m}");
}

#[test]
fn link_of_the_wrong_type() {
    let text = format!(
        "{}  - id: g\n    operator: grid_user\n    inputs: {{ grid: src/odom }}\n",
        common::GOOD
    );
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (17, 21));
    assert_eq!(
        m,
        "input `grid` takes `grid` messages but `src/odom` sends `odometry`"
    );
}

#[test]
fn unknown_operator() {
    let text = common::GOOD.replace("operator: scale", "operator: scael");
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (7, 15));
    assert!(
        m.starts_with("unknown operator `scael` (known: grid_user, scale, sink, source)"),
        "{m}"
    );
}

#[test]
fn cycle_without_a_delay_is_refused_and_with_one_accepted() {
    let cyclic = format!(
        "{}    inputs:\n      feedback: sum/total\n",
        common::GOOD.replace(
            "    params: { ticks: 5, step_ns: 50000000 }\n",
            "    params: { ticks: 5, step_ns: 50000000 }\n    inputs:\n      feedback: sum/total\n"
        )
    );
    // The replacement above already added the feedback input to `src`; drop the trailing copy.
    let cyclic = cyclic
        .trim_end_matches("    inputs:\n      feedback: sum/total\n")
        .to_string()
        + "\n";
    let (l, c, m) = refusal(&cyclic);
    assert_eq!((l, c), (12, 13));
    assert!(
        m.starts_with("cycle without a declared delay: src → double → sum → src"),
        "{m}"
    );
    let delayed = cyclic.replace(
        "feedback: sum/total",
        "feedback: { from: sum/total, delay: 1 }",
    );
    let df = load(&delayed).unwrap();
    let ids: Vec<&str> = df.order().iter().map(|&i| df.node(i).id()).collect();
    assert_eq!(ids, ["src", "double", "sum"]);
}

#[test]
fn node_on_an_undeclared_machine() {
    let text = format!(
        "machines:\n  - name: robot\n    zenoh: {{ listen: [tls/127.0.0.1:7457] }}\n{}",
        common::GOOD.replace("robot: test-bot\n", "").replace(
            "    operator: scale\n",
            "    operator: scale\n    machine: offboard\n"
        )
    );
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (10, 14));
    assert_eq!(
        m,
        "node `double`: machine `offboard` is not declared (machines: robot)"
    );
}

#[test]
fn several_machines_need_a_machine_per_node() {
    let text = format!(
        "machines:\n  - name: robot\n  - name: offboard\n{}",
        common::GOOD
            .replace("robot: test-bot\n", "")
            .replace(
                "    operator: source\n",
                "    operator: source\n    machine: robot\n"
            )
            .replace(
                "    operator: scale\n",
                "    operator: scale\n    machine: robot\n"
            )
    );
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (15, 9));
    assert!(m.starts_with("node `sum`: say which machine"), "{m}");
}

#[test]
fn bad_zenoh_endpoint() {
    let text = format!(
        "machines:\n  - name: robot\n    zenoh: {{ listen: [127.0.0.1:7457] }}\n{}",
        common::GOOD.replace("robot: test-bot\n", "")
    );
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (3, 23));
    assert!(m.contains("expected `<protocol>/<ip>:<port>`"), "{m}");
}

#[test]
fn a_machine_is_mutual_tls_unless_set_insecure_and_its_endpoints_say_which() {
    let with = |zenoh: &str| {
        format!(
            "machines:\n  - name: robot\n    zenoh: {zenoh}\n{}",
            common::GOOD.replace("robot: test-bot\n", "")
        )
    };
    // Default: TLS, the development CA, identity `<robot>.<machine>`.
    let df = load(&with("{ listen: [tls/127.0.0.1:7457] }")).unwrap();
    let m = &df.machines()[0];
    assert_eq!(
        m.security,
        Security::Tls {
            certs: None,
            identity: None
        }
    );
    assert_eq!(
        m.identity("forklift-9").as_deref(),
        Some("forklift-9.robot")
    );
    // A site CA, relative to the file's folder, and an identity of its own.
    let df = load(&with(
        "{ listen: [tls/10.0.0.2:7457], certs: site-ca, identity: truck-1 }",
    ))
    .unwrap();
    let m = &df.machines()[0];
    assert_eq!(
        m.security,
        Security::Tls {
            certs: Some(PathBuf::from("./site-ca")),
            identity: Some("truck-1".into())
        }
    );
    assert_eq!(m.identity("x").as_deref(), Some("truck-1"));
    // Plain TCP only when asked, and then no certificate.
    let df = load(&with("{ listen: [tcp/127.0.0.1:7457], insecure: true }")).unwrap();
    assert_eq!(df.machines()[0].security, Security::Insecure);
    assert_eq!(df.machines()[0].identity("x"), None);
    // Refusals, located at the value.
    for (zenoh, col, says) in [
        (
            "{ listen: [tcp/127.0.0.1:7457] }",
            23,
            "plain TCP on a machine with mutual TLS; write `tls/127.0.0.1:7457`, or set `insecure: true`",
        ),
        (
            "{ listen: [tls/127.0.0.1:7457], insecure: true }",
            23,
            "TLS on a machine set `insecure: true`; write `tcp/127.0.0.1:7457`",
        ),
        (
            "{ listen: [tcp/127.0.0.1:7457], insecure: true, certs: x }",
            67,
            "`certs` on a machine set `insecure: true`",
        ),
        (
            "{ listen: [udp/127.0.0.1:7457] }",
            23,
            "unknown protocol `udp` (tls, or tcp with `insecure: true`)",
        ),
    ] {
        let (l, c, m) = refusal(&with(zenoh));
        assert_eq!((l, c), (3, col), "{zenoh}: {m}");
        assert!(m.contains(says), "{zenoh}: {m}");
    }
}

#[test]
fn missing_required_input() {
    let text = common::GOOD.replace("    inputs:\n      odom: double/odom\n", "");
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (11, 9));
    assert_eq!(
        m,
        "node `sum`: operator `sink` needs its input `odom` (odometry) linked"
    );
}

#[test]
fn external_node_outputs_need_types() {
    let text = format!(
        "{}  - id: ext\n    executable: ./ext\n    outputs: [cmd]\n",
        common::GOOD
    );
    let (l, c, m) = refusal(&text);
    assert_eq!((l, c), (17, 14));
    assert!(m.contains("needs a type"), "{m}");
    let ok = format!(
        "{}  - id: ext\n    executable: ./ext\n    args: [-v]\n    inputs: {{ odom: sum/total }}\n    outputs: {{ cmd: drive_cmd }}\n    restart: {{ on-failure: 5 }}\n",
        common::GOOD
    );
    let df = load(&ok).unwrap();
    let ext = df.node(df.find("ext").unwrap());
    assert_eq!(
        ext.kind,
        NodeKind::Executable {
            path: "./ext".into(),
            args: vec!["-v".into()]
        }
    );
    assert_eq!(ext.restart, Restart::OnFailure { max: 5 });
    assert_eq!(ext.outputs[0].kind, msgs::MsgKind::DriveCmd);
}

#[test]
fn all_errors_are_reported_at_once() {
    let text = common::GOOD
        .replace("odom: src/odom", "odom: nope/odom")
        .replace("operator: sink", "operator: snk");
    let e = load(&text).unwrap_err();
    assert_eq!(e.0.len(), 2, "{e}");
}

#[test]
fn bad_params_are_located_inside_the_params() {
    let text = common::GOOD.replace(
        "    params: { gain: 2.0 }\n",
        "    params:\n      gain: 2.0\n      gian: 3\n",
    );
    let df = load(&text).unwrap();
    let e = match flow::InProcess::new(&df, &common::registry()) {
        Ok(_) => panic!("bad params accepted"),
        Err(e) => e,
    };
    let d = &e.0[0];
    assert_eq!((d.line, d.column), (10, 7), "{d}");
    assert!(d.message.contains("unknown field `gian`"), "{d}");
}

#[test]
fn overrides_from_the_command_line_change_the_robot_params_and_endpoints_or_nothing() {
    // NODE.KEY=VALUE: JSON when it is JSON, else a string; anything else refused.
    assert_eq!(
        Overrides::parse_set("double.gain=3.5").unwrap(),
        ("double".into(), "gain".into(), serde_json::json!(3.5))
    );
    assert_eq!(
        Overrides::parse_set("bridge.home=park_1").unwrap().2,
        serde_json::json!("park_1")
    );
    for bad in ["double.gain", "gain=3", "bad id.gain=1", "double.=1"] {
        assert!(Overrides::parse_set(bad).is_err(), "{bad}");
    }
    let o = Overrides {
        robot: Some("forklift-2".into()),
        sets: vec![
            ("double".into(), "gain".into(), serde_json::json!(3.5)),
            ("src".into(), "label".into(), serde_json::json!("7")),
            ("src".into(), "name".into(), serde_json::json!("park_1")),
        ],
        listen: vec!["tls/127.0.0.1:0".into()],
        connect: vec!["tls/127.0.0.1:7460".into()],
        processes: vec![("*".into(), "all".into())],
    };
    // What `forkflow run` hands its nodes reads back the same (a string "7" stays a string).
    let args = o.to_args();
    let back: Vec<_> = args
        .chunks(2)
        .filter(|p| p[0] == "--set")
        .map(|p| Overrides::parse_set(&p[1]).unwrap())
        .collect();
    assert_eq!(back, o.sets);
    assert_eq!(&args[..2], ["--robot", "forklift-2"]);
    // … and as a whole, as a recorded run's overrides are read back.
    assert_eq!(Overrides::from_args(&args).unwrap(), o);
    let inline: Vec<String> = ["--robot=forklift-2", "--listen", "tls/127.0.0.1:0"]
        .map(String::from)
        .to_vec();
    let back = Overrides::from_args(&inline).unwrap();
    assert_eq!(back.robot.as_deref(), Some("forklift-2"));
    assert_eq!(back.listen, ["tls/127.0.0.1:0"]);
    for bad in [
        &["--robot"][..],
        &["--speed", "3"],
        &["--set", "gain=3"],
        &["stray"],
    ] {
        let bad: Vec<String> = bad.iter().map(|s| s.to_string()).collect();
        assert!(Overrides::from_args(&bad).is_err(), "{bad:?}");
    }

    let mut df = load(common::GOOD).unwrap();
    let o = Overrides {
        sets: vec![("double".into(), "gain".into(), serde_json::json!(3.5))],
        ..o
    };
    df.apply(&o).unwrap();
    assert_eq!(df.robot(), "forklift-2");
    assert_eq!(df.machines()[0].listen, ["tls/127.0.0.1:0"]);
    assert_eq!(df.machines()[0].connect, ["tls/127.0.0.1:7460"]);
    let p: serde_json::Value = df.params(df.find("double").unwrap()).unwrap();
    assert_eq!(p, serde_json::json!({ "gain": 3.5 }));
    let procs = df.processes_on(flow::MachineIndex(0));
    assert_eq!(procs.len(), 1, "{procs:?}");
    assert_eq!(procs[0].nodes.len(), 3);
    // Other nodes keep their params as written.
    let p: serde_json::Value = df.params(df.find("src").unwrap()).unwrap();
    assert_eq!(p, serde_json::json!({ "ticks": 5, "step_ns": 50000000 }));

    // Refusals leave the graph as it was.
    let before = load(common::GOOD).unwrap();
    for (bad, says) in [
        (
            Overrides {
                robot: Some("a/b".into()),
                ..Overrides::default()
            },
            "--robot `a/b`",
        ),
        (
            Overrides {
                robot: Some("x".into()),
                sets: vec![("nope".into(), "k".into(), serde_json::json!(1))],
                ..Overrides::default()
            },
            "no node `nope`",
        ),
        (
            Overrides {
                listen: vec!["tcp/localhost".into()],
                ..Overrides::default()
            },
            "endpoint `tcp/localhost`",
        ),
        (
            Overrides {
                listen: vec!["tcp/127.0.0.1:0".into()],
                ..Overrides::default()
            },
            "plain TCP on a machine with mutual TLS; write `tls/127.0.0.1:0`",
        ),
    ] {
        let mut df = load(common::GOOD).unwrap();
        let e = df.apply(&bad).expect_err("refused");
        assert!(e.contains(says), "{e}");
        assert_eq!(df.robot(), before.robot());
        assert_eq!(df.machines(), before.machines());
    }
    let mut two = load(
        "machines:\n  - name: a\n  - name: b\nnodes:\n  - id: src\n    operator: source\n    machine: a\n",
    )
    .unwrap();
    let e = two
        .apply(&Overrides {
            listen: vec!["tls/127.0.0.1:0".into()],
            ..Overrides::default()
        })
        .expect_err("two machines");
    assert!(e.contains("2 machines"), "{e}");
}

/// `GOOD` with `extra` lines added to node `id`'s entry.
fn good_with(id: &str, extra: &str) -> String {
    let at = common::GOOD
        .find(&format!("  - id: {id}\n"))
        .expect("a node of GOOD");
    let end = common::GOOD[at + 1..]
        .find("  - id:")
        .map_or(common::GOOD.len(), |e| at + 1 + e);
    format!("{}{extra}{}", &common::GOOD[..end], &common::GOOD[end..])
}

#[test]
fn nodes_that_name_one_process_share_it_and_the_rest_have_their_own() {
    let text = good_with("src", "    process: pipe\n    restart: on-failure\n");
    let text = text.replacen(
        "      odom: src/odom\n",
        "      odom: src/odom\n    process: pipe\n    restart: { on-failure: 1 }\n",
        1,
    );
    let df = load(&text).unwrap();
    let procs = df.processes_on(flow::MachineIndex(0));
    let names: Vec<(&str, Vec<&str>)> = procs
        .iter()
        .map(|p| {
            (
                p.name.as_str(),
                p.nodes.iter().map(|&i| df.node(i).id()).collect(),
            )
        })
        .collect();
    assert_eq!(
        names,
        [("pipe", vec!["src", "double"]), ("sum", vec!["sum"])]
    );
    assert!(procs[0].is_shared(&df) && !procs[1].is_shared(&df));
    // They fail together: the strictest of their policies.
    assert_eq!(procs[0].restart(&df), Restart::OnFailure { max: 1 });
    assert_eq!(procs[1].restart(&df), Restart::Never);
    assert_eq!(df.process_of(df.find("double").unwrap()).name, "pipe");
    // Drawn inside their machine, inside their process; the others beside it.
    let m = df.to_mermaid();
    let inside = "    subgraph p_local_pipe[\"process: pipe\"]\n      src[\"src<br/><small>source</small>\"]\n      double[\"double<br/><small>scale</small>\"]\n    end\n";
    assert!(m.contains(inside), "{m}");
    assert!(
        m.contains("\n    sum[\"sum<br/><small>sink</small>\"]\n"),
        "{m}"
    );
    assert!(m.contains("src -->|\"odom: odometry\"| double"), "{m}");
    assert!(
        df.summary()
            .contains("processes on local: 2 (1 shared: pipe [src, double]"),
        "{}",
        df.summary()
    );
    let never = text.replacen("    restart: on-failure\n", "", 1);
    let df = load(&never).unwrap();
    assert_eq!(
        df.processes_on(flow::MachineIndex(0))[0].restart(&df),
        Restart::Never
    );
}

#[test]
fn a_process_name_that_cannot_be_one_is_refused_where_it_is_written() {
    let (l, c, m) = refusal(&good_with("sum", "    process: a/b\n"));
    assert_eq!((l, c), (15, 14), "{m}");
    assert!(m.contains("process name `a/b`"), "{m}");
    let (l, _, m) = refusal(&good_with("sum", "    process: double\n"));
    assert_eq!(l, 15);
    assert!(
        m.contains("node `double` has that id and is not in it"),
        "{m}"
    );
    // A node may name the process after itself.
    assert!(load(&good_with("sum", "    process: sum\n")).is_ok());
    let ext = "nodes:\n  - id: a\n    executable: ./prog\n    process: p\n";
    let (l, c, m) = refusal(ext);
    assert_eq!((l, c), (4, 14));
    assert!(
        m.contains("an external program runs as a process of its own"),
        "{m}"
    );
    // A process is a machine's: one name on two machines is one process on each.
    let two = "machines:\n  - name: a\n  - name: b\nnodes:\n  - id: x\n    operator: source\n    machine: a\n    process: p\n  - id: y\n    operator: source\n    machine: b\n    process: p\n";
    let df = load(two).unwrap();
    for m in [0, 1] {
        let procs = df.processes_on(flow::MachineIndex(m));
        assert_eq!(procs.len(), 1);
        assert_eq!((procs[0].name.as_str(), procs[0].nodes.len()), ("p", 1));
        assert!(procs[0].is_shared(&df));
    }
}

#[test]
fn process_overrides_group_nodes_or_are_refused_leaving_the_graph_as_it_was() {
    for (s, ok) in [
        ("*=stack", true),
        ("planner=p", true),
        ("planner", false),
        ("a=b/c", false),
        ("=x", false),
    ] {
        assert_eq!(Overrides::parse_process(s).is_ok(), ok, "{s}");
    }
    let mut df = load(common::GOOD).unwrap();
    df.apply(&Overrides {
        processes: vec![
            ("src".into(), "pipe".into()),
            ("double".into(), "pipe".into()),
        ],
        ..Overrides::default()
    })
    .unwrap();
    assert_eq!(df.processes_on(flow::MachineIndex(0)).len(), 2);
    for (bad, says) in [
        (("nope", "p"), "no node `nope`"),
        (("src", "sum"), "node `sum` has that id"),
    ] {
        let mut df = load(common::GOOD).unwrap();
        let e = df
            .apply(&Overrides {
                processes: vec![(bad.0.into(), bad.1.into())],
                ..Overrides::default()
            })
            .expect_err("refused");
        assert!(e.contains(says), "{e}");
        assert_eq!(df.processes_on(flow::MachineIndex(0)).len(), 3);
    }
}
