//! The planner with the forklift's real footprint: the body test along a path (hand-computed
//! clearances), and the search over poses where the cell path cannot be followed.

mod common;

use common::*;
use forklift::Footprint;
use msgs::cost::Inflation;
use msgs::{
    Corridor, CostGrid, FixedVec, Frame, Header, Mission, NavState, Odometry, Path, PlanStatus,
    Point2, Pose2, Twist2, zeroed_box,
};
use planner::pose::FootprintCheck;
use planner::{Known, LocalPlanner, Planner, PlannerParams, ReplanPolicy};

/// A 10 m window from (0, −1.7) at 0.05 m: cell edges fall on multiples of 0.05 m in y, so a
/// wall "beyond |y| = w/2" has its nearest lethal cell's edge exactly at w/2.
fn window(law: &Inflation, lethal: impl Fn(Point2) -> bool) -> Box<CostGrid> {
    inflated(200, 68, RES, Point2::new(0.0, -1.7), law, lethal)
}

fn unloaded() -> FootprintCheck {
    FootprintCheck::new(&Footprint::UNLOADED, &Inflation::paper(0.40))
}

/// A straight path along `heading` through (5, 0), 0.05 m between points.
fn line(heading: f64) -> Vec<Point2> {
    (-40..=40)
        .map(|i| {
            let s = f64::from(i) * 0.05;
            Point2::new(5.0 + s * heading.cos(), s * heading.sin())
        })
        .collect()
}

#[test]
fn the_body_fits_where_its_enlarged_half_width_and_the_slack_do() {
    let law = Inflation::paper(0.40);
    let check = unloaded();
    // Enlarged half width 0.4 · 1.04 = 0.416 m, plus 0.02 m of slack: 0.436 m a side.
    assert!((check.half_width_m - 0.416).abs() < 1e-12);
    for (width, fits) in [(0.9, true), (0.8, false)] {
        let g = window(&law, |p| p.y.abs() > 0.5 * width);
        assert_eq!(
            check.first_misfit(&g, &line(0.0), 2).is_none(),
            fits,
            "{width} m wide"
        );
    }
    // Loaded: 0.45 · 1.04 + 0.02 = 0.488 m a side.
    let loaded = FootprintCheck::new(&Footprint::LOADED, &Inflation::paper(0.45));
    for (width, fits) in [(1.0, true), (0.9, false)] {
        let g = window(&Inflation::paper(0.45), |p| p.y.abs() > 0.5 * width);
        assert_eq!(
            loaded.first_misfit(&g, &line(0.0), 2).is_none(),
            fits,
            "loaded, {width} m wide"
        );
    }
}

#[test]
fn a_body_at_an_angle_to_a_gap_meets_its_walls_at_its_ends() {
    // A 1.2 m gap (walls at |y| = 0.6), crossed by a straight line at heading θ through its
    // middle. Across the tilted line, the wall is (0.6 − ξ·sin θ)/cos θ from the point ξ along
    // it: least at the tail (ξ = −0.957, right) and at the nose (ξ = 0.468, left). At 0.1 rad:
    // (0.6 − 0.957·sin 0.1)/cos 0.1 = 0.507 m ≥ 0.436, it fits; at 0.2 rad 0.418 m, it does
    // not — though the control point's own clearance, 0.6·cos θ = 0.588 m, is the same as a
    // straight pass's within 1 cm.
    let g = window(&Inflation::paper(0.40), |p| {
        p.y.abs() > 0.6 && (4.0..=6.0).contains(&p.x)
    });
    let check = unloaded();
    let tail = |th: f64| (0.6 - 0.957 * th.sin()) / th.cos();
    assert!(tail(0.1) > 0.436 && tail(0.2) < 0.436);
    assert!(check.first_misfit(&g, &line(0.1), 2).is_none());
    let at = check
        .first_misfit(&g, &line(0.2), 2)
        .expect("0.2 rad does not fit");
    // It fails where the body is in the gap, not before.
    let p = line(0.2)[at];
    assert!(p.x > 3.0 && p.x < 7.0, "{p:?}");
}

