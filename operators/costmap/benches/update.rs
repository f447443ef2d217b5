//! One costmap update on the paper's setting: a 1081-beam, 270° scan in a 3 m wide corridor
//! (walls 1.5 m either side) with a few boxes, on a 10 m × 10 m window at 0.05 m: ray clearing,
//! marking, the corridor layer and the inflation (EDT + eq. 1). Also the EDT alone.
//!
//! Goal: the update under 1 ms (2 % of a 50 ms control period).

use std::hint::black_box;

use costmap::edt::DistanceTransform;
use costmap::{Costmap, CostmapParams, UpdateInput};
use criterion::{Criterion, criterion_group, criterion_main};
use forklift::free_distance;
use msgs::{Corridor, FixedVec, Header, Point2, Pose2, cost};

const BEAMS: usize = 1081;
const FOV_RAD: f64 = 270.0 * std::f64::consts::PI / 180.0;
const RANGE_MAX_M: f64 = 10.0;
/// Where a beam that saw nothing is cleared to (the lidar operator's clearing range).
const FREE_RANGE_M: f64 = 6.0;
/// The lidar sits this far ahead of the control point.
const MOUNT_M: f64 = 0.5;

/// The world: two walls at y = ±1.5 m (unless `open`: a hall with nothing but the boxes) and
/// four 0.6 m boxes, as segments.
fn world(open: bool) -> Vec<(Point2, Point2)> {
    let mut w = if open {
        Vec::new()
    } else {
        vec![
            (Point2::new(-50.0, 1.5), Point2::new(50.0, 1.5)),
            (Point2::new(-50.0, -1.5), Point2::new(50.0, -1.5)),
        ]
    };
    for (cx, cy) in [(2.5, 0.8), (4.0, -0.9), (1.0, -1.0), (6.5, 0.4)] {
        let h = 0.3;
        let c = [
            Point2::new(cx - h, cy - h),
            Point2::new(cx + h, cy - h),
            Point2::new(cx + h, cy + h),
            Point2::new(cx - h, cy + h),
        ];
        for i in 0..4 {
            w.push((c[i], c[(i + 1) % 4]));
        }
    }
    w
}

/// Range along `dir` from `o` to the nearest segment, if any within `RANGE_MAX_M`.
fn cast(o: Point2, dir: Point2, world: &[(Point2, Point2)]) -> Option<f64> {
    let mut best: Option<f64> = None;
    for &(a, b) in world {
        let e = Point2::new(b.x - a.x, b.y - a.y);
        let den = dir.x * e.y - dir.y * e.x;
        if den.abs() < 1e-12 {
            continue;
        }
        let (ax, ay) = (a.x - o.x, a.y - o.y);
        let t = (ax * e.y - ay * e.x) / den;
        let u = (ax * dir.y - ay * dir.x) / den;
        if t > 0.0 && (0.0..=1.0).contains(&u) && t <= RANGE_MAX_M && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    }
    best
}

/// The robot at `(x, 0)` heading +x: its sensor position, hits and free endpoints.
fn scan_at(x: f64, world: &[(Point2, Point2)]) -> (Point2, Vec<Point2>, Vec<Point2>) {
    let sensor = Point2::new(x + MOUNT_M, 0.0);
    let (mut hits, mut free) = (Vec::new(), Vec::new());
    for i in 0..BEAMS {
        let a = -FOV_RAD / 2.0 + FOV_RAD * i as f64 / (BEAMS - 1) as f64;
        let dir = Point2::new(a.cos(), a.sin());
        match cast(sensor, dir, world) {
            Some(r) => hits.push(Point2::new(sensor.x + r * dir.x, sensor.y + r * dir.y)),
            None => free.push(Point2::new(
                sensor.x + FREE_RANGE_M * dir.x,
                sensor.y + FREE_RANGE_M * dir.y,
            )),
        }
    }
    (sensor, hits, free)
}

fn corridor(width_m: f64) -> Corridor {
    Corridor {
        centre: FixedVec::from_slice(&[Point2::new(-20.0, 0.0), Point2::new(20.0, 0.0)])
            .unwrap_or_default(),
        width_m,
    }
}

struct Scene {
    poses: Vec<Pose2>,
    scans: Vec<(Point2, Vec<Point2>, Vec<Point2>)>,
}

