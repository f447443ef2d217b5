//! The 2D lidar: ray casting against segments, Gaussian range noise, seeded.
//!
//! Casting visits, for each segment, only the beams inside the angle the segment subtends from
//! the sensor (a wall covers up to half the beams, a box a few dozen), so a scan costs about one
//! ray–segment test per beam and wall plus a few per box, instead of beams × segments.

use std::f64::consts::TAU;

use msgs::{Frame, Header, LaserScan, Point2, Pose2};

use crate::geom::{self, Segment};
use crate::noise::Gaussian;
use crate::scenario::LidarParams;

/// A lidar: its beam table, its noise generator and its scan counter.
#[derive(Debug, Clone)]
pub struct Lidar {
    params: LidarParams,
    angle_min: f64,
    increment: f64,
    /// Beam directions in the sensor frame (cos, sin).
    beams: Vec<(f64, f64)>,
    /// Beam directions in the world, for the current scan.
    world: Vec<Point2>,
    /// Noiseless ranges of the current scan, m.
    exact: Vec<f64>,
    rng: Gaussian,
    seq: u64,
}

impl Lidar {
    /// A lidar with `params` (beams at most [`msgs::MAX_BEAMS`]: the scenario check sees to it).
    pub fn new(params: &LidarParams) -> Self {
        let angle_min = params.angle_min_rad();
        let increment = params.angle_increment_rad();
        let n = params.beams.min(msgs::MAX_BEAMS);
        let beams = (0..n)
            .map(|i| {
                let a = angle_min + i as f64 * increment;
                (a.cos(), a.sin())
            })
            .collect();
        Self {
            params: *params,
            angle_min,
            increment,
            beams,
            world: vec![Point2::default(); n],
            exact: vec![f64::INFINITY; n],
            rng: Gaussian::new(params.seed),
            seq: 0,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &LidarParams {
        &self.params
    }

    /// Noiseless ranges from a sensor at `sensor` (world pose) against `segments`, m, one per
    /// beam; `f64::INFINITY` where a beam meets nothing within range.
    pub fn cast(&mut self, sensor: Pose2, segments: &[Segment]) -> &[f64] {
        let n = self.beams.len();
        let (sy, cy) = sensor.yaw.sin_cos();
        for (w, &(c, s)) in self.world.iter_mut().zip(&self.beams) {
            *w = Point2::new(c * cy - s * sy, c * sy + s * cy);
        }
        self.exact.fill(f64::INFINITY);
        if n == 0 {
            return &self.exact;
        }
        let origin = sensor.position();
        let range = self.params.range_m;
        let inc = self.increment;
        for seg in segments {
            if seg.dist_to_point(origin) > range {
                continue;
            }
            let (ua, ub) = (geom::sub(seg.a, origin), geom::sub(seg.b, origin));
            let ta = ua.y.atan2(ua.x) - sensor.yaw;
            let tb = ub.y.atan2(ub.x) - sensor.yaw;
            // The smaller arc from one end to the other: a segment not through the sensor
            // subtends less than π.
            let mut span = msgs::wrap_angle(tb - ta);
            let mut lo = ta;
            if span < 0.0 {
                lo = tb;
                span = -span;
            }
            let d = (lo - self.angle_min).rem_euclid(TAU);
            for start in [d, d - TAU] {
                let (i0, i1) = if inc > 0.0 {
                    (
                        (start / inc).floor() - 1.0,
                        ((start + span) / inc).ceil() + 1.0,
                    )
                } else {
                    (0.0, 0.0)
                };
                if i1 < 0.0 || i0 > (n - 1) as f64 {
                    continue;
                }
                let i0 = i0.max(0.0) as usize;
                let i1 = (i1 as usize).min(n - 1);
                for i in i0..=i1 {
                    if let Some(t) = seg.ray_hit(origin, self.world[i])
                        && t < self.exact[i]
                    {
                        self.exact[i] = t;
                    }
                }
            }
        }
        for r in &mut self.exact {
            if *r > range {
                *r = f64::INFINITY;
            }
        }
        &self.exact
    }

    /// A scan from the body at `body` (world pose of the control point), stamped `stamp_ns`:
    /// noiseless ranges plus Gaussian noise (clamped at 0), `f32::INFINITY` for no return.
    pub fn scan(&mut self, body: Pose2, segments: &[Segment], stamp_ns: u64, out: &mut LaserScan) {
        let p = self.params;
        let sensor = body.compose(p.mount);
        self.cast(sensor, segments);
        out.header = Header::new(stamp_ns, self.seq, Frame::Laser);
        self.seq += 1;
        out.mount = p.mount;
        out.angle_min = self.angle_min as f32;
        out.angle_increment = self.increment as f32;
        out.range_min = p.range_min_m as f32;
        out.range_max = p.range_m as f32;
        out.ranges.clear();
        // `beams` never exceeds the capacity (see `new`).
        let _ = out.ranges.resize(self.exact.len(), f32::INFINITY);
        let std = p.noise_std_m;
        for (o, &r) in out.ranges.iter_mut().zip(&self.exact) {
            *o = if !r.is_finite() {
                f32::INFINITY
            } else if std > 0.0 {
                (r + std * self.rng.sample()).max(0.0) as f32
            } else {
                r as f32
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brute_force_agrees_with_the_angular_window() {
        // Boxes all around a sensor: every beam's nearest hit equals a test against every segment.
        let params = LidarParams {
            fov_deg: 360.0,
            beams: 720,
            ..LidarParams::default()
        };
        let mut lidar = Lidar::new(&params);
        let mut segs = Vec::new();
        for k in 0..12 {
            let a = k as f64 * 0.5;
            let c = Point2::new(3.0 * a.cos() + 0.3, 3.0 * a.sin() - 0.2);
            segs.extend(crate::geom::Rect::new(c, 0.7, 0.3, a * 1.7).edges());
        }
        segs.push(Segment::new(
            Point2::new(-10.0, 5.0),
            Point2::new(10.0, 5.0),
        ));
        let sensor = Pose2::new(0.1, 0.2, 2.9);
        let fast = lidar.cast(sensor, &segs).to_vec();
        for (i, &f) in fast.iter().enumerate() {
            // The same direction as the lidar's (rotated from the sensor frame), so that grazing
            // beams at box corners compare like with like.
            let a = params.angle_min_rad() + i as f64 * params.angle_increment_rad();
            let (sy, cy) = sensor.yaw.sin_cos();
            let dir = Point2::new(a.cos() * cy - a.sin() * sy, a.cos() * sy + a.sin() * cy);
            let slow = segs
                .iter()
                .filter_map(|s| s.ray_hit(sensor.position(), dir))
                .fold(f64::INFINITY, f64::min);
            let slow = if slow > params.range_m {
                f64::INFINITY
            } else {
                slow
            };
            assert!(
                f == slow || (f - slow).abs() < 1e-9,
                "beam {i}: {f} vs {slow}"
            );
        }
        let hits = fast.iter().filter(|r| r.is_finite()).count();
        assert!(hits > 250 && hits < 720, "{hits}");
    }
}
