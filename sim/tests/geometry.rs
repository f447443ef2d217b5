//! Ray casting and footprint intersection against known geometry.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use msgs::{Point2, Pose2};
use sim::geom::{Rect, Segment};
use sim::{Lidar, LidarParams};

fn p(x: f64, y: f64) -> Point2 {
    Point2::new(x, y)
}

fn noiseless(fov_deg: f64, beams: usize) -> Lidar {
    Lidar::new(&LidarParams {
        fov_deg,
        beams,
        noise_std_m: 0.0,
        ..LidarParams::default()
    })
}

#[test]
fn a_wall_at_known_distance_along_known_beams() {
    // Default lidar: 270°, 1081 beams, 0.25° apart, beam 540 straight ahead. A wall along x = 5.
    let mut lidar = noiseless(270.0, 1081);
    let wall = [Segment::new(p(5.0, -100.0), p(5.0, 100.0))];
    let r = lidar.cast(Pose2::new(0.0, 0.0, 0.0), &wall).to_vec();
    assert!((r[540] - 5.0).abs() < 1e-12, "ahead: {}", r[540]);
    // 45° to the left is beam 540 + 180: 5 / cos 45°.
    assert!((r[720] - 5.0 * 2f64.sqrt()).abs() < 1e-9, "{}", r[720]);
    assert!((r[360] - 5.0 * 2f64.sqrt()).abs() < 1e-9, "{}", r[360]);
    // 60° right: beam 540 − 240; 5 / cos 60° = 10.
    assert!((r[300] - 10.0).abs() < 1e-9, "{}", r[300]);
    // Beams at or beyond ±90° never meet it; beyond 75.52° it is farther than 20 m.
    assert!(r[0].is_infinite() && r[180].is_infinite() && r[1080].is_infinite());
    assert!(r[540 + 4 * 76].is_infinite() && r[540 + 4 * 75].is_finite());
    // The sensor turned by +90° sees the wall on its right: beam 540 − 360 = 180.
    let r = lidar.cast(Pose2::new(0.0, 0.0, FRAC_PI_2), &wall).to_vec();
    assert!((r[180] - 5.0).abs() < 1e-9, "{}", r[180]);
    assert!(r[540].is_infinite());
}

#[test]
fn a_rotated_box() {
    // A 1 m square turned 45° at (4, 0): its near corner is at 4 − √2/2 straight ahead.
    let mut lidar = noiseless(270.0, 1081);
    let edges = Rect::new(p(4.0, 0.0), 1.0, 1.0, FRAC_PI_4).edges();
    let r = lidar.cast(Pose2::default(), &edges).to_vec();
    assert!(
        (r[540] - (4.0 - 0.5 * 2f64.sqrt())).abs() < 1e-9,
        "{}",
        r[540]
    );
    // A beam 2° left meets the face from (4 − √2/2, 0) to (4, √2/2): the line x + (−y) … solve:
    // the face is x − y = 4 − √2/2; a ray (t cos a, t sin a) hits at t = (4 − √2/2)/(cos a − sin a).
    let a = 2f64.to_radians();
    let want = (4.0 - 0.5 * 2f64.sqrt()) / (a.cos() - a.sin());
    assert!((r[548] - want).abs() < 1e-9, "{} vs {want}", r[548]);
    // The box subtends about ±10°; beyond, nothing.
    assert!(r[540 + 4 * 11].is_infinite() && r[540 - 4 * 11].is_infinite());
    assert_eq!(
        r.iter().filter(|x| x.is_finite()).count() % 2,
        1,
        "symmetric about the beam ahead"
    );
}

#[test]
fn the_nearest_of_two_hits_and_a_miss() {
    let mut lidar = noiseless(270.0, 1081);
    let segs = [
        Segment::new(p(6.0, -1.0), p(6.0, 1.0)),
        Segment::new(p(3.0, -1.0), p(3.0, 1.0)),
    ];
    let r = lidar.cast(Pose2::default(), &segs).to_vec();
    assert!((r[540] - 3.0).abs() < 1e-12, "{}", r[540]);
    // Straight behind is outside the field of view; 90° left misses both.
    assert!(r[900].is_infinite());
    // From behind both (sensor at x = 8 facing −x) the nearer is the other one.
    let r = lidar.cast(Pose2::new(8.0, 0.0, PI), &segs).to_vec();
    assert!((r[540] - 2.0).abs() < 1e-9, "{}", r[540]);
}

#[test]
fn scans_carry_the_layout_and_infinity_for_no_return() {
    let mut lidar = noiseless(270.0, 1081);
    let mut scan = msgs::zeroed_box::<msgs::LaserScan>();
    // The body at the origin; the sensor 0.40 m ahead of it, so a wall at x = 5 reads 4.6.
    lidar.scan(
        Pose2::default(),
        &[Segment::new(p(5.0, -100.0), p(5.0, 100.0))],
        123,
        &mut scan,
    );
    assert_eq!(scan.ranges.len(), 1081);
    assert!(
        (scan.ranges[540] - 4.6).abs() < 1e-6,
        "{}",
        scan.ranges[540]
    );
    assert_eq!(scan.ranges[0], f32::INFINITY);
    assert_eq!(scan.header.stamp_ns, 123);
    assert_eq!(scan.header.frame, msgs::Frame::Laser);
    assert_eq!(scan.mount, Pose2::new(0.40, 0.0, 0.0));
    assert!((scan.angle_min as f64 + 135f64.to_radians()).abs() < 1e-6);
    assert!((scan.angle_increment as f64 - 0.25f64.to_radians()).abs() < 1e-7);
    assert_eq!(scan.range_max, 20.0);
}

