//! The fleet manager as a process (the offboard machine's, `forkflow fleet`), talking to the
//! forklifts over zenoh. Each forklift's graph has a `fleet_link` node that connects to it; the
//! manager listens (loopback unless told otherwise), reads each forklift's progress, runs the
//! dispatcher ([`fleet::Dispatcher`]: missions asked for in turn, granted, carried out in order)
//! and puts each forklift's orders, 20 times a second.
//!
//! Its router speaks mutual TLS (a `tls/` endpoint, the default) with the manager's certificate
//! (`fleet-manager`, role fleet), under access control from the fleet
//! ([`runtime::security::fleet_acl`]): each forklift's certificate puts only its own progress
//! (and its own footprint in a shared simulated world); nobody but the manager puts orders.
//! Plain TCP only when asked for (`insecure`), said at start.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use msgs::{Frame, Header, MsgKind, MsgRef};
use roadmap::RoadMap;
use runtime::fleet_link::{orders_key, progress_key};
use transport::remote::{RemoteConfig, RemoteSession};

/// The manager's period.
pub const PERIOD: Duration = Duration::from_millis(50);

/// The fleet's time, s: the forklifts' own, as their progress is stamped.
///
/// A forklift's graph time runs at the pace its computer keeps (above real time a simulated world
/// waits for its stack), which need not be the pace asked: the manager's timetables, waits and
/// pins are on the forklifts' clock, not the wall's. It is the latest stamp heard from any
/// forklift (never going back; 0 before the first). Only to give up does the wall clock, at the
/// pace asked, stand in for the time since the last report: a fleet that stopped reporting
/// still ends.
#[derive(Debug, Clone, Copy)]
pub struct FleetClock {
    speed: f64,
    /// (latest stamp, s; when it was heard), or when the clock started.
    last: (f64, Instant),
}

impl FleetClock {
    /// A clock at 0, at `start`, for forklifts asked to run `speed` times faster than real time.
    pub fn new(speed: f64, start: Instant) -> Self {
        Self {
            speed,
            last: (0.0, start),
        }
    }

    /// A forklift's progress stamped `stamp_ns` arrived `at`.
    pub fn heard(&mut self, stamp_ns: u64, at: Instant) {
        let t = stamp_ns as f64 * 1e-9;
        if t > self.last.0 {
            self.last = (t, at);
        }
    }

    /// The fleet's time, s.
    pub fn now(&self) -> f64 {
        self.last.0
    }

