//! Behaviour of the lidar ingest, with geometry computed by hand.

use std::f32::consts::{FRAC_PI_2 as FRAC_PI_2_F32, PI as PI_F32};
use std::f64::consts::FRAC_PI_2;

use lidar::{LidarIngest, LidarParams, Load, ScanContext, ScanError, ScanStats};
use msgs::{Frame, Header, LaserScan, ObstaclePoints, Point2, Pose2};
use proptest::prelude::*;

fn scan(mount: Pose2, angle_min: f32, increment: f32, ranges: &[f32]) -> Box<LaserScan> {
    let mut s: Box<LaserScan> = msgs::zeroed_box();
    s.header = Header::new(123_456_789, 7, Frame::Laser);
    s.mount = mount;
    s.angle_min = angle_min;
    s.angle_increment = increment;
    s.range_min = 0.1;
    s.range_max = 30.0;
    s.ranges.extend_from_slice(ranges).unwrap();
    s
}

fn ctx(pose: Pose2, load: Load) -> ScanContext {
    ScanContext {
        pose,
        frame: Frame::Map,
        load,
    }
}

fn ingest() -> LidarIngest {
    LidarIngest::new(LidarParams::default()).unwrap()
}

fn assert_point(p: Point2, x: f64, y: f64) {
    assert!(
        (p.x - x).abs() < 1e-6 && (p.y - y).abs() < 1e-6,
        "got ({}, {}), want ({x}, {y})",
        p.x,
        p.y
    );
}

#[test]
fn beam_through_a_rotated_offset_mount_lands_on_the_hand_computed_point() {
    // Sensor 0.40 m ahead and 0.10 m left of the control point, looking left (+90°); robot at
    // (2, 3) heading +90°, so the sensor looks towards −x in the map, from (1.90, 3.40).
    // Beam 1 (angle 0, straight out of the sensor), 2 m: body (0.40, 2.10), map (−0.10, 3.40).
    // Beam 0 (−90° in the sensor frame, i.e. forward for the robot), 1 m: body (1.40, 0.10),
    // map (1.90, 4.40).
    let s = scan(
        Pose2::new(0.40, 0.10, FRAC_PI_2),
        -FRAC_PI_2_F32,
        FRAC_PI_2_F32,
        &[1.0, 2.0],
    );
    let mut out: Box<ObstaclePoints> = msgs::zeroed_box();
    let stats = ingest()
        .step(
            &s,
            &ctx(Pose2::new(2.0, 3.0, FRAC_PI_2), Load::Unloaded),
            &mut out,
        )
        .unwrap();
    assert_eq!(
        stats,
        ScanStats {
            beams: 2,
            hits: 2,
            ..ScanStats::default()
        }
    );
    assert_eq!(out.hits.len(), 2);
    assert_point(out.hits[0], 1.90, 4.40);
    assert_point(out.hits[1], -0.10, 3.40);
    assert_point(out.sensor, 1.90, 3.40);
    assert!(out.free.is_empty());
    assert_eq!(out.header, Header::new(123_456_789, 7, Frame::Map));
}

#[test]
fn nan_short_and_no_return_beams() {
    // All beams straight ahead of a sensor 0.6 m ahead of the control point, robot at the origin.
    let ranges = [
        f32::NAN,
        f32::INFINITY,
        31.0,
        0.05,
        -1.0,
        f32::NEG_INFINITY,
        5.0,
        30.0,
    ];
    let s = scan(Pose2::new(0.6, 0.0, 0.0), 0.0, 0.0, &ranges);
    let mut out: Box<ObstaclePoints> = msgs::zeroed_box();
    let mut ing = ingest();
    let stats = ing
        .step(&s, &ctx(Pose2::default(), Load::Unloaded), &mut out)
        .unwrap();
    assert_eq!(
        stats,
        ScanStats {
            beams: 8,
            hits: 2,
            free: 2,
            nan: 1,
            too_short: 3,
            on_body: 0,
            overflow: 0
        }
    );
    assert_eq!(stats.beams, stats.hits + stats.free + stats.dropped());
    // Valid returns, including exactly range_max.
    assert_point(out.hits[0], 5.6, 0.0);
    assert_point(out.hits[1], 30.6, 0.0);
    // inf and > range_max clear to 10 m from the sensor.
    assert_eq!(out.free.len(), 2);
    for p in out.free.iter() {
        assert_point(*p, 10.6, 0.0);
    }
    assert_eq!(ing.totals().scans, 1);
    assert_eq!(ing.totals().beams, stats);
}

