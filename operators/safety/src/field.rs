//! The protective and warning fields: the footprint swept along the truck's arc over the
//! distance (and angle) it needs to stop.

use forklift::Footprint;
use msgs::{LaserScan, Point2, Pose2};

use crate::SafetyParams;

/// The sweep is sampled at least this finely along the path, m …
const STEP_M: f64 = 0.02;
/// … and in heading, rad: between two samples a corner 1.5 m from the control point moves less
/// than 2 cm, and the union of the sampled boxes misses less than 3 mm of the swept area, which
/// the side margin must cover ([`MIN_SIDE_MARGIN_M`]).
const STEP_RAD: f64 = 0.01;
/// At most this many samples (a 6 m field at 2 cm).
const MAX_SAMPLES: usize = 300;
/// The sweep's motion is integrated in steps of this, s (midpoint rule: its error over a 3 s
/// stop is well under a millimetre).
const INTEGRATION_S: f64 = 0.005;
/// The smallest side margin that covers the sampling's slivers, m.
pub const MIN_SIDE_MARGIN_M: f64 = 0.005;

/// A region around the truck, in its body frame: the footprint at every sampled pose of a
/// sweep, grown by margins.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Sampled poses of the control point.
    poses: Vec<Pose2>,
    /// (sin, cos) of each sampled pose's heading.
    trig: Vec<(f64, f64)>,
    /// The box around every sampled box: min x, max x, min y, max y.
    bounds: [f64; 4],
    /// Each sampled box, around its pose: how far ahead, behind and to each side it reaches (the
    /// footprint grown by the margin in the direction of travel, the side margin elsewhere), m.
    ahead_m: f64,
    behind_m: f64,
    half_width_m: f64,
    /// How far the field reaches beyond the footprint in the direction of travel, m.
    reach_m: f64,
    /// Whether the travel is reverse.
    reverse: bool,
}

impl Field {
    /// The protective field for body velocity `(v, omega)`: the reaction time at that velocity,
    /// then the speed braking at `brake_mps2` and the yaw rate at `yaw_brake_rps2`, each on its
    /// own (as the drive brakes both when told zero), plus `margin_m` in the direction of travel
    /// and `side_margin_m` at the sides.
    pub fn protective(footprint: Footprint, v: f64, omega: f64, p: &SafetyParams) -> Field {
        Self::sweep(footprint, v, omega, 0.0, p)
    }

    /// The warning field: the protective sweep driven `warning_s` longer at `(v, omega)`.
    pub fn warning(footprint: Footprint, v: f64, omega: f64, p: &SafetyParams) -> Field {
        Self::sweep(footprint, v, omega, p.warning_s, p)
    }

