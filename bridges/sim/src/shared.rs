//! One simulated world shared by simulated forklifts that run as separate graphs (`forkflow run`
//! of `dataflows/fleet.yml`): each bridge puts its forklift's footprint on zenoh after every step
//! and reads the others' before the next, so its lidar sees them and touching one counts as a
//! collision. This is the simulator's ground truth, not something a real forklift is told: it
//! travels on its own verbatim key space (`forkflow/@world/<robot>`), which no dataflow link,
//! tap or `forkflow topics` ever matches.
//!
//! The in-process fleet (`stack::run_fleet`) shares a [`crate::Board`] in memory instead.
//! Here each forklift's world keeps its own clock, paced by its own stack; each footprint goes
//! out with the time of the world that posted it, and above real time a world does not step
//! while another one that keeps moving is more than a tick behind it ([`SharedWorld::lagging`]),
//! so the footprints seen are at most a tick or two old, however differently the forklifts'
//! computers keep up. A forklift whose process is gone leaves its last footprint standing where
//! it stopped, and is not waited for.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use msgs::Point2;
use sim::geom::Rect;
use transport::remote::{RemoteConfig, RemoteSession};
use transport::tls::Tls;
use zenoh::Wait;

/// The key a forklift's footprint goes out on.
pub use runtime::world_key as footprint_key;

/// A footprint on the wire: centre x, centre y, half sizes x and y, yaw (f64), then the
/// posting world's time, ns (u64); little-endian.
const WIRE_LEN: usize = 48;

fn encode(r: &Rect, time_ns: u64) -> [u8; WIRE_LEN] {
    let mut b = [0u8; WIRE_LEN];
    for (i, v) in [r.centre.x, r.centre.y, r.half_x, r.half_y, r.yaw]
        .into_iter()
        .enumerate()
    {
        b[8 * i..8 * i + 8].copy_from_slice(&v.to_le_bytes());
    }
    b[40..].copy_from_slice(&time_ns.to_le_bytes());
    b
}

/// A footprint and its world's time off the wire, if it is one: 48 bytes, finite, with half
/// sizes in (0, 10] m.
fn decode(bytes: &[u8]) -> Option<(Rect, u64)> {
    if bytes.len() != WIRE_LEN {
        return None;
    }
    let mut t = [0u8; 8];
    t.copy_from_slice(&bytes[40..]);
    let mut v = [0.0f64; 5];
    for (i, x) in v.iter_mut().enumerate() {
        let mut a = [0u8; 8];
        a.copy_from_slice(&bytes[8 * i..8 * i + 8]);
        *x = f64::from_le_bytes(a);
    }
    let half = |h: f64| h > 0.0 && h <= 10.0;
    let ok = v.iter().all(|x| x.is_finite()) && half(v[2]) && half(v[3]);
    ok.then(|| {
        let r = Rect {
            centre: Point2::new(v[0], v[1]),
            half_x: v[2],
            half_y: v[3],
            yaw: v[4],
        };
        (r, u64::from_le_bytes(t))
    })
}

/// Another forklift as last heard of.
#[derive(Debug, Clone, Copy)]
struct Other {
    footprint: Rect,
    /// Its world's time, ns.
    time_ns: u64,
    /// It was behind when this world stepped anyway, at this time of its own: not waited for
    /// again until its time moves on (a forklift that stopped for good is not waited for).
    given_up_at: Option<u64>,
}

impl Other {
    fn lags(&self, before_ns: u64) -> bool {
        self.time_ns < before_ns && self.given_up_at != Some(self.time_ns)
    }
}

/// A bridge's seat in a world shared over zenoh.
pub struct SharedWorld {
    _session: RemoteSession,
    publisher: zenoh::pubsub::Publisher<'static>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    others: Arc<Mutex<BTreeMap<String, Other>>>,
    refused: Arc<AtomicU64>,
}

/// The session a shared world opens to the router at `connect`, presenting `tls` (the
/// machine's certificate; none on a machine set `insecure: true`).
fn client_config(connect: &str, tls: Option<Tls>) -> RemoteConfig {
    RemoteConfig {
        connect: vec![connect.to_string()],
        mode: transport::Mode::Client,
        tls,
        ..RemoteConfig::default()
    }
}

/// Whether a shared world could open a session to `connect` presenting `tls`, without opening
/// it: the endpoint as the session's configuration takes or refuses it (`forkflow check`).
pub fn check_endpoint(connect: &str, tls: Option<Tls>) -> Result<(), String> {
    transport::remote::zenoh_config(&client_config(connect, tls))
        .map(drop)
        .map_err(|e| e.to_string())
}

