//! The filter: odometry predicts, the scan match corrects, and a small state machine says
//! whether the estimate can be trusted.
//!
//! The state is the map pose of the control point at the last scan's stamp, with its 3 × 3
//! covariance. At each scan:
//!
//! 1. **predict** with the odometry increment since the last scan, `u = o_prev⁻¹ ∘ o_now` (body
//!    frame), the covariance propagated through `x ∘ u` and grown by noise proportional to the
//!    distance and rotation of `u` ([`FilterParams`]) and by a small random walk in time;
//! 2. **match** the scan around the prediction ([`crate::Matcher::match_scan`]);
//! 3. **correct**: while tracking, a Kalman blend of the prediction and the match's refined pose
//!    by their covariances, if the match's quality reaches `accept_quality` and its innovation
//!    is within `gate_sigmas` (Mahalanobis) — a jump beyond that is refused; while initialising
//!    or lost, the search window is the wide one and a match of quality `regain_quality` or more
//!    replaces the estimate outright.
//!
//! **Lost**: while tracking, scans that are not accepted (quality under `accept_quality`, too
//! few beams, or refused by the gate) for `lost_hold_s` of stamps, or no scan for
//! `scan_timeout_s`, make the state [`State::Lost`]: the estimate is no longer valid and
//! [`Localizer::pose`] gives nothing. `regain_scans` successive wide matches of quality
//! `regain_quality` or more make it [`State::Tracking`] again. [`Localizer::status`] says the
//! state, why, the last quality and the covariance.

use msgs::{LaserScan, Mission, Odometry, Point2, Pose2, wrap_angle};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::matcher::{Covariance, MatchError, MatchResult, Matcher, scan_points};
use crate::odometry::{OdometryBuffer, between, dt_s};

/// The filter's tunables. `FilterParams::default()` gives the documented defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterParams {
    /// The initial map pose `[x, y, yaw]` (m, m, rad). Default none: the first mission's start
    /// ([`start_of_mission`]), or [`Localizer::set_initial_pose`].
    pub initial_pose: Option<[f64; 3]>,
    /// σ of the initial pose in x and y, m. Default 0.3.
    pub initial_std_m: f64,
    /// σ of the initial heading, degrees. Default 5.
    pub initial_std_deg: f64,
    /// σ of the distance driven, per metre driven. Default 0.05.
    pub odom_along_per_m: f64,
    /// σ sideways, per metre driven. Default 0.02.
    pub odom_lateral_per_m: f64,
    /// σ of the rotation, per radian turned. Default 0.05.
    pub odom_rot_per_rad: f64,
    /// σ of the rotation, rad per metre driven. Default 0.01.
    pub odom_rot_per_m: f64,
    /// σ of a random walk in x and y, m per √s. Default 0.01.
    pub walk_m_per_sqrt_s: f64,
    /// σ of a random walk in heading, degrees per √s. Default 0.2.
    pub walk_deg_per_sqrt_s: f64,
    /// Least quality of a match to correct the estimate while tracking; below it a scan counts
    /// towards being lost. Default 0.5.
    pub accept_quality: f64,
    /// Largest Mahalanobis distance of a correction (prediction against match); beyond it the
    /// match is a jump and refused. Default 4.
    pub gate_sigmas: f64,
    /// While tracking, scans not accepted (low quality, too few beams, gated) for this long make
    /// the state lost, s. Default 1.
    pub lost_hold_s: f64,
    /// Least quality of a wide match to set the estimate when initialising or lost. Default 0.6.
    pub regain_quality: f64,
    /// While lost, a wide match regains the pose only if it pins it down: the largest standard
    /// deviation of its position (from the scores around it) at most this, m. A corridor whose
    /// walls are all the scan sees matches at any point along it, as well as at the right one:
    /// that is no place to resume from. Default 0.08.
    pub regain_max_std_m: f64,
    /// Successive such matches to be tracking again after being lost. Default 5.
    pub regain_scans: u32,
    /// No scan for this long (odometry stamps) while tracking: lost, s. Default 1.
    pub scan_timeout_s: f64,
    /// How far odometry is extrapolated past its messages to reach a scan's stamp, s.
    /// Default 0.2.
    pub max_odom_gap_s: f64,
}

