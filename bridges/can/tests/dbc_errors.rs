//! A user's DBC with a mistake is refused before anything starts, each problem located.

use std::path::PathBuf;

use can_bridge::dbc::SHIPPED_DBC;
use can_bridge::{Database, ForkliftCan};

/// A scratch folder of this test process.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("can-bridge-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(name: &str, text: &str) -> PathBuf {
    let p = scratch(name).join(format!("{name}.dbc"));
    std::fs::write(&p, text).unwrap();
    p
}

/// 1-based number of the line of `text` that starts (after spaces) with `prefix`, the `nth`
/// such line (0-based).
fn line_of(text: &str, prefix: &str, nth: usize) -> u32 {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with(prefix))
        .nth(nth)
        .map(|(i, _)| i as u32 + 1)
        .unwrap()
}

#[test]
fn a_missing_signal_is_located_at_its_message() {
    // WheelFeedbackRight without its EncoderTicks (the second such line in the file).
    let mut lines: Vec<&str> = SHIPPED_DBC.lines().collect();
    let i = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with("SG_ EncoderTicks"))
        .nth(1)
        .unwrap()
        .0;
    lines.remove(i);
    let text = lines.join("\n");
    let path = write("missing_signal", &text);
    let db = Database::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let errs = ForkliftCan::new(&db).unwrap_err().0;
    assert_eq!(errs.len(), 1, "{errs:?}");
    let e = &errs[0];
    assert_eq!(e.file, path.display().to_string());
    assert_eq!(e.line, line_of(&text, "BO_ 385 WheelFeedbackRight", 0));
    assert_eq!(e.column, 9, "at the message's name");
    assert!(
        e.message
            .starts_with("message `WheelFeedbackRight` has no signal `EncoderTicks`"),
        "{}",
        e.message
    );
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{}:{}:9: ", path.display(), e.line)),
        "{shown}"
    );
    assert!(
        shown.contains("BO_ 385 WheelFeedbackRight: 8 Drive"),
        "{shown}"
    );
}

#[test]
fn a_missing_message_is_file_message_and_every_problem_is_reported_at_once() {
    let text = SHIPPED_DBC
        .replace("BO_ 528 ForkStatus:", "BO_ 528 ForkState:")
        .replace(" SG_ DriveEnable :", " SG_ Enable :");
    let path = write("missing_message", &text);
    let db = Database::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let errs = ForkliftCan::new(&db).unwrap_err().0;
    assert_eq!(errs.len(), 2, "{errs:?}");
    let shown: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
    assert!(
        shown[0].starts_with(&format!(
            "{}:{}:",
            path.display(),
            line_of(&text, "BO_ 256 DriveCommand", 0)
        )) && shown[0].contains("has no signal `DriveEnable`"),
        "{}",
        shown[0]
    );
    assert!(
        shown[1].starts_with(&format!("{}: no message `ForkStatus`", path.display())),
        "{}",
        shown[1]
    );
    assert!(
        shown[1].contains("ForkState"),
        "names what the file has: {}",
        shown[1]
    );
}

#[test]
fn a_syntax_error_is_located_by_the_parser() {
    // `@2` is no byte order.
    let text = SHIPPED_DBC.replace(" SG_ DriveEnable : 32|1@1+", " SG_ DriveEnable : 32|1@2+");
    let path = write("syntax", &text);
    let e = Database::load(&path).unwrap_err();
    assert_eq!(e.line, line_of(&text, "SG_ DriveEnable", 0), "{e}");
    assert!(e.column > 1, "{e}");
    assert!(e.message.starts_with("not valid DBC"), "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("{}:{}:", path.display(), e.line))
    );
}

#[test]
fn a_signal_past_the_end_of_its_frame_or_a_bad_checksum_is_located_at_its_line() {
    let text = SHIPPED_DBC.replacen(" SG_ Checksum : 56|8@1+", " SG_ Checksum : 60|8@1+", 1);
    let path = write("past_end", &text);
    let db = Database::load(&path).unwrap();
    let errs = ForkliftCan::new(&db).unwrap_err().0;
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert_eq!(errs[0].line, line_of(&text, "SG_ Checksum", 0));
    assert_eq!(errs[0].column, 6);
    assert!(
        errs[0]
            .message
            .contains("run past the end of the 8-byte frame"),
        "{}",
        errs[0]
    );

    // A checksum that does not fill one byte.
    let text = SHIPPED_DBC.replacen(" SG_ Checksum : 56|8@1+", " SG_ Checksum : 55|8@1+", 1);
    let path = write("unaligned", &text);
    let db = Database::load(&path).unwrap();
    let errs = ForkliftCan::new(&db).unwrap_err().0;
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert_eq!(errs[0].line, line_of(&text, "SG_ Checksum", 0));
    assert!(
        errs[0].message.contains("must fill exactly one byte"),
        "{}",
        errs[0]
    );
}

