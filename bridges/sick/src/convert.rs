//! A scan telegram as the stack's [`LaserScan`], and back (what the emulator sends).
//!
//! **Angles.** SICK's LMS1xx, LMS5xx, TiM5xx and TiM7xx give a channel's start angle in their
//! own frame, where 90° is straight ahead of the scanner (0° to its right), angles growing
//! counter-clockwise seen from above, so that a 270° scanner reports −45° … 225°. The message's
//! angles are counter-clockwise from the sensor's x axis, which points ahead. So
//! `angle = sick_angle − 90°` and the increment keeps its sign. This is the −π/2 "scan angle
//! shift", without mirroring, that SICK's `sick_scan_xd` driver applies to these four families,
//! and the `startAngle − π/2` of the `LMS1xx` ROS driver; a telegram's −45° first beam becomes
//! −135°, the message's angle_min for a 270° scanner looking ahead.
//!
//! **Upside down.** A scanner mounted upside down (rolled half a turn about its forward axis)
//! sees the world mirrored: its angle `a` is `−a` in the upright sensor frame. The beams are
//! then given in reverse order, from `−(last angle)` up by the same positive increment, so the
//! message keeps a positive increment.
//!
//! **Ranges.** A distance is `value × scale factor + scale offset` millimetres (the offset is 0
//! on every device seen), converted to metres. A value of 0 is no return (`f32::INFINITY`:
//! free up to the range). Values 1 to 15 are invalid readings (1: dazzled, e.g. by a reflector;
//! 2–15 reserved) — not known to be free, they are `NaN`, which the stack drops as unknown
//! rather than clearing space with them.

use msgs::{Header, LaserScan, MAX_BEAMS, Pose2};

use crate::cola::{Channel, DIST1, RSSI1, ScanData};

/// Values below this are not distances (see the module's doc).
pub const FIRST_VALID_VALUE: u16 = 16;

/// How a scanner's telegrams become [`LaserScan`]s: what the telegram does not say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanConfig {
    /// The sensor's pose in the body frame. Default: at the control point, facing ahead.
    pub mount: Pose2,
    /// Shortest valid range, m (written into the message). Default 0.05.
    pub range_min_m: f32,
    /// Longest valid range, m (written into the message). Default 20.
    pub range_max_m: f32,
    /// Mounted upside down. Default false.
    pub upside_down: bool,
}

impl Default for ScanConfig {
    fn default() -> Self {
        Self {
            mount: Pose2::default(),
            range_min_m: 0.05,
            range_max_m: 20.0,
            upside_down: false,
        }
    }
}

/// Why a scan telegram could not become a [`LaserScan`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    /// No `DIST1` channel (the scanner was configured without distances).
    #[error("no DIST1 channel in the scan")]
    NoDistances,
    /// A scan with no beams.
    #[error("DIST1 has no values")]
    Empty,
    /// More beams than a message holds.
    #[error("{beams} beams, more than the {max} a scan message holds")]
    TooManyBeams {
        /// Beams in the telegram.
        beams: usize,
        /// [`MAX_BEAMS`].
        max: usize,
    },
    /// A scale factor that is not a positive finite number, or an offset that is not finite.
    #[error("DIST1 scale factor {factor} / offset {offset} unusable")]
    Scale {
        /// The factor.
        factor: f32,
        /// The offset.
        offset: f32,
    },
    /// Several beams but no angle between them.
    #[error("DIST1 angular step is 0 with {beams} beams")]
    ZeroStep {
        /// Beams in the telegram.
        beams: usize,
    },
    /// A message that cannot be written as a telegram (emulator side).
    #[error("cannot encode the scan: {0}")]
    Unencodable(String),
}

/// 1/10 000 degree in radians.
const TENTH_MILLIDEG_RAD: f64 = std::f64::consts::PI / 180.0 / 10_000.0;

