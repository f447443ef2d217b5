//! Worlds and scans shared by the tests: an L-shaped corridor with boxes, a hand ray-caster.
#![allow(dead_code)]

use localization::OccupancyMap;
use localization::map::{self, Bounds};
use msgs::{Frame, Header, LaserScan, Point2, Pose2, zeroed_box};

/// A wall or box edge.
pub type Seg = (Point2, Point2);

/// The outline of the box centred at `(cx, cy)` with half-sides `hx`, `hy`.
pub fn boxed(cx: f64, cy: f64, hx: f64, hy: f64) -> Vec<Seg> {
    let c = [
        Point2::new(cx - hx, cy - hy),
        Point2::new(cx + hx, cy - hy),
        Point2::new(cx + hx, cy + hy),
        Point2::new(cx - hx, cy + hy),
    ];
    (0..4).map(|i| (c[i], c[(i + 1) % 4])).collect()
}

/// An L-shaped corridor 3 m wide: along +x from a closed end at x = −1 to a corner at x = 10,
/// then along +y to y = 10, with four boxes against its walls.
pub fn l_world() -> Vec<Seg> {
    let p = Point2::new;
    let mut w = vec![
        (p(-1.0, -1.5), p(11.5, -1.5)),
        (p(11.5, -1.5), p(11.5, 10.0)),
        (p(-1.0, 1.5), p(8.5, 1.5)),
        (p(8.5, 1.5), p(8.5, 10.0)),
        (p(-1.0, -1.5), p(-1.0, 1.5)),
    ];
    w.extend(boxed(3.0, -1.1, 0.4, 0.4));
    w.extend(boxed(6.0, 1.2, 0.3, 0.3));
    w.extend(boxed(11.1, 4.0, 0.4, 0.5));
    w.extend(boxed(8.8, 7.0, 0.3, 0.6));
    w
}

/// The map of `world` at `res` with a little over 1 m of margin: the walls of the worlds here,
/// at round coordinates, then fall inside their cells rather than on cell boundaries (a map of a
/// real site has its walls anywhere).
pub fn map_of(world: &[Seg], res: f64) -> OccupancyMap {
    let b = Bounds::around(world, 1.013).unwrap();
    map::rasterize(world, b, res).unwrap()
}

/// The range from `o` along the unit `d` to the nearest segment (infinite if none).
pub fn cast(o: Point2, d: Point2, world: &[Seg]) -> f64 {
    let mut best = f64::INFINITY;
    for (a, b) in world {
        let e = Point2::new(b.x - a.x, b.y - a.y);
        let den = d.x * e.y - d.y * e.x;
        if den.abs() < 1e-12 {
            continue;
        }
        let w = Point2::new(a.x - o.x, a.y - o.y);
        let t = (w.x * e.y - w.y * e.x) / den;
        let u = (w.x * d.y - w.y * d.x) / den;
        if t > 1e-9 && (0.0..=1.0).contains(&u) {
            best = best.min(t);
        }
    }
    best
}

/// A noiseless 270° scan of `beams` beams from a lidar mounted 0.4 m ahead of the control point
/// at `truth`, range 20 m.
pub fn scan(world: &[Seg], truth: Pose2, beams: usize, stamp_ns: u64) -> Box<LaserScan> {
    let mut s: Box<LaserScan> = zeroed_box();
    s.header = Header::new(stamp_ns, 0, Frame::Laser);
    s.mount = Pose2::new(0.4, 0.0, 0.0);
    let fov = 270f64.to_radians();
    s.angle_min = (-fov / 2.0) as f32;
    s.angle_increment = (fov / (beams - 1) as f64) as f32;
    s.range_min = 0.05;
    s.range_max = 20.0;
    let sensor = truth.compose(s.mount);
    for i in 0..beams {
        let a = sensor.yaw + f64::from(s.angle_min) + i as f64 * f64::from(s.angle_increment);
        let r = cast(sensor.position(), Point2::new(a.cos(), a.sin()), world);
        let r = if r <= 20.0 { r as f32 } else { f32::INFINITY };
        s.ranges.push(r).unwrap();
    }
    s
}
