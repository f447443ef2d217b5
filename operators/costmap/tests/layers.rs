//! Behaviour of the costmap through its public API: eq. (1) on a real grid, clearing, the corridor
//! layer, rolling, the load switch, bad input.

use costmap::{Costmap, CostmapParams, InputError, UpdateInput, distance_to_centre_line};
use forklift::free_distance;
use msgs::cost::Inflation;
use msgs::{Corridor, FixedVec, Header, Point2, Pose2, cost};

const RES: f64 = 0.05;

fn map() -> Costmap {
    Costmap::new(CostmapParams::default()).unwrap()
}

fn scan<'a>(robot: Point2, hits: &'a [Point2], free: &'a [Point2]) -> UpdateInput<'a> {
    UpdateInput {
        header: Header::default(),
        robot: Pose2::new(robot.x, robot.y, 0.0),
        sensor: robot,
        hits,
        free,
        corridor: None,
        loaded: false,
    }
}

fn corridor(pts: &[(f64, f64)], width_m: f64) -> Corridor {
    let v: Vec<Point2> = pts.iter().map(|&(x, y)| Point2::new(x, y)).collect();
    Corridor {
        centre: FixedVec::from_slice(&v).unwrap(),
        width_m,
    }
}

fn cost_at(m: &Costmap, x: f64, y: f64) -> u8 {
    m.grid().cost_at(Point2::new(x, y)).unwrap()
}

fn count(m: &Costmap, c: u8) -> usize {
    m.grid().cells.iter().filter(|&&v| v == c).count()
}

/// One obstacle cell at (1.025, 0.025) (the centre of cell (120, 100) of the window centred on the
/// origin): the costs at known distances are eq. (1) by hand, r = 0.40 m, factor 1.
#[test]
fn one_obstacle_inflates_as_eq1() {
    let mut m = map();
    let o = Point2::new(0.0, 0.0);
    let hit = [Point2::new(1.025, 0.025)];
    let stats = m.update(&scan(o, &hit, &[])).unwrap();
    assert_eq!(stats.hits_marked, 1);
    let g = m.grid();
    assert_eq!((g.width, g.height), (200, 200));
    assert!((g.origin.x + 5.0).abs() < 1e-12 && (g.origin.y + 5.0).abs() < 1e-12);
    assert_eq!(g.cell_of(hit[0]), Some((120, 100)));
    let c = |ix: u32, iy: u32| g.cost(ix, iy).unwrap();
    assert_eq!(c(120, 100), cost::LETHAL);
    assert_eq!(count(&m, cost::LETHAL), 1);
    // d = 0.05 … 0.40 m: inscribed.
    assert_eq!(c(119, 100), cost::INSCRIBED);
    assert_eq!(c(112, 100), cost::INSCRIBED);
    // d = 0.45 m: ⌊254·e^−0.05⌋ = 241.
    assert_eq!(c(111, 100), 241);
    // d = 0.90 m (d − r = 0.5): ⌊254·e^−0.5⌋ = 154, along x, along y, behind.
    assert_eq!(c(102, 100), 154);
    assert_eq!(c(120, 118), 154);
    assert_eq!(c(138, 100), 154);
    // d = 1.40 m (d − r = 1): 93.
    assert_eq!(c(92, 100), 93);
    // Diagonal (12, 16) cells = 1.0 m: ⌊254·e^−0.6⌋ = 139.
    assert_eq!(c(132, 116), 139);
    // 117 cells = 5.85 m: ⌊254·e^−5.45⌋ = 1; 120 cells = 6.0 m: ⌊254·e^−5.6⌋ = 0.
    assert_eq!(c(3, 100), 1);
    assert_eq!(c(0, 100), 0);
    // And everywhere: eq. (1) of the distance between cell centres, √(Δx² + Δy²) cells (computed
    // from the cell indices: through world coordinates 8 cells would be 0.40000000000000036 m).
    for iy in 0..200u32 {
        for ix in 0..200u32 {
            let (dx, dy) = (ix.abs_diff(120), iy.abs_diff(100));
            let d = f64::from(dx * dx + dy * dy).sqrt() * RES;
            assert_eq!(c(ix, iy), Inflation::paper(0.40).cost_at(d), "({ix}, {iy})");
            let dm = m.distance_m(ix, iy).unwrap();
            assert!(
                (dm - d).abs() < 1e-9,
                "distance at ({ix}, {iy}): {dm} vs {d}"
            );
        }
    }
    // The grid says which law it was inflated by: the unloaded radius, half the 0.80 m width.
    assert_eq!(m.grid().inflation, Inflation::paper(0.40));
    // Inscribed cells: the lattice points within 8 cells, but the centre (197 − 1).
    assert_eq!(count(&m, cost::INSCRIBED), 196);
    assert_eq!(m.distance_at_m(Point2::new(1.025, 1.025)), Some(1.0));
    assert_eq!(m.distance_m(200, 0), None);
}