#[test]
fn an_unreadable_dbc_says_so() {
    let e = Database::load(&scratch("absent").join("nope.dbc")).unwrap_err();
    assert_eq!(e.line, 0);
    assert!(
        e.to_string().contains("nope.dbc: cannot read the DBC file"),
        "{e}"
    );
}

#[test]
fn through_the_dataflow_file_the_errors_point_at_the_dbc_and_at_the_params() {
    let mut r = flow::Registry::new();
    can_bridge::register(&mut r);
    let dir = scratch("graph");
    let bad = SHIPPED_DBC.replace("BO_ 512 DriveStatus:", "BO_ 512 Status:");
    std::fs::write(dir.join("truck.dbc"), &bad).unwrap();
    let scenario = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../sim/scenarios/right_obstacle.yml");
    let path = dir.join("graph.yml");
    // A node whose params name the bad DBC. (The registry's `can_bridge` needs `cmd` linked; this
    // one takes no input, so that the graph is this node alone.)
    let text = format!(
        "robot: t\nnodes:\n  - id: bridge\n    operator: can_bridge\n    params: {{ dbc: truck.dbc, scenario: {} }}\n",
        scenario.display()
    );
    let src = config::Source::new(path.display().to_string(), text);
    let loose = loose();
    let df =
        flow::Dataflow::from_source(src, dir.clone(), &loose).unwrap_or_else(|e| panic!("{e}"));
    let Err(e) = flow::InProcess::new(&df, &loose) else {
        panic!("a DBC without DriveStatus was accepted")
    };
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!(
            "{}: no message `DriveStatus`",
            dir.join("truck.dbc").display()
        )),
        "{shown}"
    );

    // A misspelt parameter is located in the dataflow file.
    let text = "robot: t\nnodes:\n  - id: bridge\n    operator: can_bridge\n    params: { wheel_radius: 0.1 }\n";
    let src = config::Source::new(path.display().to_string(), text);
    let df =
        flow::Dataflow::from_source(src, dir.clone(), &loose).unwrap_or_else(|e| panic!("{e}"));
    let Err(e) = flow::InProcess::new(&df, &loose) else {
        panic!("an unknown parameter was accepted")
    };
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{}:5:", path.display())),
        "{shown}"
    );
    assert!(shown.contains("wheel_radius"), "{shown}");
}

/// `can_bridge::register` alone is the truck's driver: a node on the virtual bus is refused, at
/// its line, with the crate that rehearses it named (it never builds half a bridge).
#[test]
fn without_the_rehearsal_crate_the_virtual_bus_is_refused_where_it_is_asked_for() {
    let dir = scratch("no-rehearsal");
    let path = dir.join("graph.yml");
    let text = "robot: t\nnodes:\n  - id: bridge\n    operator: can_bridge\n    params: { bus: virtual, scenario: x.yml }\n";
    let src = config::Source::new(path.display().to_string(), text);
    let loose = loose();
    let df =
        flow::Dataflow::from_source(src, dir.clone(), &loose).unwrap_or_else(|e| panic!("{e}"));
    let Err(e) = flow::InProcess::new(&df, &loose) else {
        panic!("a virtual bus was built without a simulated truck")
    };
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{}:", path.display())),
        "{shown}"
    );
    assert!(shown.contains("can_rehearsal::register"), "{shown}");
}

/// The registry's `can_bridge` (a truck's, `can_bridge::register`'s build) without inputs, so
/// that a graph of this node alone is valid.
fn loose() -> flow::Registry {
    let mut r = flow::Registry::new();
    r.register(
        flow::OperatorSpec {
            inputs: &[],
            ..can_bridge::CAN_BRIDGE
        },
        |ctx| {
            Ok(Box::new(can_bridge::build_truck(
                ctx,
                can_bridge::setup(ctx)?,
            )?))
        },
    );
    r
}
