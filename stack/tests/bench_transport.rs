//! The benchmark end to end, tiny: every transport at two sizes, the subscriber in a child
//! process re-executed from this test binary.

use std::time::Duration;

use stack::bench::transport::{self as bench, Options, Transport};

/// The child side of the benchmark (does nothing when run normally).
#[test]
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
            ["--exact", "bench_child", "--nocapture", "--test-threads=1"]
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
    assert!(report.elapsed < Duration::from_secs(60));
}