impl Default for FilterParams {
    fn default() -> Self {
        Self {
            initial_pose: None,
            initial_std_m: 0.3,
            initial_std_deg: 5.0,
            odom_along_per_m: 0.05,
            odom_lateral_per_m: 0.02,
            odom_rot_per_rad: 0.05,
            odom_rot_per_m: 0.01,
            walk_m_per_sqrt_s: 0.01,
            walk_deg_per_sqrt_s: 0.2,
            accept_quality: 0.5,
            gate_sigmas: 4.0,
            lost_hold_s: 1.0,
            regain_quality: 0.6,
            regain_max_std_m: 0.08,
            regain_scans: 5,
            scan_timeout_s: 1.0,
            max_odom_gap_s: 0.2,
        }
    }
}

/// A [`FilterParams`] value that cannot work.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{name} must be finite and {rule}, got {value}")]
pub struct FilterParamsError {
    /// The field.
    pub name: &'static str,
    /// What it must be.
    pub rule: &'static str,
    /// What it is.
    pub value: f64,
}

impl FilterParams {
    /// Checks every field; [`Localizer::new`] calls this.
    pub fn validate(&self) -> Result<(), FilterParamsError> {
        let check = |name, value: f64, ok: bool, rule| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(FilterParamsError { name, rule, value })
            }
        };
        if let Some(p) = self.initial_pose {
            for v in p {
                check("initial_pose", v, true, "a number")?;
            }
        }
        for (name, v) in [
            ("initial_std_m", self.initial_std_m),
            ("initial_std_deg", self.initial_std_deg),
            ("odom_along_per_m", self.odom_along_per_m),
            ("odom_lateral_per_m", self.odom_lateral_per_m),
            ("odom_rot_per_rad", self.odom_rot_per_rad),
            ("odom_rot_per_m", self.odom_rot_per_m),
            ("walk_m_per_sqrt_s", self.walk_m_per_sqrt_s),
            ("walk_deg_per_sqrt_s", self.walk_deg_per_sqrt_s),
            ("max_odom_gap_s", self.max_odom_gap_s),
            ("regain_max_std_m", self.regain_max_std_m),
        ] {
            check(name, v, v >= 0.0, ">= 0")?;
        }
        for (name, v) in [
            ("gate_sigmas", self.gate_sigmas),
            ("lost_hold_s", self.lost_hold_s),
            ("scan_timeout_s", self.scan_timeout_s),
        ] {
            check(name, v, v > 0.0, "> 0")?;
        }
        for (name, v) in [
            ("accept_quality", self.accept_quality),
            ("regain_quality", self.regain_quality),
        ] {
            check(name, v, (0.0..=1.0).contains(&v), "within [0, 1]")?;
        }
        check(
            "regain_scans",
            f64::from(self.regain_scans),
            self.regain_scans >= 1,
            ">= 1",
        )
    }
}

/// Whether the estimate can be used: initializing (no fix yet), tracking ([`Localizer::pose`]
/// gives it) or lost (the scans stopped matching the map). The message's own enum, so the
/// status goes out as it is.
pub type State = msgs::LocalizationState;

/// Why the state is not [`State::Tracking`] (the last cause seen).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// No initial pose: neither the parameter, nor a mission, nor a call.
    NoInitialPose,
    /// An initial pose, and no scan matched around it yet.
    AwaitingScan,
    /// No odometry around the scan's stamp.
    NoOdometry,
    /// The scan kept too few beams to be matched.
    TooFewBeams {
        /// Beams kept.
        got: usize,
    },
    /// The best match was of too low a quality.
    LowQuality {
        /// Its quality.
        quality: f64,
    },
    /// The matches were refused by the gate: they jump away from the prediction.
    Jump {
        /// Mahalanobis distance of the last one.
        sigmas: f64,
    },
    /// No scan for this long, s.
    NoScans {
        /// Seconds since the last scan.
        age_s: f64,
    },
}

