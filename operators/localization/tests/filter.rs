//! The filter over a synthetic drive: a simulated lidar (the simulator's ray caster, with its
//! range noise) in a hall with boxes, wheel odometry that drifts (scale errors, a gyro bias,
//! noise), ground truth known. The estimate must stay within 0.05 m and 1° of the truth and never
//! be lost; scans from another world must make it lost within the hold time, and scans from the
//! right world again must bring it back.

mod common;

use common::{Seg, boxed, map_of};
use localization::{
    Correction, FilterParams, Localizer, Matcher, MatcherParams, Reason, State, start_of_mission,
};
use msgs::{Frame, Header, LaserScan, Odometry, Point2, Pose2, Twist2, wrap_angle, zeroed_box};
use rand::RngExt;
use rand::SeedableRng;
use sim::geom::Segment;
use sim::lidar::Lidar;

/// A 16 m × 12 m hall with boxes and pillars along its walls and in its middle.
fn hall() -> Vec<Seg> {
    let mut w = boxed(8.0, 6.0, 8.0, 6.0);
    for (x, y, hx, hy) in [
        (2.0, 1.0, 0.5, 0.4),
        (13.5, 0.8, 0.6, 0.3),
        (15.2, 7.0, 0.4, 1.0),
        (4.0, 11.0, 1.0, 0.4),
        (8.0, 6.0, 0.3, 0.3),
        (0.6, 8.0, 0.3, 0.8),
        (11.0, 10.9, 0.5, 0.5),
    ] {
        w.extend(boxed(x, y, hx, hy));
    }
    w
}

/// Another site: a 30 m × 6 m aisle with its own boxes, to scan where the map is the hall.
fn aisle() -> Vec<Seg> {
    let mut w = boxed(8.0, 6.0, 15.0, 3.0);
    for (x, y) in [(3.0, 3.5), (9.0, 8.4), (14.0, 4.0), (19.0, 8.0)] {
        w.extend(boxed(x, y, 0.4, 0.4));
    }
    w
}

fn segments(w: &[Seg]) -> Vec<Segment> {
    w.iter().map(|(a, b)| Segment::new(*a, *b)).collect()
}

/// The truth drives at 1 m/s round a loop about the hall's middle (radius about 3.2 m, the
/// yaw rate wavering); odometry integrates what the encoders say.
struct Drive {
    truth: Pose2,
    odom: Pose2,
    odom_twist: Twist2,
    t_ns: u64,
    rng: rand_pcg::Pcg64,
}

const DT_NS: u64 = 10_000_000;

impl Drive {
    fn new() -> Self {
        Self {
            truth: Pose2::new(8.0, 2.5, 0.0),
            odom: Pose2::new(0.0, 0.0, 0.0),
            odom_twist: Twist2::default(),
            t_ns: 0,
            rng: rand_pcg::Pcg64::seed_from_u64(5),
        }
    }

    fn step(&mut self) {
        let t = self.t_ns as f64 * 1e-9;
        let dt = DT_NS as f64 * 1e-9;
        let v = 1.0;
        let w = 0.3 + 0.08 * (0.6 * t).sin();
        let arc = |p: Pose2, v: f64, w: f64| {
            let mid = p.yaw + 0.5 * w * dt;
            Pose2::new(
                p.x + v * dt * mid.cos(),
                p.y + v * dt * mid.sin(),
                wrap_angle(p.yaw + w * dt),
            )
        };
        self.truth = arc(self.truth, v, w);
        // The encoders: 3 % long, the yaw rate 2 % short with a 0.01 rad/s bias, and noise.
        let vo = v * 1.03 + 0.02 * self.rng.random_range(-1.0..1.0);
        let wo = w * 0.98 + 0.03 + 0.02 * self.rng.random_range(-1.0..1.0);
        self.odom = arc(self.odom, vo, wo);
        self.odom_twist = Twist2 { v: vo, omega: wo };
        self.t_ns += DT_NS;
    }

    fn odometry(&self) -> Odometry {
        Odometry {
            header: Header::new(self.t_ns, 0, Frame::Odom),
            pose: self.odom,
            twist: self.odom_twist,
        }
    }
}

fn lidar() -> Lidar {
    Lidar::new(&sim::params::LidarParams::default())
}

fn localizer(world: &[Seg], initial: Pose2) -> Localizer {
    let site = map_of(world, 0.05);
    let matcher = Matcher::new(&site, MatcherParams::default()).unwrap();
    let filter = FilterParams {
        initial_pose: Some([initial.x, initial.y, initial.yaw]),
        ..FilterParams::default()
    };
    Localizer::new(matcher, filter).unwrap()
}

/// Errors of `est` from `truth`: metres, degrees.
fn err(est: Pose2, truth: Pose2) -> (f64, f64) {
    (
        est.position().dist(truth.position()),
        wrap_angle(est.yaw - truth.yaw).abs().to_degrees(),
    )
}

