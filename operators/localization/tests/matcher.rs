//! The likelihood field against hand values, the matcher recovering a known offset, and the
//! branch and bound equal to the brute force on random poses.

mod common;

use common::{boxed, l_world, map_of, scan};
use localization::map::{Bounds, FREE, OCCUPIED};
use localization::{Matcher, MatcherParams, OccupancyMap, SearchWindow, scan_points};
use msgs::{Point2, Pose2, wrap_angle};
use proptest::prelude::*;

#[test]
fn the_field_is_the_gaussian_of_the_exact_distance() {
    // 5 × 4 cells of 0.1 m; obstacles at (1, 1) and (4, 3).
    let mut m = OccupancyMap::new(5, 4, 0.1, Pose2::new(-1.0, 0.0, 0.0), FREE).unwrap();
    m.set(1, 1, OCCUPIED);
    m.set(4, 3, OCCUPIED);
    // An unknown cell is no obstacle.
    m.set(0, 3, -1);
    let f = localization::LikelihoodField::new(&m, 0.1).unwrap();
    // By hand, in cells: (3, 1) is 2 from (1, 1) and √5 from (4, 3); (0, 3) is √5 and 4;
    // (2, 2) is √2 and √5; (4, 0) is 3 and 3; the obstacles themselves 0.
    for (ix, iy, d) in [
        (3, 1, 0.2),
        (0, 3, 0.05f64.sqrt()),
        (2, 2, 0.02f64.sqrt()),
        (4, 0, 0.3),
        (1, 1, 0.0),
        (4, 3, 0.0),
    ] {
        let got = f.distance_m(ix, iy).unwrap();
        assert!((got - d).abs() < 1e-6, "({ix}, {iy}): {got} vs {d}");
        let l = f.likelihood(ix, iy).unwrap();
        let want = (-d * d / (2.0 * 0.01)).exp();
        assert!(
            (l - want).abs() <= 1.0 / 65535.0,
            "({ix}, {iy}): {l} vs {want}"
        );
    }
    // exp(−2) at 0.2 m = 2σ.
    assert!((f.likelihood(3, 1).unwrap() - (-2.0f64).exp()).abs() < 1e-4);
    // By position (the map's origin applied), and 0 off the map.
    assert_eq!(f.likelihood_at(Point2::new(-0.85, 0.15)), 1.0);
    assert_eq!(f.likelihood_at(Point2::new(-1.01, 0.15)), 0.0);
    assert_eq!(f.distance_m(5, 0), None);
    // No obstacle at all: infinitely far, likelihood 0.
    let empty = OccupancyMap::new(3, 3, 0.1, Pose2::default(), FREE).unwrap();
    let f = localization::LikelihoodField::new(&empty, 0.1).unwrap();
    assert_eq!(f.distance_m(1, 1), Some(f64::INFINITY));
    assert_eq!(f.likelihood(1, 1), Some(0.0));
    assert!(localization::LikelihoodField::new(&empty, 0.0).is_err());
}

fn err(a: Pose2, b: Pose2) -> (f64, f64, f64) {
    (
        (a.x - b.x).abs(),
        (a.y - b.y).abs(),
        wrap_angle(a.yaw - b.yaw).abs(),
    )
}