/// What the filter did with one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Correction {
    /// Blended into the estimate (tracking).
    Corrected,
    /// Replaced the estimate (a wide match when initialising or lost).
    Reset,
    /// Refused by the gate (Mahalanobis distance).
    Gated(f64),
    /// Not used: too low a quality, or no match.
    Unused,
    /// Not processed: no initial pose, no odometry at its stamp, or older than the last scan.
    Skipped,
}

/// The outcome of [`Localizer::on_scan`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanOutcome {
    /// The match, if one was made.
    pub matched: Option<MatchResult>,
    /// What was done with it.
    pub correction: Correction,
    /// The state after the scan.
    pub state: State,
}

/// What the localizer says of itself: what a status message carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// The state.
    pub state: State,
    /// Why it is not tracking (`None` while tracking).
    pub reason: Option<Reason>,
    /// The quality of the last match (0 without one).
    pub quality: f64,
    /// The estimate's covariance at the last scan, map frame.
    pub covariance: Covariance,
    /// The last scan's stamp.
    pub stamp_ns: u64,
    /// For how long, in the scans' stamps, the matches have not been good enough to correct
    /// the estimate (0 while they are; it goes on counting while lost), s.
    pub poor_for_s: f64,
    /// Beams of the last scan used in its match.
    pub beams: u32,
    /// Counts since the start.
    pub counts: Counts,
}

/// What the localizer counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counts {
    /// Scans received.
    pub scans: u64,
    /// Scans matched.
    pub matched: u64,
    /// Matches that corrected or reset the estimate.
    pub accepted: u64,
    /// Matches refused by the gate.
    pub gated: u64,
    /// Scans skipped (no pose, no odometry, out of order).
    pub skipped: u64,
    /// Odometry messages refused (older than the newest).
    pub stale_odometry: u64,
    /// Times the state became lost.
    pub lost: u64,
}

#[derive(Debug, Clone, Copy)]
struct Estimate {
    pose: Pose2,
    cov: Matrix3<f64>,
    /// The odometry pose at the estimate's stamp (`None` until a scan placed it in time).
    odom: Option<Pose2>,
}

/// The localization filter over one map ([`Matcher`]).
#[derive(Debug, Clone)]
pub struct Localizer {
    matcher: Matcher,
    params: FilterParams,
    odometry: OdometryBuffer,
    estimate: Option<Estimate>,
    state: State,
    reason: Option<Reason>,
    /// While tracking: the stamp of the first of the scans not accepted since the last one that
    /// was.
    bad_since_ns: Option<u64>,
    /// Start of the current streak of poor matches, kept through a loss (for the status).
    poor_since_ns: Option<u64>,
    /// The initial pose was told (a parameter, [`Localizer::set_initial_pose`]), not guessed
    /// from a mission: the first match searches the tracking window only.
    told_start: bool,
    /// While lost: successive good wide matches.
    good_scans: u32,
    last_scan_ns: Option<u64>,
    quality: f64,
    counts: Counts,
    points: Vec<Point2>,
    beams: u32,
}

/// The control point's start for `mission`: the first point of its corridor's centre line,
/// facing along the first segment (the other way for a reverse mission, forks first). `None`
/// for a centre line of fewer than two distinct points. A mission has no start pose of its own:
/// this is a prior, good to the wide window ([`crate::MatcherParams::initial_linear_window_m`]).
pub fn start_of_mission(mission: &Mission) -> Option<Pose2> {
    let pts: &[Point2] = &mission.corridor.centre;
    let a = *pts.first()?;
    let b = pts.iter().find(|p| p.dist(a) > 1e-9)?;
    let mut yaw = (b.y - a.y).atan2(b.x - a.x);
    if mission.direction == msgs::Direction::Reverse {
        yaw = wrap_angle(yaw + std::f64::consts::PI);
    }
    Some(Pose2::new(a.x, a.y, yaw))
}