fn mission() -> Mission {
    let mut m: Box<Mission> = zeroed_box();
    m.id = 1;
    m.corridor = Corridor {
        centre: FixedVec::from_slice(&[Point2::new(0.0, 0.0), Point2::new(30.0, 0.0)]).unwrap(),
        width_m: 3.0,
    };
    m.goal = Point2::new(25.0, 0.0);
    m.cruise_mps = 1.0;
    *m
}

/// The forklift at (3.5, 0) heading +x on the corridor of [`mission`], in Avoid on `g`: the
/// local planner and the path it sends.
fn avoid_from_3_5(g: &CostGrid) -> (LocalPlanner, Box<Path>) {
    let m = mission();
    let at = Odometry {
        header: Header::new(0, 0, Frame::Map),
        pose: Pose2::new(3.5, 0.0, 0.0),
        twist: Twist2::default(),
    };
    let mut p = LocalPlanner::new(
        Planner::new(PlannerParams::default()).unwrap(),
        ReplanPolicy::default(),
    );
    let mut out: Box<Path> = zeroed_box();
    let known = Known {
        grid: Some(g),
        pose: Some(&at),
        mission: Some(&m),
    };
    p.on_state(NavState::Avoid, &known, &mut out);
    (p, out)
}

/// The corridor |y| ≤ 1.5 with a box on the right, x 5–5.8 m, up to y = 0.25: a 1.25 m gap on
/// the left (0.225 m a side for the unloaded forklift).
fn gap_grid() -> Box<CostGrid> {
    window(&Inflation::paper(0.40), |p| {
        p.y.abs() > 1.5 || ((5.0..=5.8).contains(&p.x) && p.y <= 0.25)
    })
}

#[test]
fn where_the_cell_path_swings_the_tail_into_the_wall_the_path_is_searched_over_poses() {
    let g = gap_grid();
    let check = unloaded();
    // The cell search alone: through the gap, but it climbs in and drops out of it at 45°,
    // which the body cannot follow.
    let mut cells = Planner::new(PlannerParams::default()).unwrap();
    let plain = cells
        .plan(
            &g,
            &planner::PlanRequest {
                start: Point2::new(4.0, 0.0),
                goal: Point2::new(7.5, 0.0),
                direction: Point2::new(1.0, 0.0),
                lead_in_from: Some(Point2::new(3.5, 0.0)),
            },
        )
        .unwrap();
    assert_eq!(plain.status, PlanStatus::Found);
    assert!(check.first_misfit(&g, &plain.path, 2).is_some());

    let (mut p, out) = avoid_from_3_5(&g);
    assert_eq!(out.status, PlanStatus::Found);
    assert_eq!(p.pose_paths(), 1);
    let pts = &out.points[..];
    // From the forklift, along its heading: the chord of the first 0.05 m of an arc of
    // curvature at most 1/m is at most 0.025 rad off it.
    assert!(pts[0].dist(Point2::new(3.5, 0.0)) < 1e-9);
    let lead = pts[1];
    assert!(lead.dist(pts[0]) < 0.051);
    assert!((lead.y - pts[0].y).atan2(lead.x - pts[0].x).abs() <= 0.026);
    // To the waypoint 4 m ahead, through the gap, and the body fits all along.
    assert!(
        out.target.dist(Point2::new(7.5, 0.0)) <= 0.25,
        "{:?}",
        out.target
    );
    assert!(
        pts.iter()
            .filter(|q| (5.0..=5.8).contains(&q.x))
            .all(|q| q.y > 0.25 + 0.4 && q.y < 1.5 - 0.4)
    );
    assert_eq!(check.first_misfit(&g, pts, 2), None);
    // Held while good, like a cell path: the same path again.
    let (m, at) = (mission(), avoid_from_3_5(&g).1);
    let start = Odometry {
        header: Header::new(0, 0, Frame::Map),
        pose: Pose2::new(3.5, 0.0, 0.0),
        twist: Twist2::default(),
    };
    let known = Known {
        grid: Some(&g),
        pose: Some(&start),
        mission: Some(&m),
    };
    assert_eq!(
        at.points[..],
        out.points[..],
        "the same plan from a fresh planner"
    );
    let mut again: Box<Path> = zeroed_box();
    p.on_state(NavState::Avoid, &known, &mut again);
    assert!(p.holds());
    assert_eq!(again.points[..], out.points[..]);
    assert_eq!(p.pose_paths(), 1);
}