#[test]
fn a_known_offset_is_recovered_within_one_step() {
    let world = l_world();
    let site = map_of(&world, 0.05);
    let p = MatcherParams::default();
    let m = Matcher::new(&site, p).unwrap();
    let step = p.angular_step_deg.to_radians();
    for truth in [
        Pose2::new(6.0, 0.2, 0.1),
        Pose2::new(9.9, 3.0, 1.4),
        Pose2::new(2.0, -0.4, -0.2),
    ] {
        let s = scan(&world, truth, 1081, 0);
        let mut pts = Vec::new();
        let valid = scan_points(&s, &p, &mut pts);
        assert!(
            valid > 900 && (150..=400).contains(&pts.len()),
            "{valid} {}",
            pts.len()
        );
        // The prediction 0.3 m and 5° off.
        let predicted = Pose2::new(
            truth.x + 0.3 * 0.6,
            truth.y - 0.3 * 0.8,
            truth.yaw + 5f64.to_radians(),
        );
        let r = m.match_scan(&pts, predicted, p.tracking_window()).unwrap();
        let (ex, ey, et) = err(r.pose, truth);
        assert!(
            ex <= 0.05 + 1e-9 && ey <= 0.05 + 1e-9 && et <= step + 1e-9,
            "{truth:?}: {r:?}"
        );
        let (rx, ry, rt) = err(r.refined, truth);
        eprintln!(
            "truth {truth:?}: lattice error ({ex:.4}, {ey:.4}, {et:.5}), refined ({rx:.4}, {ry:.4}, {rt:.5}), evaluations {}",
            r.evaluations
        );
        assert!(
            rx.hypot(ry) <= 0.05 && rt <= step,
            "{truth:?}: refined {:?}",
            r.refined
        );
        assert!(r.quality > 0.95 && r.score > 0.5, "{r:?}");
        // The covariance is a covariance: symmetric, positive diagonal, at least the lattice's.
        let c = r.covariance;
        assert!((0..9).all(|k| (c[k / 3][k % 3] - c[k % 3][k / 3]).abs() < 1e-12));
        assert!(c[0][0] >= 0.05 * 0.05 / 12.0 - 1e-12 && c[2][2] >= step * step / 12.0 - 1e-12);
        // The prediction itself scores worse than the match.
        let (at_pred, q_pred) = m.evaluate(&pts, predicted);
        assert!(
            at_pred < r.score && q_pred < r.quality,
            "{at_pred} {q_pred}"
        );
    }
}

#[test]
fn a_featureless_corridor_is_uncertain_along_itself_only() {
    // Two parallel walls 3 m apart, 60 m long, nothing else within range.
    let p = Point2::new;
    let world = vec![
        (p(-30.0, -1.5), p(30.0, -1.5)),
        (p(-30.0, 1.5), p(30.0, 1.5)),
    ];
    let site = map_of(&world, 0.05);
    let params = MatcherParams::default();
    let m = Matcher::new(&site, params).unwrap();
    let truth = Pose2::new(0.0, 0.3, 0.0);
    let mut pts = Vec::new();
    scan_points(&scan(&world, truth, 1081, 0), &params, &mut pts);
    let r = m
        .match_scan(&pts, Pose2::new(0.2, 0.1, 0.02), params.tracking_window())
        .unwrap();
    // Across the corridor and in heading: found; along it: anywhere, so the tie goes to the
    // prediction (x = 0.2).
    assert!(
        (r.pose.y - 0.3).abs() <= 0.05 + 1e-9 && r.pose.yaw.abs() <= 0.0044,
        "{r:?}"
    );
    assert!((r.pose.x - 0.2).abs() < 1e-9, "{r:?}");
    let (sx, sy) = (r.covariance[0][0].sqrt(), r.covariance[1][1].sqrt());
    assert!(sx > 5.0 * sy && sx > 0.1, "σx {sx} σy {sy}");
}

