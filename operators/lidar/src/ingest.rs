//! One scan in, obstacle hits and free-space rays out.

use std::fmt;
use std::ops::AddAssign;

use msgs::{Frame, Header, LaserScan, ObstaclePoints, Point2, Pose2};

use crate::params::{LidarParams, Load, ParamsError};

/// Where the robot was when the scan was taken, and in which frame to write the points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanContext {
    /// Pose of the control point in `frame` at the scan's stamp (from localization or odometry;
    /// [`crate::pose_at`] and [`crate::interpolate_pose`] bring an [`msgs::Odometry`] to the
    /// stamp).
    pub pose: Pose2,
    /// The frame of `pose`, written into the output header ([`Frame::Map`] for the costmap).
    pub frame: Frame,
    /// Whether the forks carry a load: picks the body box to filter out.
    pub load: Load,
}

/// What happened to the beams of one scan (or, summed, of many).
///
/// `beams == hits + free + dropped()` always holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScanStats {
    /// Beams in the scan.
    pub beams: u64,
    /// Beams with a valid return outside the body box: written to `hits`.
    pub hits: u64,
    /// Beams with no return (infinite, or beyond the maximum range): written to `free`.
    pub free: u64,
    /// Dropped: the range was NaN.
    pub nan: u64,
    /// Dropped: the range was below the minimum range (too close to trust, or negative).
    pub too_short: u64,
    /// Dropped: the return lies inside the robot's own body box (chassis, forks, load).
    pub on_body: u64,
    /// Dropped: the output list was full (cannot happen with the message's capacities; counted
    /// rather than assumed).
    pub overflow: u64,
}

impl ScanStats {
    /// Beams dropped for any reason.
    pub fn dropped(&self) -> u64 {
        self.nan + self.too_short + self.on_body + self.overflow
    }
}

impl AddAssign for ScanStats {
    fn add_assign(&mut self, o: ScanStats) {
        self.beams += o.beams;
        self.hits += o.hits;
        self.free += o.free;
        self.nan += o.nan;
        self.too_short += o.too_short;
        self.on_body += o.on_body;
        self.overflow += o.overflow;
    }
}

impl fmt::Display for ScanStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} beams: {} hits, {} free, dropped {} NaN, {} too short, {} on the body",
            self.beams, self.hits, self.free, self.nan, self.too_short, self.on_body
        )?;
        if self.overflow > 0 {
            write!(f, ", {} over capacity", self.overflow)?;
        }
        Ok(())
    }
}

/// Everything an [`LidarIngest`] has processed since it was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScanTotals {
    /// Scans turned into points.
    pub scans: u64,
    /// Scans refused with a [`ScanError`] (their beams are not in `beams`).
    pub rejected: u64,
    /// The beams of the accepted scans.
    pub beams: ScanStats,
}

/// A scan, or the pose that goes with it, that cannot be turned into points. The output is left
/// as it was.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// The robot pose has a NaN or infinite component.
    #[error("robot pose is not finite: {0:?}")]
    NonFinitePose(Pose2),
    /// The sensor mount has a NaN or infinite component.
    #[error("lidar mount is not finite: {0:?}")]
    NonFiniteMount(Pose2),
    /// The beam angles are not finite.
    #[error("beam angles are not finite (angle_min {angle_min}, angle_increment {increment})")]
    BeamAngles {
        /// `angle_min` of the scan.
        angle_min: f32,
        /// `angle_increment` of the scan.
        increment: f32,
    },
    /// The range limits in force (the scan's, or the overrides) are NaN, negative or not ordered.
    #[error("range limits unusable: min {min} m, max {max} m")]
    RangeLimits {
        /// The minimum range in force, m.
        min: f64,
        /// The maximum range in force, m.
        max: f64,
    },
}

/// The lidar ingest: a plain struct with a step function (one scan per step).
#[derive(Debug, Clone)]
pub struct LidarIngest {
    params: LidarParams,
    totals: ScanTotals,
    beams: msgs::BeamDirections,
}

impl LidarIngest {
    /// An ingest with `params`, checked first.
    pub fn new(params: LidarParams) -> Result<Self, ParamsError> {
        params.validate()?;
        Ok(Self {
            params,
            totals: ScanTotals::default(),
            beams: msgs::BeamDirections::default(),
        })
    }

