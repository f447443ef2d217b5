//! Plane geometry for the world: segments, oriented rectangles, exact intersection (separating
//! axes) and distances, ray casting against segments.
//!
//! Everything is `f64` and allocation-free; shapes are small `Copy` values.

use msgs::{Point2, Pose2};

/// `a − b`.
#[inline]
pub fn sub(a: Point2, b: Point2) -> Point2 {
    Point2::new(a.x - b.x, a.y - b.y)
}

/// Dot product.
#[inline]
pub fn dot(a: Point2, b: Point2) -> f64 {
    a.x * b.x + a.y * b.y
}

/// z of the cross product `a × b`.
#[inline]
pub fn cross(a: Point2, b: Point2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// A line segment from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// One end.
    pub a: Point2,
    /// The other end.
    pub b: Point2,
}

impl Segment {
    /// The segment from `a` to `b`.
    pub const fn new(a: Point2, b: Point2) -> Self {
        Self { a, b }
    }

    /// Length, m.
    pub fn length(&self) -> f64 {
        self.a.dist(self.b)
    }

    /// The point of the segment nearest to `p`, and the parameter `s ∈ [0, 1]` of that point.
    pub fn closest(&self, p: Point2) -> (Point2, f64) {
        let d = sub(self.b, self.a);
        let l2 = dot(d, d);
        let s = if l2 > 0.0 {
            (dot(sub(p, self.a), d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (Point2::new(self.a.x + s * d.x, self.a.y + s * d.y), s)
    }

    /// Distance from `p` to the segment.
    pub fn dist_to_point(&self, p: Point2) -> f64 {
        self.closest(p).0.dist(p)
    }

    /// Whether the two segments share a point (touching counts).
    pub fn intersects(&self, other: &Segment) -> bool {
        let o1 = orient(self.a, self.b, other.a);
        let o2 = orient(self.a, self.b, other.b);
        let o3 = orient(other.a, other.b, self.a);
        let o4 = orient(other.a, other.b, self.b);
        if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
            return true;
        }
        (o1 == 0.0 && on_segment(self.a, self.b, other.a))
            || (o2 == 0.0 && on_segment(self.a, self.b, other.b))
            || (o3 == 0.0 && on_segment(other.a, other.b, self.a))
            || (o4 == 0.0 && on_segment(other.a, other.b, self.b))
    }

    /// Distance between two segments (0 if they intersect).
    pub fn dist_to_segment(&self, other: &Segment) -> f64 {
        if self.intersects(other) {
            return 0.0;
        }
        self.dist_to_point(other.a)
            .min(self.dist_to_point(other.b))
            .min(other.dist_to_point(self.a))
            .min(other.dist_to_point(self.b))
    }

    /// Distance along the ray `origin + t·dir` (with `dir` a unit vector) to the segment, if the
    /// ray meets it at `t ≥ 0`. A ray running along a collinear segment reports no hit (the
    /// segment's neighbours at its ends do).
    #[inline]
    pub fn ray_hit(&self, origin: Point2, dir: Point2) -> Option<f64> {
        let e = sub(self.b, self.a);
        let denom = cross(dir, e);
        if denom == 0.0 {
            return None;
        }
        let w = sub(self.a, origin);
        let t = cross(w, e) / denom;
        let s = cross(w, dir) / denom;
        (t >= 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
    }
}

fn orient(a: Point2, b: Point2, c: Point2) -> f64 {
    cross(sub(b, a), sub(c, a))
}

fn on_segment(a: Point2, b: Point2, p: Point2) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// An oriented rectangle: centre, half extents along its own axes, heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Centre.
    pub centre: Point2,
    /// Half the size along the rectangle's x axis, m.
    pub half_x: f64,
    /// Half the size along the rectangle's y axis, m.
    pub half_y: f64,
    /// Heading of the rectangle's x axis, rad.
    pub yaw: f64,
}

impl Rect {
    /// A rectangle of `size_x × size_y` centred at `centre`, turned by `yaw`.
    pub fn new(centre: Point2, size_x: f64, size_y: f64, yaw: f64) -> Self {
        Self {
            centre,
            half_x: size_x / 2.0,
            half_y: size_y / 2.0,
            yaw,
        }
    }

    /// The rectangle covered by a body extending `front` ahead of and `rear` behind the pose's
    /// origin, `width` wide, centred laterally (a robot footprint).
    pub fn footprint(pose: Pose2, front: f64, rear: f64, width: f64) -> Self {
        let centre = pose.transform(Point2::new((front - rear) / 2.0, 0.0));
        Self::new(centre, front + rear, width, pose.yaw)
    }

    /// The four corners, counter-clockwise, starting at (+x, −y) in the rectangle's frame.
    pub fn corners(&self) -> [Point2; 4] {
        let pose = Pose2::new(self.centre.x, self.centre.y, self.yaw);
        let (hx, hy) = (self.half_x, self.half_y);
        [
            pose.transform(Point2::new(hx, -hy)),
            pose.transform(Point2::new(hx, hy)),
            pose.transform(Point2::new(-hx, hy)),
            pose.transform(Point2::new(-hx, -hy)),
        ]
    }

    /// The four edges, counter-clockwise.
    pub fn edges(&self) -> [Segment; 4] {
        let c = self.corners();
        [
            Segment::new(c[0], c[1]),
            Segment::new(c[1], c[2]),
            Segment::new(c[2], c[3]),
            Segment::new(c[3], c[0]),
        ]
    }

    /// Radius of the circle around the centre through the corners.
    pub fn circumradius(&self) -> f64 {
        self.half_x.hypot(self.half_y)
    }

    /// The rectangle's two unit axes.
    fn axes(&self) -> [Point2; 2] {
        let (s, c) = self.yaw.sin_cos();
        [Point2::new(c, s), Point2::new(-s, c)]
    }

    /// Whether `p` is inside or on the rectangle.
    pub fn contains(&self, p: Point2) -> bool {
        let d = sub(p, self.centre);
        let [ax, ay] = self.axes();
        dot(d, ax).abs() <= self.half_x && dot(d, ay).abs() <= self.half_y
    }

    /// Whether two rectangles overlap or touch: exact separating-axis test on the four edge
    /// normals.
    pub fn intersects(&self, other: &Rect) -> bool {
        let (ca, cb) = (self.corners(), other.corners());
        self.axes()
            .into_iter()
            .chain(other.axes())
            .all(|axis| overlaps(project(&ca, axis), project(&cb, axis)))
    }

    /// Whether the rectangle and a segment overlap or touch: separating axes of both (the
    /// segment is a degenerate convex polygon; its normal is the third candidate axis).
    pub fn intersects_segment(&self, seg: &Segment) -> bool {
        let c = self.corners();
        let e = sub(seg.b, seg.a);
        let ends = [seg.a, seg.b];
        let [ax, ay] = self.axes();
        // A zero-length segment (a point) needs only the rectangle's axes.
        let normal = if dot(e, e) > 0.0 {
            Point2::new(-e.y, e.x)
        } else {
            ax
        };
        [ax, ay, normal]
            .iter()
            .all(|&axis| overlaps(project(&c, axis), project(&ends, axis)))
    }

    /// Distance between two rectangles (0 when they intersect).
    pub fn dist_to_rect(&self, other: &Rect) -> f64 {
        if self.intersects(other) {
            return 0.0;
        }
        let (ea, eb) = (self.edges(), other.edges());
        let mut best = f64::INFINITY;
        for a in &ea {
            for b in &eb {
                best = best.min(a.dist_to_segment(b));
            }
        }
        best
    }

    /// Distance between the rectangle and a segment (0 when they intersect).
    pub fn dist_to_segment(&self, seg: &Segment) -> f64 {
        if self.intersects_segment(seg) {
            return 0.0;
        }
        self.edges()
            .iter()
            .map(|e| e.dist_to_segment(seg))
            .fold(f64::INFINITY, f64::min)
    }
}

fn project(points: &[Point2], axis: Point2) -> (f64, f64) {
    points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &p| {
            let d = dot(p, axis);
            (lo.min(d), hi.max(d))
        })
}

fn overlaps(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0 <= b.1 && b.0 <= a.1
}

/// Whether `p` lies inside the closed polygon `poly` (even–odd rule; points on the boundary may
/// go either way).
pub fn point_in_polygon(p: Point2, poly: &[Point2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    #[test]
    fn footprint_corners_by_hand() {
        // 0.45 ahead, 0.92 behind, 0.80 wide, heading +90° at (1, 2).
        let r = Rect::footprint(
            Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2),
            0.45,
            0.92,
            0.8,
        );
        let c = r.corners();
        let want = [p(1.4, 2.45), p(0.6, 2.45), p(0.6, 1.08), p(1.4, 1.08)];
        for (g, w) in c.iter().zip(want) {
            assert!(g.dist(w) < 1e-12, "{g:?} vs {w:?}");
        }
    }

    #[test]
    fn segment_distance_and_crossing() {
        let s = Segment::new(p(0.0, 0.0), p(2.0, 0.0));
        assert!((s.dist_to_point(p(1.0, 0.5)) - 0.5).abs() < 1e-12);
        assert!((s.dist_to_point(p(3.0, 0.0)) - 1.0).abs() < 1e-12);
        let t = Segment::new(p(1.0, -1.0), p(1.0, 1.0));
        assert!(s.intersects(&t));
        assert_eq!(s.dist_to_segment(&t), 0.0);
        let u = Segment::new(p(3.0, -1.0), p(3.0, 1.0));
        assert!(!s.intersects(&u));
        assert!((s.dist_to_segment(&u) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn polygon_membership() {
        let sq = [p(0.0, 0.0), p(2.0, 0.0), p(2.0, 2.0), p(0.0, 2.0)];
        assert!(point_in_polygon(p(1.0, 1.0), &sq));
        assert!(!point_in_polygon(p(3.0, 1.0), &sq));
        assert!(!point_in_polygon(p(1.0, -0.1), &sq));
    }
}