/// A world of walls and `n` boxes placed by the seed.
fn random_world(seed: u64, n: usize) -> Vec<common::Seg> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut w = boxed(5.0, 3.0, 5.0, 3.0);
    for _ in 0..n {
        let (x, y) = (rng.random_range(0.5..9.5), rng.random_range(0.5..5.5));
        let (hx, hy) = (rng.random_range(0.1..0.5), rng.random_range(0.1..0.5));
        w.extend(boxed(x, y, hx, hy));
    }
    w
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The branch and bound finds exactly what scoring every candidate finds, with less work.
    #[test]
    fn branch_and_bound_equals_brute_force(
        seed in 0u64..1000,
        x in 1.0f64..9.0, y in 1.0f64..5.0, yaw in -3.1f64..3.1,
        ox in -0.3f64..0.3, oy in -0.3f64..0.3, oyaw in -0.08f64..0.08,
        linear in 0.1f64..0.4, angular_deg in 0.0f64..4.0,
    ) {
        let world = random_world(seed, 4);
        let site = map_of(&world, 0.05);
        let params = MatcherParams { beam_step_deg: 1.5, ..MatcherParams::default() };
        let m = Matcher::new(&site, params).unwrap();
        let truth = Pose2::new(x, y, yaw);
        let mut pts = Vec::new();
        scan_points(&scan(&world, truth, 541, 0), &params, &mut pts);
        prop_assume!(pts.len() >= params.min_beams);
        let predicted = Pose2::new(x + ox, y + oy, yaw + oyaw);
        let w = SearchWindow { linear_m: linear, angular_rad: angular_deg.to_radians() };
        let fast = m.match_scan(&pts, predicted, w).unwrap();
        let brute = m.match_brute_force(&pts, predicted, w).unwrap();
        prop_assert_eq!(fast.pose, brute.pose);
        prop_assert_eq!(fast.score, brute.score);
        prop_assert_eq!(fast.quality, brute.quality);
        prop_assert_eq!(fast.refined, brute.refined);
        prop_assert_eq!(fast.covariance, brute.covariance);
        prop_assert!(fast.evaluations <= brute.evaluations * 2, "{} vs {}", fast.evaluations, brute.evaluations);
    }
}

#[test]
fn branch_and_bound_prunes_on_a_real_window() {
    let world = l_world();
    let site = map_of(&world, 0.05);
    let p = MatcherParams::default();
    let m = Matcher::new(&site, p).unwrap();
    let truth = Pose2::new(6.0, 0.2, 0.1);
    let mut pts = Vec::new();
    scan_points(&scan(&world, truth, 1081, 0), &p, &mut pts);
    let predicted = Pose2::new(6.2, 0.0, 0.15);
    let fast = m.match_scan(&pts, predicted, p.tracking_window()).unwrap();
    let brute = m
        .match_brute_force(&pts, predicted, p.tracking_window())
        .unwrap();
    assert_eq!((fast.pose, fast.score), (brute.pose, brute.score));
    // 21 × 21 × 65 candidates for the brute force; the bound opens a small part of them.
    assert_eq!(brute.evaluations, 21 * 21 * 65);
    assert!(
        fast.evaluations * 10 < brute.evaluations,
        "{} vs {}",
        fast.evaluations,
        brute.evaluations
    );
}

#[test]
fn a_map_turned_by_its_origin_matches_the_same() {
    // The L world drawn in a grid turned 30° (origin yaw): the segments are rasterised in the
    // grid's own frame, then the cells are given the turned origin. The matcher must find the
    // same poses in the map frame.
    let world = l_world();
    let origin = Pose2::new(0.0, -9.5, 30f64.to_radians());
    let (s, c) = origin.yaw.sin_cos();
    let to_grid = |p: Point2| {
        let (dx, dy) = (p.x - origin.x, p.y - origin.y);
        Point2::new(c * dx + s * dy, -s * dx + c * dy)
    };
    let in_grid: Vec<_> = world
        .iter()
        .map(|(a, b)| (to_grid(*a), to_grid(*b)))
        .collect();
    let bounds = localization::map::Bounds {
        min: Point2::new(0.0, 0.0),
        max: Point2::new(24.0, 24.0),
    };
    let g = localization::map::rasterize(&in_grid, bounds, 0.05).unwrap();
    assert!(in_grid.iter().all(|(a, b)| {
        [a, b]
            .iter()
            .all(|p| p.x > 0.0 && p.y > 0.0 && p.x < 24.0 && p.y < 24.0)
    }));
    let turned =
        OccupancyMap::from_cells(g.width(), g.height(), 0.05, origin, g.cells().to_vec()).unwrap();
    let p = MatcherParams::default();
    let m = Matcher::new(&turned, p).unwrap();
    let truth = Pose2::new(6.0, 0.2, 0.1);
    let mut pts = Vec::new();
    scan_points(&scan(&world, truth, 1081, 0), &p, &mut pts);
    let r = m
        .match_scan(&pts, Pose2::new(6.15, 0.05, 0.05), p.tracking_window())
        .unwrap();
    let (ex, ey, et) = err(r.refined, truth);
    assert!(ex.hypot(ey) <= 0.05 && et <= 0.005, "{r:?}");
    assert!(r.quality > 0.95, "{r:?}");
}