    fn sweep(footprint: Footprint, v: f64, omega: f64, extra_s: f64, p: &SafetyParams) -> Field {
        let (v, omega) = (finite(v), finite(omega));
        // The reaction (and the warning's extra time) at (v, ω), then each braking on its own
        // at its deceleration, as the drive does when told zero.
        let t_const = p.reaction_s + extra_s;
        let t_end = t_const + (v.abs() / p.brake_mps2).max(omega.abs() / p.yaw_brake_rps2);
        let at = |t: f64, x0: f64, dec: f64| {
            let slow = (t - t_const).max(0.0) * dec;
            x0.signum() * (x0.abs() - slow).max(0.0)
        };
        let s = v * t_const + v * v.abs() / (2.0 * p.brake_mps2);
        let mut poses = vec![Pose2::new(0.0, 0.0, 0.0)];
        let (mut q, mut last) = (Pose2::new(0.0, 0.0, 0.0), Pose2::new(0.0, 0.0, 0.0));
        let steps = ((t_end / INTEGRATION_S).ceil() as usize).max(1);
        let dt = t_end / steps as f64;
        // Once the yaw rate has braked to zero the heading stops changing: its sine and cosine
        // are the last step's.
        let mut trig = SinCos::default();
        for k in 0..steps {
            let t = (k as f64 + 0.5) * dt;
            let (vk, wk) = (at(t, v, p.brake_mps2), at(t, omega, p.yaw_brake_rps2));
            let mid = q.yaw + wk * dt / 2.0;
            let (sin, cos) = trig.of(mid);
            q = Pose2::new(q.x + vk * cos * dt, q.y + vk * sin * dt, q.yaw + wk * dt);
            if (msgs::hypot_at_least(q.x - last.x, q.y - last.y, STEP_M)
                || (q.yaw - last.yaw).abs() >= STEP_RAD
                || k + 1 == steps)
                && poses.len() < MAX_SAMPLES
            {
                poses.push(q);
                last = q;
            }
        }
        let reverse = v < 0.0;
        let moving = v != 0.0;
        let side = p.side_margin_m;
        let ahead_m = footprint.front_m
            + if moving && !reverse {
                p.margin_m.max(side)
            } else {
                side
            };
        let behind_m = footprint.rear_m + if reverse { p.margin_m.max(side) } else { side };
        let half_width_m = footprint.half_width_m() + side;
        // Each sampled box's heading once, and the box around them all: most returns of a scan
        // are outside it and cost one comparison.
        let trig: Vec<(f64, f64)> = poses.iter().map(|q| trig.of(q.yaw)).collect();
        let mut bounds = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for (q, (sin, cos)) in poses.iter().zip(&trig) {
            for (bx, by) in [
                (ahead_m, half_width_m),
                (ahead_m, -half_width_m),
                (-behind_m, half_width_m),
                (-behind_m, -half_width_m),
            ] {
                let (x, y) = (q.x + cos * bx - sin * by, q.y + sin * bx + cos * by);
                bounds = [
                    bounds[0].min(x),
                    bounds[1].max(x),
                    bounds[2].min(y),
                    bounds[3].max(y),
                ];
            }
        }
        Field {
            poses,
            trig,
            bounds,
            ahead_m,
            behind_m,
            half_width_m,
            reach_m: s.abs() + if moving { p.margin_m } else { 0.0 },
            reverse,
        }
    }

    /// Whether `point` (body frame) lies in the field.
    pub fn contains(&self, point: Point2) -> bool {
        let b = &self.bounds;
        if point.x < b[0] || point.x > b[1] || point.y < b[2] || point.y > b[3] {
            return false;
        }
        self.poses.iter().zip(&self.trig).any(|(q, (sin, cos))| {
            let (dx, dy) = (point.x - q.x, point.y - q.y);
            let (x, y) = (cos * dx + sin * dy, -sin * dx + cos * dy);
            x <= self.ahead_m && x >= -self.behind_m && y.abs() <= self.half_width_m
        })
    }

    /// How far the field reaches beyond the footprint in the direction of travel, m.
    pub fn reach_m(&self) -> f64 {
        self.reach_m
    }

    /// The two corners of the field's leading edge (the far end's, ahead or behind as the truck
    /// travels), body frame: what a scanner must see for the field to be watched.
    pub fn leading_corners(&self) -> [Point2; 2] {
        let q = self.poses[self.poses.len() - 1];
        let x = if self.reverse {
            -self.behind_m
        } else {
            self.ahead_m
        };
        let w = self.half_width_m;
        let (sin, cos) = q.yaw.sin_cos();
        [w, -w].map(|y| Point2::new(q.x + cos * x - sin * y, q.y + sin * x + cos * y))
    }
}

/// The sine and cosine of the last angle asked, kept for the next ask of the same angle.
#[derive(Debug, Clone, Copy)]
struct SinCos {
    angle: f64,
    sin: f64,
    cos: f64,
}

impl Default for SinCos {
    fn default() -> Self {
        Self {
            angle: f64::NAN,
            sin: f64::NAN,
            cos: f64::NAN,
        }
    }
}

impl SinCos {
    /// `angle.sin_cos()`.
    fn of(&mut self, angle: f64) -> (f64, f64) {
        if angle.to_bits() != self.angle.to_bits() {
            (self.sin, self.cos) = angle.sin_cos();
            self.angle = angle;
        }
        (self.sin, self.cos)
    }
}

fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

