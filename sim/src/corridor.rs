//! A corridor's geometry: centre polyline, walls offset at ± half the width (mitred at the
//! bends), the band between them.

use msgs::Point2;

use crate::geom::{self, Rect, Segment};

/// How far the band is extended past the corridor's two open ends when judging whether the
/// footprint left it sideways (the forks may hang past the start line: that is not a violation).
const OPEN_END_M: f64 = 1000.0;

/// The geometry of a corridor, computed once.
#[derive(Debug, Clone)]
pub struct CorridorGeometry {
    centre: Vec<Point2>,
    width_m: f64,
    centre_segments: Vec<Segment>,
    left: Vec<Point2>,
    right: Vec<Point2>,
    band: Vec<Point2>,
    band_open: Vec<Point2>,
    /// A corridor of sections of different widths (a route on a road map), if it is one.
    sections: Option<Sections>,
}

/// The free space of a road network: one rectangle per straight piece of each corridor, at its
/// width, capped by half that width past both ends so that the junctions are covered (a
/// forklift turns in place at a node); the walls are the boundary of their union.
#[derive(Debug, Clone)]
struct Sections {
    rects: Vec<Rect>,
    walls: Vec<Segment>,
}

/// The parameter interval of segment `a → b` inside `r` (Liang–Barsky in the rectangle's frame).
fn inside_interval(r: &Rect, a: Point2, b: Point2) -> Option<(f64, f64)> {
    let (s, c) = r.yaw.sin_cos();
    let local = |p: Point2| {
        let d = geom::sub(p, r.centre);
        (d.x * c + d.y * s, -d.x * s + d.y * c)
    };
    let (pa, pb) = (local(a), local(b));
    let (dx, dy) = (pb.0 - pa.0, pb.1 - pa.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, pa.0 + r.half_x),
        (dx, r.half_x - pa.0),
        (-dy, pa.1 + r.half_y),
        (dy, r.half_y - pa.1),
    ] {
        if p.abs() < 1e-15 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t1 > t0).then_some((t0, t1))
}

/// The pieces of `seg` not inside any of `others` (to within a millimetre).
fn outside(seg: &Segment, others: &[&Rect]) -> Vec<Segment> {
    let mut cuts: Vec<(f64, f64)> = others
        .iter()
        .filter_map(|r| {
            // Shrink by a hair so an edge lying on another rectangle's edge stays a wall.
            let inner = Rect {
                half_x: r.half_x - 1e-6,
                half_y: r.half_y - 1e-6,
                ..**r
            };
            inside_interval(&inner, seg.a, seg.b)
        })
        .collect();
    cuts.sort_by(|x, y| x.0.total_cmp(&y.0));
    let len = seg.length();
    let at = |t: f64| {
        Point2::new(
            seg.a.x + t * (seg.b.x - seg.a.x),
            seg.a.y + t * (seg.b.y - seg.a.y),
        )
    };
    let mut out = Vec::new();
    let mut from = 0.0;
    for (c0, c1) in cuts {
        if c0 > from && (c0 - from) * len > 1e-3 {
            out.push(Segment::new(at(from), at(c0)));
        }
        from = from.max(c1);
    }
    if from < 1.0 && (1.0 - from) * len > 1e-3 {
        out.push(Segment::new(at(from), at(1.0)));
    }
    out
}

