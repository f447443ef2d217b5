//! The two operators as a dataflow builds them: parameters refused where they are written, and
//! `sick_emulator` → TCP → `sick_scanner` carrying a scan through their `scan` ports.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use config::Source;
use flow::{Dataflow, NodeContext, Registry};
use msgs::{Frame, Header, LaserScan, Msg, MsgRef, Pose2, zeroed_box};

fn registry() -> Registry {
    let mut r = Registry::new();
    sick::register(&mut r);
    r
}

fn graph(scanner: &str, emulator: &str) -> Result<Dataflow, flow::Diagnostics> {
    let text = format!(
        "robot: t\nnodes:\n  - id: scanner\n    operator: sick_scanner\n    params: {scanner}\n  - id: emulator\n    operator: sick_emulator\n    params: {emulator}\n    inputs:\n      scan: scanner/scan\n"
    );
    Dataflow::from_source(Source::new("t.yml", text), PathBuf::from("."), &registry())
}

#[test]
fn the_parameters_are_checked_where_they_are_written() {
    let r = registry();
    let df = graph("{}", "{}").unwrap_or_else(|e| panic!("{e}"));
    assert!(r.check_operators(&df).is_ok());
    assert!(r.is_active("sick_scanner") && r.is_active("sick_emulator"));

    let df = graph("{}", "{ listen: '0.0.0.0:2112' }").unwrap_or_else(|e| panic!("{e}"));
    let e = r.check_operators(&df).unwrap_err().to_string();
    assert!(e.starts_with("t.yml:8:"), "{e}");
    assert!(
        e.contains("node `emulator`: listen: 0.0.0.0:2112 is not a loopback address"),
        "{e}"
    );

    let df = graph("{ range_max: 30 }", "{}").unwrap_or_else(|e| panic!("{e}"));
    let e = r.check_operators(&df).unwrap_err().to_string();
    assert!(e.starts_with("t.yml:5:") && e.contains("range_max"), "{e}");

    let df = graph("{ login_level: 3 }", "{}").unwrap_or_else(|e| panic!("{e}"));
    let e = r.check_operators(&df).unwrap_err().to_string();
    assert!(
        e.contains("node `scanner`: login_level needs password_hash"),
        "{e}"
    );
}

#[test]
fn a_scan_into_sick_emulator_comes_out_of_sick_scanner() {
    // A free loopback port for the emulator to listen on.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .unwrap_or_else(|e| panic!("{e}"));
    let df = graph(
        &format!(
            "{{ address: '127.0.0.1:{port}', mount: {{ x_m: 0.4, y_m: 0.0, theta_rad: 0.0 }}, timeout_ms: 300, login_level: 3, password_hash: F4724744 }}"
        ),
        &format!("{{ listen: '127.0.0.1:{port}', login_level: 3, password_hash: F4724744 }}"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let r = registry();
    let build = |id: &str| {
        let node = df.find(id).unwrap_or_else(|| panic!("{id}"));
        let name = if id == "scanner" {
            "sick_scanner"
        } else {
            "sick_emulator"
        };
        let f = r.factory(name).unwrap_or_else(|| panic!("{name}"));
        f(&NodeContext {
            dataflow: &df,
            node,
        })
        .unwrap_or_else(|e| panic!("{e}"))
    };
    let mut emulator = build("emulator");
    let mut scanner = build("scanner");
    let mut scan: Box<LaserScan> = zeroed_box();
    scan.header = Header::new(1, 0, Frame::Laser);
    scan.angle_min = -1.0;
    scan.angle_increment = 0.01;
    for i in 0..100 {
        let _ = scan.ranges.push(1.0 + i as f32 * 0.05);
    }
    let mut em_out = sick::operator::EMULATOR.outputs();
    let mut sc_out = sick::operator::SCANNER.outputs();
    let input = sick::operator::EMULATOR.input_id("scan");
    let t0 = Instant::now();
    let mut got: Vec<Msg> = Vec::new();
    while got.is_empty() && t0.elapsed() < Duration::from_secs(5) {
        emulator
            .on_input(input, MsgRef::Scan(&scan), &mut em_out)
            .unwrap_or_else(|e| panic!("{e}"));
        std::thread::sleep(Duration::from_millis(20));
        scanner
            .on_tick(&mut sc_out)
            .unwrap_or_else(|e| panic!("{e}"));
        got.extend(sc_out.drain().map(|(name, m)| {
            assert_eq!(name, "scan");
            m
        }));
    }
    let Some(MsgRef::Scan(s)) = got.first().map(Msg::as_ref) else {
        panic!("no scan came out")
    };
    assert_eq!(s.mount, Pose2::new(0.4, 0.0, 0.0));
    assert_eq!(s.ranges.len(), 100);
    assert!((s.ranges[10] - 1.5).abs() < 0.0006, "{}", s.ranges[10]);
    assert!((s.angle_min + 1.0).abs() < 1e-5);
    assert_eq!(scanner.counters().dropped, 0);
    assert_eq!(emulator.counters().rejected, 0);
}
