//! Unit tests that need the QP internals.

use super::*;

fn straight() -> ReferencePath {
    ReferencePath::new(&[(0.0, 0.0), (20.0, 0.0)]).unwrap()
}

fn input<'a>(path: &'a ReferencePath, pose: Pose, corridor: Corridor<'a>) -> ClmpcInput<'a> {
    ClmpcInput {
        pose,
        speed_mps: 1.0,
        path: Some(path),
        direction: Direction::Forward,
        dt_s: 0.05,
        corridor,
        cost_ahead: 0,
    }
}

/// A path that bends left at 3 m and straightens at 6 m.
fn curved() -> ReferencePath {
    ReferencePath::new(&[(0.0, 0.0), (3.0, 0.0), (6.0, 1.0), (12.0, 1.0)]).unwrap()
}

/// Free space between walls at `y = lo` and `y = hi` with a bollard (x in [4, 4.4), below
/// `bollard_top`), probed in 1 cm steps.
fn walls_and_bollard(
    lo: f64,
    hi: f64,
    bollard_top: f64,
) -> impl Fn((f64, f64), (f64, f64), f64) -> f64 {
    move |from, dir, max_m| {
        let mut d = 0.0;
        while d < max_m {
            let (x, y) = (from.0 + d * dir.0, from.1 + d * dir.1);
            if !(lo..hi).contains(&y) || ((4.0..4.4).contains(&x) && y < bollard_top) {
                return d;
            }
            d += 0.01;
        }
        max_m
    }
}

const CORRIDOR: Corridor<'static> = Corridor::Constant {
    left_m: 1.5,
    right_m: 1.5,
};

#[test]
fn corner_constraints_hold_at_every_predicted_step_of_solved_qps() {
    let path = straight();
    let mut active = 0;
    let cases = [
        (1.0, 0.0),
        (-1.0, 0.05),
        (0.6, 0.3),
        (0.0, -0.2),
        (1.05, -0.08),
    ];
    for formulation in [Formulation::Condensed, Formulation::Sparse] {
        for (y, th) in cases {
            for direction in [Direction::Forward, Direction::Reverse] {
                let p = ClmpcParams {
                    formulation,
                    ..ClmpcParams::default()
                };
                let mut mpc = Clmpc::new(p).unwrap();
                let yaw = if direction == Direction::Forward {
                    th
                } else {
                    th + std::f64::consts::PI
                };
                let out = mpc.step(&ClmpcInput {
                    direction,
                    speed_mps: if direction == Direction::Forward {
                        1.0
                    } else {
                        -1.0
                    },
                    ..input(
                        &path,
                        Pose {
                            x_m: 2.0,
                            y_m: y,
                            yaw_rad: yaw,
                        },
                        CORRIDOR,
                    )
                });
                assert_eq!(out.status, Status::Solved, "y {y} θ {th} {direction:?}");
                let u: Vec<f64> = out.horizon.iter().map(|s| s.u_per_m).collect();
                // From the matrices: b − A_c U ≥ 0 on every row (corners and |u| bounds).
                // (For the sparse form, rebuild the condensed rows from the same cycle data.)
                let cq = match mpc.qp() {
                    qp::Qp::Condensed(cq) => cq.clone(),
                    qp::Qp::Sparse(sq) => {
                        let mut cq = qp::CondensedQp::new(20, 0.1, sq.weights, sq.arms);
                        let curv: Vec<f64> =
                            out.horizon.iter().map(|s| s.curvature_per_m).collect();
                        let tol: Vec<Tolerances> =
                            out.horizon.iter().map(|s| s.tolerances).collect();
                        cq.update(&qp::CycleData {
                            x0: [y, th],
                            curvature: &curv,
                            tolerances: &tol,
                            u_max: 1.0,
                            u_prev: 0.0,
                        });
                        cq
                    }
                };
                let slacks = cq.slacks(&u);
                let min = slacks.iter().copied().fold(f64::INFINITY, f64::min);
                assert!(min >= -1e-7, "y {y} θ {th} {direction:?}: slack {min}");
                if min < 1e-4 {
                    active += 1;
                }
                // Independently, by stepping the model and placing the corners.
                let arms = mpc.footprint().arms(direction, 0.04);
                let mut x = [y, th];
                for (k, st) in out.horizon.iter().enumerate() {
                    x = model::step(0.1, x, u[k] - st.curvature_per_m);
                    assert!((x[0] - st.lateral_m).abs() < 1e-12);
                    let c = arms.linear_corners(x[0], x[1]);
                    assert!(c.max_left_m() <= 1.5 + 1e-7, "step {k}: {c:?}");
                    assert!(c.min_right_m() >= -1.5 - 1e-7, "step {k}: {c:?}");
                    assert!(st.u_per_m.abs() <= 1.0 + 1e-7);
                }
            }
        }
    }
    // The 1 m offsets start against the wall: the constraints must have been active.
    assert!(active >= 8, "only {active} solves had an active constraint");
}