/// A site map drawn with its cell centres on multiples of the resolution puts a wall at a round
/// coordinate through its cells' centres; drawn from a plain margin it lies on their edges, and
/// the occupied cells sit half a cell to one side of it.
#[test]
fn a_map_centred_on_multiples_draws_a_round_wall_through_its_cells_centres() {
    let wall = [(Point2::new(0.0, 1.0), Point2::new(4.0, 1.0))];
    let centre_y = |b: Bounds| {
        let site = localization::map::rasterize(&wall, b, 0.05).unwrap();
        let rows: Vec<u32> = (0..site.height())
            .filter(|&iy| {
                (0..site.width()).any(|ix| {
                    site.get(ix, iy)
                        .is_some_and(localization::OccupancyMap::is_occupied)
                })
            })
            .collect();
        assert_eq!(rows.len(), 1, "one row: {rows:?}");
        site.origin().y + (f64::from(rows[0]) + 0.5) * 0.05
    };
    let plain = Bounds::around(&wall, 1.0).unwrap();
    assert!(
        (centre_y(plain) - 1.025).abs() < 1e-9,
        "{}",
        centre_y(plain)
    );
    let centred = plain.centred_on_multiples(0.05);
    assert!(
        (centre_y(centred) - 1.0).abs() < 1e-9,
        "{}",
        centre_y(centred)
    );
    assert!(centred.min.x <= plain.min.x && plain.min.x - centred.min.x < 0.075 + 1e-9);
}

/// Between lattice points: from the lattice's best pose, up to half a cell and half an angular
/// step off the truth, the refinement on the interpolated distances lands within 3 mm and 0.02°
/// of it on a map whose walls run through cell centres.
#[test]
fn the_refinement_lands_between_lattice_points_on_the_truth() {
    let world = l_world();
    let bounds = Bounds::around(&world, 1.0)
        .unwrap()
        .centred_on_multiples(0.05);
    let site = localization::map::rasterize(&world, bounds, 0.05).unwrap();
    let p = MatcherParams::default();
    let m = Matcher::new(&site, p).unwrap();
    let mut worst_lattice: f64 = 0.0;
    for truth in [
        Pose2::new(6.013, 0.221, 0.1013),
        Pose2::new(9.987, 3.019, 1.4021),
        Pose2::new(2.018, -0.386, -0.2017),
    ] {
        let s = scan(&world, truth, 1081, 0);
        let mut pts = Vec::new();
        scan_points(&s, &p, &mut pts);
        let predicted = Pose2::new(truth.x + 0.117, truth.y - 0.092, truth.yaw + 0.0313);
        let r = m.match_scan(&pts, predicted, p.tracking_window()).unwrap();
        let (ex, ey, _) = err(r.pose, truth);
        worst_lattice = worst_lattice.max(ex.hypot(ey));
        let (rx, ry, rt) = err(r.refined, truth);
        assert!(
            rx.hypot(ry) <= 0.003 && rt <= 0.02f64.to_radians(),
            "{truth:?}: lattice {:?}, refined {:?}",
            r.pose,
            r.refined
        );
        // Brute force gives the same lattice pose, so the same refinement.
        let b = m
            .match_brute_force(&pts, predicted, p.tracking_window())
            .unwrap();
        assert_eq!(b.refined, r.refined);
    }
    // The lattice alone is off by more than the refinement's bound somewhere.
    assert!(worst_lattice > 0.01, "{worst_lattice}");
}