/// The scan's returns as points in the body frame (the sensor's mount applied), without the
/// ones inside `body` grown by `padding_m` (the truck's own chassis, forks and load) and without
/// beams that saw nothing.
pub fn to_body_points(
    scan: &LaserScan,
    beams: &mut msgs::BeamDirections,
    body: Footprint,
    padding_m: f64,
    out: &mut Vec<Point2>,
) {
    out.clear();
    let m = scan.mount;
    let (ms, mc) = m.yaw.sin_cos();
    for (&r, &(sin, cos)) in scan.ranges.iter().zip(beams.of(scan)) {
        if !(r.is_finite() && r >= scan.range_min && r <= scan.range_max) {
            continue;
        }
        let (sx, sy) = (f64::from(r) * cos, f64::from(r) * sin);
        let p = Point2::new(m.x + mc * sx - ms * sy, m.y + ms * sx + mc * sy);
        if !body.contains(p, padding_m) {
            out.push(p);
        }
    }
}

/// Whether the scanner of `scan` looks toward `p` (body frame): its bearing from the mount lies
/// within the scan's angles and it is within range.
pub fn sees(scan: &LaserScan, p: Point2) -> bool {
    let m = scan.mount;
    let (dx, dy) = (p.x - m.x, p.y - m.y);
    let bearing = msgs::wrap_angle(dy.atan2(dx) - m.yaw);
    let first = f64::from(scan.angle_min);
    let last = first + f64::from(scan.angle_increment) * (scan.ranges.len().max(1) - 1) as f64;
    let (lo, hi) = if first <= last {
        (first, last)
    } else {
        (last, first)
    };
    let full = hi - lo >= std::f64::consts::TAU - 1e-6;
    (full || (bearing >= lo && bearing <= hi)) && dx.hypot(dy) <= f64::from(scan.range_max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_ahead_the_field_is_the_footprint_stretched_by_the_stopping_distance() {
        let p = SafetyParams::default();
        let fp = Footprint::UNLOADED;
        // 1 m/s: 1.2 m to stop, plus the 0.10 m margin, ahead of the 0.45 m front.
        let f = Field::protective(fp, 1.0, 0.0, &p);
        assert!((f.reach_m() - 1.3).abs() < 1e-9);
        assert!(f.contains(Point2::new(0.45 + 1.2 + 0.1 - 0.01, 0.0)));
        assert!(!f.contains(Point2::new(0.45 + 1.2 + 0.1 + 0.01, 0.0)));
        // Sides: the half width and the 1 cm side margin.
        assert!(f.contains(Point2::new(1.0, 0.405)));
        assert!(!f.contains(Point2::new(1.0, 0.415)));
        // Behind: the side margin only.
        assert!(f.contains(Point2::new(-0.925, 0.0)));
        assert!(!f.contains(Point2::new(-0.935, 0.0)));
    }

    #[test]
    fn reversing_the_field_lies_behind_and_turning_in_place_it_is_the_swept_circle() {
        let p = SafetyParams::default();
        let fp = Footprint::UNLOADED;
        let f = Field::protective(fp, -0.5, 0.0, &p);
        // 0.5 m/s: 0.1 + 0.25 = 0.35 m, plus 0.10, behind the 0.92 m rear.
        assert!(f.contains(Point2::new(-0.92 - 0.44, 0.0)));
        assert!(!f.contains(Point2::new(-0.92 - 0.46, 0.0)));
        assert!(!f.contains(Point2::new(0.48, 0.0)));
        // 1 rad/s in place: 0.2 rad of reaction, 0.25 rad of braking (0.45 rad in all). Halfway
        // through, the rear right corner (−0.92, −0.40) is where the standing box is not.
        let f = Field::protective(fp, 0.0, 1.0, &p);
        let corner = Point2::new(-0.92, -0.40);
        let (s, c) = 0.225f64.sin_cos();
        let mid = Point2::new(c * corner.x - s * corner.y, s * corner.x + c * corner.y);
        assert!(f.contains(mid));
        assert!(!Field::protective(fp, 0.0, 0.0, &p).contains(mid));
        // Turning the other way it is not swept.
        assert!(!Field::protective(fp, 0.0, -1.0, &p).contains(mid));
    }
}