#[test]
fn an_empty_window_costs_nothing() {
    let mut m = map();
    let stats = m.update(&scan(Point2::new(3.0, -2.0), &[], &[])).unwrap();
    assert!(m.grid().cells.iter().all(|&c| c == cost::FREE));
    assert_eq!(m.distance_m(10, 10), Some(f64::INFINITY));
    assert_eq!(stats.shift_cells, (60, -40));
}

/// An obstacle seen at x = 2.025, then it moves to y = 1.025 and the beam through its old place
/// reaches a wall at x = 3.525: the old cell is cleared, the new ones are lethal.
#[test]
fn a_moved_obstacle_is_cleared_along_the_beam() {
    let mut m = map();
    let o = Point2::new(0.0, 0.0);
    let old = Point2::new(2.025, 0.025);
    m.update(&scan(o, &[old], &[])).unwrap();
    assert_eq!(cost_at(&m, old.x, old.y), cost::LETHAL);

    let new = Point2::new(2.025, 1.025);
    let wall = Point2::new(3.525, 0.025);
    m.update(&scan(o, &[new, wall], &[])).unwrap();
    assert_eq!(cost_at(&m, new.x, new.y), cost::LETHAL);
    assert_eq!(cost_at(&m, wall.x, wall.y), cost::LETHAL);
    assert_eq!(count(&m, cost::LETHAL), 2);
    // The old place is 1.0 m from the obstacle, 1.5 m from the wall: ⌊254·e^−0.6⌋ = 139.
    assert_eq!(cost_at(&m, old.x, old.y), 139);

    // A beam that saw nothing (free endpoint) clears too, its endpoint cell included.
    m.update(&scan(o, &[], &[Point2::new(2.025, 2.025)]))
        .unwrap();
    assert_eq!(cost_at(&m, new.x, new.y), cost::LETHAL, "not on that beam");
    m.update(&scan(o, &[], &[Point2::new(0.0, 0.0), new]))
        .unwrap();
    assert_ne!(cost_at(&m, new.x, new.y), cost::LETHAL);
    assert_eq!(count(&m, cost::LETHAL), 1);
}

/// A beam that grazes a wall seen by the others does not erase it: the scan clears first, marks
/// after.
#[test]
fn marking_wins_over_clearing_in_one_scan() {
    let mut m = map();
    let o = Point2::new(0.0, 0.0);
    // The second beam's far end lies beyond the first hit, on the same row of cells.
    let hits = [Point2::new(1.025, 0.025), Point2::new(2.025, 0.03)];
    m.update(&scan(o, &hits, &[])).unwrap();
    assert_eq!(cost_at(&m, 1.025, 0.025), cost::LETHAL);
    assert_eq!(cost_at(&m, 2.025, 0.025), cost::LETHAL);
}