#[test]
fn a_closed_gap_stays_closed() {
    // The box reaches to 0.9 m: a 0.6 m gap, narrower than the forklift. Neither search goes
    // through; the path stops short of the box, or there is none.
    let g = window(&Inflation::paper(0.40), |p| {
        p.y.abs() > 1.5 || ((5.0..=5.8).contains(&p.x) && p.y <= 0.9)
    });
    let (_, out) = avoid_from_3_5(&g);
    assert_ne!(out.status, PlanStatus::Found);
    assert!(
        out.points.iter().all(|q| q.x < 5.0),
        "{:?}",
        out.points.last()
    );
}

/// A gate across the corridor at x 5–5.8 m with a 1.2 m gap round the centre line (0.2 m a
/// side for the unloaded forklift).
fn gate_grid() -> Box<CostGrid> {
    window(&Inflation::paper(0.40), |p| {
        p.y.abs() > 1.5 || ((5.0..=5.8).contains(&p.x) && p.y.abs() > 0.6)
    })
}

fn gate_request(start: Pose2, turn_in_place: bool) -> planner::pose::PoseRequest {
    planner::pose::PoseRequest {
        start,
        goal: Point2::new(7.5, 0.0),
        direction: Point2::new(1.0, 0.0),
        goal_tolerance_m: 0.25,
        rule: planner::Traversability {
            threshold: msgs::cost::INSCRIBED - 1,
            allow_unknown: false,
        },
        neutral_cost: PlannerParams::default().neutral_cost,
        max_expansions: planner::replan::POSE_EXPANSIONS,
        turn_in_place,
    }
}

#[test]
fn a_gap_met_at_an_angle_is_entered_after_a_turn_in_place_and_only_from_standing() {
    // Standing at (4, 0) turned 0.6 rad to the left, the nose 0.47 m ahead: 0.53 m of travel
    // before it reaches the gate. In the gap the covering discs (0.433 m + 0.05 m) leave the
    // control point 0.6 − 0.483 = 0.117 m either side of the centre and about 0.1 rad of
    // heading; an arc of the search's 1/m takes 0.6 m to come round from 0.6 rad and ends
    // (1 − cos 0.6) = 0.175 m to the left. No forward path gets in: only a turn first does.
    let g = gate_grid();
    let check = unloaded();
    let start = Pose2::new(4.0, 0.0, 0.6);
    let mut search = planner::pose::PoseSearch::default();
    let mut out = planner::PlanResult::default();
    assert!(!search.search(&g, &check, &gate_request(start, false), &mut out));

    assert!(search.search(&g, &check, &gate_request(start, true), &mut out));
    let turn = out
        .turn_first
        .expect("the path starts with a turn in place");
    // Whole heading bins of 7.5° to the right of 0.6 rad.
    let bins = (0.6 - turn) / (std::f64::consts::TAU / 48.0);
    assert!(
        bins >= 0.999 && (bins - bins.round()).abs() < 1e-9,
        "{turn}"
    );
    // The turn itself leaves the body clear at every heading on the way.
    for k in 0..=60 {
        let yaw = 0.6 + (turn - 0.6) * f64::from(k) / 60.0;
        assert!(check.fits(&g, 4.0, 0.0, yaw), "at {yaw} rad");
    }
    // Then the path leaves along the turned heading, through the gap, the body fitting it.
    let pts = &out.path;
    assert!(pts[0].dist(Point2::new(4.0, 0.0)) < 1e-9);
    let lead = (pts[1].y - pts[0].y).atan2(pts[1].x - pts[0].x);
    assert!((lead - turn).abs() <= 0.026, "{lead} vs {turn}");
    assert!(
        pts.iter()
            .filter(|q| (5.0..=5.8).contains(&q.x))
            .all(|q| q.y.abs() < 0.6 - 0.416)
    );
    assert!(out.target.dist(Point2::new(7.5, 0.0)) <= 0.25);

    // Where an arc fits (no gate), the search arcs: no turn, though it may.
    let open = window(&Inflation::paper(0.40), |p| p.y.abs() > 1.5);
    assert!(search.search(&open, &check, &gate_request(start, true), &mut out));
    assert_eq!(out.turn_first, None);
}