impl SharedWorld {
    /// Joins the world shared through the zenoh router at `connect` as `robot`, presenting
    /// `tls` (the router lets a forklift's certificate put only its own footprint).
    pub fn open(robot: &str, connect: &str, tls: Option<Tls>) -> Result<Self, String> {
        // A client of the router: it carries the footprints between the forklifts. Started
        // before the router, it says so and waits for it.
        let cfg = client_config(connect, tls);
        let session = match RemoteSession::open(&cfg) {
            Ok(s) => s,
            Err(transport::RemoteError::Config(e)) => return Err(e),
            Err(_) => {
                eprintln!(
                    "sim: no shared world at {connect} yet (the fleet manager's router): waiting for it"
                );
                RemoteSession::open(&RemoteConfig {
                    wait_to_connect: true,
                    ..cfg
                })
                .map_err(|e| e.to_string())?
            }
        };
        let z = session.zenoh();
        let publisher = z
            .declare_publisher(footprint_key(robot))
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .wait()
            .map_err(|e| format!("{}: {e}", footprint_key(robot)))?;
        let others: Arc<Mutex<BTreeMap<String, Other>>> = Arc::default();
        let refused = Arc::new(AtomicU64::new(0));
        let (seen, bad, me) = (others.clone(), refused.clone(), footprint_key(robot));
        let subscriber = z
            .declare_subscriber(footprint_key("*"))
            .callback(move |s: zenoh::sample::Sample| {
                let key = s.key_expr().as_str();
                if key == me {
                    return;
                }
                match decode(&s.payload().to_bytes()) {
                    Some((footprint, time_ns)) => {
                        if let Ok(mut m) = seen.lock() {
                            let given_up_at = m.get(key).and_then(|o| o.given_up_at);
                            m.insert(
                                key.to_string(),
                                Other {
                                    footprint,
                                    time_ns,
                                    given_up_at,
                                },
                            );
                        }
                    }
                    None => {
                        bad.fetch_add(1, Ordering::Relaxed);
                    }
                }
            })
            .wait()
            .map_err(|e| format!("{}: {e}", footprint_key("*")))?;
        Ok(Self {
            _session: session,
            publisher,
            _subscriber: subscriber,
            others,
            refused,
        })
    }

    /// Puts this forklift's footprint, as of its world's time `time_ns`.
    pub fn post(&self, r: &Rect, time_ns: u64) {
        // Nobody listening (no other forklift yet) is not a failure.
        let _ = self.publisher.put(encode(r, time_ns).to_vec()).wait();
    }

    /// The other forklifts' latest footprints, in the order of their ids.
    pub fn others(&self) -> Vec<Rect> {
        self.others
            .lock()
            .map(|m| m.values().map(|o| o.footprint).collect())
            .unwrap_or_default()
    }

    /// Whether another forklift's world is behind `before_ns` and still to be waited for.
    pub fn lagging(&self, before_ns: u64) -> bool {
        self.others
            .lock()
            .is_ok_and(|m| m.values().any(|o| o.lags(before_ns)))
    }

    /// This world steps now: whoever still lags behind `before_ns` is not waited for again until
    /// its time moves on.
    pub fn stepping(&self, before_ns: u64) {
        if let Ok(mut m) = self.others.lock() {
            for o in m.values_mut().filter(|o| o.lags(before_ns)) {
                o.given_up_at = Some(o.time_ns);
            }
        }
    }