impl Localizer {
    /// The filter over `matcher`'s map with `params` (and, if it names one, the initial pose).
    pub fn new(matcher: Matcher, params: FilterParams) -> Result<Self, FilterParamsError> {
        params.validate()?;
        let mut l = Self {
            matcher,
            params,
            odometry: OdometryBuffer::new(),
            estimate: None,
            state: State::Initializing,
            reason: Some(Reason::NoInitialPose),
            bad_since_ns: None,
            poor_since_ns: None,
            told_start: false,
            good_scans: 0,
            last_scan_ns: None,
            quality: 0.0,
            counts: Counts::default(),
            points: Vec::with_capacity(msgs::MAX_BEAMS),
            beams: 0,
        };
        if let Some([x, y, yaw]) = params.initial_pose {
            l.set_initial_pose(Pose2::new(x, y, yaw));
        }
        Ok(l)
    }

    /// The matcher.
    pub fn matcher(&self) -> &Matcher {
        &self.matcher
    }

    /// The tunables.
    pub fn params(&self) -> &FilterParams {
        &self.params
    }

    /// Starts over from `pose` (map frame) with the initial σ: the next scan is searched over the
    /// wide window, and a good match there makes the state tracking.
    pub fn set_initial_pose(&mut self, pose: Pose2) {
        self.start_at(pose);
        self.told_start = true;
    }

    fn start_at(&mut self, pose: Pose2) {
        self.told_start = false;
        let s = self.params.initial_std_m;
        let r = self.params.initial_std_deg.to_radians();
        self.estimate = Some(Estimate {
            pose,
            cov: Matrix3::from_diagonal(&Vector3::new(s * s, s * s, r * r)),
            odom: None,
        });
        self.state = State::Initializing;
        self.reason = Some(Reason::AwaitingScan);
        self.bad_since_ns = None;
        self.good_scans = 0;
    }

    /// A mission: its start ([`start_of_mission`]) is the initial pose if there is none yet
    /// (no parameter, no earlier mission or call). Later missions change nothing.
    pub fn on_mission(&mut self, mission: &Mission) {
        if self.estimate.is_none()
            && let Some(p) = start_of_mission(mission)
        {
            self.start_at(p);
        }
    }

    /// An odometry message (any frame: only its increments are used). Returns `false` if it was
    /// refused as older than the newest. While tracking, no scan for `scan_timeout_s` of its
    /// stamps makes the state lost.
    pub fn on_odometry(&mut self, odom: &Odometry) -> bool {
        if !self.odometry.push(*odom) {
            self.counts.stale_odometry += 1;
            return false;
        }
        if self.state == State::Tracking
            && let Some(t) = self.last_scan_ns
        {
            let age_s = dt_s(t, odom.header.stamp_ns);
            if age_s >= self.params.scan_timeout_s {
                self.lose(Reason::NoScans { age_s });
            }
        }
        true
    }