#[test]
fn mark_and_clear_ranges() {
    let params = CostmapParams {
        mark_range_m: 2.0,
        clear_range_m: 1.0,
        ..CostmapParams::default()
    };
    let mut m = Costmap::new(params).unwrap();
    let o = Point2::new(0.0, 0.0);
    // Two obstacles on the −x axis, at 0.5 m and 1.5 m.
    m.update(&scan(
        o,
        &[Point2::new(-0.525, 0.025), Point2::new(-1.525, 0.025)],
        &[],
    ))
    .unwrap();
    assert_eq!(count(&m, cost::LETHAL), 2);
    // A beam to 3 m: too far to mark; it clears only up to 1 m, so only the near obstacle goes.
    let stats = m
        .update(&scan(o, &[Point2::new(-3.025, 0.025)], &[]))
        .unwrap();
    assert_eq!((stats.hits_marked, stats.hits_not_marked), (0, 1));
    assert_ne!(cost_at(&m, -0.525, 0.025), cost::LETHAL);
    assert_eq!(cost_at(&m, -1.525, 0.025), cost::LETHAL);
    // Not marked: 1.5 m from the far obstacle, ⌊254·e^−1.1⌋ = 84.
    assert_eq!(cost_at(&m, -3.025, 0.025), 84);
    // Hits outside the window are not marked but still clear up to the window's edge.
    let mut m = map();
    m.update(&scan(o, &[Point2::new(4.0, 0.025)], &[])).unwrap();
    let stats = m
        .update(&scan(
            o,
            &[Point2::new(9.0, 0.025), Point2::new(f64::NAN, 0.0)],
            &[],
        ))
        .unwrap();
    assert_eq!(
        (
            stats.hits_marked,
            stats.hits_not_marked,
            stats.points_rejected
        ),
        (0, 1, 1)
    );
    assert_eq!(count(&m, cost::LETHAL), 0);
}

/// A hit too far away to be marked does not clear its own cell: an obstacle marked from close by
/// stays when it is seen again from beyond the marking range.
#[test]
fn a_hit_beyond_mark_range_keeps_its_cell() {
    let params = CostmapParams {
        mark_range_m: 2.0,
        ..CostmapParams::default()
    };
    let mut m = Costmap::new(params).unwrap();
    let box_ = Point2::new(1.525, 0.025);
    m.update(&scan(Point2::new(0.0, 0.0), &[box_], &[]))
        .unwrap();
    assert_eq!(cost_at(&m, box_.x, box_.y), cost::LETHAL);
    let stats = m
        .update(&scan(Point2::new(-1.5, 0.0), &[box_], &[]))
        .unwrap();
    assert_eq!(stats.hits_not_marked, 1);
    assert_eq!(cost_at(&m, box_.x, box_.y), cost::LETHAL);
    assert_eq!(count(&m, cost::LETHAL), 1);
}

/// Corridor along x, 3 m wide: cell centres at |y| = 1.475 are inside, at 1.525 outside.
#[test]
fn straight_corridor_band() {
    let mut m = map();
    let c = corridor(&[(-20.0, 0.0), (20.0, 0.0)], 3.0);
    let input = UpdateInput {
        corridor: Some(&c),
        ..scan(Point2::new(0.0, 0.0), &[], &[])
    };
    m.update(&input).unwrap();
    for x in [-4.975, 0.025, 4.975] {
        assert_eq!(cost_at(&m, x, 1.525), cost::LETHAL);
        assert_eq!(cost_at(&m, x, -1.525), cost::LETHAL);
        assert_eq!(
            cost_at(&m, x, 1.475),
            cost::INSCRIBED,
            "0.05 m from the wall"
        );
        assert_eq!(cost_at(&m, x, -1.475), cost::INSCRIBED);
        // The centre row (y = 0.025) is 1.5 m from the upper wall: ⌊254·e^−1.1⌋ = 84.
        assert_eq!(cost_at(&m, x, 0.025), 84);
        assert_eq!(cost_at(&m, x, 4.975), cost::LETHAL);
    }
    // 2 × 70 lethal rows (|y| ≥ 1.525: rows 0‥=69 and 130‥=199) of 200 cells.
    assert_eq!(count(&m, cost::LETHAL), 140 * 200);
    // The tracker's query: 1.5 m up to the wall's face at y = 1.5, 1.5 / sin 30° = 3 m at 30°.
    let g = m.grid();
    let up = free_distance(g, Point2::new(0.0, 0.0), Point2::new(0.0, 1.0), 5.0);
    assert!((up - 1.5).abs() < 1e-9, "{up}");
    let slant = free_distance(
        g,
        Point2::new(0.0, 0.0),
        Point2::new(3f64.sqrt() / 2.0, 0.5),
        5.0,
    );
    assert!((slant - 3.0).abs() < 1e-9, "{slant}");
    // Along the corridor nothing stops the ray but the window's edge, 5 m ahead.
    let ahead = free_distance(g, Point2::new(0.0, 0.0), Point2::new(1.0, 0.0), 8.0);
    assert!((ahead - 5.0).abs() < 1e-9, "{ahead}");
}