    /// The ids of the other forklifts seen so far.
    pub fn seen(&self) -> Vec<String> {
        self.others
            .lock()
            .map(|m| {
                m.keys()
                    .map(|k| k.rsplit('/').next().unwrap_or(k).to_string())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Messages on the world's keys that were not a footprint (ignored).
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A router on a free loopback port and two forklifts' seats through it.
    fn two_forklifts() -> (RemoteSession, SharedWorld, SharedWorld) {
        let router = RemoteSession::open(&RemoteConfig {
            listen: vec!["tcp/127.0.0.1:0".into()],
            mode: transport::Mode::Router,
            ..RemoteConfig::default()
        })
        .expect("router");
        let at = format!("tcp/127.0.0.1:{}", router.listen_port().expect("port"));
        let a = SharedWorld::open("forklift-a", &at, None).expect("a");
        let b = SharedWorld::open("forklift-b", &at, None).expect("b");
        (router, a, b)
    }

    #[test]
    fn forklifts_see_each_other_through_a_router_and_not_themselves() {
        let (router, a, b) = two_forklifts();
        let ra = Rect::new(Point2::new(1.0, 2.0), 2.2, 1.1, 0.5);
        let rb = Rect::new(Point2::new(5.0, 2.0), 2.2, 1.1, -0.5);
        let t0 = std::time::Instant::now();
        while (a.others().is_empty() || b.others().is_empty())
            && t0.elapsed() < std::time::Duration::from_secs(10)
        {
            a.post(&ra, 0);
            b.post(&rb, 0);
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        assert_eq!(a.others(), vec![rb]);
        assert_eq!(b.others(), vec![ra]);
        assert_eq!(a.seen(), vec!["forklift-b".to_string()]);
        // Something that is not a footprint on the world's keys is counted and ignored.
        router
            .zenoh()
            .put(footprint_key("intruder"), vec![1u8, 2, 3])
            .wait()
            .expect("put");
        let t0 = std::time::Instant::now();
        while a.refused() == 0 && t0.elapsed() < std::time::Duration::from_secs(5) {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert_eq!(a.refused(), 1);
        assert_eq!(a.others(), vec![rb]);
    }

    #[test]
    fn a_forklift_started_before_the_router_waits_for_it() {
        let port = {
            let l = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
            l.local_addr().expect("addr").port()
        };
        let at = format!("tcp/127.0.0.1:{port}");
        let waiting = {
            let at = at.clone();
            std::thread::spawn(move || SharedWorld::open("forklift-a", &at, None))
        };
        std::thread::sleep(std::time::Duration::from_millis(500));
        assert!(
            !waiting.is_finished(),
            "opened with no router to connect to"
        );
        let router = RemoteSession::open(&RemoteConfig {
            listen: vec![at.clone()],
            mode: transport::Mode::Router,
            ..RemoteConfig::default()
        })
        .expect("router");
        let a = waiting
            .join()
            .expect("no panic")
            .expect("opened once the router is up");
        let b = SharedWorld::open("forklift-b", &at, None).expect("b");
        let rb = Rect::new(Point2::new(5.0, 2.0), 2.2, 1.1, -0.5);
        let t0 = std::time::Instant::now();
        while a.others().is_empty() && t0.elapsed() < std::time::Duration::from_secs(20) {
            b.post(&rb, 0);
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        assert_eq!(a.others(), vec![rb]);
        drop(router);
    }

    #[test]
    fn a_footprint_goes_over_the_wire_and_anything_else_is_refused() {
        let r = Rect {
            centre: Point2::new(12.5, -3.25),
            half_x: 1.1,
            half_y: 0.55,
            yaw: -1.5,
        };
        let t = 12_345_000_000;
        assert_eq!(decode(&encode(&r, t)), Some((r, t)));
        assert_eq!(decode(&encode(&r, t)[..47]), None);
        assert_eq!(
            decode(&encode(&r, t)[..40]),
            None,
            "the old footprint without a time"
        );
        let mut nan = encode(&r, t);
        nan[0..8].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(decode(&nan), None);
        let huge = Rect { half_x: 11.0, ..r };
        assert_eq!(decode(&encode(&huge, t)), None);
        let flat = Rect { half_y: 0.0, ..r };
        assert_eq!(decode(&encode(&flat, t)), None);
    }

    #[test]
    fn a_world_waits_for_one_that_lags_and_keeps_moving_not_for_one_that_stopped() {
        let (_router, a, b) = two_forklifts();
        let rb = Rect::new(Point2::new(5.0, 2.0), 2.2, 1.1, -0.5);
        const MS: u64 = 1_000_000;
        // Until a has heard of b at b's time t.
        let heard = |t: u64| {
            let t0 = std::time::Instant::now();
            while t0.elapsed() < std::time::Duration::from_secs(10) {
                b.post(&rb, t);
                std::thread::sleep(std::time::Duration::from_millis(20));
                if !a.lagging(t) && a.lagging(t + 1) {
                    return;
                }
            }
            panic!("b's time {t} never reached a");
        };
        heard(1_000 * MS);
        // a at 1.1 s waits while b, at 1.0 s, is more than a tick (50 ms) behind it.
        assert!(a.lagging(1_050 * MS));
        assert!(!a.lagging(1_000 * MS), "a tick behind is close enough");
        // a steps anyway (its wait ran out): b is not waited for at the same time again...
        a.stepping(1_050 * MS);
        assert!(!a.lagging(1_100 * MS));
        // ...until b moves on, still behind: waited for again.
        heard(1_020 * MS);
        assert!(a.lagging(1_100 * MS));
    }
}