    /// A laser scan: predict, match, correct, and update the state.
    pub fn on_scan(&mut self, scan: &LaserScan) -> ScanOutcome {
        self.counts.scans += 1;
        let t = scan.header.stamp_ns;
        let skipped = |l: &mut Self| {
            l.counts.skipped += 1;
            ScanOutcome {
                matched: None,
                correction: Correction::Skipped,
                state: l.state,
            }
        };
        if self.last_scan_ns.is_some_and(|last| t <= last) {
            return skipped(self);
        }
        let Some(odom_now) = self.odometry.at(t, self.params.max_odom_gap_s) else {
            if self.state == State::Initializing {
                self.reason = Some(Reason::NoOdometry);
            }
            return skipped(self);
        };
        let Some(mut est) = self.estimate else {
            self.reason = Some(Reason::NoInitialPose);
            return skipped(self);
        };
        // 1. Predict.
        if let (Some(prev), Some(prev_t)) = (est.odom, self.last_scan_ns) {
            self.predict(&mut est, between(prev, odom_now), dt_s(prev_t, t).max(0.0));
        }
        est.odom = Some(odom_now);
        self.last_scan_ns = Some(t);

        // 2. Match.
        scan_points(scan, self.matcher.params(), &mut self.points);
        self.beams = self.points.len() as u32;
        // A guessed start, or a lost estimate, is searched for widely. A told start is trusted to
        // the tracking window: in a wide one, a box's unseen back face lines up with the scan's
        // hits on its front as well as the front face does (a likelihood field does not know
        // which side of a line is free), and the far candidate can win by a rounding.
        let wide = match self.state {
            State::Tracking => false,
            State::Initializing => !self.told_start,
            State::Lost => true,
        };
        let window = if wide {
            self.matcher.params().initial_window()
        } else {
            self.matcher.params().tracking_window()
        };
        let matched = match self.matcher.match_scan(&self.points, est.pose, window) {
            Ok(m) => {
                self.counts.matched += 1;
                self.quality = m.quality;
                Ok(m)
            }
            Err(e) => {
                self.quality = 0.0;
                Err(e)
            }
        };

        // 3. Correct.
        let p = self.params;
        let (correction, cause) = match &matched {
            Err(MatchError::TooFewBeams { got, .. }) => {
                (Correction::Unused, Reason::TooFewBeams { got: *got })
            }
            Ok(m) if self.state != State::Tracking => {
                let pinned = self.state != State::Lost
                    || position_std_m(&m.covariance) <= p.regain_max_std_m;
                if m.quality >= p.regain_quality && pinned {
                    est.pose = m.refined;
                    est.cov = to_matrix(&m.covariance);
                    (Correction::Reset, Reason::LowQuality { quality: m.quality })
                } else {
                    (
                        Correction::Unused,
                        Reason::LowQuality { quality: m.quality },
                    )
                }
            }
            Ok(m) if m.quality >= p.accept_quality => match kalman(&mut est, m, p.gate_sigmas) {
                Ok(()) => (
                    Correction::Corrected,
                    Reason::LowQuality { quality: m.quality },
                ),
                Err(sigmas) => (Correction::Gated(sigmas), Reason::Jump { sigmas }),
            },
            Ok(m) => (
                Correction::Unused,
                Reason::LowQuality { quality: m.quality },
            ),
        };
        match correction {
            Correction::Corrected | Correction::Reset => self.counts.accepted += 1,
            Correction::Gated(_) => self.counts.gated += 1,
            _ => {}
        }
        self.estimate = Some(est);

        // 4. The state.
        match self.state {
            State::Initializing => {
                if correction == Correction::Reset {
                    self.track();
                } else {
                    self.reason = Some(cause);
                }
            }
            State::Tracking => {
                if correction == Correction::Corrected {
                    self.bad_since_ns = None;
                    self.poor_since_ns = None;
                } else {
                    self.poor_since_ns.get_or_insert(t);
                    let since = *self.bad_since_ns.get_or_insert(t);
                    if dt_s(since, t) >= p.lost_hold_s {
                        self.lose(cause);
                    }
                }
            }
            State::Lost => {
                if correction == Correction::Reset {
                    self.good_scans += 1;
                    if self.good_scans >= p.regain_scans {
                        self.track();
                    }
                } else {
                    self.good_scans = 0;
                    self.reason = Some(cause);
                }
            }
        }
        ScanOutcome {
            matched: matched.ok(),
            correction,
            state: self.state,
        }
    }

    /// The map pose now — the estimate at the last scan advanced by odometry to the newest
    /// odometry message, with that message's stamp and twist, in [`msgs::Frame::Map`] — while
    /// tracking; `None` otherwise (the header's `seq` is left 0 for the sender to number).
    pub fn pose(&self) -> Option<Odometry> {
        if self.state != State::Tracking {
            return None;
        }
        let est = self.estimate?;
        let latest = self.odometry.latest()?;
        let pose = match est.odom {
            Some(o) => est.pose.compose(between(o, latest.pose)),
            None => est.pose,
        };
        Some(Odometry {
            header: msgs::Header::new(latest.header.stamp_ns, 0, msgs::Frame::Map),
            pose,
            twist: latest.twist,
        })
    }

