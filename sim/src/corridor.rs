//! A corridor's geometry: centre polyline, walls offset at ± half the width (mitred at the
//! bends), the band between them.

use msgs::Point2;

use crate::geom::{self, Segment};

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
        }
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

    /// The segments of both walls.
    pub fn wall_segments(&self) -> Vec<Segment> {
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

    /// Whether `p` is between the walls and between the corridor's two ends.
    pub fn contains(&self, p: Point2) -> bool {
        geom::point_in_polygon(p, &self.band)
    }

    /// Whether `p` is between the walls, the band being open at both ends (a point behind the
    /// start line but between the walls' extensions is inside).
    pub fn in_band(&self, p: Point2) -> bool {
        geom::point_in_polygon(p, &self.band_open)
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