#[test]
fn update_in_place_and_rebuild_give_the_same_solution() {
    let path = straight();
    let mut a = Clmpc::with_backend(ClmpcParams::default(), ClarabelBackend::default()).unwrap();
    let mut b = Clmpc::with_backend(
        ClmpcParams::default(),
        ClarabelBackend::new(Strategy::Rebuild),
    )
    .unwrap();
    for (i, (y, th)) in [(1.0, 0.0), (0.9, -0.1), (0.5, -0.3), (0.1, 0.05)]
        .iter()
        .enumerate()
    {
        let direction = if i == 2 {
            Direction::Reverse
        } else {
            Direction::Forward
        };
        let yaw = if direction == Direction::Forward {
            *th
        } else {
            th + std::f64::consts::PI
        };
        let inp = ClmpcInput {
            direction,
            ..input(
                &path,
                Pose {
                    x_m: 1.0 + i as f64,
                    y_m: *y,
                    yaw_rad: yaw,
                },
                CORRIDOR,
            )
        };
        let (oa, ob) = (a.step(&inp), b.step(&inp));
        assert_eq!(oa.status, Status::Solved);
        assert_eq!(ob.status, Status::Solved);
        for (sa, sb) in oa.horizon.iter().zip(&ob.horizon) {
            assert!(
                (sa.u_per_m - sb.u_per_m).abs() < 1e-6,
                "{} vs {}",
                sa.u_per_m,
                sb.u_per_m
            );
        }
    }
}

#[test]
fn infeasible_horizon_is_a_safety_stop_from_the_solver() {
    // 0.9 m of free space (δ = 0.45 each side), the enlarged width is 0.832 m: the robot fits
    // only nearly aligned. Heading 0.2 rad: the front-left corner is at 0.51 m at once and no
    // curvature within the limit brings it back in one step.
    let path = straight();
    let mut mpc = Clmpc::new(ClmpcParams::default()).unwrap();
    let narrow = Corridor::Constant {
        left_m: 0.45,
        right_m: 0.45,
    };
    let out = mpc.step(&input(
        &path,
        Pose {
            x_m: 1.0,
            y_m: 0.0,
            yaw_rad: 0.2,
        },
        narrow,
    ));
    assert_eq!(out.status, Status::SafetyStop(StopReason::Infeasible));
    assert_eq!(out.qp_status, Some(QpStatus::Infeasible));
    assert_eq!(out.command, Command::default());
    // aligned, it fits
    let out = mpc.step(&input(
        &path,
        Pose {
            x_m: 1.0,
            y_m: 0.0,
            yaw_rad: 0.0,
        },
        narrow,
    ));
    assert_eq!(out.status, Status::Solved);
}

#[test]
fn condensed_and_sparse_formulations_agree() {
    let path = curved();
    let gap = walls_and_bollard(-1.5, 2.5, -0.2);
    let mk = |formulation, mu| {
        Clmpc::new(ClmpcParams {
            formulation,
            mu,
            ..ClmpcParams::default()
        })
        .unwrap()
    };
    let mut solved = 0;
    for mu in [0.0, 0.5] {
        let (mut a, mut b) = (mk(Formulation::Condensed, mu), mk(Formulation::Sparse, mu));
        for (x, y, yaw) in [
            (2.0, 0.3, 0.1),
            (2.5, -0.2, 0.3),
            (3.5, 0.4, 0.0),
            (5.0, 1.0, 0.5),
        ] {
            for corridor in [CORRIDOR, Corridor::FreeSpace(&gap)] {
                let inp = input(
                    &path,
                    Pose {
                        x_m: x,
                        y_m: y,
                        yaw_rad: yaw,
                    },
                    corridor,
                );
                let (oa, ob) = (a.step(&inp), b.step(&inp));
                assert_eq!(oa.status, ob.status, "{x} {y} {yaw}");
                solved += usize::from(oa.status == Status::Solved);
                for (sa, sb) in oa.horizon.iter().zip(&ob.horizon) {
                    assert!((sa.u_per_m - sb.u_per_m).abs() < 1e-5, "{sa:?} vs {sb:?}");
                }
                assert!((oa.command.omega_radps - ob.command.omega_radps).abs() < 1e-5);
            }
        }
    }
    assert!(solved >= 12, "only {solved} of 16 solved");
}