/// Writes the `DIST1` channel of `data` into `out` (which keeps its header as `header`).
pub fn to_laser_scan(
    data: &ScanData,
    cfg: &ScanConfig,
    header: Header,
    out: &mut LaserScan,
) -> Result<(), ConvertError> {
    let ch = data.channel16(&DIST1).ok_or(ConvertError::NoDistances)?;
    let n = ch.values.len();
    if n == 0 {
        return Err(ConvertError::Empty);
    }
    if n > MAX_BEAMS {
        return Err(ConvertError::TooManyBeams {
            beams: n,
            max: MAX_BEAMS,
        });
    }
    let (factor, offset) = (ch.scale_factor, ch.scale_offset);
    if !(factor.is_finite() && factor > 0.0 && offset.is_finite()) {
        return Err(ConvertError::Scale { factor, offset });
    }
    if ch.angular_step == 0 && n > 1 {
        return Err(ConvertError::ZeroStep { beams: n });
    }
    let step = f64::from(ch.angular_step) * TENTH_MILLIDEG_RAD;
    let first = f64::from(ch.start_angle) * TENTH_MILLIDEG_RAD - std::f64::consts::FRAC_PI_2;
    let range = |v: u16| -> f32 {
        match v {
            0 => f32::INFINITY,
            v if v < FIRST_VALID_VALUE => f32::NAN,
            v => ((f64::from(v) * f64::from(factor) + f64::from(offset)) / 1000.0) as f32,
        }
    };
    out.header = header;
    out.mount = cfg.mount;
    out.range_min = cfg.range_min_m;
    out.range_max = cfg.range_max_m;
    out.angle_increment = step as f32;
    out.ranges.clear();
    if cfg.upside_down {
        out.angle_min = (-(first + (n - 1) as f64 * step)) as f32;
        for &v in ch.values.iter().rev() {
            // n ≤ MAX_BEAMS was checked.
            let _ = out.ranges.push(range(v));
        }
    } else {
        out.angle_min = first as f32;
        for &v in &ch.values {
            let _ = out.ranges.push(range(v));
        }
    }
    Ok(())
}

/// What an emulated scanner says about itself in each telegram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceInfo {
    /// Serial number. Default 0x0123_4567.
    pub serial_number: u32,
    /// Scan frequency, Hz. Default 20 (the simulator's).
    pub scan_frequency_hz: f64,
    /// Remission sent for beams that hit something (`RSSI1`, 8 bits), none when `None`.
    /// Default `Some(200)`.
    pub rssi: Option<u8>,
}

impl Default for DeviceInfo {
    fn default() -> Self {
        Self {
            serial_number: 0x0123_4567,
            scan_frequency_hz: 20.0,
            rssi: Some(200),
        }
    }
}