    /// The parameters in force.
    pub fn params(&self) -> &LidarParams {
        &self.params
    }

    /// What has been processed so far.
    pub fn totals(&self) -> &ScanTotals {
        &self.totals
    }

    /// Turns `scan`, taken with the robot at `ctx.pose`, into points in `ctx.frame`, written
    /// over `out` (build it once with [`msgs::zeroed_box`]; it is large).
    ///
    /// Per beam `i` at angle `angle_min + i·angle_increment` in the sensor frame, with range `r`:
    /// - NaN: dropped ([`ScanStats::nan`]);
    /// - `r < min`: dropped ([`ScanStats::too_short`]);
    /// - infinite or `r > max`: no return; a `free` endpoint at `min(clear_range_m, max)` from
    ///   the sensor;
    /// - otherwise the endpoint, if it lies inside the body box for `ctx.load` grown by
    ///   `padding_m`, is dropped ([`ScanStats::on_body`]), else it is a `hits` point.
    ///
    /// `min`/`max` are the scan's `range_min`/`range_max` unless the parameters override them.
    /// The header gets the scan's stamp and sequence number and `ctx.frame`; `sensor` is the
    /// sensor's position in that frame. On error `out` is not touched.
    pub fn step(
        &mut self,
        scan: &LaserScan,
        ctx: &ScanContext,
        out: &mut ObstaclePoints,
    ) -> Result<ScanStats, ScanError> {
        match ingest(&self.params, scan, self.beams.of(scan), ctx, out) {
            Ok(stats) => {
                self.totals.scans += 1;
                self.totals.beams += stats;
                Ok(stats)
            }
            Err(e) => {
                self.totals.rejected += 1;
                Err(e)
            }
        }
    }
}

fn finite_pose(p: Pose2) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.yaw.is_finite()
}

/// `dirs`: the beams' directions ([`msgs::BeamDirections`]).
fn ingest(
    params: &LidarParams,
    scan: &LaserScan,
    dirs: &[(f64, f64)],
    ctx: &ScanContext,
    out: &mut ObstaclePoints,
) -> Result<ScanStats, ScanError> {
    if !finite_pose(ctx.pose) {
        return Err(ScanError::NonFinitePose(ctx.pose));
    }
    if !finite_pose(scan.mount) {
        return Err(ScanError::NonFiniteMount(scan.mount));
    }
    if !(scan.angle_min.is_finite() && scan.angle_increment.is_finite()) {
        return Err(ScanError::BeamAngles {
            angle_min: scan.angle_min,
            increment: scan.angle_increment,
        });
    }
    let min = params.range_min_m.unwrap_or(f64::from(scan.range_min));
    let max = params.range_max_m.unwrap_or(f64::from(scan.range_max));
    // `max` may be +inf (a sensor that never saturates); NaN fails every comparison.
    if !(min.is_finite() && min >= 0.0 && max > min) {
        return Err(ScanError::RangeLimits { min, max });
    }
    let clear_m = params.clear_range_m.min(max);
    let body = params.footprint(ctx.load);
    let sensor = ctx.pose.compose(scan.mount);

    out.header = Header::new(scan.header.stamp_ns, scan.header.seq, ctx.frame);
    out.sensor = sensor.position();
    out.hits.clear();
    out.free.clear();

    let mut stats = ScanStats {
        beams: scan.ranges.len() as u64,
        ..ScanStats::default()
    };
    for (&r, &(sin, cos)) in scan.ranges.iter().zip(dirs) {
        let r = f64::from(r);
        let (list, point, count) = if r.is_nan() {
            stats.nan += 1;
            continue;
        } else if r < min {
            stats.too_short += 1;
            continue;
        } else if r.is_infinite() || r > max {
            let p = sensor.transform(Point2::new(clear_m * cos, clear_m * sin));
            (&mut out.free, p, &mut stats.free)
        } else {
            let in_body = scan.mount.transform(Point2::new(r * cos, r * sin));
            if body.contains(in_body, params.padding_m) {
                stats.on_body += 1;
                continue;
            }
            (&mut out.hits, ctx.pose.transform(in_body), &mut stats.hits)
        };
        match list.push(point) {
            Ok(()) => *count += 1,
            Err(_) => stats.overflow += 1,
        }
    }
    Ok(stats)
}