#[test]
fn range_noise_has_the_configured_spread() {
    let mut lidar = Lidar::new(&LidarParams {
        noise_std_m: 0.05,
        ..LidarParams::default()
    });
    let mut scan = msgs::zeroed_box::<msgs::LaserScan>();
    let wall = [
        Segment::new(p(-100.0, 5.0), p(100.0, 5.0)),
        Segment::new(p(-100.0, -5.0), p(100.0, -5.0)),
    ];
    let (mut sum, mut sum2, mut n) = (0.0, 0.0, 0);
    let mut exact = noiseless(270.0, 1081);
    let truth = exact.cast(Pose2::new(0.4, 0.0, 0.0), &wall).to_vec();
    for _ in 0..20 {
        lidar.scan(Pose2::default(), &wall, 0, &mut scan);
        for (m, t) in scan.ranges.iter().zip(&truth) {
            if t.is_finite() {
                let e = *m as f64 - t;
                sum += e;
                sum2 += e * e;
                n += 1;
            }
        }
    }
    let mean = sum / n as f64;
    let std = (sum2 / n as f64 - mean * mean).sqrt();
    assert!(mean.abs() < 0.003, "mean {mean}");
    assert!((std - 0.05).abs() < 0.003, "std {std}");
}

#[test]
fn rectangles_touching_overlapping_separate() {
    let a = Rect::new(p(0.5, 0.5), 1.0, 1.0, 0.0);
    // Sharing the edge x = 1: touching counts as intersecting.
    assert!(a.intersects(&Rect::new(p(1.5, 0.5), 1.0, 1.0, 0.0)));
    // Sharing only the corner (1, 1).
    assert!(a.intersects(&Rect::new(p(1.5, 1.5), 1.0, 1.0, 0.0)));
    // Overlapping by 0.1.
    let b = Rect::new(p(1.4, 0.5), 1.0, 1.0, 0.0);
    assert!(a.intersects(&b) && b.intersects(&a));
    assert_eq!(a.dist_to_rect(&b), 0.0);
    // Separate by 0.01.
    let c = Rect::new(p(1.51, 0.5), 1.0, 1.0, 0.0);
    assert!(!a.intersects(&c));
    assert!((a.dist_to_rect(&c) - 0.01).abs() < 1e-12);
}

#[test]
fn rotated_rectangles_need_all_four_axes() {
    // A diamond (unit square turned 45°, half-diagonal √2/2) right of an axis-aligned unit square:
    // its left corner at x − √2/2 meets the square's right edge x = 0.5 when x ≤ 1.2071.
    let a = Rect::new(p(0.0, 0.0), 1.0, 1.0, 0.0);
    let d = |x: f64| Rect::new(p(x, 0.0), 1.0, 1.0, FRAC_PI_4);
    assert!(a.intersects(&d(1.2)));
    assert!(!a.intersects(&d(1.21)));
    assert!((a.dist_to_rect(&d(1.3)) - (1.3 - 0.5f64.sqrt() - 0.5)).abs() < 1e-12);
    // On the diagonal at (1.1, 1.1) the projections on x and y overlap ([−0.5, 0.5] and
    // [0.393, 1.807]); only the diamond's own axis (1, 1)/√2 separates them: the square's corner
    // projects to 0.707, the diamond's near face to 1.1·√2 − 0.5 = 1.056.
    let diag = Rect::new(p(1.1, 1.1), 1.0, 1.0, FRAC_PI_4);
    assert!(!a.intersects(&diag));
    assert!((a.dist_to_rect(&diag) - (1.1 * 2f64.sqrt() - 0.5 - 0.5f64.sqrt())).abs() < 1e-12);
    // A thin bar (0.2 thick along (1, 1)/√2, 2 m long) across the corner: its near face projects
    // to c·√2 − 0.1 for a centre (c, c); it touches the corner (0.707) when c ≤ 0.5707.
    let bar = |c: f64| Rect::new(p(c, c), 0.2, 2.0, FRAC_PI_4);
    assert!(!a.intersects(&bar(0.58)));
    assert!(a.intersects(&bar(0.56)));
    assert!(bar(0.56).intersects(&a));
}

#[test]
fn footprint_against_wall_segments() {
    // The default footprint (0.45 / 0.92 / 0.80) at the origin against a wall y = 0.4 + gap.
    let fp = Rect::footprint(Pose2::default(), 0.45, 0.92, 0.8);
    let wall = |y: f64| Segment::new(p(-5.0, y), p(5.0, y));
    assert!(fp.intersects_segment(&wall(0.4)), "touching");
    assert!(fp.intersects_segment(&wall(0.3)), "crossing");
    assert!(!fp.intersects_segment(&wall(0.41)));
    assert!((fp.dist_to_segment(&wall(0.5)) - 0.1).abs() < 1e-12);
    // A segment fully inside the footprint intersects it.
    assert!(fp.intersects_segment(&Segment::new(p(-0.1, 0.0), p(0.1, 0.0))));
    // Turned 30°: the front-left corner rises to y = 0.45 sin 30° + 0.4 cos 30° = 0.5714.
    let turned = Rect::footprint(Pose2::new(0.0, 0.0, 30f64.to_radians()), 0.45, 0.92, 0.8);
    let top = 0.45 * 0.5 + 0.4 * 3f64.sqrt() / 2.0;
    assert!(turned.intersects_segment(&wall(top - 1e-6)));
    assert!(!turned.intersects_segment(&wall(top + 1e-6)));
    // A short wall segment beside the corner but not reaching it.
    assert!(!turned.intersects_segment(&Segment::new(p(0.8, 0.5), p(2.0, 0.5))));
}
