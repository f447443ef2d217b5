//! The emulator and the driver over TCP on loopback: a scan given to the emulator comes out of
//! the scanner equal within the telegram's quantisation; when the emulator stops sending, no
//! scan comes out past the timeout and the reason is given; the driver reconnects; a refused
//! login is reported. Every socket is on 127.0.0.1, port 0.

use std::time::{Duration, Instant};

use msgs::{Frame, Header, LaserScan, MAX_BEAMS, Pose2, zeroed_box};
use sick::cola::{Framing, Login};
use sick::driver::DriverConfig;
use sick::emulator::{Emulator, EmulatorConfig, EmulatorError};
use sick::scanner::{Polled, Scanner, ScannerConfig};

const LOGIN: Login = Login {
    level: 3,
    hash: 0xF472_4744,
};
const TIMEOUT: Duration = Duration::from_millis(300);

fn loopback() -> std::net::SocketAddr {
    "127.0.0.1:0".parse().unwrap_or_else(|e| panic!("{e}"))
}

/// The simulator's lidar: 1081 beams over 270°, some with no return.
fn truth(seq: u64) -> Box<LaserScan> {
    let mut s: Box<LaserScan> = zeroed_box();
    s.header = Header::new(seq * 50_000_000, seq, Frame::Laser);
    s.mount = Pose2::new(0.4, 0.1, 0.05);
    s.angle_min = (-135f32).to_radians();
    s.angle_increment = 0.25f32.to_radians();
    s.range_min = 0.05;
    s.range_max = 20.0;
    for i in 0..1081 {
        let r = if i % 7 == 0 {
            f32::INFINITY
        } else {
            0.3 + (i as f32 * 0.37) % 19.0 + seq as f32 * 0.001
        };
        let _ = s.ranges.push(r);
    }
    s
}

fn emulator(login: Option<Login>) -> Emulator {
    Emulator::start(EmulatorConfig {
        listen: loopback(),
        login,
        ..EmulatorConfig::default()
    })
    .unwrap_or_else(|e| panic!("{e}"))
}

fn scanner(emu: &Emulator, login: Option<Login>, framing: Framing) -> Scanner {
    Scanner::start(ScannerConfig {
        driver: DriverConfig {
            address: emu.local_addr(),
            framing,
            login,
            backoff_min: Duration::from_millis(20),
            backoff_max: Duration::from_millis(200),
            reply_timeout: Duration::from_millis(500),
            ..DriverConfig::default()
        },
        scan: sick::convert::ScanConfig {
            mount: Pose2::new(0.4, 0.1, 0.05),
            ..Default::default()
        },
        timeout: TIMEOUT,
    })
    .unwrap_or_else(|e| panic!("{e}"))
}

/// Publishes a scan every 20 ms and polls, until `want` scans came out or `limit` passed.
fn stream(emu: &Emulator, sc: &mut Scanner, want: usize, limit: Duration) -> Vec<Box<LaserScan>> {
    let t0 = Instant::now();
    let mut got = Vec::new();
    let mut seq = 0;
    while got.len() < want && t0.elapsed() < limit {
        emu.publish(&truth(seq)).unwrap_or_else(|e| panic!("{e}"));
        seq += 1;
        std::thread::sleep(Duration::from_millis(20));
        got.extend(sc.poll().scans);
    }
    got
}

fn assert_same_within_quantisation(got: &LaserScan, want: &LaserScan) {
    // Angles go through 1/10 000 degree.
    let q = (0.5e-4f64).to_radians() + 1e-6;
    assert!((f64::from(got.angle_min) - f64::from(want.angle_min)).abs() < q);
    assert!((f64::from(got.angle_increment) - f64::from(want.angle_increment)).abs() < q);
    assert_eq!(got.mount, want.mount);
    assert_eq!(
        (got.range_min, got.range_max),
        (want.range_min, want.range_max)
    );
    assert_eq!(got.header.frame, Frame::Laser);
    assert_eq!(got.ranges.len(), want.ranges.len());
    for (i, (&g, &w)) in got.ranges.iter().zip(want.ranges.iter()).enumerate() {
        if w.is_finite() {
            // Millimetres.
            assert!((g - w).abs() <= 0.000_51, "beam {i}: {g} for {w}");
        } else {
            assert_eq!(g, f32::INFINITY, "beam {i}");
        }
    }
}

#[test]
fn a_scan_goes_through_emulator_tcp_and_driver_unchanged_within_a_millimetre() {
    for framing in [Framing::Binary, Framing::Ascii] {
        let emu = emulator(Some(LOGIN));
        assert!(emu.local_addr().ip().is_loopback());
        let mut sc = scanner(&emu, Some(LOGIN), framing);
        let got = stream(&emu, &mut sc, 3, Duration::from_secs(5));
        assert!(got.len() >= 3, "{framing:?}: {:?}", sc.status());
        // Which truth each scan is: the emulator numbers telegrams by the header's sequence,
        // and the ranges carry it (+1 mm per scan); compare with the one of the same ranges.
        for g in &got {
            let seq = (0..400)
                .find(|&k| (truth(k).ranges[1] - g.ranges[1]).abs() < 0.0004)
                .unwrap_or_else(|| panic!("no truth matches beam 1 = {}", g.ranges[1]));
            assert_same_within_quantisation(g, &truth(seq));
        }
        // Stamps grow, sequence numbers count from 0.
        assert!(
            got.windows(2)
                .all(|w| w[0].header.stamp_ns < w[1].header.stamp_ns)
        );
        assert_eq!(got[0].header.seq, 0);
        let st = sc.status().clone();
        assert!(st.live && st.reason.is_none(), "{st:?}");
        assert!(st.driver.connected);
        assert_eq!(st.driver.dropped(), 0, "{st:?}");
        assert_eq!(emu.stats().logins_ok, 1);
        assert_eq!(emu.stats().logins_refused, 0);
    }
}

