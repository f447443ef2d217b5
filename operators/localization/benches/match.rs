//! One scan matched on a factory-sized map: a 40 m × 20 m hall at 0.05 m (800 × 400 cells)
//! with racks and boxes, a 1081-beam, 270°, 20 m scan from the simulator's lidar (its range
//! noise), subsampled by the default parameters, the prediction 0.25 m and 3° off. The fast
//! matcher (branch and bound) beside the brute force on the same data and window (the tracking
//! window: ±0.5 m, ±8°, 0.25° steps: 21 × 21 × 65 candidates); and the fast one on the wide
//! window of a first fix (±1.5 m, ±30°: 61 × 61 × 241).
//!
//! Goal: the fast matcher under 2 ms per scan (median), tracking window.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use localization::map::{self, Bounds};
use localization::{Matcher, MatcherParams, scan_points};
use msgs::{LaserScan, Point2, Pose2, zeroed_box};
use rand::{RngExt, SeedableRng};
use sim::geom::Segment;

fn boxed(cx: f64, cy: f64, hx: f64, hy: f64) -> Vec<(Point2, Point2)> {
    let c = [
        Point2::new(cx - hx, cy - hy),
        Point2::new(cx + hx, cy - hy),
        Point2::new(cx + hx, cy + hy),
        Point2::new(cx - hx, cy + hy),
    ];
    (0..4).map(|i| (c[i], c[(i + 1) % 4])).collect()
}

/// The hall's walls, three rows of racks with gaps, and 40 boxes placed by a fixed seed.
fn factory() -> Vec<(Point2, Point2)> {
    let mut w = boxed(20.0, 10.0, 20.0, 10.0);
    for row in [5.0, 10.0, 15.0] {
        for k in 0..4 {
            w.extend(boxed(6.0 + 9.0 * f64::from(k), row, 3.0, 0.5));
        }
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    for _ in 0..40 {
        let (x, y) = (rng.random_range(1.0..39.0), rng.random_range(1.0..19.0));
        w.extend(boxed(
            x,
            y,
            rng.random_range(0.2..0.6),
            rng.random_range(0.2..0.6),
        ));
    }
    w
}

fn bench(c: &mut Criterion) {
    let world = factory();
    let site = map::rasterize(
        &world,
        Bounds {
            min: Point2::new(0.0, 0.0),
            max: Point2::new(40.0, 20.0),
        },
        0.05,
    )
    .expect("the map");
    assert_eq!((site.width(), site.height()), (800, 400));
    let params = MatcherParams::default();
    let built = std::time::Instant::now();
    let m = Matcher::new(&site, params).expect("the matcher");
    eprintln!(
        "matcher built (field, pyramid) in {:.1} ms",
        built.elapsed().as_secs_f64() * 1e3
    );
    let segs: Vec<Segment> = world.iter().map(|(a, b)| Segment::new(*a, *b)).collect();
    let mut lidar = sim::lidar::Lidar::new(&sim::params::LidarParams::default());
    let truth = Pose2::new(10.3, 7.6, 0.4);
    let mut scan: Box<LaserScan> = zeroed_box();
    lidar.scan(truth, &segs, 0, &mut scan);
    let mut pts = Vec::new();
    let valid = scan_points(&scan, &params, &mut pts);
    let predicted = Pose2::new(truth.x + 0.2, truth.y - 0.15, truth.yaw + 3f64.to_radians());
    let w = params.tracking_window();
    let fast = m.match_scan(&pts, predicted, w).expect("a match");
    let brute = m.match_brute_force(&pts, predicted, w).expect("a match");
    assert_eq!((fast.pose, fast.score), (brute.pose, brute.score));
    eprintln!(
        "{valid} valid beams, {} matched; error {:.3} m {:.2}°, quality {:.2}; evaluations fast {} / brute {}",
        pts.len(),
        fast.refined.position().dist(truth.position()),
        msgs::wrap_angle(fast.refined.yaw - truth.yaw).to_degrees(),
        fast.quality,
        fast.evaluations,
        brute.evaluations
    );
    let wide = m
        .match_scan(&pts, predicted, params.initial_window())
        .expect("a match");
    eprintln!("wide window: evaluations {}", wide.evaluations);

    let mut g = c.benchmark_group("match");
    g.bench_function("fast_tracking_window", |b| {
        b.iter(|| m.match_scan(black_box(&pts), black_box(predicted), w))
    });
    g.bench_function("brute_force_tracking_window", |b| {
        b.iter(|| m.match_brute_force(black_box(&pts), black_box(predicted), w))
    });
    g.bench_function("fast_wide_window", |b| {
        b.iter(|| {
            m.match_scan(
                black_box(&pts),
                black_box(predicted),
                params.initial_window(),
            )
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
