//! The benchmark end to end, tiny: every transport at two sizes, the subscriber in a child
//! process re-executed from this test binary.

use std::time::Duration;

use stack::bench::transport::{self as bench, Options, Transport};

/// The child side of the benchmark: the test below starts this binary with `--ignored --exact
/// bench_child`; a default run shows it ignored.
#[test]
#[ignore = "the benchmark's child process (the test here starts it with --ignored), not a test of its own"]
fn bench_child() {
    if let Some(code) = bench::child_from_env() {
        std::process::exit(code);
    }
}

#[test]
fn the_bench_measures_every_transport_side_by_side() {
    let exe = std::env::current_exe().unwrap();
    let opts = Options {
        sizes: vec![64, 1 << 20],
        scale: 0.01,
        child: Some((
            exe,
            [
                "--exact",
                "bench_child",
                "--ignored",
                "--nocapture",
                "--test-threads=1",
            ]
            .map(String::from)
            .to_vec(),
        )),
        budget: Duration::from_secs(60),
        ..Options::default()
    };
    let report = bench::run(&opts).unwrap();
    println!("{}", bench::table(&report));
    assert_eq!(report.failures, 0, "{:?}", report.notes);
    for bytes in [64, 1 << 20] {
        for t in Transport::ALL {
            let Some(row) = report.row(t, bytes) else {
                assert_eq!(t, Transport::ZenohShm, "{} at {bytes} missing", t.name());
                continue;
            };
            assert!(row.p50_us > 0.0 && row.p99_us >= row.p50_us, "{row:?}");
            assert!(row.msgs_per_s > 0.0, "{row:?}");
        }
    }
    // The benchmark's goals, within twice their tolerance for a busy machine and a run this short:
    // the local link near the bare wake-up (goal 1.5×), and far below zenoh over TCP at 1 MB
    // (goal 20×). A copying local link, or one that waited on a timer, misses both.
    let p50 = |t: Transport, bytes: usize| report.row(t, bytes).map(|r| r.p50_us);
    for bytes in [64, 1 << 20] {
        let (Some(local), Some(floor)) = (
            p50(Transport::Iceoryx2, bytes),
            p50(Transport::Floor, bytes),
        ) else {
            panic!("no iceoryx2 or floor row at {bytes} B");
        };
        assert!(
            local <= 3.0 * floor,
            "iceoryx2 p50 {local:.1} us is {:.2}x the floor's {floor:.1} us at {bytes} B",
            local / floor
        );
    }
    let (Some(local), Some(tcp)) = (
        p50(Transport::Iceoryx2, 1 << 20),
        p50(Transport::ZenohTcp, 1 << 20),
    ) else {
        panic!("no iceoryx2 or zenoh-tcp row at 1 MB");
    };
    assert!(
        tcp >= 10.0 * local,
        "iceoryx2 only {:.1}x below zenoh-tcp at 1 MB ({local:.1} us vs {tcp:.1} us)",
        tcp / local
    );
    assert!(report.elapsed < Duration::from_secs(60));
}