#[test]
fn no_scan_comes_out_past_the_timeout_and_the_reason_is_given() {
    let emu = emulator(None);
    let mut sc = scanner(&emu, None, Framing::Binary);
    assert!(!stream(&emu, &mut sc, 2, Duration::from_secs(5)).is_empty());
    assert!(sc.status().live);

    // The emulator stops sending (it stays connected). Every scan that still comes out must
    // have been decoded within the timeout; past it, none, and the poll says why, once.
    let stopped = Instant::now();
    let mut went_stale = Vec::new();
    let mut late = 0;
    while stopped.elapsed() < TIMEOUT * 3 {
        let Polled {
            scans,
            went_stale: w,
            ..
        } = sc.poll();
        if stopped.elapsed() > TIMEOUT + Duration::from_millis(30) {
            late += scans.len();
        }
        went_stale.extend(w);
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(late, 0, "scans came out past the timeout");
    assert_eq!(went_stale.len(), 1, "{went_stale:?}");
    let st = sc.status().clone();
    assert!(!st.live);
    let why = st.reason.clone().unwrap_or_default();
    assert!(why.starts_with("no scan for "), "{why}");
    assert!(why.contains("(timeout 300 ms)"), "{why}");
    assert!(why.contains("but it sends no scans"), "{why}");
    assert_eq!(st.outages, 1);
    assert!(st.stale_polls > 0);

    // A scan decoded but taken from the queue after the timeout is dropped, not published.
    emu.publish(&truth(1000)).unwrap_or_else(|e| panic!("{e}"));
    // On loopback it is decoded within 100 ms; then it waits in the queue past the timeout.
    std::thread::sleep(Duration::from_millis(100));
    std::thread::sleep(TIMEOUT + Duration::from_millis(50));
    let p = sc.poll();
    assert!(p.scans.is_empty());
    assert_eq!(sc.status().stale_dropped, 1, "{:?}", sc.status());

    // Scans again: published again, and said so.
    let mut resumed = false;
    let t = Instant::now();
    let mut seq = 2000;
    while !resumed && t.elapsed() < Duration::from_secs(3) {
        emu.publish(&truth(seq)).unwrap_or_else(|e| panic!("{e}"));
        seq += 1;
        std::thread::sleep(Duration::from_millis(20));
        let p = sc.poll();
        resumed |= p.resumed && !p.scans.is_empty();
    }
    assert!(resumed);
    assert!(sc.status().live);
}

#[test]
fn the_driver_reconnects_after_the_scanner_goes_away() {
    let emu = emulator(None);
    let addr = emu.local_addr();
    let mut sc = scanner(&emu, None, Framing::Binary);
    assert!(!stream(&emu, &mut sc, 1, Duration::from_secs(5)).is_empty());
    drop(emu);
    // Gone: stale, and the reason says disconnected.
    let t = Instant::now();
    while t.elapsed() < TIMEOUT * 2 {
        assert!(
            sc.poll().scans.is_empty() || t.elapsed() < TIMEOUT,
            "a scan after the scanner left"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let why = sc.status().reason.clone().unwrap_or_default();
    assert!(why.contains("disconnected from"), "{why}");
    // Back on the same port.
    let emu = Emulator::start(EmulatorConfig {
        listen: addr,
        ..EmulatorConfig::default()
    })
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(!stream(&emu, &mut sc, 1, Duration::from_secs(5)).is_empty());
    let st = sc.status();
    assert!(st.driver.reconnects >= 1, "{st:?}");
    assert!(st.live);
}

#[test]
fn a_refused_login_is_reported_and_nothing_is_published() {
    let emu = emulator(Some(LOGIN));
    let wrong = Login {
        level: 3,
        hash: 0x1234_5678,
    };
    let mut sc = scanner(&emu, Some(wrong), Framing::Binary);
    let got = stream(&emu, &mut sc, 1, Duration::from_millis(800));
    assert!(got.is_empty());
    let st = sc.status();
    assert!(emu.stats().logins_refused >= 1);
    let why = st.reason.clone().unwrap_or_default();
    assert!(why.contains("login refused"), "{why}");
}

#[test]
fn the_emulator_refuses_any_address_but_loopback() {
    for a in ["0.0.0.0:0", "192.168.1.2:2112", "[::]:0"] {
        let listen = a.parse().unwrap_or_else(|e| panic!("{e}"));
        let e = Emulator::start(EmulatorConfig {
            listen,
            ..EmulatorConfig::default()
        });
        assert_eq!(e.err(), Some(EmulatorError::NotLoopback(listen)), "{a}");
    }
}

#[test]
fn a_scan_with_more_beams_than_a_message_holds_is_refused_and_counted() {
    let emu = emulator(None);
    let mut sc = scanner(&emu, None, Framing::Binary);
    assert!(!stream(&emu, &mut sc, 1, Duration::from_secs(5)).is_empty());
    let mut data = sick::convert::from_laser_scan(&truth(0), &Default::default())
        .unwrap_or_else(|e| panic!("{e}"));
    data.channels16[0].values = vec![1000; MAX_BEAMS + 1];
    let t = Instant::now();
    while sc.status().refused == 0 && t.elapsed() < Duration::from_secs(3) {
        emu.publish_data(data.clone());
        std::thread::sleep(Duration::from_millis(20));
        assert!(sc.poll().scans.is_empty() || t.elapsed() < TIMEOUT);
    }
    let st = sc.status();
    assert!(st.refused >= 1);
    assert!(
        st.last_refusal
            .as_deref()
            .is_some_and(|r| r.contains("more than the 2048")),
        "{st:?}"
    );
}