/// The telegram an upright scanner would send for `scan` (the inverse of [`to_laser_scan`]
/// without a mount): distances in millimetres with scale factor 1, no return (and anything not
/// finite, or beyond 65.535 m) as 0, ranges under 16 mm as 16 mm; angles to the 1/10 000°;
/// the counters from the header's sequence number, the start-up time from its stamp (µs,
/// wrapping).
pub fn from_laser_scan(scan: &LaserScan, dev: &DeviceInfo) -> Result<ScanData, ConvertError> {
    let n = scan.ranges.len();
    if n == 0 {
        return Err(ConvertError::Empty);
    }
    let step = f64::from(scan.angle_increment) / TENTH_MILLIDEG_RAD;
    if !(step.is_finite() && step.round() >= 1.0 && step.round() <= f64::from(u16::MAX)) {
        return Err(ConvertError::Unencodable(format!(
            "angle increment {} rad is not 0.0001° to 6.5535°",
            scan.angle_increment
        )));
    }
    let start = (f64::from(scan.angle_min) + std::f64::consts::FRAC_PI_2) / TENTH_MILLIDEG_RAD;
    if !(start.is_finite() && start.abs() < f64::from(i32::MAX)) {
        return Err(ConvertError::Unencodable(format!(
            "angle_min {} rad",
            scan.angle_min
        )));
    }
    let mm = |r: f32| -> u16 {
        if !r.is_finite() || r <= 0.0 {
            0
        } else {
            let v = (f64::from(r) * 1000.0).round();
            if v > f64::from(u16::MAX) {
                0
            } else {
                (v as u16).max(FIRST_VALID_VALUE)
            }
        }
    };
    let dist: Vec<u16> = scan.ranges.iter().map(|&r| mm(r)).collect();
    let hz = if dev.scan_frequency_hz.is_finite() && dev.scan_frequency_hz > 0.0 {
        dev.scan_frequency_hz
    } else {
        0.0
    };
    let mut channels8 = Vec::new();
    if let Some(level) = dev.rssi {
        channels8.push(Channel {
            name: RSSI1,
            scale_factor: 1.0,
            scale_offset: 0.0,
            start_angle: start.round() as i32,
            angular_step: step.round() as u16,
            values: dist
                .iter()
                .map(|&d| if d == 0 { 0 } else { level })
                .collect(),
        });
    }
    let seq = scan.header.seq as u16;
    let t_us = (scan.header.stamp_ns / 1000) as u32;
    Ok(ScanData {
        serial_number: dev.serial_number,
        telegram_counter: seq,
        scan_counter: seq,
        time_since_startup_us: t_us,
        time_of_transmission_us: t_us,
        scan_frequency: (hz * 100.0).round() as u32,
        // Beams per second over the whole turn, in units of 100 Hz.
        measurement_frequency: if step > 0.0 {
            (hz * 3_600_000.0 / step.round() / 100.0).round() as u32
        } else {
            0
        },
        channels16: vec![Channel {
            name: DIST1,
            scale_factor: 1.0,
            scale_offset: 0.0,
            start_angle: start.round() as i32,
            angular_step: step.round() as u16,
            values: dist,
        }],
        channels8,
        ..ScanData::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Frame, zeroed_box};

    fn data(start: i32, step: u16, values: Vec<u16>) -> ScanData {
        ScanData {
            channels16: vec![Channel {
                name: DIST1,
                scale_factor: 1.0,
                scale_offset: 0.0,
                start_angle: start,
                angular_step: step,
                values,
            }],
            ..ScanData::default()
        }
    }

    #[test]
    fn the_lms1xx_first_beam_at_minus_45_is_135_degrees_right_of_ahead() {
        // −45° in the scanner's angles, 0.5° apart: the second beam at −44.5°, the last (541st)
        // at 225°.
        let d = data(-450_000, 5000, vec![1000; 541]);
        let mut s: Box<LaserScan> = zeroed_box();
        to_laser_scan(&d, &ScanConfig::default(), Header::default(), &mut s).unwrap();
        assert!((f64::from(s.angle_min) - (-135f64).to_radians()).abs() < 1e-6);
        assert!((f64::from(s.angle_increment) - 0.5f64.to_radians()).abs() < 1e-7);
        let last = f64::from(s.angle_min) + 540.0 * f64::from(s.angle_increment);
        assert!((last - 135f64.to_radians()).abs() < 1e-4, "{last}");
        assert_eq!(s.ranges.len(), 541);
        assert_eq!(s.ranges[0], 1.0);
    }

    #[test]
    fn upside_down_mirrors_the_beams_and_keeps_the_increment_positive() {
        // Beams at sick 90° (ahead), 95°, 100° → message 0°, 5°, 10°; upside down they are at
        // 0°, −5°, −10°: given from −10° up, ranges reversed.
        let d = data(900_000, 50_000, vec![1000, 2000, 3000]);
        let cfg = ScanConfig {
            upside_down: true,
            ..ScanConfig::default()
        };
        let mut s: Box<LaserScan> = zeroed_box();
        to_laser_scan(&d, &cfg, Header::new(5, 1, Frame::Laser), &mut s).unwrap();
        assert!((f64::from(s.angle_min) - (-10f64).to_radians()).abs() < 1e-6);
        assert!((f64::from(s.angle_increment) - 5f64.to_radians()).abs() < 1e-6);
        assert_eq!(&s.ranges[..], &[3.0, 2.0, 1.0]);
    }

    #[test]
    fn zero_is_no_return_small_values_are_invalid_and_the_factor_scales_to_mm() {
        let mut d = data(0, 10_000, vec![0, 1, 15, 16, 2000]);
        d.channels16[0].scale_factor = 2.0;
        let mut s: Box<LaserScan> = zeroed_box();
        to_laser_scan(&d, &ScanConfig::default(), Header::default(), &mut s).unwrap();
        assert_eq!(s.ranges[0], f32::INFINITY);
        assert!(s.ranges[1].is_nan() && s.ranges[2].is_nan());
        assert_eq!(s.ranges[3], 0.032);
        assert_eq!(s.ranges[4], 4.0);
    }

    #[test]
    fn more_beams_than_a_message_holds_is_refused() {
        let d = data(0, 1, vec![100; MAX_BEAMS + 1]);
        let mut s: Box<LaserScan> = zeroed_box();
        assert_eq!(
            to_laser_scan(&d, &ScanConfig::default(), Header::default(), &mut s),
            Err(ConvertError::TooManyBeams {
                beams: MAX_BEAMS + 1,
                max: MAX_BEAMS
            })
        );
        let d = data(0, 1, vec![100; MAX_BEAMS]);
        assert!(to_laser_scan(&d, &ScanConfig::default(), Header::default(), &mut s).is_ok());
    }
}
