//! v/ω ↔ wheel speeds, and odometry from encoder ticks on hand-computed arcs.

use std::f64::consts::{FRAC_PI_2, PI};

use can_bridge::{DiffDrive, TickOdometry, WheelRates};
use msgs::{Pose2, Twist2};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn body_velocity_to_wheel_speeds_and_back() {
    let k = DiffDrive::default(); // r = 0.10 m, track 0.60 m
    // v = 1 m/s, ω = 0.5 rad/s: the wheels' rims move at v ∓ ω·0.30 = 0.85 and 1.15 m/s, so
    // they turn at 8.5 and 11.5 rad/s.
    let w = k.wheel_rates(Twist2 { v: 1.0, omega: 0.5 });
    assert!(
        close(w.left_radps, 8.5, 1e-12) && close(w.right_radps, 11.5, 1e-12),
        "{w:?}"
    );
    let t = k.twist(w);
    assert!(
        close(t.v, 1.0, 1e-12) && close(t.omega, 0.5, 1e-12),
        "{t:?}"
    );
    // Turning in place at 1 rad/s: ∓0.30 m/s at the rims, ∓3 rad/s.
    let w = k.wheel_rates(Twist2 { v: 0.0, omega: 1.0 });
    assert!(close(w.left_radps, -3.0, 1e-12) && close(w.right_radps, 3.0, 1e-12));
    // Wheel speeds to body velocity: left 2 rad/s, right 4 rad/s → rims 0.2 and 0.4 m/s →
    // v = 0.3 m/s, ω = 0.2 / 0.6 = 1/3 rad/s.
    let t = k.twist(WheelRates {
        left_radps: 2.0,
        right_radps: 4.0,
    });
    assert!(
        close(t.v, 0.3, 1e-12) && close(t.omega, 1.0 / 3.0, 1e-12),
        "{t:?}"
    );
    // Another geometry: r = 0.2, track 1.0; v = −0.4 (reverse), ω = 0.
    let k2 = DiffDrive {
        wheel_radius_m: 0.2,
        track_m: 1.0,
        ticks_per_rev: 1000,
    };
    let w = k2.wheel_rates(Twist2 {
        v: -0.4,
        omega: 0.0,
    });
    assert!(close(w.left_radps, -2.0, 1e-12) && close(w.right_radps, -2.0, 1e-12));
}

#[test]
fn the_wheel_limit_scales_both_wheels_and_keeps_the_curvature() {
    let w = WheelRates {
        left_radps: 10.0,
        right_radps: 20.0,
    }
    .limited(15.0);
    assert!(close(w.left_radps, 7.5, 1e-12) && close(w.right_radps, 15.0, 1e-12));
    let same = WheelRates {
        left_radps: -3.0,
        right_radps: 4.0,
    };
    assert_eq!(same.limited(15.0), same);
    let nan = WheelRates {
        left_radps: f64::NAN,
        right_radps: 1.0,
    };
    assert_eq!(nan.limited(15.0), WheelRates::default());
}

#[test]
fn a_quarter_circle_of_radius_one_from_ticks() {
    // The control point drives a quarter circle of radius 1 m to the left, from (0, 0) heading
    // +x. The left wheel rolls on radius 1 − 0.3 = 0.7 m: 0.7·π/2 m; the right on 1.3 m: 1.3·π/2.
    // One wheel revolution is 2π·0.1 = 0.2π m and 4096 ticks, so
    //   left  = 0.7·(π/2)/(0.2π)·4096 = 0.7·2.5·4096 =  7168 ticks,
    //   right = 1.3·(π/2)/(0.2π)·4096 = 1.3·2.5·4096 = 13312 ticks,
    // and the end pose is (1, 1, π/2).
    let k = DiffDrive::default();
    let mut o = TickOdometry::new(k, Pose2::default());
    o.update(0, 0);
    let p = o.update(7168, 13312);
    assert!(
        close(p.x, 1.0, 1e-12) && close(p.y, 1.0, 1e-12) && close(p.yaw, FRAC_PI_2, 1e-12),
        "{p:?}"
    );
    assert!(close(o.distance_m(), FRAC_PI_2, 1e-12));

    // The same arc in uneven pieces, with the counters starting just below their wrap at 2³²:
    // exact arcs compose, so the end pose is the same.
    let start = u32::MAX - 3000;
    let mut o = TickOdometry::new(k, Pose2::default());
    o.update(start, start);
    let cuts = [0.0, 0.05, 0.3, 0.31, 0.7, 0.95, 1.0];
    for &f in &cuts[1..] {
        let l = start.wrapping_add((7168.0 * f) as u32);
        let r = start.wrapping_add((13312.0 * f) as u32);
        o.update(l, r);
    }
    // (7168·f and 13312·f are whole at each cut to within the truncation, so each piece is a
    // slightly different arc; the sum of the pieces still ends within a tick of the truth.)
    let p = o.pose();
    let tick_m = k.ticks_to_m(1.0);
    assert!(
        close(p.x, 1.0, 4.0 * tick_m) && close(p.y, 1.0, 4.0 * tick_m),
        "{p:?}"
    );
    assert!(close(p.yaw, FRAC_PI_2, 4.0 * tick_m / k.track_m), "{p:?}");
}

#[test]
fn exact_pieces_of_one_arc_compose_exactly() {
    // Four equal pieces (1792, 3328 ticks each) of the quarter circle: (1, 1, π/2) again, to
    // rounding.
    let mut o = TickOdometry::new(DiffDrive::default(), Pose2::default());
    let (mut l, mut r) = (4_000_000_000u32, 4_000_000_000u32);
    o.update(l, r);
    for _ in 0..4 {
        l = l.wrapping_add(1792);
        r = r.wrapping_add(3328);
        o.update(l, r);
    }
    let p = o.pose();
    assert!(
        close(p.x, 1.0, 1e-12) && close(p.y, 1.0, 1e-12) && close(p.yaw, FRAC_PI_2, 1e-12),
        "{p:?}"
    );
}

#[test]
fn straight_reverse_and_turn_in_place_from_ticks() {
    let k = DiffDrive::default();
    let mut o = TickOdometry::new(k, Pose2::new(2.0, 3.0, PI));
    o.update(100, 100);
    // Both wheels back by 4096 ticks (one revolution, 0.2π m) heading −x: x grows by 0.2π.
    let p = o.update(100u32.wrapping_sub(4096), 100u32.wrapping_sub(4096));
    assert!(
        close(p.x, 2.0 + 0.2 * PI, 1e-12) && close(p.y, 3.0, 1e-12),
        "{p:?}"
    );
    assert!(close(p.yaw, PI, 1e-12));
    // Turn in place by π/2: each wheel rolls 0.3·π/2 m, i.e. 0.75 rev = 3072 ticks, opposite.
    let (l0, r0) = (100u32.wrapping_sub(4096), 100u32.wrapping_sub(4096));
    let p = o.update(l0.wrapping_sub(3072), r0.wrapping_add(3072));
    assert!(
        close(p.x, 2.0 + 0.2 * PI, 1e-12) && close(p.y, 3.0, 1e-12),
        "{p:?}"
    );
    assert!(close(p.yaw, PI + FRAC_PI_2, 1e-12), "{p:?}");
}
