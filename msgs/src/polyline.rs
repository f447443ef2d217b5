//! Geometry on a polyline (a corridor's centre line, a path), in the direction of travel.

use crate::Point2;

/// Segments shorter than this, m, are ignored (repeated vertices).
pub const MIN_SEGMENT_M: f64 = 1e-9;

/// Where a point projects onto the centre line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length from the first vertex to the projected point, m.
    pub s_m: f64,
    /// Heading of the segment it falls on, rad.
    pub heading_rad: f64,
    /// Signed distance from the line, m: positive to the left of the direction of travel.
    pub lateral_m: f64,
}

/// Total length of the polyline, m.
pub fn length(centre: &[Point2]) -> f64 {
    centre.windows(2).map(|w| w[0].dist(w[1])).sum()
}

/// The closest point of the polyline to `p` (the first segment wins a tie), or `None` if every
/// segment is degenerate.
pub fn project(centre: &[Point2], p: Point2) -> Option<Projection> {
    let mut best: Option<(f64, Projection)> = None;
    let mut s0 = 0.0;
    for w in centre.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len = dx.hypot(dy);
        if len < MIN_SEGMENT_M {
            continue;
        }
        let t = (((p.x - a.x) * dx + (p.y - a.y) * dy) / (len * len)).clamp(0.0, 1.0);
        let q = Point2::new(a.x + t * dx, a.y + t * dy);
        let d = q.dist(p);
        if best.is_none_or(|(bd, _)| d < bd) {
            let side = dx * (p.y - a.y) - dy * (p.x - a.x);
            best = Some((
                d,
                Projection {
                    s_m: s0 + t * len,
                    heading_rad: dy.atan2(dx),
                    lateral_m: if side < 0.0 { -d } else { d },
                },
            ));
        }
        s0 += len;
    }
    best.map(|(_, proj)| proj)
}

/// The point at arc length `s_m` (clamped to the polyline's ends).
pub fn point_at(centre: &[Point2], s_m: f64) -> Option<Point2> {
    let mut rest = s_m.max(0.0);
    for w in centre.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = a.dist(b);
        if rest <= len && len >= MIN_SEGMENT_M {
            let t = rest / len;
            return Some(Point2::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)));
        }
        rest -= len;
    }
    centre.last().copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l_shape() -> Vec<Point2> {
        vec![
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 5.0),
        ]
    }

    #[test]
    fn projection_on_an_l_shaped_line() {
        let c = l_shape();
        let p = project(&c, Point2::new(3.0, 1.0)).unwrap();
        assert!((p.s_m - 3.0).abs() < 1e-12 && p.heading_rad.abs() < 1e-12);
        assert!(
            (p.lateral_m - 1.0).abs() < 1e-12,
            "left of the line is positive"
        );
        let p = project(&c, Point2::new(11.0, 4.0)).unwrap();
        assert!((p.s_m - 14.0).abs() < 1e-12);
        assert!(
            (p.lateral_m + 1.0).abs() < 1e-12,
            "right of the upward leg is negative"
        );
        assert!((p.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((length(&c) - 15.0).abs() < 1e-12);
    }

    #[test]
    fn point_at_walks_the_line_and_clamps() {
        let c = l_shape();
        assert_eq!(point_at(&c, 12.0), Some(Point2::new(10.0, 2.0)));
        assert_eq!(point_at(&c, -1.0), Some(Point2::new(0.0, 0.0)));
        assert_eq!(point_at(&c, 99.0), Some(Point2::new(10.0, 5.0)));
    }
}