/// The corridor's ends are open: past the last point the band goes on straight.
#[test]
fn corridor_ends_are_open() {
    let mut m = map();
    let c = corridor(&[(-1.0, 0.0), (1.0, 0.0)], 2.0);
    m.update(&UpdateInput {
        corridor: Some(&c),
        ..scan(Point2::new(0.0, 0.0), &[], &[])
    })
    .unwrap();
    assert_ne!(cost_at(&m, 4.025, 0.025), cost::LETHAL);
    assert_ne!(cost_at(&m, -4.025, 0.925), cost::LETHAL);
    assert_eq!(cost_at(&m, 4.025, 1.025), cost::LETHAL);
}

/// A corridor along the diagonal y = x, 2 m wide: the distance of a centre is |x − y| / √2.
#[test]
fn diagonal_corridor_band() {
    let mut m = map();
    let c = corridor(&[(-10.0, -10.0), (10.0, 10.0)], 2.0);
    m.update(&UpdateInput {
        corridor: Some(&c),
        ..scan(Point2::new(0.3, 0.2), &[], &[])
    })
    .unwrap();
    // (1.425, 0.025): 1.4/√2 = 0.990 m, inside; (1.475, 0.025): 1.45/√2 = 1.025 m, outside.
    assert_ne!(cost_at(&m, 1.425, 0.025), cost::LETHAL);
    assert_eq!(cost_at(&m, 1.475, 0.025), cost::LETHAL);
    assert_ne!(cost_at(&m, 0.025, 1.425), cost::LETHAL);
    assert_eq!(cost_at(&m, 0.025, 1.475), cost::LETHAL);
    // On the centre line the nearest lethal centre is (15, −14) cells away (|Δx − Δy| = 29 cells
    // = 1.45 m > 1.414 m): √421 · 0.05 = 1.0259 m, ⌊254·e^−0.6259⌋ = 135.
    assert_eq!(cost_at(&m, 0.025, 0.025), 135);
    // Every cell follows the rule.
    let g = m.grid();
    for iy in 0..g.height {
        for ix in 0..g.width {
            let p = g.cell_centre(ix, iy);
            let outside = (p.x - p.y).abs() / 2f64.sqrt() > 1.0;
            assert_eq!(outside, distance_to_centre_line(&c.centre, p) > 1.0);
            assert_eq!(
                g.cost(ix, iy) == Some(cost::LETHAL),
                outside,
                "({ix}, {iy})"
            );
        }
    }
}