#[test]
fn a_drive_with_drifting_odometry_stays_within_5_cm_and_1_degree() {
    let world = hall();
    let segs = segments(&world);
    let mut drive = Drive::new();
    let start = drive.truth;
    let mut loc = localizer(
        &world,
        Pose2::new(start.x + 0.2, start.y - 0.15, start.yaw + 0.05),
    );
    let mut lidar = lidar();
    let mut scan: Box<LaserScan> = zeroed_box();
    let (mut max_m, mut max_deg, mut sum2, mut n) = (0.0f64, 0.0f64, 0.0, 0);
    let (mut max_pose_m, mut max_odom_m) = (0.0f64, 0.0f64);
    let mut qualities = Vec::new();
    for k in 0..2000 {
        drive.step();
        if k % 5 != 4 {
            continue;
        }
        // Every 50 ms: the odometry, the pose it gives, then a scan (the in-process order).
        assert!(loc.on_odometry(&drive.odometry()));
        if let Some(p) = loc.pose() {
            assert_eq!(p.header.stamp_ns, drive.t_ns);
            assert_eq!(p.header.frame, Frame::Map);
            max_pose_m = max_pose_m.max(err(p.pose, drive.truth).0);
        } else {
            assert_eq!(k, 4, "no pose while tracking at step {k}");
        }
        lidar.scan(drive.truth, &segs, drive.t_ns, &mut scan);
        let out = loc.on_scan(&scan);
        assert_eq!(
            out.state,
            State::Tracking,
            "step {k}: {out:?} {:?}",
            loc.status()
        );
        assert!(
            matches!(out.correction, Correction::Corrected | Correction::Reset),
            "step {k}: {out:?} truth {:?} {:?}",
            drive.truth,
            loc.status()
        );
        if let Some(m) = out.matched {
            qualities.push(m.quality);
        }
        let (e_m, e_deg) = err(loc.estimate().unwrap(), drive.truth);
        max_m = max_m.max(e_m);
        max_deg = max_deg.max(e_deg);
        sum2 += e_m * e_m;
        n += 1;
        // What odometry alone would say (its frame started at the truth's start).
        let dead = start.compose(drive.odom);
        max_odom_m = max_odom_m.max(err(dead, drive.truth).0);
    }
    let rms = (sum2 / f64::from(n)).sqrt();
    let q_min = qualities.iter().copied().fold(1.0, f64::min);
    eprintln!(
        "{n} scans: max error {max_m:.4} m, {max_deg:.3}°, rms {rms:.4} m; published pose max {max_pose_m:.4} m; odometry alone drifted {max_odom_m:.2} m; least quality {q_min:.3}"
    );
    assert!(max_m <= 0.05 && max_deg <= 1.0, "{max_m} m, {max_deg}°");
    assert!(max_pose_m <= 0.05, "{max_pose_m}");
    // The test means something: odometry alone is far off by the end.
    assert!(max_odom_m > 0.5, "{max_odom_m}");
    assert_eq!(loc.status().counts.lost, 0);
}

#[test]
fn scans_of_another_world_are_lost_within_the_hold_time_and_found_again() {
    let world = hall();
    let (good, wrong) = (segments(&world), segments(&aisle()));
    let mut drive = Drive::new();
    let start = drive.truth;
    let mut loc = localizer(&world, start);
    let hold_s = loc.params().lost_hold_s;
    let mut lidar = lidar();
    let mut scan: Box<LaserScan> = zeroed_box();
    let (switch_ns, back_ns) = (6_000_000_000u64, 10_000_000_000u64);
    let (mut lost_at, mut found_at) = (None, None);
    let mut wrong_quality = 0.0f64;
    for k in 0..1600 {
        drive.step();
        if k % 5 != 4 {
            continue;
        }
        let t = drive.t_ns;
        loc.on_odometry(&drive.odometry());
        let published = loc.pose().is_some();
        let segs = if (switch_ns..back_ns).contains(&t) {
            &wrong
        } else {
            &good
        };
        lidar.scan(drive.truth, segs, t, &mut scan);
        let out = loc.on_scan(&scan);
        if (switch_ns..back_ns).contains(&t)
            && let Some(m) = out.matched
        {
            wrong_quality = wrong_quality.max(m.quality);
        }
        match out.state {
            State::Lost if lost_at.is_none() => {
                lost_at = Some(t);
                let st = loc.status();
                assert!(
                    matches!(
                        st.reason,
                        Some(Reason::LowQuality { .. } | Reason::Jump { .. })
                    ),
                    "{st:?}"
                );
                // The status says for how long: the hold time at least, from the switch on.
                let hold = FilterParams::default().lost_hold_s;
                assert!(
                    st.poor_for_s >= hold - 1e-9 && st.poor_for_s <= (t - switch_ns) as f64 * 1e-9,
                    "{st:?}"
                );
            }
            State::Tracking if lost_at.is_some() && found_at.is_none() => {
                found_at = Some(t);
                assert_eq!(loc.status().poor_for_s, 0.0);
            }
            _ => {}
        }
        if t < switch_ns {
            assert_eq!(out.state, State::Tracking, "lost on the good part at {t}");
        }
        // Nothing is published from the moment the state is lost until it is found.
        if lost_at.is_some_and(|l| t > l) && found_at.is_none() {
            assert!(!published, "a pose while lost at {t}");
            assert!(loc.pose().is_none());
        }
    }
    let lost_at = lost_at.expect("never lost on another world's scans");
    let found_at = found_at.expect("never found again");
    let delay_s = (lost_at - switch_ns) as f64 * 1e-9;
    let regain_s = (found_at - back_ns) as f64 * 1e-9;
    eprintln!(
        "lost {delay_s:.2} s after the switch (hold {hold_s} s), best quality on the wrong world {wrong_quality:.3}; found {regain_s:.2} s after the scans came back"
    );
    assert!(delay_s <= hold_s + 0.051, "{delay_s}");
    assert!(
        delay_s >= hold_s - 0.051,
        "{delay_s}: lost before the hold time"
    );
    // Five good wide matches (the fifth at 0.20 s), and then the estimate is right again.
    assert!(regain_s <= 0.3, "{regain_s}");
    let (e_m, e_deg) = err(loc.estimate().unwrap(), drive.truth);
    assert!(e_m <= 0.05 && e_deg <= 1.0, "{e_m} {e_deg}");
    assert_eq!(loc.status().counts.lost, 1);
}

