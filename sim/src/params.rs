//! The simulated truck's parameters, as a scenario file gives them: the robot (footprint,
//! inertia, limits), its lidar, and the noise of its localization and odometry. The defaults are
//! the paper's forklift; the file format that reads them is [`crate::scenario`].

use forklift::Footprint;
use msgs::Pose2;

use crate::geom::Rect;

/// The forklift: footprint, inertia, actuator limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// From the control point (wheelbase centre) to the front, m. Default 0.45.
    pub front_m: f64,
    /// From the control point to the rear end of the forks, m. Default 0.92 (1.37 m in all).
    pub rear_m: f64,
    /// Width, m. Default 0.80.
    pub width_m: f64,
    /// Mass, kg, for the energy metric. Default 120.
    pub mass_kg: f64,
    /// Moment of inertia about the control point, kg·m², for the energy metric. Default 25.
    pub inertia_kgm2: f64,
    /// Largest forward or reverse speed, m/s. Default 1.0.
    pub max_speed_mps: f64,
    /// Largest longitudinal acceleration, m/s². Default 0.5.
    pub max_accel_mps2: f64,
    /// Largest yaw rate, rad/s. Default 1.0.
    pub max_yaw_rate_rps: f64,
    /// Largest yaw acceleration, rad/s². Default 2.0.
    pub max_yaw_accel_rps2: f64,
    /// Time constant of the first-order actuator lag, s. Default 0.1.
    pub lag_s: f64,
    /// Distance between the drive wheels, m (odometry). Default 0.60.
    pub track_m: f64,
    /// Whether the forks carry a load. Default false.
    pub loaded: bool,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            front_m: Footprint::UNLOADED.front_m,
            rear_m: Footprint::UNLOADED.rear_m,
            width_m: Footprint::UNLOADED.width_m,
            mass_kg: 120.0,
            inertia_kgm2: 25.0,
            max_speed_mps: 1.0,
            max_accel_mps2: 0.5,
            max_yaw_rate_rps: 1.0,
            max_yaw_accel_rps2: 2.0,
            lag_s: 0.1,
            track_m: 0.60,
            loaded: false,
        }
    }
}

impl RobotParams {
    /// The footprint rectangle with the control point at `pose`.
    pub fn footprint(&self, pose: Pose2) -> Rect {
        Rect::footprint(pose, self.front_m, self.rear_m, self.width_m)
    }
}

/// The 2D lidar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarParams {
    /// Longest range, m; beyond it a beam reads `f32::INFINITY`. Default 20.
    pub range_m: f64,
    /// Shortest valid range, m (reported in the scan). Default 0.05.
    pub range_min_m: f64,
    /// Field of view, degrees, centred on the sensor's x axis. Default 270.
    pub fov_deg: f64,
    /// Beams per revolution. Default 1081 (0.25° apart over 270°).
    pub beams: usize,
    /// Scans per second. Default 20.
    pub rate_hz: f64,
    /// Standard deviation of the Gaussian range noise, m. Default 0.01.
    pub noise_std_m: f64,
    /// Seed of the range noise. Default 7.
    pub seed: u64,
    /// Pose of the sensor in the body frame. Default 0.40 m ahead of the control point, facing
    /// forward: the rear quarter (the forks) is outside its 270° view.
    pub mount: Pose2,
}

impl Default for LidarParams {
    fn default() -> Self {
        Self {
            range_m: 20.0,
            range_min_m: 0.05,
            fov_deg: 270.0,
            beams: 1081,
            rate_hz: 20.0,
            noise_std_m: 0.01,
            seed: 7,
            mount: Pose2::new(0.40, 0.0, 0.0),
        }
    }
}

impl LidarParams {
    /// Angle of the first beam in the sensor frame, rad.
    pub fn angle_min_rad(&self) -> f64 {
        -self.fov_deg.to_radians() / 2.0
    }

    /// Angle between consecutive beams, rad: the field of view spans the first to the last beam,
    /// except a full 360° where the last beam stops one increment short of the first.
    pub fn angle_increment_rad(&self) -> f64 {
        let fov = self.fov_deg.to_radians();
        if self.beams < 2 {
            0.0
        } else if self.fov_deg >= 360.0 {
            fov / self.beams as f64
        } else {
            fov / (self.beams - 1) as f64
        }
    }
}

/// Noise of the map-frame pose that localization (SLAM) reports: truth plus white Gaussian noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizationNoise {
    /// Standard deviation of x and y, m. Default 0.01.
    pub std_m: f64,
    /// Standard deviation of the heading, rad. Default 0.0035 (0.2°).
    pub std_rad: f64,
    /// Seed. Default 11.
    pub seed: u64,
}

impl Default for LocalizationNoise {
    fn default() -> Self {
        Self {
            std_m: 0.01,
            std_rad: 0.0035,
            seed: 11,
        }
    }
}

/// Noise of the wheel speeds that odometry integrates (so that it drifts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryNoise {
    /// Standard deviation of each wheel's speed error, relative to its speed, drawn afresh each
    /// step. Default 0.01.
    pub noise_std: f64,
    /// Calibration error of the wheel radii, relative: the left wheel reads `1 + scale_error`
    /// times its speed, the right `1 − scale_error` (a slow drift to the right). Default 0.0005:
    /// about 1–2 % of the distance driven, sideways, over a 20 m corridor.
    pub scale_error: f64,
    /// Seed. Default 13.
    pub seed: u64,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        Self {
            noise_std: 0.01,
            scale_error: 0.0005,
            seed: 13,
        }
    }
}