    /// The time to judge a give-up by at `at`: the fleet's, plus the wall time since it last
    /// moved at the pace asked.
    pub fn give_up_time(&self, at: Instant) -> f64 {
        self.last.0 + at.saturating_duration_since(self.last.1).as_secs_f64() * self.speed
    }
}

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
    /// Where to listen: `tls/…` (mutual TLS) or, with `insecure`, `tcp/…`.
    pub listen: String,
    /// The directory of the site's certificates (`forkflow certs`); [`None`]: the development
    /// CA's.
    pub certs: Option<PathBuf>,
    /// The manager's certificate's name ([`runtime::security::FLEET_IDENTITY`] unless told).
    pub identity: Option<String>,
    /// Plain TCP was asked for: anyone who reaches the router could put orders.
    pub insecure: bool,
    /// The forklifts' graph, when known (a fleet file): their routers connect to the manager's,
    /// and the access control lets each put what its graph's machines put.
    pub graph: Option<PathBuf>,
    /// Give up after this long, s of the fleet's time.
    pub for_s: Option<f64>,
    /// The pace the forklifts were asked for (their `forkflow run --speed`): the fleet's time is
    /// theirs, as their progress is stamped ([`FleetClock`]); wall time × `speed` stands in for it
    /// only to give up (`for_s`) when they stop reporting.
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
            "{}: {} forklifts, the map has {} parking places",
            args.map.display(),
            args.robots.len(),
            homes.len()
        ));
    }
    let missions =
        fleet::dispatch::random_missions(map, args.robots.len(), args.missions, args.seed)
            .map_err(|e| format!("{}: {e}", args.map.display()))?;
    let (tls, access_control) = security(args, log)?;
    // A router: it carries the forklifts' links to it, and between the forklifts whatever they
    // share through it (their simulated world, `sim_bridge`'s `shared_world`).
    let session = RemoteSession::open(&RemoteConfig {
        listen: vec![args.listen.clone()],
        mode: transport::Mode::Router,
        tls,
        access_control,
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
    let mut clock = FleetClock::new(args.speed, Instant::now());
    let mut latest: Vec<Option<roadmap::orders::Progress>> = vec![None; args.robots.len()];
    let mut seq = 0u64;
    let done = loop {
        for (l, s) in latest.iter_mut().zip(&subs) {
            while let Some(m) = s.try_recv() {
                if let MsgRef::FleetProgress(p) = m.as_ref() {
                    clock.heard(p.header.stamp_ns, Instant::now());
                    *l = Some(roadmap::orders::Progress::from_msg(p));
                }
            }
        }
        let now = clock.now();
        if stop.load(Ordering::Relaxed)
            || args
                .for_s
                .is_some_and(|t| clock.give_up_time(Instant::now()) > t)
        {
            break false;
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

/// The manager's certificate and its router's access control (zenoh's section, as JSON), or
/// neither for plain TCP, which must have been asked for (and is said).
fn security(
    args: &FleetArgs,
    log: &mut dyn FnMut(&str),
) -> Result<(Option<transport::tls::Tls>, Option<String>), String> {
    let (tls, note) = runtime::security::fleet_tls(
        &args.listen,
        args.certs.as_deref(),
        args.identity.as_deref(),
    )?;
    if let Some(n) = note {
        log(&n);
    }
    if tls.is_none() {
        if !security_faults(&args.listen, args.insecure, false).is_empty() {
            return Err(insecure_refused(&args.listen));
        }
        log(&format!(
            "WARNING: listening on {} in plain TCP (insecure): anyone who reaches it can read the fleet and give the forklifts orders",
            args.listen
        ));
        return Ok((None, None));
    }
    let registry = crate::registry();
    let mut graphs = Vec::new();
    for r in &args.robots {
        let Some(path) = &args.graph else { break };
        let mut df = flow::Dataflow::load(path, &registry).map_err(|e| e.to_string())?;
        df.apply(&flow::Overrides {
            robot: Some(r.clone()),
            ..flow::Overrides::default()
        })
        .map_err(|e| format!("{}: forklift `{r}`: {e}", path.display()))?;
        graphs.push(df);
    }
    let members: Vec<runtime::security::FleetMember<'_>> = args
        .robots
        .iter()
        .enumerate()
        .map(|(i, r)| runtime::security::FleetMember {
            robot: r,
            graph: graphs.get(i),
        })
        .collect();
    let acl = runtime::security::fleet_acl(&members);
    Ok((tls, Some(acl.to_zenoh().to_string())))
}

/// What is wrong with how a manager is asked to secure its router.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SecurityFault {
    /// A `tcp/` endpoint without `insecure`.
    PlainWithoutInsecure,
    /// `insecure` with a `tls/` endpoint.
    InsecureOnTls,
    /// A certificate (`certs`, `identity`) named for a plain-TCP manager.
    CertificateOnPlain,
}

/// The faults, in the order they are said, in listening on `listen` with `insecure` and a
/// certificate named or not (the command line says the first, a fleet file each at its place,
/// before anything starts).
pub fn security_faults(
    listen: &str,
    insecure: bool,
    certificate_named: bool,
) -> Vec<SecurityFault> {
    let tls = transport::remote::is_tls(listen);
    let mut out = Vec::new();
    match (tls, insecure) {
        (false, false) => out.push(SecurityFault::PlainWithoutInsecure),
        (true, true) => out.push(SecurityFault::InsecureOnTls),
        _ => {}
    }
    if !tls && certificate_named {
        out.push(SecurityFault::CertificateOnPlain);
    }
    out
}

/// Why a manager on plain TCP is refused unless asked for.
pub fn insecure_refused(listen: &str) -> String {
    format!(
        "{listen}: plain TCP, where anyone who reaches the manager could give the forklifts orders; listen on `tls/…` (mutual TLS, the default), or say `insecure` to mean it"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fleets_time_is_the_forklifts_and_the_wall_stands_in_only_to_give_up() {
        let t0 = Instant::now();
        let mut c = FleetClock::new(5.0, t0);
        assert_eq!(c.now(), 0.0);
        // Nobody reports for 2 s of wall time: give up after 10 s at 5×, yet no time passed.
        let at = t0 + Duration::from_secs(2);
        assert_eq!(c.give_up_time(at), 10.0);
        assert_eq!(c.now(), 0.0);
        // The forklifts report 3.0 s and 2.5 s (a late one): the fleet's time is 3.0 s, whatever
        // the wall clock says; it never goes back.
        c.heard(3_000_000_000, at);
        c.heard(2_500_000_000, at + Duration::from_millis(100));
        assert_eq!(c.now(), 3.0);
        assert_eq!(c.give_up_time(at), 3.0);
        assert_eq!(c.give_up_time(at + Duration::from_secs(1)), 8.0);
    }
}
