//! The operators' parameters as a dataflow file gives them, and their checks: every refusal
//! says which parameter and why; names are never resolved (an address is an IP and a port).

use std::net::SocketAddr;
use std::time::Duration;

use serde::Deserialize;

use crate::cola::{Framing, Login};
use crate::convert::{DeviceInfo, ScanConfig};
use crate::driver::DriverConfig;
use crate::emulator::{EmulatorConfig, check_loopback};
use crate::scanner::ScannerConfig;

pub use forklift::bridge::MountParams;

/// Parameters of `sick_scanner`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScannerParams {
    /// The scanner's IP address and port. Default `127.0.0.1:2112`.
    #[serde(default = "default_address")]
    pub address: String,
    /// `binary` (CoLa-B, port 2112; the default) or `ascii` (CoLa-A, port 2111).
    #[serde(default)]
    pub framing: Framing,
    /// The sensor's pose on the truck. Default at the control point, facing ahead.
    #[serde(default)]
    pub mount: MountParams,
    /// No scan for this long: stop publishing scans, ms. Default 200.
    #[serde(default = "default_timeout_ms")]
    pub timeout_ms: u64,
    /// Log in with this user level (3: authorised client) before streaming. Default none.
    #[serde(default)]
    pub login_level: Option<u8>,
    /// The password's hash for `login_level`, 8 hexadecimal digits (e.g. `F4724744`).
    #[serde(default)]
    pub password_hash: Option<String>,
    /// Shortest valid range, m. Default 0.05.
    #[serde(default = "default_range_min")]
    pub range_min_m: f32,
    /// Longest valid range, m. Default 20.
    #[serde(default = "default_range_max")]
    pub range_max_m: f32,
    /// Mounted upside down. Default false.
    #[serde(default)]
    pub upside_down: bool,
}

/// Parameters of `sick_emulator`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmulatorParams {
    /// Where to listen: a loopback IP address and port. Default `127.0.0.1:2112`.
    #[serde(default = "default_address")]
    pub listen: String,
    /// The scan frequency it reports, Hz. Default 20.
    #[serde(default = "default_frequency")]
    pub scan_frequency_hz: f64,
    /// Accept only this login level (with `password_hash`). Default: any login.
    #[serde(default)]
    pub login_level: Option<u8>,
    /// The password hash it accepts, 8 hexadecimal digits.
    #[serde(default)]
    pub password_hash: Option<String>,
}

fn default_address() -> String {
    "127.0.0.1:2112".into()
}
fn default_timeout_ms() -> u64 {
    200
}
fn default_range_min() -> f32 {
    ScanConfig::default().range_min_m
}
fn default_range_max() -> f32 {
    ScanConfig::default().range_max_m
}
fn default_frequency() -> f64 {
    DeviceInfo::default().scan_frequency_hz
}

fn address(name: &str, text: &str) -> Result<SocketAddr, String> {
    text.parse().map_err(|_| {
        format!("{name} `{text}` is not an IP address and port, like 127.0.0.1:2112 (names are not resolved)")
    })
}

fn login(level: Option<u8>, hash: &Option<String>) -> Result<Option<Login>, String> {
    match (level, hash) {
        (None, None) => Ok(None),
        (Some(level), Some(h)) => {
            let ok = h.len() == 8 && h.chars().all(|c| c.is_ascii_hexdigit());
            let hash = u32::from_str_radix(h, 16)
                .ok()
                .filter(|_| ok)
                .ok_or_else(|| format!("password_hash `{h}` is not 8 hexadecimal digits"))?;
            Ok(Some(Login { level, hash }))
        }
        (Some(_), None) => Err("login_level needs password_hash".into()),
        (None, Some(_)) => Err("password_hash needs login_level".into()),
    }
}