/// The robot moves by (7.4, 2.4) cells: the window moves by whole cells and the obstacle keeps its
/// world position, and so does its inflation.
#[test]
fn rolling_keeps_obstacles_in_place() {
    let mut m = map();
    let hit = Point2::new(1.025, 0.525);
    m.update(&scan(Point2::new(0.0, 0.0), &[hit], &[])).unwrap();
    let probe: Vec<Point2> = (0..40)
        .flat_map(|i| {
            (0..40).map(move |j| Point2::new(-0.475 + i as f64 * RES, -0.475 + j as f64 * RES))
        })
        .collect();
    let before: Vec<u8> = probe
        .iter()
        .map(|&p| m.grid().cost_at(p).unwrap())
        .collect();

    let robot = Point2::new(7.4 * RES, 2.4 * RES);
    let stats = m.update(&scan(robot, &[], &[])).unwrap();
    assert_eq!(stats.shift_cells, (7, 2));
    let g = m.grid();
    assert!(
        (g.origin.x - (-93.0 * RES)).abs() < 1e-12 && (g.origin.y - (-98.0 * RES)).abs() < 1e-12
    );
    let (ix, iy) = g.cell_of(hit).unwrap();
    assert_eq!((ix, iy), (113, 108));
    assert_eq!(g.cost(ix, iy), Some(cost::LETHAL));
    assert!(g.cell_centre(ix, iy).dist(hit) < 1e-9);
    assert_eq!(count(&m, cost::LETHAL), 1);
    let after: Vec<u8> = probe.iter().map(|&p| g.cost_at(p).unwrap()).collect();
    assert_eq!(before, after);

    // Small moves, some within a cell, some across cell boundaries: the obstacle stays put.
    for k in 0..10 {
        let r = Point2::new(robot.x + 0.013 * k as f64, robot.y - 0.007 * k as f64);
        m.update(&scan(r, &[], &[])).unwrap();
        assert_eq!(m.grid().cost_at(hit), Some(cost::LETHAL));
        assert_eq!(count(&m, cost::LETHAL), 1);
    }
    // Far enough that the obstacle leaves the window: it is dropped, and does not come back.
    m.update(&scan(Point2::new(-5.0, 0.0), &[], &[])).unwrap();
    assert_eq!(count(&m, cost::LETHAL), 0);
    m.update(&scan(Point2::new(0.0, 0.0), &[], &[])).unwrap();
    assert_eq!(count(&m, cost::LETHAL), 0);
}

/// Loaded, r grows from 0.40 to 0.45 m: the inscribed disc around one obstacle goes from the
/// lattice points within 8 cells to those within 9 (197 − 1 → 253 − 1).
#[test]
fn the_inscribed_band_is_wider_when_loaded() {
    let mut m = map();
    let o = Point2::new(0.0, 0.0);
    let hit = [Point2::new(1.025, 0.025)];
    m.update(&scan(o, &hit, &[])).unwrap();
    assert_eq!(count(&m, cost::INSCRIBED), 196);
    assert_eq!(cost_at(&m, 1.025 - 0.45, 0.025), 241);
    assert_eq!(m.radius_m(), 0.40);

    let stats = m
        .update(&UpdateInput {
            loaded: true,
            ..scan(o, &hit, &[])
        })
        .unwrap();
    assert!(
        !stats.distances_recomputed,
        "same lethal cells: only the costs change"
    );
    assert_eq!(m.radius_m(), 0.45);
    assert_eq!(m.grid().inflation, Inflation::paper(0.45));
    assert_eq!(count(&m, cost::INSCRIBED), 252);
    assert_eq!(cost_at(&m, 1.025 - 0.45, 0.025), cost::INSCRIBED);
    // d − r = 0.5 m is now 0.95 m away: 19 cells.
    assert_eq!(cost_at(&m, 1.025 - 0.95, 0.025), 154);

    // And in a corridor: the inscribed band along each wall is one cell wider.
    let c = corridor(&[(-20.0, 0.0), (20.0, 0.0)], 3.0);
    let unloaded = UpdateInput {
        corridor: Some(&c),
        ..scan(o, &[], &[])
    };
    m.clear_obstacles();
    m.update(&unloaded).unwrap();
    assert_eq!(count(&m, cost::INSCRIBED), 2 * 8 * 200);
    m.update(&UpdateInput {
        loaded: true,
        ..unloaded
    })
    .unwrap();
    assert_eq!(count(&m, cost::INSCRIBED), 2 * 9 * 200);
}

#[test]
fn nothing_changed_skips_the_transform() {
    let mut m = map();
    let o = Point2::new(0.0, 0.0);
    let hits = [Point2::new(1.025, 0.025), Point2::new(-0.6, 2.0)];
    assert!(m.update(&scan(o, &hits, &[])).unwrap().distances_recomputed);
    let first = m.grid().cells;
    let stats = m.update(&scan(o, &hits, &[])).unwrap();
    assert!(!stats.distances_recomputed);
    assert_eq!(m.grid().cells, first);
}