#[test]
fn free_rays_stop_at_the_sensor_range_and_overrides_replace_the_scan_limits() {
    let mut s = scan(Pose2::default(), 0.0, 0.0, &[f32::INFINITY, 0.3, 5.0]);
    s.range_max = 8.0;
    let mut out: Box<ObstaclePoints> = msgs::zeroed_box();
    let c = ctx(Pose2::new(1.0, 1.0, 0.0), Load::Unloaded);
    ingest().step(&s, &c, &mut out).unwrap();
    // The sensor vouches for nothing beyond its 8 m, so the ray clears 8 m, not 10 m.
    assert_point(out.free[0], 9.0, 1.0);
    // 0.3 m is inside the body box (sensor at the control point): dropped; 5 m is a hit.
    assert_eq!(out.hits.len(), 1);

    let params = LidarParams {
        range_min_m: Some(0.5),
        range_max_m: Some(4.0),
        ..LidarParams::default()
    };
    let stats = LidarIngest::new(params)
        .unwrap()
        .step(&s, &c, &mut out)
        .unwrap();
    assert_eq!(stats.too_short, 1);
    assert_eq!(stats.free, 2);
    assert_eq!(stats.hits, 0);
    assert_point(out.free[1], 5.0, 1.0);
}

/// One beam from a sensor at the control point at `angle`, with `range`, robot somewhere rotated:
/// was it kept as a hit?
fn kept(angle: f32, range: f32, load: Load) -> bool {
    let s = scan(Pose2::default(), angle, 0.0, &[range]);
    let mut out: Box<ObstaclePoints> = msgs::zeroed_box();
    let stats = ingest()
        .step(&s, &ctx(Pose2::new(-4.0, 7.0, 2.5), load), &mut out)
        .unwrap();
    assert_eq!(stats.hits + stats.on_body, 1);
    stats.hits == 1
}

#[test]
fn returns_inside_the_body_box_are_dropped_and_just_outside_kept() {
    // Unloaded box with 0.05 m padding: x in [−0.97, 0.50], |y| ≤ 0.45.
    assert!(
        !kept(PI_F32, 0.96, Load::Unloaded),
        "fork return 0.96 m behind"
    );
    assert!(kept(PI_F32, 0.98, Load::Unloaded));
    assert!(!kept(0.0, 0.49, Load::Unloaded));
    assert!(kept(0.0, 0.51, Load::Unloaded));
    assert!(!kept(FRAC_PI_2_F32, 0.44, Load::Unloaded));
    assert!(kept(FRAC_PI_2_F32, 0.46, Load::Unloaded));
    assert!(kept(-FRAC_PI_2_F32, 0.46, Load::Unloaded));
}

#[test]
fn the_loaded_box_is_longer_and_wider() {
    // Loaded box with padding: x in [−1.15, 0.50], |y| ≤ 0.50.
    assert!(kept(PI_F32, 1.10, Load::Unloaded));
    assert!(!kept(PI_F32, 1.10, Load::Loaded), "the load itself");
    assert!(kept(PI_F32, 1.16, Load::Loaded));
    assert!(!kept(FRAC_PI_2_F32, 0.46, Load::Loaded));
    assert!(kept(FRAC_PI_2_F32, 0.51, Load::Loaded));
    assert_eq!(Load::from(true), Load::Loaded);
}

