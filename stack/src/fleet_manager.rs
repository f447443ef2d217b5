//! The fleet manager as a process (the offboard machine's, `forkflow fleet`), talking to the
//! forklifts over zenoh. Each forklift's graph has a `fleet_link` node that connects to it; the
//! manager listens (loopback unless told otherwise), reads each forklift's progress, runs the
//! dispatcher ([`fleet::Dispatcher`]: missions asked for in turn, granted, carried out in order)
//! and puts each forklift's orders, 20 times a second.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use msgs::{Frame, Header, MsgKind, MsgRef};
use roadmap::RoadMap;
use runtime::fleet_link::{orders_key, progress_key};
use transport::remote::{RemoteConfig, RemoteSession};

/// The manager's period.
pub const PERIOD: Duration = Duration::from_millis(50);

/// What `forkflow fleet` was asked.
#[derive(Debug, Clone)]
pub struct FleetArgs {
    /// The road map.
    pub map: PathBuf,
    /// The forklifts' robot ids, each parked at the map's parking places in order.
    pub robots: Vec<String>,
    /// Missions for each.
    pub missions: usize,
    /// Chooses the stations.
    pub seed: u64,
    /// Where to listen.
    pub listen: String,
    /// Give up after this long, s of the fleet's time.
    pub for_s: Option<f64>,
    /// The forklifts' pace: the fleet's time is wall time × `speed`.
    pub speed: f64,
}

/// How a manager's run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Served {
    /// Every mission done.
    pub done: bool,
    /// Each forklift's missions done.
    pub missions_done: Vec<usize>,
    /// Each forklift's last orders' limit, m.
    pub granted_m: Vec<f64>,
}

/// Runs the manager on `map` for `robots` (missions each as drawn by [`fleet::dispatch::
/// random_missions`]), listening on `listen`, until every mission is done, `stop` is set, or
/// `for_s` has passed; every step's log line goes to `log`. `ready` is told the port it listens
/// on, once it does.
pub fn serve(
    map: &RoadMap,
    args: &FleetArgs,
    stop: &AtomicBool,
    ready: &mut dyn FnMut(Option<u16>),
    log: &mut dyn FnMut(&str),
) -> Result<Served, String> {
    let homes = map.parking_places();
    if args.robots.is_empty() || args.robots.len() > homes.len() {
        return Err(format!(
            "{} forklifts, the map has {} parking places",
            args.robots.len(),
            homes.len()
        ));
    }
    let missions =
        fleet::dispatch::random_missions(map, args.robots.len(), args.missions, args.seed)?;
    // A router: it carries the forklifts' links to it, and between the forklifts whatever they
    // share through it (their simulated world, `sim_bridge`'s `shared_world`).
    let session = RemoteSession::open(&RemoteConfig {
        listen: vec![args.listen.clone()],
        mode: transport::Mode::Router,
        ..RemoteConfig::default()
    })
    .map_err(|e| e.to_string())?;
    let mut subs = Vec::new();
    let mut pubs = Vec::new();
    for r in &args.robots {
        subs.push(
            session
                .subscriber(&progress_key(r)?, MsgKind::FleetProgress, 8)
                .map_err(|e| e.to_string())?,
        );
        pubs.push(
            session
                .publisher(&orders_key(r)?, MsgKind::FleetOrders)
                .map_err(|e| e.to_string())?,
        );
    }
    let mut d = fleet::Dispatcher::new(
        map,
        fleet::Safety::stack(),
        &args.robots,
        &homes[..args.robots.len()],
        missions,
    )
    .map_err(|e| e.to_string())?;
    ready(session.listen_port());
    let t0 = Instant::now();
    let mut latest: Vec<Option<roadmap::orders::Progress>> = vec![None; args.robots.len()];
    let mut seq = 0u64;
    let done = loop {
        let now = t0.elapsed().as_secs_f64() * args.speed;
        if stop.load(Ordering::Relaxed) || args.for_s.is_some_and(|t| now > t) {
            break false;
        }
        for (l, s) in latest.iter_mut().zip(&subs) {
            while let Some(m) = s.try_recv() {
                if let MsgRef::FleetProgress(p) = m.as_ref() {
                    *l = Some(roadmap::orders::Progress::from_msg(p));
                }
            }
        }
        for line in d.step(now, &latest) {
            log(&line);
        }
        let stamp = (now * 1e9) as u64;
        for (f, p) in d.forklifts().iter().zip(&pubs) {
            if f.orders.grant == 0 {
                continue;
            }
            if let Some(m) = f.orders.to_msg(Header::new(stamp, seq, Frame::Map)) {
                let _ = p.publish(MsgRef::FleetOrders(&m));
            }
        }
        seq += 1;
        if !d.working() {
            break true;
        }
        std::thread::sleep(PERIOD.div_f64(args.speed.max(1.0)));
    };
    Ok(Served {
        done,
        missions_done: d.forklifts().iter().map(|f| f.done).collect(),
        granted_m: d.forklifts().iter().map(|f| f.orders.limit_m).collect(),
    })
}