impl ScannerParams {
    /// The scanner's settings, or why the parameters cannot be used.
    pub fn config(&self) -> Result<ScannerConfig, String> {
        let m = self.mount;
        if !(m.x_m.is_finite() && m.y_m.is_finite() && m.theta_rad.is_finite()) {
            return Err("mount: x_m, y_m and theta_rad must be finite".into());
        }
        if self.timeout_ms == 0 {
            return Err("timeout_ms must be positive".into());
        }
        let (lo, hi) = (self.range_min_m, self.range_max_m);
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
            return Err(format!(
                "range_min_m {lo} and range_max_m {hi}: need 0 <= range_min_m < range_max_m"
            ));
        }
        Ok(ScannerConfig {
            driver: DriverConfig {
                address: address("address", &self.address)?,
                framing: self.framing,
                login: login(self.login_level, &self.password_hash)?,
                ..DriverConfig::default()
            },
            scan: ScanConfig {
                mount: m.pose(),
                range_min_m: lo,
                range_max_m: hi,
                upside_down: self.upside_down,
            },
            timeout: Duration::from_millis(self.timeout_ms),
        })
    }
}

impl EmulatorParams {
    /// The emulator's settings, or why the parameters cannot be used (a non-loopback address
    /// among them).
    pub fn config(&self) -> Result<EmulatorConfig, String> {
        let listen = address("listen", &self.listen)?;
        check_loopback(listen).map_err(|e| format!("listen: {e}"))?;
        let f = self.scan_frequency_hz;
        if !(f.is_finite() && f > 0.0 && f <= 1000.0) {
            return Err(format!("scan_frequency_hz {f} must be in (0, 1000]"));
        }
        Ok(EmulatorConfig {
            listen,
            device: DeviceInfo {
                scan_frequency_hz: f,
                ..DeviceInfo::default()
            },
            login: login(self.login_level, &self.password_hash)?,
            ..EmulatorConfig::default()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scanner(yaml_like: impl FnOnce(&mut ScannerParams)) -> Result<ScannerConfig, String> {
        let mut p: ScannerParams = serde_json::from_str("{}").unwrap();
        yaml_like(&mut p);
        p.config()
    }

    #[test]
    fn defaults_are_loopback_200_ms_and_no_login() {
        let c = scanner(|_| {}).unwrap();
        assert_eq!(c.driver.address, SocketAddr::from(([127, 0, 0, 1], 2112)));
        assert_eq!(c.timeout, Duration::from_millis(200));
        assert_eq!(c.driver.login, None);
        assert_eq!(c.scan, ScanConfig::default());
    }

    #[test]
    fn what_the_scanner_parameters_refuse() {
        let e = scanner(|p| p.address = "scanner.local:2112".into()).unwrap_err();
        assert!(e.contains("names are not resolved"), "{e}");
        let e = scanner(|p| p.login_level = Some(3)).unwrap_err();
        assert_eq!(e, "login_level needs password_hash");
        let e = scanner(|p| {
            p.login_level = Some(3);
            p.password_hash = Some("F47247".into());
        })
        .unwrap_err();
        assert!(e.contains("8 hexadecimal digits"), "{e}");
        let c = scanner(|p| {
            p.login_level = Some(3);
            p.password_hash = Some("f4724744".into());
        })
        .unwrap();
        assert_eq!(
            c.driver.login,
            Some(Login {
                level: 3,
                hash: 0xF472_4744
            })
        );
        assert!(scanner(|p| p.timeout_ms = 0).is_err());
        assert!(scanner(|p| p.range_max_m = 0.01).is_err());
    }

    #[test]
    fn the_emulator_listens_on_loopback_only() {
        let mut p: EmulatorParams = serde_json::from_str("{}").unwrap();
        assert!(p.config().is_ok());
        p.listen = "[::1]:0".into();
        assert!(p.config().is_ok());
        for bad in ["0.0.0.0:2112", "192.168.0.1:2112", "[::]:2112"] {
            p.listen = bad.into();
            let e = p.config().unwrap_err();
            assert!(e.contains("is not a loopback address"), "{bad}: {e}");
        }
    }
}