impl CorridorGeometry {
    /// The corridor along `centre` (at least two points, no two consecutive equal), `width_m`
    /// wide. Its walls are the centre line offset by ± `width_m / 2`, mitred at the bends.
    pub fn new(centre: &[Point2], width_m: f64) -> Self {
        let h = width_m / 2.0;
        let n = centre.len();
        let dirs: Vec<Point2> = centre
            .windows(2)
            .map(|w| {
                let d = geom::sub(w[1], w[0]);
                let l = d.x.hypot(d.y);
                if l > 0.0 {
                    Point2::new(d.x / l, d.y / l)
                } else {
                    Point2::new(1.0, 0.0)
                }
            })
            .collect();
        let normal = |d: Point2| Point2::new(-d.y, d.x);
        let mut left = Vec::with_capacity(n);
        let mut right = Vec::with_capacity(n);
        for (i, &p) in centre.iter().enumerate() {
            let n0 = normal(dirs[i.saturating_sub(1).min(dirs.len() - 1)]);
            let n1 = normal(dirs[i.min(dirs.len() - 1)]);
            let m = Point2::new(n0.x + n1.x, n0.y + n1.y);
            let k = geom::dot(m, n0);
            // A mitre of the two offset lines; a turn back on itself (k = 0) is refused by the
            // scenario check, but keep a finite point anyway.
            let off = if k.abs() > 1e-9 {
                Point2::new(m.x * h / k, m.y * h / k)
            } else {
                Point2::new(n0.x * h, n0.y * h)
            };
            left.push(Point2::new(p.x + off.x, p.y + off.y));
            right.push(Point2::new(p.x - off.x, p.y - off.y));
        }
        let band: Vec<Point2> = left
            .iter()
            .copied()
            .chain(right.iter().rev().copied())
            .collect();
        let (d0, d1) = (dirs[0], dirs[dirs.len() - 1]);
        let ext = |p: Point2, d: Point2, s: f64| Point2::new(p.x + s * d.x, p.y + s * d.y);
        let mut left_open = left.clone();
        let mut right_open = right.clone();
        left_open[0] = ext(left[0], d0, -OPEN_END_M);
        right_open[0] = ext(right[0], d0, -OPEN_END_M);
        left_open[n - 1] = ext(left[n - 1], d1, OPEN_END_M);
        right_open[n - 1] = ext(right[n - 1], d1, OPEN_END_M);
        let band_open = left_open
            .into_iter()
            .chain(right_open.into_iter().rev())
            .collect();
        let centre_segments = centre
            .windows(2)
            .map(|w| Segment::new(w[0], w[1]))
            .collect();
        Self {
            centre: centre.to_vec(),
            width_m,
            centre_segments,
            left,
            right,
            band,
            band_open,
            sections: None,
        }
    }