/// 40 scans, the robot moving 0.05 m (one cell) between each: every update rolls the window.
fn scene(open: bool) -> Scene {
    let world = world(open);
    let poses: Vec<Pose2> = (0..40)
        .map(|k| Pose2::new(k as f64 * 0.05, 0.0, 0.0))
        .collect();
    let scans = poses.iter().map(|p| scan_at(p.x, &world)).collect();
    Scene { poses, scans }
}

fn input<'a>(scene: &'a Scene, k: usize, corridor: &'a Corridor) -> UpdateInput<'a> {
    let (sensor, hits, free) = &scene.scans[k];
    UpdateInput {
        header: Header::default(),
        robot: scene.poses[k],
        sensor: *sensor,
        hits,
        free,
        corridor: Some(corridor),
        loaded: false,
    }
}

fn bench(c: &mut Criterion) {
    let corridor_scene = scene(false);
    let hall = scene(true);
    let scene = corridor_scene;
    let narrow = corridor(3.0);
    let wide = corridor(3.1);
    let hits: usize = scene.scans.iter().map(|s| s.1.len()).sum::<usize>() / scene.scans.len();
    eprintln!("scene: {BEAMS} beams per scan, {hits} hits on average, the rest free endpoints");

    let mut g = c.benchmark_group("costmap");
    // The steady state: the robot moves one cell per scan, the corridor stays.
    g.bench_function("update/moving", |b| {
        let mut map = Costmap::new(CostmapParams::default()).unwrap_or_else(|e| panic!("{e}"));
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % scene.poses.len();
            black_box(map.update(&input(&scene, k, &narrow)).ok());
        });
    });
    // Worst case: the robot moves and the corridor changes every scan (corridor layer recomputed
    // in full).
    g.bench_function("update/moving_new_corridor", |b| {
        let mut map = Costmap::new(CostmapParams::default()).unwrap_or_else(|e| panic!("{e}"));
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % scene.poses.len();
            let c = if k % 2 == 0 { &narrow } else { &wide };
            black_box(map.update(&input(&scene, k, c)).ok());
        });
    });
    // The worst case for clearing: an open hall, no corridor, nearly every beam sees nothing
    // and clears to 6 m (or the window's edge).
    g.bench_function("update/moving_open_hall", |b| {
        let mut map = Costmap::new(CostmapParams::default()).unwrap_or_else(|e| panic!("{e}"));
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % hall.poses.len();
            let input = UpdateInput {
                corridor: None,
                ..input(&hall, k, &narrow)
            };
            black_box(map.update(&input).ok());
        });
    });
    // Standing still, same scan: no lethal cell changes, so no distance transform.
    g.bench_function("update/standing", |b| {
        let mut map = Costmap::new(CostmapParams::default()).unwrap_or_else(|e| panic!("{e}"));
        b.iter(|| black_box(map.update(&input(&scene, 0, &narrow)).ok()));
    });

    // The EDT alone, on the lethal cells of the scene.
    let mut map = Costmap::new(CostmapParams::default()).unwrap_or_else(|e| panic!("{e}"));
    let _ = map.update(&input(&scene, 0, &narrow));
    let grid = map.grid();
    let sites: Vec<bool> = grid.cells.iter().map(|&c| c == cost::LETHAL).collect();
    let (w, h) = (grid.width as usize, grid.height as usize);
    eprintln!(
        "EDT input: {w} × {h}, {} lethal cells",
        sites.iter().filter(|&&s| s).count()
    );
    let mut edt = DistanceTransform::new(w, h);
    let mut out = vec![0u32; w * h];
    g.bench_function("edt/200x200", |b| {
        b.iter(|| edt.compute(black_box(&sites), black_box(&mut out)))
    });
    let empty = vec![false; w * h];
    g.bench_function("edt/200x200_empty", |b| {
        b.iter(|| edt.compute(black_box(&empty), black_box(&mut out)))
    });

    // The tracker's query: 2 m at 45° to the left, nothing lethal on the way (the wall is
    // 2.12 m away along it): the whole 2 m, some 57 cells, is walked.
    let from = Point2::new(0.0, 0.0);
    let dir = Point2::new(
        std::f64::consts::FRAC_1_SQRT_2,
        std::f64::consts::FRAC_1_SQRT_2,
    );
    eprintln!(
        "free distance at 45°: {:.3} m",
        free_distance(grid, from, dir, 2.0)
    );
    g.bench_function("free_distance/2m", |b| {
        b.iter(|| free_distance(grid, black_box(from), black_box(dir), 2.0))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
