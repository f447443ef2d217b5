//! The protective field against a brute-force braking simulation, over 10⁵ random states: a
//! point the truck would touch while it reacts and brakes (at `brake_mps2` and `yaw_brake_rps2`)
//! is inside the field, and an object (three returns) there gives a zero command.

use forklift::Footprint;
use msgs::{Point2, SafetyAction, Twist2};
use proptest::prelude::*;
use safety::{Field, Guard, SafetyParams, Situation};

/// The speed and yaw rate at `t` on the way to standstill: `reaction_s` at (v, ω), then each
/// falling at its deceleration to zero.
fn braking(v: f64, omega: f64, t: f64, sp: &SafetyParams) -> (f64, f64) {
    let after = (t - sp.reaction_s).max(0.0);
    (
        v.signum() * (v.abs() - after * sp.brake_mps2).max(0.0),
        omega.signum() * (omega.abs() - after * sp.yaw_brake_rps2).max(0.0),
    )
}

/// Whether the footprint touches `p` on the way from (v, ω) to standstill ([`braking`]).
/// Euler steps of 1 ms.
fn touched_while_stopping(fp: Footprint, v: f64, omega: f64, p: Point2, sp: &SafetyParams) -> bool {
    let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
    let dt = 1e-3;
    let mut t = 0.0;
    loop {
        let (s, c) = yaw.sin_cos();
        let (dx, dy) = (p.x - x, p.y - y);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        if lx <= fp.front_m && lx >= -fp.rear_m && ly.abs() <= fp.half_width_m() {
            return true;
        }
        let (vt, wt) = braking(v, omega, t, sp);
        if vt == 0.0 && wt == 0.0 && t >= sp.reaction_s {
            return false;
        }
        x += vt * yaw.cos() * dt;
        y += vt * yaw.sin() * dt;
        yaw += wt * dt;
        t += dt;
    }
}

/// A point of the footprint (at fractions `fx` of its length and `fy` of its width) where it is
/// at fraction `ft` of the way from (v, ω) to standstill, by the same Euler steps.
fn point_on_the_way(
    fp: Footprint,
    v: f64,
    omega: f64,
    fx: f64,
    fy: f64,
    ft: f64,
    sp: &SafetyParams,
) -> Point2 {
    let t_stop = (v.abs() / sp.brake_mps2).max(omega.abs() / sp.yaw_brake_rps2);
    let t_end = sp.reaction_s + t_stop;
    let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
    let dt = 1e-3;
    let mut t = 0.0;
    while t < ft * t_end {
        let (vt, wt) = braking(v, omega, t, sp);
        x += vt * yaw.cos() * dt;
        y += vt * yaw.sin() * dt;
        yaw += wt * dt;
        t += dt;
    }
    let lx = -fp.rear_m + fx * (fp.front_m + fp.rear_m);
    let ly = (fy - 0.5) * fp.width_m;
    let (s, c) = yaw.sin_cos();
    Point2::new(x + c * lx - s * ly, y + s * lx + c * ly)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 100_000,
        max_global_rejects: 1_000_000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn a_point_the_braking_truck_would_touch_is_in_the_field_and_one_in_the_field_stops_it(
        v in -0.5f64..1.0,
        omega in -1.0f64..1.0,
        loaded in any::<bool>(),
        // Half the points anywhere near the truck, half on the footprint somewhere along its way
        // to standstill (the ones the first claim is about).
        on_path in any::<bool>(),
        (a, b, c) in (-3.5f64..3.5, -3.5f64..3.5, 0.0f64..1.0),
    ) {
        let sp = SafetyParams::default();
        let fp = sp.footprint(loaded);
        // A state the truck can be in: within its limits for the load (the layer caps commands
        // to them, and reads the yaw rate off the command's arc).
        let lim = sp.limits(loaded);
        let v = v.clamp(-lim.max_reverse_mps, lim.max_mps);
        let omega = omega.clamp(-lim.max_yaw_rate_rps, lim.max_yaw_rate_rps);
        let p = if on_path {
            point_on_the_way(fp, v, omega, (a + 3.5) / 7.0, (b + 3.5) / 7.0, c, &sp)
        } else {
            Point2::new(a, b)
        };
        // The truck's own box is filtered out of every scan.
        prop_assume!(!fp.contains(p, sp.padding_m));
        let field = Field::protective(fp, v, omega, &sp);
        if touched_while_stopping(fp, v, omega, p, &sp) {
            prop_assert!(field.contains(p), "touched at {p:?} from v {v}, ω {omega}, but outside the field");
        }
        if field.contains(p) {
            let mut g = Guard::new(sp).unwrap();
            // An object: the returns of a few beams (one alone is noise, `min_returns`).
            let pts = [p; 3];
            let twist = Twist2 { v, omega };
            let d = g.decide(&Situation {
                now_ns: 1_000_000_000,
                cmd: twist,
                measured: Some(twist),
                scan: Some((&pts, 1_000_000_000)),
                odom_ns: Some(1_000_000_000),
                loaded,
                sees: None,
            });
            prop_assert_eq!(d.action, SafetyAction::Stopped);
            prop_assert_eq!(d.out, Twist2::default());
        }
    }
}

/// The check above can fail: without the margins, a point at the stopping front is outside.
#[test]
fn without_margins_the_field_ends_where_the_truck_stops() {
    let sp = SafetyParams {
        margin_m: 0.0,
        side_margin_m: 0.0,
        ..SafetyParams::default()
    };
    let fp = Footprint::UNLOADED;
    // 1 m/s: 1.2 m; the Euler path reaches 1.2 m (within a millimetre).
    let p = Point2::new(fp.front_m + 1.2 - 0.002, 0.0);
    assert!(touched_while_stopping(fp, 1.0, 0.0, p, &sp));
    assert!(Field::protective(fp, 1.0, 0.0, &sp).contains(p));
    let beyond = Point2::new(fp.front_m + 1.2 + 0.002, 0.0);
    assert!(!touched_while_stopping(fp, 1.0, 0.0, beyond, &sp));
    assert!(!Field::protective(fp, 1.0, 0.0, &sp).contains(beyond));
}