    /// The corridors of a whole road network (each a centre line and its width, every one
    /// capped by half its width past both ends, so junctions are covered and dead ends closed),
    /// with `route` as the centre line the forklift is measured against: the free space is their
    /// union, the walls its boundary, with no open end; the lateral error is the distance to the
    /// nearest corridor's centre line (after a reroute the forklift is on another route).
    pub fn from_network(route: &[Point2], corridors: &[(Vec<Point2>, f64)]) -> Self {
        let mut base = Self::new(
            route,
            corridors.iter().map(|c| c.1).fold(f64::INFINITY, f64::min),
        );
        let mut rects = Vec::new();
        let mut centre_segments = Vec::new();
        for (line, w) in corridors {
            for seg in line.windows(2) {
                let (a, b) = (seg[0], seg[1]);
                let d = a.dist(b);
                if d <= 1e-9 {
                    continue;
                }
                let c = Point2::new(0.5 * (a.x + b.x), 0.5 * (a.y + b.y));
                rects.push(Rect::new(c, d + w, *w, (b.y - a.y).atan2(b.x - a.x)));
                centre_segments.push(Segment::new(a, b));
            }
        }
        let mut walls = Vec::new();
        for (i, r) in rects.iter().enumerate() {
            let others: Vec<&Rect> = rects
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, r)| r)
                .collect();
            for e in r.edges() {
                walls.extend(outside(&e, &others));
            }
        }
        base.centre_segments = centre_segments;
        base.sections = Some(Sections { rects, walls });
        base
    }

    /// The centre line.
    pub fn centre(&self) -> &[Point2] {
        &self.centre
    }

    /// Full width, m.
    pub fn width_m(&self) -> f64 {
        self.width_m
    }

    /// The left wall (in the direction of travel), from the first point to the last.
    pub fn left_wall(&self) -> &[Point2] {
        &self.left
    }

    /// The right wall, from the first point to the last.
    pub fn right_wall(&self) -> &[Point2] {
        &self.right
    }

    /// The segments of both walls (of every section's boundary, for a route).
    pub fn wall_segments(&self) -> Vec<Segment> {
        if let Some(s) = &self.sections {
            return s.walls.clone();
        }
        self.left
            .windows(2)
            .chain(self.right.windows(2))
            .map(|w| Segment::new(w[0], w[1]))
            .collect()
    }

    /// The band between the walls, from the first point to the last, as a polygon.
    pub fn band(&self) -> &[Point2] {
        &self.band
    }

    /// The free space as polygons to draw: the band, or a route's rectangles.
    pub fn areas(&self) -> Vec<Vec<Point2>> {
        match &self.sections {
            Some(s) => s.rects.iter().map(|r| r.corners().to_vec()).collect(),
            None => vec![self.band.clone()],
        }
    }

    /// Whether `p` is between the walls and between the corridor's two ends.
    pub fn contains(&self, p: Point2) -> bool {
        match &self.sections {
            Some(s) => s.rects.iter().any(|r| r.contains(p)),
            None => geom::point_in_polygon(p, &self.band),
        }
    }

    /// Whether `p` is between the walls, the band being open at both ends (a point behind the
    /// start line but between the walls' extensions is inside).
    pub fn in_band(&self, p: Point2) -> bool {
        match &self.sections {
            // A network has no open end: its dead ends are walls.
            Some(s) => s.rects.iter().any(|r| r.contains(p)),
            None => geom::point_in_polygon(p, &self.band_open),
        }
    }

    /// Distance from `p` to the centre line, m.
    pub fn lateral_error(&self, p: Point2) -> f64 {
        self.centre_segments
            .iter()
            .map(|s| s.dist_to_point(p))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_corridor_walls_and_band() {
        let c = CorridorGeometry::new(&[Point2::new(0.0, 0.0), Point2::new(20.0, 0.0)], 3.0);
        assert_eq!(
            c.left_wall(),
            &[Point2::new(0.0, 1.5), Point2::new(20.0, 1.5)]
        );
        assert_eq!(
            c.right_wall(),
            &[Point2::new(0.0, -1.5), Point2::new(20.0, -1.5)]
        );
        assert!(c.contains(Point2::new(10.0, 1.4)));
        assert!(!c.contains(Point2::new(10.0, 1.6)));
        assert!(!c.contains(Point2::new(-0.4, 0.0)));
        assert!(c.in_band(Point2::new(-0.4, 0.0)));
        assert!(!c.in_band(Point2::new(-0.4, -1.6)));
        assert!((c.lateral_error(Point2::new(5.0, -0.7)) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn a_network_of_two_widths_is_the_union_of_its_pieces_with_its_junction_covered() {
        // 3.4 m wide along x from (0, 0) to (15, 0), then 1.6 m wide down to (15, −6): a
        // T-junction's corner. The aisle's cap reaches 1.7 m past the node, so a forklift turning
        // at the node (radius ≈ 1.2 m) stays inside; the spur starts inside the aisle.
        let route = [
            Point2::new(0.0, 0.0),
            Point2::new(15.0, 0.0),
            Point2::new(15.0, -6.0),
        ];
        let c = CorridorGeometry::from_network(
            &route,
            &[(route[..2].to_vec(), 3.4), (route[1..].to_vec(), 1.6)],
        );
        assert_eq!(c.width_m(), 1.6);
        assert_eq!(c.centre(), &route);
        let r = std::f64::consts::FRAC_1_SQRT_2 * 1.2;
        for p in [
            (15.0, 1.69),
            (16.69, 0.0),
            (15.0 + r, r),
            (14.3, -5.9),
            (-1.6, 1.6),
        ] {
            assert!(c.contains(Point2::new(p.0, p.1)), "{p:?}");
            assert!(c.in_band(Point2::new(p.0, p.1)), "{p:?}");
        }
        for p in [
            (16.71, 0.0),
            (15.9, -3.0),
            (14.0, -3.0),
            (15.0, -6.9),
            (-1.8, 0.0),
        ] {
            assert!(!c.contains(Point2::new(p.0, p.1)), "{p:?}");
            assert!(!c.in_band(Point2::new(p.0, p.1)), "{p:?}");
        }
        // Walls: both caps; the spur's sides only below the aisle (y < −1.7), and the aisle's
        // lower wall has a gap for it.
        let walls = c.wall_segments();
        let on = |p: Point2| walls.iter().any(|w| w.dist_to_point(p) < 1e-6);
        assert!(on(Point2::new(-1.7, 0.5)) && on(Point2::new(16.7, 0.5)));
        assert!(on(Point2::new(15.8, -3.0)) && on(Point2::new(14.2, -3.0)));
        assert!(!on(Point2::new(15.8, -1.0)));
        assert!(!on(Point2::new(15.0, -1.7)) && on(Point2::new(10.0, -1.7)));
        assert!(on(Point2::new(10.0, 1.7)) && on(Point2::new(15.0, -6.8)));
        // The lateral error is to the nearest corridor's centre line.
        assert!((c.lateral_error(Point2::new(15.3, -4.0)) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn bend_is_mitred() {
        // An L: along x then along y; the outer wall corner is at (10 + 1, −1).
        let pts = [
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 10.0),
        ];
        let c = CorridorGeometry::new(&pts, 2.0);
        assert!(c.right_wall()[1].dist(Point2::new(11.0, -1.0)) < 1e-12);
        assert!(c.left_wall()[1].dist(Point2::new(9.0, 1.0)) < 1e-12);
        assert!(c.contains(Point2::new(10.9, -0.9)));
        assert!(!c.contains(Point2::new(11.1, 5.0)));
    }
}
