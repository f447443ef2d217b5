//! One CLMPC cycle (projection, tolerances, speed law, q/b, solve, outputs) at n = 20, 40, 80
//! steps over the 2 m horizon: Clarabel updated in place, Clarabel rebuilt every cycle (both in
//! the sparse and the condensed formulation), and (with `--features osqp`) OSQP updated in place
//! and warm-started.
//!
//! Two workloads:
//! - `fixed`: one state of the lateral-offset manoeuvre against the wall (y = 0.8 m,
//!   θ = −0.1 rad in a 3 m corridor, rear-corner constraints active), the same every cycle —
//!   which flatters a warm-started solver (OSQP);
//! - `manoeuvre`: the 240 states of the whole lateral-offset run (1 m offset, 12 s at 20 Hz),
//!   one per cycle, in order, as the controller meets them.
//!
//! A dynamic-corridor case (free-space probe) is measured at n = 20.

use clmpc::{
    ClarabelBackend, Clmpc, ClmpcInput, ClmpcParams, Corridor, Direction, Formulation, Pose,
    QpBackend, ReferencePath, Status, Strategy,
};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn params(n: usize) -> ClmpcParams {
    let step_m = 2.0 / n as f64;
    ClmpcParams {
        step_m,
        probe_spacing_m: 0.05,
        ..ClmpcParams::default()
    }
}

fn input<'a>(path: &'a ReferencePath, corridor: Corridor<'a>) -> ClmpcInput<'a> {
    ClmpcInput {
        pose: Pose {
            x_m: 3.0,
            y_m: 0.8,
            yaw_rad: -0.1,
        },
        speed_mps: 1.0,
        path: Some(path),
        direction: Direction::Forward,
        dt_s: 0.05,
        corridor,
        cost_ahead: 0,
    }
}

const CORRIDOR: Corridor<'static> = Corridor::Constant {
    left_m: 1.5,
    right_m: 1.5,
};

/// The poses of the closed-loop lateral-offset run (default controller, exact unicycle).
fn manoeuvre(path: &ReferencePath) -> Vec<Pose> {
    let mut mpc = Clmpc::new(ClmpcParams::default()).unwrap();
    let mut pose = Pose {
        x_m: 0.0,
        y_m: 1.0,
        yaw_rad: 0.0,
    };
    let mut poses = Vec::new();
    for _ in 0..240 {
        poses.push(pose);
        let out = mpc.step(&ClmpcInput {
            pose,
            ..input(path, CORRIDOR)
        });
        let (v, w) = (out.command.v_mps, out.command.omega_radps);
        let yaw1 = pose.yaw_rad + w * 0.05;
        pose = if w.abs() < 1e-12 {
            Pose {
                x_m: pose.x_m + v * 0.05 * pose.yaw_rad.cos(),
                y_m: pose.y_m + v * 0.05 * pose.yaw_rad.sin(),
                yaw_rad: yaw1,
            }
        } else {
            Pose {
                x_m: pose.x_m + v / w * (yaw1.sin() - pose.yaw_rad.sin()),
                y_m: pose.y_m - v / w * (yaw1.cos() - pose.yaw_rad.cos()),
                yaw_rad: yaw1,
            }
        };
    }
    poses
}

fn bench_backend<B: QpBackend>(
    c: &mut Criterion,
    group: &str,
    formulation: Formulation,
    make: impl Fn() -> B,
    path: &ReferencePath,
    poses: &[Pose],
) {
    let mut g = c.benchmark_group(group);
    for n in [20, 40, 80] {
        let p = ClmpcParams {
            formulation,
            ..params(n)
        };
        let mut mpc = Clmpc::with_backend(p, make()).unwrap();
        let inp = input(path, CORRIDOR);
        let out = mpc.step(&inp);
        assert_eq!(out.status, Status::Solved, "{group} n = {n}");
        g.bench_with_input(BenchmarkId::new("fixed", n), &n, |b, _| {
            b.iter(|| black_box(mpc.step(black_box(&inp))))
        });
        let mut mpc = Clmpc::with_backend(p, make()).unwrap();
        let mut i = 0;
        let mut iterations = 0;
        for &pose in poses {
            let out = mpc.step(&ClmpcInput { pose, ..inp });
            assert_eq!(out.status, Status::Solved, "{group} n = {n}");
            iterations += out.qp_iterations;
        }
        eprintln!(
            "{group} n = {n}: fixed state {} iterations, manoeuvre {:.1} iterations on average",
            out.qp_iterations,
            f64::from(iterations) / poses.len() as f64
        );
        g.bench_with_input(BenchmarkId::new("manoeuvre", n), &n, |b, _| {
            b.iter(|| {
                let pose = poses[i % poses.len()];
                i += 1;
                black_box(mpc.step(black_box(&ClmpcInput { pose, ..inp })))
            })
        });
    }
    g.finish();
}

fn cycle(c: &mut Criterion) {
    let path = ReferencePath::new(&[(0.0, 0.0), (20.0, 0.0)]).unwrap();
    let poses = manoeuvre(&path);
    let update = || ClarabelBackend::new(Strategy::UpdateInPlace);
    let rebuild = || ClarabelBackend::new(Strategy::Rebuild);
    let sparse = Formulation::Sparse;
    let condensed = Formulation::Condensed;
    bench_backend(c, "sparse/clarabel_update", sparse, update, &path, &poses);
    bench_backend(c, "sparse/clarabel_rebuild", sparse, rebuild, &path, &poses);
    bench_backend(
        c,
        "condensed/clarabel_update",
        condensed,
        update,
        &path,
        &poses,
    );
    bench_backend(
        c,
        "condensed/clarabel_rebuild",
        condensed,
        rebuild,
        &path,
        &poses,
    );
    #[cfg(feature = "osqp")]
    {
        let osqp = clmpc::backend::OsqpBackend::default;
        bench_backend(c, "sparse/osqp_update", sparse, osqp, &path, &poses);
        bench_backend(c, "condensed/osqp_update", condensed, osqp, &path, &poses);
    }

    // Dynamic corridor: a free-space probe stepping 1 cm through an analytic map.
    let space = |from: (f64, f64), dir: (f64, f64), max_m: f64| -> f64 {
        let mut d = 0.0;
        while d < max_m {
            let (x, y) = (from.0 + d * dir.0, from.1 + d * dir.1);
            if y.abs() >= 1.5 || ((4.0..4.5).contains(&x) && y < -0.6) {
                return d;
            }
            d += 0.01;
        }
        max_m
    };
    let mut mpc = Clmpc::new(params(20)).unwrap();
    let inp = input(&path, Corridor::FreeSpace(&space));
    assert_eq!(mpc.step(&inp).status, Status::Solved);
    c.bench_function("sparse/clarabel_update_free_space/20", |b| {
        b.iter(|| black_box(mpc.step(black_box(&inp))))
    });
}

criterion_group!(benches, cycle);
criterion_main!(benches);