    /// The estimate at the last scan, valid or not (`None` before an initial pose).
    pub fn estimate(&self) -> Option<Pose2> {
        self.estimate.map(|e| e.pose)
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The state, why, the last quality, the covariance and the counts.
    pub fn status(&self) -> Status {
        Status {
            state: self.state,
            reason: if self.state == State::Tracking {
                None
            } else {
                self.reason
            },
            quality: self.quality,
            covariance: self
                .estimate
                .map(|e| from_matrix(&e.cov))
                .unwrap_or([[0.0; 3]; 3]),
            stamp_ns: self.last_scan_ns.unwrap_or(0),
            poor_for_s: match (self.poor_since_ns, self.last_scan_ns) {
                (Some(since), Some(last)) => dt_s(since, last).max(0.0),
                _ => 0.0,
            },
            beams: self.beams,
            counts: self.counts,
        }
    }

    fn track(&mut self) {
        self.state = State::Tracking;
        self.reason = None;
        self.bad_since_ns = None;
        self.poor_since_ns = None;
        self.good_scans = 0;
    }

    fn lose(&mut self, reason: Reason) {
        self.state = State::Lost;
        self.reason = Some(reason);
        self.bad_since_ns = None;
        self.good_scans = 0;
        self.counts.lost += 1;
    }

    /// `est ∘ u`, its covariance through the Jacobians plus the noise of `u` and of `dt` s.
    fn predict(&self, est: &mut Estimate, u: Pose2, dt: f64) {
        let p = &self.params;
        let (s, c) = est.pose.yaw.sin_cos();
        let jx = Matrix3::new(
            1.0,
            0.0,
            -s * u.x - c * u.y,
            0.0,
            1.0,
            c * u.x - s * u.y,
            0.0,
            0.0,
            1.0,
        );
        let ju = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let d = u.x.hypot(u.y);
        let turn = u.yaw.abs();
        let along = p.odom_along_per_m * d;
        let lateral = p.odom_lateral_per_m * d;
        let rot = p.odom_rot_per_rad * turn + p.odom_rot_per_m * d;
        let q = Matrix3::from_diagonal(&Vector3::new(along * along, lateral * lateral, rot * rot));
        let walk_m = p.walk_m_per_sqrt_s * p.walk_m_per_sqrt_s * dt;
        let walk_r = p.walk_deg_per_sqrt_s.to_radians().powi(2) * dt;
        let walk = Matrix3::from_diagonal(&Vector3::new(walk_m, walk_m, walk_r));
        est.pose = est.pose.compose(u);
        est.cov = jx * est.cov * jx.transpose() + ju * q * ju.transpose() + walk;
    }
}

/// The Kalman correction of `est` by the match `m` (the pose is observed directly, `H = I`);
/// `Err(mahalanobis)` if the innovation is beyond `gate` σ.
fn kalman(est: &mut Estimate, m: &MatchResult, gate: f64) -> Result<(), f64> {
    let r = to_matrix(&m.covariance);
    let s = est.cov + r;
    let Some(s_inv) = s.try_inverse() else {
        return Err(f64::INFINITY);
    };
    let nu = Vector3::new(
        m.refined.x - est.pose.x,
        m.refined.y - est.pose.y,
        wrap_angle(m.refined.yaw - est.pose.yaw),
    );
    let d2 = (nu.transpose() * s_inv * nu)[(0, 0)];
    if !d2.is_finite() {
        return Err(f64::INFINITY);
    }
    let sigmas = d2.max(0.0).sqrt();
    if sigmas > gate {
        return Err(sigmas);
    }
    let k = est.cov * s_inv;
    let dx = k * nu;
    est.pose = Pose2::new(
        est.pose.x + dx[0],
        est.pose.y + dx[1],
        wrap_angle(est.pose.yaw + dx[2]),
    );
    let p = (Matrix3::identity() - k) * est.cov;
    est.cov = (p + p.transpose()) * 0.5;
    Ok(())
}

fn to_matrix(c: &Covariance) -> Matrix3<f64> {
    Matrix3::from_fn(|r, k| c[r][k])
}

fn from_matrix(m: &Matrix3<f64>) -> Covariance {
    let mut c = [[0.0; 3]; 3];
    for (r, row) in c.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = m[(r, k)];
        }
    }
    c
}

/// The largest standard deviation of the position in `cov` (its 2 × 2 block's larger
/// eigenvalue, square-rooted), m.
fn position_std_m(cov: &[[f64; 3]; 3]) -> f64 {
    let (a, b, d) = (cov[0][0], cov[0][1], cov[1][1]);
    let half = 0.5 * (a - d);
    (0.5 * (a + d) + (half * half + b * b).sqrt())
        .max(0.0)
        .sqrt()
}