#[test]
fn a_bad_pose_or_scan_is_refused_and_changes_nothing() {
    let s = scan(Pose2::default(), 0.0, 0.0, &[5.0]);
    let mut out: Box<ObstaclePoints> = msgs::zeroed_box();
    let mut ing = ingest();
    ing.step(&s, &ctx(Pose2::default(), Load::Unloaded), &mut out)
        .unwrap();
    let before = out.clone();

    let bad = Pose2::new(f64::NAN, 0.0, 0.0);
    let err = ing
        .step(&s, &ctx(bad, Load::Unloaded), &mut out)
        .unwrap_err();
    assert!(matches!(err, ScanError::NonFinitePose(_)));

    let mut s2 = s.clone();
    s2.range_min = f32::NAN;
    let err = ing
        .step(&s2, &ctx(Pose2::default(), Load::Unloaded), &mut out)
        .unwrap_err();
    assert!(matches!(err, ScanError::RangeLimits { .. }), "{err}");

    let mut s3 = s.clone();
    s3.angle_increment = f32::INFINITY;
    assert!(matches!(
        ing.step(&s3, &ctx(Pose2::default(), Load::Unloaded), &mut out),
        Err(ScanError::BeamAngles { .. })
    ));
    let mut s4 = s.clone();
    s4.mount.yaw = f64::NAN;
    assert!(matches!(
        ing.step(&s4, &ctx(Pose2::default(), Load::Unloaded), &mut out),
        Err(ScanError::NonFiniteMount(_))
    ));

    assert_eq!(out, before);
    assert_eq!(ing.totals().scans, 1);
    assert_eq!(ing.totals().rejected, 4);
}

#[test]
fn stats_display_names_every_cause() {
    let s = ScanStats {
        beams: 10,
        hits: 5,
        free: 2,
        nan: 1,
        too_short: 1,
        on_body: 1,
        overflow: 0,
    };
    assert_eq!(
        s.to_string(),
        "10 beams: 5 hits, 2 free, dropped 1 NaN, 1 too short, 1 on the body"
    );
}

fn any_range() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => -1.0f32..40.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
    ]
}

proptest! {
    #[test]
    fn every_beam_is_accounted_for_and_no_hit_is_on_the_body(
        ranges in proptest::collection::vec(any_range(), 0..400),
        x in -50.0f64..50.0, y in -50.0f64..50.0, yaw in -4.0f64..4.0,
        mx in -0.5f64..0.5, my in -0.4f64..0.4, myaw in -3.2f64..3.2,
        loaded in any::<bool>(),
    ) {
        let n = ranges.len().max(1) as f32;
        let s = scan(Pose2::new(mx, my, myaw), -PI_F32, 2.0 * PI_F32 / n, &ranges);
        let pose = Pose2::new(x, y, yaw);
        let mut out: Box<ObstaclePoints> = msgs::zeroed_box();
        let params = LidarParams::default();
        let stats = LidarIngest::new(params).unwrap()
            .step(&s, &ctx(pose, Load::from(loaded)), &mut out).unwrap();
        prop_assert_eq!(stats.beams, ranges.len() as u64);
        prop_assert_eq!(stats.beams, stats.hits + stats.free + stats.dropped());
        prop_assert_eq!(out.hits.len() as u64, stats.hits);
        prop_assert_eq!(out.free.len() as u64, stats.free);
        let body = params.footprint(Load::from(loaded));
        let (sin, cos) = yaw.sin_cos();
        for p in out.hits.iter() {
            // Back into the body frame.
            let (dx, dy) = (p.x - x, p.y - y);
            let local = Point2::new(cos * dx + sin * dy, -sin * dx + cos * dy);
            prop_assert!(!body.contains(local, params.padding_m - 1e-9));
        }
        for p in out.free.iter() {
            prop_assert!((p.dist(out.sensor) - params.clear_range_m).abs() < 1e-9);
        }
    }
}
