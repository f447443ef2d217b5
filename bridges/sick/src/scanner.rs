//! What a scanner node publishes: the driver's scans as [`LaserScan`]s, and nothing once they
//! are stale.
//!
//! A scan is published only if it was decoded less than [`ScannerConfig::timeout`] ago; when
//! no scan came for that long (or none came yet), nothing is published and
//! [`ScannerStatus::reason`] says why, with what the driver knows (disconnected and why,
//! connected but silent, scans refused). Downstream the stack then stops on a stale scan. When
//! scans come again, they are published again.
//!
//! **Stamps.** A scan is stamped with the time it was decoded, on the drive's clock once the
//! node hears it ([`Scanner::clock_reference`], [`forklift::clock::ClockSync`]): what the stack's
//! other stamps are on. Without a reference, in nanoseconds of the monotonic clock since the
//! [`Scanner`] started. The scanner's own clock (time since its start-up, in the telegram) is
//! not used for the stamp.

use std::time::{Duration, Instant};

use msgs::{Frame, Header, LaserScan, zeroed_box};

use crate::convert::{ScanConfig, to_laser_scan};
use crate::driver::{Driver, DriverConfig, DriverStats};

/// The settings of a scanner node.
#[derive(Debug, Clone, PartialEq)]
pub struct ScannerConfig {
    /// The connection.
    pub driver: DriverConfig,
    /// The conversion to messages.
    pub scan: ScanConfig,
    /// No scan for this long: stop publishing. Default 200 ms.
    pub timeout: Duration,
}

impl Default for ScannerConfig {
    fn default() -> Self {
        Self {
            driver: DriverConfig::default(),
            scan: ScanConfig::default(),
            timeout: Duration::from_millis(200),
        }
    }
}

/// What the scanner node did, and why it publishes nothing now, if it does not.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ScannerStatus {
    /// Publishing: the last scan is fresh.
    pub live: bool,
    /// Why nothing is published now, if nothing is.
    pub reason: Option<String>,
    /// The last reason it stopped publishing.
    pub last_reason: Option<String>,
    /// Scans published.
    pub published: u64,
    /// Scans dropped because they were older than the timeout when taken from the queue.
    pub stale_dropped: u64,
    /// Scans the conversion refused (no DIST1, too many beams, …).
    pub refused: u64,
    /// Why the last one was refused.
    pub last_refusal: Option<String>,
    /// Polls that published nothing because the scans were stale.
    pub stale_polls: u64,
    /// Times it went from live to stale.
    pub outages: u64,
    /// The driver's side.
    pub driver: DriverStats,
}

/// What one poll gives.
#[derive(Debug, Default)]
pub struct Polled {
    /// The scans to publish, oldest first.
    pub scans: Vec<Box<LaserScan>>,
    /// The scans went stale at this poll: why.
    pub went_stale: Option<String>,
    /// Scans came again at this poll after an outage.
    pub resumed: bool,
}

/// The driver and the decisions on top of it.
pub struct Scanner {
    driver: Driver,
    cfg: ScannerConfig,
    started: Instant,
    last_ok: Option<Instant>,
    seq: u64,
    status: ScannerStatus,
    /// The wait for a first scan passed the timeout and was told.
    told_waiting: bool,
    clock: forklift::clock::ClockSync,
}

impl Scanner {
    /// Starts the driver.
    pub fn start(cfg: ScannerConfig) -> std::io::Result<Self> {
        let driver = Driver::start(cfg.driver.clone())?;
        Ok(Self {
            driver,
            cfg,
            started: Instant::now(),
            last_ok: None,
            seq: 0,
            status: ScannerStatus::default(),
            told_waiting: false,
            clock: forklift::clock::ClockSync::new(),
        })
    }

    /// A message from the drive stamped `stamp_ns` arrived at `at`: scans are stamped on its
    /// clock from now on.
    pub fn clock_reference(&mut self, at: Instant, stamp_ns: u64) {
        self.clock.observe(at, stamp_ns);
    }

    /// The scans to publish now (none when stale), and whether that changed.
    pub fn poll(&mut self) -> Polled {
        self.poll_at(Instant::now())
    }

    /// [`Scanner::poll`] as of `now`.
    pub fn poll_at(&mut self, now: Instant) -> Polled {
        let was_live = self.status.live;
        let had_outage = self.status.outages > 0;
        let mut out = Vec::new();
        for r in self.driver.drain() {
            if now.saturating_duration_since(r.at) > self.cfg.timeout {
                self.status.stale_dropped += 1;
                continue;
            }
            let stamp = self
                .clock
                .stamp(r.at)
                .unwrap_or_else(|| r.at.saturating_duration_since(self.started).as_nanos() as u64);
            let mut scan: Box<LaserScan> = zeroed_box();
            match to_laser_scan(
                &r.data,
                &self.cfg.scan,
                Header::new(stamp, self.seq, Frame::Laser),
                &mut scan,
            ) {
                Ok(()) => {
                    self.seq += 1;
                    self.last_ok = Some(r.at);
                    out.push(scan);
                }
                Err(e) => {
                    self.status.refused += 1;
                    self.status.last_refusal = Some(e.to_string());
                }
            }
        }
        self.status.driver = self.driver.stats();
        self.status.published += out.len() as u64;
        let age = now.saturating_duration_since(self.last_ok.unwrap_or(self.started));
        let fresh = !out.is_empty() || (self.last_ok.is_some() && age <= self.cfg.timeout);
        if fresh {
            self.status.live = true;
            self.status.reason = None;
        } else {
            if self.status.live {
                self.status.outages += 1;
            }
            self.status.live = false;
            self.status.stale_polls += 1;
            let why = self.reason(age);
            self.status.last_reason = Some(why.clone());
            self.status.reason = Some(why);
        }
        // Going stale is news once; so is the first wait past the timeout with no scan yet.
        let first_wait = self.last_ok.is_none() && age > self.cfg.timeout && !self.told_waiting;
        let went_stale = if !fresh && (was_live || first_wait) {
            self.told_waiting |= first_wait;
            self.status.reason.clone()
        } else {
            None
        };
        Polled {
            resumed: fresh && !was_live && (had_outage || self.told_waiting),
            scans: out,
            went_stale,
        }
    }

    fn reason(&self, age: Duration) -> String {
        let d = &self.status.driver;
        let head = match self.last_ok {
            None => format!("no scan yet after {} ms", age.as_millis()),
            Some(_) => format!(
                "no scan for {} ms (timeout {} ms)",
                age.as_millis(),
                self.cfg.timeout.as_millis()
            ),
        };
        let why = if !d.connected {
            match &d.last_error {
                Some(e) => format!("disconnected from {}: {e}", self.cfg.driver.address),
                None => format!("connecting to {}", self.cfg.driver.address),
            }
        } else if let Some(r) = &self.status.last_refusal {
            format!("connected; last scan refused: {r}")
        } else if let Some(m) = &d.last_malformed {
            format!("connected; last frame malformed: {m}")
        } else {
            format!(
                "connected to {}, but it sends no scans",
                self.cfg.driver.address
            )
        };
        format!("{head}: {why}")
    }

    /// What it did so far and why it publishes nothing now, if it does not.
    pub fn status(&self) -> &ScannerStatus {
        &self.status
    }

    /// The settings.
    pub fn config(&self) -> &ScannerConfig {
        &self.cfg
    }
}