/// Absurd but finite input (a pose of 1e300 m, hits at 1e300 m) does not panic: the window just
/// moves there, empty.
#[test]
fn absurd_coordinates_do_not_panic() {
    let mut m = map();
    let far = Point2::new(1e300, -1e300);
    let hits = [Point2::new(1e300, 1e300), Point2::new(-1e300, 0.0)];
    m.update(&scan(far, &hits, &hits)).unwrap();
    m.update(&scan(Point2::new(-1e300, 1e300), &hits, &[]))
        .unwrap();
    m.update(&scan(
        Point2::new(0.0, 0.0),
        &[Point2::new(1.025, 0.025)],
        &[],
    ))
    .unwrap();
    assert_eq!(count(&m, cost::LETHAL), 1);
}

#[test]
fn bad_input_is_refused_and_changes_nothing() {
    let mut m = map();
    let o = Point2::new(0.0, 0.0);
    m.update(&scan(o, &[Point2::new(1.025, 0.025)], &[]))
        .unwrap();
    let before = (m.grid().origin, m.grid().cells.to_vec());
    let err = m
        .update(&scan(Point2::new(f64::NAN, 0.0), &[], &[]))
        .unwrap_err();
    assert!(matches!(err, InputError::NonFinitePose(_)));
    let bad_sensor = UpdateInput {
        sensor: Point2::new(0.0, f64::INFINITY),
        ..scan(o, &[], &[])
    };
    assert!(matches!(
        m.update(&bad_sensor),
        Err(InputError::NonFiniteSensor(_))
    ));
    let c = corridor(&[(-1.0, 0.0), (1.0, 0.0)], 0.0);
    let e = m
        .update(&UpdateInput {
            corridor: Some(&c),
            ..scan(o, &[], &[])
        })
        .unwrap_err();
    assert_eq!(e, InputError::CorridorWidth(0.0));
    assert!(e.to_string().contains("corridor width"), "{e}");
    let c = corridor(&[(-1.0, 0.0), (f64::NAN, 0.0)], 2.0);
    let e = m
        .update(&UpdateInput {
            corridor: Some(&c),
            ..scan(o, &[], &[])
        })
        .unwrap_err();
    assert!(matches!(e, InputError::CorridorPoint { index: 1, .. }));
    assert_eq!((m.grid().origin, m.grid().cells.to_vec()), before);
    assert!(
        Costmap::new(CostmapParams {
            resolution_m: -1.0,
            ..CostmapParams::default()
        })
        .is_err()
    );
}

/// With `track_unknown`, cells no beam crossed are published UNKNOWN (unless inscribed).
#[test]
fn unknown_space_when_tracked() {
    let params = CostmapParams {
        track_unknown: true,
        ..CostmapParams::default()
    };
    let mut m = Costmap::new(params).unwrap();
    assert!(m.grid().cells.iter().all(|&c| c == cost::UNKNOWN));
    m.update(&scan(
        Point2::new(0.0, 0.0),
        &[Point2::new(1.025, 0.025)],
        &[],
    ))
    .unwrap();
    assert_eq!(cost_at(&m, 1.025, 0.025), cost::LETHAL);
    // On the beam: seen free, eq. (1) of 0.9 m.
    assert_eq!(cost_at(&m, 0.125, 0.025), 154);
    // Behind the obstacle, within r: inscribed; farther: unknown.
    assert_eq!(cost_at(&m, 1.125, 0.025), cost::INSCRIBED);
    assert_eq!(cost_at(&m, 1.525, 0.025), cost::UNKNOWN);
    assert_eq!(cost_at(&m, -2.0, 3.0), cost::UNKNOWN);
}

#[test]
fn write_grid_copies_the_used_cells() {
    let mut m = map();
    let header = Header::new(1_000, 7, msgs::Frame::Map);
    m.update(&UpdateInput {
        header,
        ..scan(Point2::new(0.2, 0.1), &[Point2::new(1.0, 1.0)], &[])
    })
    .unwrap();
    let mut out = msgs::zeroed_box::<msgs::CostGrid>();
    m.write_grid(&mut out);
    assert_eq!(*out, *m.grid());
    assert_eq!(out.header, header);
    assert_eq!(out.cells.len(), 200 * 200);
}