#[test]
fn the_local_planner_asks_for_the_turn_only_of_a_standing_forklift() {
    let g = gate_grid();
    let m = mission();
    let plan = |v: f64| {
        let at = Odometry {
            header: Header::new(0, 0, Frame::Map),
            pose: Pose2::new(4.0, 0.0, 0.6),
            twist: Twist2 { v, omega: 0.0 },
        };
        let mut p = LocalPlanner::new(
            Planner::new(PlannerParams::default()).unwrap(),
            ReplanPolicy::default(),
        );
        let mut out: Box<Path> = zeroed_box();
        let known = Known {
            grid: Some(&g),
            pose: Some(&at),
            mission: Some(&m),
        };
        p.on_state(NavState::Stop, &known, &mut out);
        out
    };
    let standing = plan(0.0);
    assert_eq!(standing.status, PlanStatus::Found);
    assert!(standing.turn_first);
    // The search's turn (whole heading bins to the right), and the path leaves along it.
    let bins = (0.6 - standing.turn_yaw_rad) / (std::f64::consts::TAU / 48.0);
    assert!(
        bins >= 0.999 && (bins - bins.round()).abs() < 1e-9,
        "{bins}"
    );
    let (a, b) = (standing.points[0], standing.points[1]);
    assert!(a.dist(Point2::new(4.0, 0.0)) < 1e-9);
    assert!(((b.y - a.y).atan2(b.x - a.x) - standing.turn_yaw_rad).abs() < 0.03);
    let moving = plan(0.3);
    assert!(!moving.turn_first);
    assert_eq!(moving.turn_yaw_rad, 0.0);
}

/// The body test's shortcut (a clear rectangle read off the costs) answers what its probes do:
/// random boxes in the 10 m window, random poses and headings, both load laws, against the
/// probes alone (`forklift::side_clearance` through the free-space walk). Many poses fit and
/// many do not, so both answers are checked.
#[test]
fn the_body_tests_shortcut_answers_what_its_probes_do() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(21);
    let (mut fits, mut misfits) = (0, 0);
    for round in 0..12 {
        let law = if round % 2 == 0 {
            Inflation::paper(0.40)
        } else {
            Inflation::paper(0.45)
        };
        let footprint = if round % 2 == 0 {
            Footprint::UNLOADED
        } else {
            Footprint::LOADED
        };
        let check = FootprintCheck::new(&footprint, &law);
        let boxes: Vec<(f64, f64, f64, f64)> = (0..rng.random_range(1..6))
            .map(|_| {
                let (x, y) = (rng.random_range(0.0..10.0), rng.random_range(-1.7..1.7));
                (
                    x,
                    y,
                    x + rng.random_range(0.05..1.0),
                    y + rng.random_range(0.05..1.0),
                )
            })
            .collect();
        let g = window(&law, |p| {
            p.y.abs() > 1.5
                || boxes
                    .iter()
                    .any(|b| p.x >= b.0 && p.x <= b.2 && p.y >= b.1 && p.y <= b.3)
        });
        let need = check.half_width_m + planner::pose::BODY_SLACK_M;
        for _ in 0..300 {
            let at = Point2::new(rng.random_range(-0.5..10.5), rng.random_range(-1.9..1.9));
            let a: f64 = rng.random_range(-0.6..0.6);
            let t = Point2::new(a.cos(), a.sin());
            let probed = forklift::side_clearance(
                |f, d, m, stop| forklift::free_distance_within(&g, f, d, m, stop),
                at,
                t,
                check.lead_m,
                check.trail_m,
                g.resolution_m,
                need + g.resolution_m,
            )
            .holds(need);
            assert_eq!(
                check.body_fits(&g, at, t),
                probed,
                "round {round}: {at:?} along {t:?}"
            );
            if probed {
                fits += 1;
            } else {
                misfits += 1;
            }
        }
    }
    assert!(fits > 300 && misfits > 300, "{fits} fit, {misfits} do not");
}