#[cfg(feature = "osqp")]
#[test]
fn osqp_peer_agrees_with_clarabel() {
    let path = straight();
    for formulation in [Formulation::Sparse, Formulation::Condensed] {
        let p = ClmpcParams {
            formulation,
            ..ClmpcParams::default()
        };
        let mut a = Clmpc::new(p).unwrap();
        let mut b = Clmpc::with_backend(p, backend::OsqpBackend::default()).unwrap();
        for (x, y, th) in [
            (1.0, 1.0, 0.0),
            (2.0, 0.7, -0.2),
            (3.0, 0.2, -0.3),
            (4.0, 0.0, 0.05),
        ] {
            let inp = input(
                &path,
                Pose {
                    x_m: x,
                    y_m: y,
                    yaw_rad: th,
                },
                CORRIDOR,
            );
            let (oa, ob) = (a.step(&inp), b.step(&inp));
            assert_eq!(oa.status, Status::Solved);
            assert_eq!(ob.status, Status::Solved);
            for (sa, sb) in oa.horizon.iter().zip(&ob.horizon) {
                assert!((sa.u_per_m - sb.u_per_m).abs() < 1e-3, "{sa:?} vs {sb:?}");
            }
        }
    }
}

#[test]
fn the_banded_method_agrees_with_clarabel_and_hands_it_what_it_cannot_solve() {
    // Curved path, free-space corridor with a bollard, both formulations and directions, from
    // inside the corridor to poses whose horizon is infeasible.
    let path = curved();
    let gap = walls_and_bollard(-1.2, 2.0, -0.1);
    let narrow = Corridor::Constant {
        left_m: 0.45,
        right_m: 0.45,
    };
    let (mut solved, mut infeasible, mut missed) = (0, 0, 0);
    let (mut most_iterations, mut before_handing_over) = (0, 0);
    for formulation in [Formulation::Sparse, Formulation::Condensed] {
        let p = ClmpcParams {
            formulation,
            ..ClmpcParams::default()
        };
        let mut a = Clmpc::with_backend(p, ClarabelBackend::default()).unwrap();
        let mut b = Clmpc::with_backend(p, BandedIpm::default()).unwrap();
        for (i, (x, y, th)) in [
            (1.0, 1.0, 0.0),
            (2.0, 0.7, -0.2),
            (2.5, -0.2, 0.3),
            (3.0, 0.2, -0.3),
            (3.5, 0.4, 0.0),
            (4.0, 0.0, 0.05),
            (5.0, 1.0, 0.5),
            (1.0, 0.0, 0.2),
        ]
        .into_iter()
        .enumerate()
        {
            for direction in [Direction::Forward, Direction::Reverse] {
                for corridor in [CORRIDOR, Corridor::FreeSpace(&gap), narrow] {
                    let reverse = direction == Direction::Reverse;
                    let inp = ClmpcInput {
                        direction,
                        speed_mps: if reverse { -1.0 } else { 1.0 },
                        ..input(
                            &path,
                            Pose {
                                x_m: x,
                                y_m: y,
                                yaw_rad: if reverse {
                                    th + std::f64::consts::PI
                                } else {
                                    th
                                },
                            },
                            corridor,
                        )
                    };
                    let before = b.backend().counts().1;
                    let (oa, ob) = (a.step(&inp), b.step(&inp));
                    if b.backend().counts().1 > before && oa.qp_status == Some(QpStatus::Solved) {
                        missed += 1;
                        eprintln!("missed: {formulation:?} case {i} {direction:?} {corridor:?}");
                    }
                    assert_eq!(oa.status, ob.status, "case {i} {direction:?}");
                    assert_eq!(oa.qp_status, ob.qp_status, "case {i} {direction:?}");
                    solved += usize::from(oa.status == Status::Solved);
                    if b.backend().counts().1 == before {
                        most_iterations = most_iterations.max(ob.qp_iterations);
                    } else {
                        before_handing_over =
                            before_handing_over.max(ob.qp_iterations - oa.qp_iterations);
                    }
                    infeasible += usize::from(oa.qp_status == Some(QpStatus::Infeasible));
                    for (sa, sb) in oa.horizon.iter().zip(&ob.horizon) {
                        assert!(
                            (sa.u_per_m - sb.u_per_m).abs() < 1e-5,
                            "case {i} {direction:?}: {sa:?} vs {sb:?}"
                        );
                    }
                    assert!((oa.command.omega_radps - ob.command.omega_radps).abs() < 1e-5);
                }
            }
        }
        let (own, handed) = b.backend().counts();
        // Every feasible QP solved by the banded method itself; what it handed over is what
        // Clarabel then found infeasible.
        assert!(own > 0 && handed > 0, "{own} solved, {handed} handed over");
        eprintln!(
            "{formulation:?}: band {:?}, {own} solved, {handed} handed over",
            b.backend().band()
        );
    }
    assert!(
        solved >= 40 && infeasible >= 4,
        "{solved} solved, {infeasible} infeasible"
    );
    assert_eq!(
        missed, 0,
        "QPs Clarabel solved that the banded method handed over"
    );
    eprintln!(
        "{solved} solved, {infeasible} infeasible; at most {most_iterations} iterations, \
         {before_handing_over} before handing over"
    );
}