#[test]
fn no_scans_for_the_timeout_is_lost_and_no_pose_is_given() {
    let world = hall();
    let segs = segments(&world);
    let mut drive = Drive::new();
    let mut loc = localizer(&world, drive.truth);
    let mut lidar = lidar();
    let mut scan: Box<LaserScan> = zeroed_box();
    for k in 0..400 {
        drive.step();
        if k % 5 != 4 {
            continue;
        }
        loc.on_odometry(&drive.odometry());
        // Scans only in the first second.
        if drive.t_ns <= 1_000_000_000 {
            lidar.scan(drive.truth, &segs, drive.t_ns, &mut scan);
            loc.on_scan(&scan);
        }
        let age = drive.t_ns.saturating_sub(1_000_000_000) as f64 * 1e-9;
        if age < 1.0 - 1e-9 {
            assert_eq!(loc.state(), State::Tracking, "{age}");
            assert!(loc.pose().is_some());
        } else {
            assert_eq!(loc.state(), State::Lost, "{age}");
            assert!(matches!(loc.status().reason, Some(Reason::NoScans { .. })));
            assert!(loc.pose().is_none());
        }
    }
}

#[test]
fn a_missions_start_is_the_initial_pose_without_a_parameter() {
    let world = hall();
    let site = map_of(&world, 0.05);
    let mut loc = Localizer::new(
        Matcher::new(&site, MatcherParams::default()).unwrap(),
        FilterParams::default(),
    )
    .unwrap();
    assert_eq!(loc.status().reason, Some(Reason::NoInitialPose));
    let mut m: Box<msgs::Mission> = zeroed_box();
    m.corridor.centre.push(Point2::new(8.0, 2.5)).unwrap();
    m.corridor.centre.push(Point2::new(8.0, 2.5)).unwrap();
    m.corridor.centre.push(Point2::new(8.0, 9.5)).unwrap();
    let s = start_of_mission(&m).unwrap();
    assert_eq!((s.x, s.y), (8.0, 2.5));
    assert!((s.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    m.direction = msgs::Direction::Reverse;
    assert!((start_of_mission(&m).unwrap().yaw + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    m.direction = msgs::Direction::Forward;
    loc.on_mission(&m);
    assert_eq!(loc.estimate(), Some(s));
    assert_eq!(loc.status().reason, Some(Reason::AwaitingScan));
    // A later mission changes nothing.
    let mut other = m.clone();
    other.corridor.centre.clear();
    other.corridor.centre.push(Point2::new(1.0, 1.0)).unwrap();
    other.corridor.centre.push(Point2::new(2.0, 1.0)).unwrap();
    loc.on_mission(&other);
    assert_eq!(loc.estimate(), Some(s));
    // The truth is 0.4 m and 10° from the mission's start (facing +y): the wide first search
    // finds it.
    let truth = Pose2::new(8.3, 2.8, s.yaw - 0.17);
    let odom = Odometry {
        header: Header::new(0, 0, Frame::Odom),
        ..Default::default()
    };
    loc.on_odometry(&odom);
    let mut scan: Box<LaserScan> = zeroed_box();
    lidar().scan(truth, &segments(&world), 0, &mut scan);
    let out = loc.on_scan(&scan);
    assert_eq!(out.correction, Correction::Reset);
    assert_eq!(out.state, State::Tracking);
    let (e_m, e_deg) = err(loc.estimate().unwrap(), truth);
    assert!(e_m <= 0.05 && e_deg <= 1.0, "{e_m} {e_deg}");
}
