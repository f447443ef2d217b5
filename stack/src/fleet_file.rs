//! A fleet file (`dataflows/fleet.yml`): the fleet manager on the offboard machine and several
//! forklifts, each running the same forklift graph as its own processes, namespaced by its robot
//! id. [`load`] reads and checks one, [`mermaid`] draws it, [`launch`] starts it all on this
//! computer (what `forkflow run FLEET` does; `--machine offboard` runs only the manager,
//! `--machine <robot>` only that forklift, one truck of a real deployment).
//!
//! ```yaml
//! fleet:                                  # the fleet manager (offboard), as `forkflow fleet`
//!   map: ../maps/factory.geojson
//!   missions: 1                           # per forklift, drawn by `seed`
//!   seed: 7
//!   listen: tls/127.0.0.1:7460            # where the forklifts reach it (mutual TLS)
//!   certs: ../site-ca                     # the site's certificates (default: the development CA)
//!   identity: fleet-manager               # the manager's certificate (this name by default)
//!   insecure: false                       # `true` for plain TCP (`tcp/…`), said at start
//! forklifts:
//!   graph: fleet_robot.yml                # every forklift's graph
//!   robots: [forklift-1, forklift-2, forklift-3]   # parked at the map's parking places in order
//!   time_limit_s: 900                     # each forklift's run ends at this simulated time
//! ```
//!
//! Each forklift is `forkflow run GRAPH --robot R --listen tls/127.0.0.1:0 --connect LISTEN`
//! (`tcp/` for an insecure manager)
//! with its graph's `route` node given `home` (its parking place), its `fleet_link` given the
//! manager's endpoint, and its simulated bridge parked at home, sharing one simulated world with
//! the others through the manager's router (`sim_bridge`'s `shared_world`).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use config::{Diagnostics, Source, Spanned};
use flow::{Dataflow, Overrides};
use roadmap::RoadMap;
use serde::Deserialize;

/// The offboard machine's name in a fleet file (`--machine offboard`).
pub const OFFBOARD: &str = "offboard";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFleetFile {
    fleet: RawManager,
    forklifts: RawForklifts,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawManager {
    map: Spanned<String>,
    #[serde(default = "one")]
    missions: usize,
    #[serde(default = "seven")]
    seed: u64,
    #[serde(default)]
    listen: Option<Spanned<String>>,
    #[serde(default)]
    certs: Option<Spanned<String>>,
    #[serde(default)]
    identity: Option<Spanned<String>>,
    #[serde(default)]
    insecure: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawForklifts {
    graph: Spanned<String>,
    robots: Spanned<Vec<Spanned<String>>>,
    time_limit_s: Spanned<f64>,
}

fn one() -> usize {
    1
}
fn seven() -> u64 {
    7
}

/// A validated fleet file.
#[derive(Debug, Clone)]
pub struct FleetFile {
    /// The manager's side, as `forkflow fleet` takes it.
    pub manager: crate::fleet_manager::FleetArgs,
    /// The forklifts' graph.
    pub graph: PathBuf,
    /// Each forklift's robot id and the changes to the graph it runs with.
    pub forklifts: Vec<(String, Overrides)>,
}

/// Whether `path` holds a fleet file (a YAML map with a `forklifts` key) rather than a dataflow.
pub fn is_fleet_file(path: &Path) -> bool {
    let Ok(src) = Source::read(path) else {
        return false;
    };
    src.parse::<serde_json::Value>()
        .ok()
        .is_some_and(|v| v.get("forklifts").is_some())
}

/// Reads and checks a fleet file: the map, the robots (key-safe, distinct, no more than the map
/// has parking places), the forklifts' graph (valid, with one `sim_bridge` or bridge, one `route`
/// and one `fleet_link` node) and the endpoint. Every problem is located.
pub fn load(path: &Path) -> Result<FleetFile, Diagnostics> {
    let src = Source::read(path)?;
    let raw: RawFleetFile = src.parse()?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut errors = Vec::new();
    let map_path = base.join(&raw.fleet.map.value);
    let map = match RoadMap::load(&map_path) {
        Ok(m) => Some(m),
        Err(e) => {
            errors.extend(e.0);
            None
        }
    };
    let listen = match &raw.fleet.listen {
        Some(l) => {
            if let Err(e) = transport::remote::check_endpoint(&l.value, true, true) {
                errors.push(src.error_at(l.referenced, e.to_string()));
            }
            l.value.clone()
        }
        None => runtime::fleet_link::DEFAULT_FLEET_ENDPOINT.to_string(),
    };
    let insecure = raw.fleet.insecure.as_ref().is_some_and(|i| i.value);
    let tls = transport::remote::is_tls(&listen);
    let named = raw.fleet.certs.as_ref().or(raw.fleet.identity.as_ref());
    use crate::fleet_manager::{SecurityFault, security_faults};
    for fault in security_faults(&listen, insecure, named.is_some()) {
        match fault {
        SecurityFault::PlainWithoutInsecure => errors.push(match &raw.fleet.listen {
            Some(l) => src.error_at(
                l.referenced,
                crate::fleet_manager::insecure_refused(&listen) + " (`insecure: true`)",
            ),
            None => src.error("fleet: plain TCP without `insecure: true`"),
        }),
        SecurityFault::InsecureOnTls => errors.push(src.error_at(
            raw.fleet
                .insecure
                .as_ref()
                .map_or(raw.fleet.map.referenced, |i| i.referenced),
            format!("`insecure: true` with the TLS endpoint `{listen}`: write `tcp/…` for plain TCP, or drop `insecure`"),
        )),
        SecurityFault::CertificateOnPlain => errors.push(src.error_at(
            named.map_or(raw.fleet.map.referenced, |c| c.referenced),
            "a certificate on a plain-TCP (insecure) manager: drop `certs`/`identity`, or listen on `tls/…`",
        )),
        }
    }
    let certs = raw.fleet.certs.as_ref().map(|c| base.join(&c.value));
    let identity = raw.fleet.identity.as_ref().map(|i| i.value.clone());
    if raw.fleet.missions == 0 {
        errors.push(src.error("fleet: `missions` must be at least 1"));
    }
    let t = raw.forklifts.time_limit_s.value;
    if !(t.is_finite() && t > 0.0) {
        errors.push(src.error_at(
            raw.forklifts.time_limit_s.referenced,
            "time_limit_s must be a positive number of seconds",
        ));
    }
    let robots = &raw.forklifts.robots;
    let mut ids: Vec<String> = Vec::new();
    for r in &robots.value {
        if !flow::is_key_safe(&r.value) || r.value == OFFBOARD {
            errors.push(src.error_at(
                r.referenced,
                format!(
                    "robot id `{}`: use letters, digits, `_` and `-` only (it is part of zenoh keys), and not `{OFFBOARD}`",
                    r.value
                ),
            ));
        } else if ids.contains(&r.value) {
            errors.push(src.error_at(r.referenced, format!("robot `{}` twice", r.value)));
        }
        ids.push(r.value.clone());
    }
    let homes: Vec<String> = map
        .as_ref()
        .map(|m| {
            m.parking_places()
                .iter()
                .map(|&n| m.nodes[n].label())
                .collect()
        })
        .unwrap_or_default();
    if ids.is_empty() {
        errors.push(src.error_at(robots.referenced, "no robots: a fleet needs at least one"));
    } else if map.is_some() && ids.len() > homes.len() {
        errors.push(src.error_at(
            robots.referenced,
            format!(
                "{} forklifts, but {} has {} parking places ({})",
                ids.len(),
                map_path.display(),
                homes.len(),
                homes.join(", ")
            ),
        ));
    }
    let graph = base.join(&raw.forklifts.graph.value);
    let roles = match Dataflow::load(&graph, &crate::registry()) {
        Ok(df) => match roles(&df) {
            Ok(r) => Some(r),
            Err(msg) => {
                errors.push(src.error_at(
                    raw.forklifts.graph.referenced,
                    format!("{}: {msg}", graph.display()),
                ));
                None
            }
        },
        Err(e) => {
            errors.extend(e.0);
            None
        }
    };
    if !errors.is_empty() {
        return Err(Diagnostics(errors));
    }
    let Some(roles) = roles else {
        return Err(Diagnostics(errors));
    };
    let forklifts = ids
        .iter()
        .zip(&homes)
        .map(|(id, home)| {
            let set = |node: &str, key: &str, v: serde_json::Value| {
                (node.to_string(), key.to_string(), v)
            };
            let s = |x: &str| serde_json::Value::String(x.to_string());
            let mut sets = vec![
                set(&roles.route, "home", s(home)),
                set(&roles.link, "connect", s(&listen)),
            ];
            if let Some(b) = &roles.sim_bridge {
                sets.push(set(b, "home", s(home)));
                sets.push(set(b, "shared_world", s(&listen)));
                sets.push(set(b, "time_limit_s", serde_json::json!(t)));
            }
            let proto = if tls { "tls" } else { "tcp" };
            let o = Overrides {
                robot: Some(id.clone()),
                sets,
                listen: vec![format!("{proto}/127.0.0.1:0")],
                connect: vec![listen.clone()],
                ..Overrides::default()
            };
            (id.clone(), o)
        })
        .collect();
    Ok(FleetFile {
        manager: crate::fleet_manager::FleetArgs {
            map: map_path,
            robots: ids,
            missions: raw.fleet.missions,
            seed: raw.fleet.seed,
            listen,
            certs,
            identity,
            insecure,
            graph: Some(graph.clone()),
            for_s: None,
            speed: 1.0,
        },
        graph,
        forklifts,
    })
}

/// Tries every forklift's graph with its settings (robot id, home, endpoints) as `forkflow run`
/// would build it, starting nothing ([`flow::Registry::check_operators`]): a home the simulated
/// world has no parking place for is refused here, not when that forklift starts. A problem
/// that only some forklifts have names them; one they all have is listed once.
pub fn check_forklifts(file: &FleetFile) -> Result<(), Diagnostics> {
    let registry = crate::registry();
    // Each problem once, with the robots that have it.
    let mut found: Vec<(config::Diagnostic, Vec<&str>)> = Vec::new();
    for (id, o) in &file.forklifts {
        let mut df = Dataflow::load(&file.graph, &registry)?;
        if let Err(e) = df.apply(o) {
            let d = df.source().error(format!("forklift `{id}`: {e}"));
            found.push((d, vec![id.as_str()]));
            continue;
        }
        for d in registry
            .check_operators(&df)
            .err()
            .map_or(Vec::new(), |e| e.0)
        {
            match found
                .iter_mut()
                .find(|(seen, _)| seen.to_string() == d.to_string())
            {
                Some((_, robots)) => robots.push(id),
                None => found.push((d, vec![id.as_str()])),
            }
        }
    }
    if found.is_empty() {
        return Ok(());
    }
    let all = file.forklifts.len();
    Err(Diagnostics(
        found
            .into_iter()
            .map(|(mut d, robots)| {
                if robots.len() < all {
                    let who = if robots.len() == 1 {
                        "forklift"
                    } else {
                        "forklifts"
                    };
                    d.message = format!("{} ({who} {})", d.message, robots.join(", "));
                }
                d
            })
            .collect(),
    ))
}

/// The nodes of a forklift graph the fleet file sets parameters of.
struct Roles {
    route: String,
    link: String,
    sim_bridge: Option<String>,
}

fn roles(df: &Dataflow) -> Result<Roles, String> {
    let one = |op: &str| -> Result<Option<String>, String> {
        let ids: Vec<&str> = df
            .nodes()
            .iter()
            .filter(|n| n.operator() == Some(op))
            .map(|n| n.id())
            .collect();
        match ids.as_slice() {
            [] => Ok(None),
            [id] => Ok(Some(id.to_string())),
            _ => Err(format!(
                "a forklift graph has one `{op}` node, not {}",
                ids.len()
            )),
        }
    };
    let need = |op: &str| -> Result<String, String> {
        one(op)?.ok_or_else(|| format!("a forklift graph needs a `{op}` node"))
    };
    if df.machines().len() != 1 {
        return Err(format!(
            "a forklift graph runs on one machine, not {}",
            df.machines().len()
        ));
    }
    Ok(Roles {
        route: need("route")?,
        link: need("fleet_link")?,
        sim_bridge: one("sim_bridge")?,
    })
}

/// A fleet file drawn (`forkflow graph`): a Mermaid flowchart of the manager (offboard) and each
/// forklift's graph, its `fleet_link` to the manager over zenoh (dotted), and its simulated
/// bridge in the world they share through the manager's router.
pub fn mermaid(path: &Path) -> Result<String, Diagnostics> {
    let file = load(path)?;
    let mut s = String::from("flowchart LR\n");
    s += &format!(
        "  subgraph m_offboard[\"machine: {OFFBOARD}\"]\n    manager[\"fleet manager<br/><small>{}</small>\"]\n  end\n",
        file.manager.listen
    );
    for (id, o) in &file.forklifts {
        let mut df = Dataflow::load(&file.graph, &crate::registry())?;
        df.apply(o)
            .map_err(|e| Diagnostics::from(Source::new(path.display().to_string(), "").error(e)))?;
        let prefix = format!("{id}__");
        s += &df.mermaid_body(&prefix);
        for n in df.nodes() {
            let node = Dataflow::mermaid_node(&prefix, n.id());
            match n.operator() {
                Some("fleet_link") => {
                    s += &format!("  manager -.->|\"orders (zenoh)\"| {node}\n");
                    s += &format!("  {node} -.->|\"progress (zenoh)\"| manager\n");
                }
                Some("sim_bridge") => {
                    s += &format!("  {node} -.-|\"shared world\"| manager\n");
                }
                _ => {}
            }
        }
    }
    Ok(s)
}

/// How one forklift's processes ended.
#[derive(Debug, Clone)]
pub struct ForkliftEnd {
    /// Its robot id.
    pub robot: String,
    /// Its `forkflow run`'s exit code (`None`: killed by a signal, or not known).
    pub code: Option<i32>,
    /// Its run's report (the last JSON line it printed), if any.
    pub report: Option<serde_json::Value>,
}

/// How a launched fleet ended.
#[derive(Debug, Clone)]
pub struct FleetEnd {
    /// What the manager served.
    pub served: crate::fleet_manager::Served,
    /// Each forklift, in the file's order.
    pub forklifts: Vec<ForkliftEnd>,
}

/// Why a fleet could not be launched or did not end normally.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The manager refused its input (the map, its endpoint): exit code 2.
    #[error("{0}")]
    BadInput(String),
    /// Something failed on the way: exit code 1.
    #[error("{0}")]
    Failed(String),
}

/// Where a launched fleet's lines go: `log(who, line)`, from several threads.
pub type Log = Arc<dyn Fn(&str, &str) + Send + Sync>;

/// Starts the fleet of `file` on this computer: the manager first (in this process, listening),
/// then each forklift as `program run GRAPH --robot R …` (its own processes), until every
/// forklift's run has ended (its time limit) or `stop` is set; each line the manager logs and
/// each line a forklift writes on stderr goes to `log(who, line)`.
pub fn launch(
    file: &FleetFile,
    program: &Path,
    speed: f64,
    tick_ms: u64,
    stop: Arc<AtomicBool>,
    log: Log,
) -> Result<FleetEnd, LaunchError> {
    let map = RoadMap::load(&file.manager.map).map_err(|e| LaunchError::BadInput(e.to_string()))?;
    let mut args = file.manager.clone();
    args.speed = speed;
    // The manager first, so the forklifts find it listening.
    let (tx, rx) = std::sync::mpsc::channel();
    let manager = {
        let (stop, log) = (stop.clone(), log.clone());
        std::thread::spawn(move || {
            let mut ready = |p: Option<u16>| {
                let _ = tx.send(p);
            };
            crate::fleet_manager::serve(&map, &args, &stop, &mut ready, &mut |l| log("fleet", l))
        })
    };
    if rx.recv().is_err() {
        return Err(match manager.join() {
            Ok(Err(e)) => LaunchError::BadInput(e),
            _ => LaunchError::Failed("the fleet manager failed".into()),
        });
    }
    log(
        "fleet",
        &format!(
            "listening on {} for {}",
            file.manager.listen,
            file.manager.robots.join(", ")
        ),
    );
    let mut children = Vec::new();
    for (id, o) in &file.forklifts {
        let mut c = Command::new(program);
        c.arg("run")
            .arg(&file.graph)
            .arg("--speed")
            .arg(speed.to_string())
            .arg("--tick-ms")
            .arg(tick_ms.to_string())
            .arg("--json")
            .args(o.to_args())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        match c.spawn() {
            Ok(mut child) => {
                let err = child.stderr.take().map(|e| {
                    let (log, id) = (log.clone(), id.clone());
                    std::thread::spawn(move || {
                        for line in BufReader::new(e).lines().map_while(Result::ok) {
                            log(&id, &line);
                        }
                    })
                });
                children.push((id.clone(), child, err));
            }
            Err(e) => {
                log("fleet", &format!("error: starting forklift {id}: {e}"));
                stop.store(true, Ordering::Relaxed);
            }
        }
    }
    let mut forklifts = Vec::new();
    for (id, mut child, err) in children {
        let mut text = String::new();
        if let Some(mut o) = child.stdout.take() {
            let _ = std::io::Read::read_to_string(&mut o, &mut text);
        }
        let status = child.wait();
        if let Some(e) = err {
            let _ = e.join();
        }
        let report = text
            .lines()
            .rev()
            .find_map(|l| serde_json::from_str(l).ok());
        forklifts.push(ForkliftEnd {
            robot: id,
            code: status.ok().and_then(|s| s.code()),
            report,
        });
    }
    // Every forklift has ended (its time limit): the manager has nothing more to wait for.
    stop.store(true, Ordering::Relaxed);
    let served = match manager.join() {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => return Err(LaunchError::Failed(format!("fleet manager: {e}"))),
        Err(_) => return Err(LaunchError::Failed("the fleet manager failed".into())),
    };
    Ok(FleetEnd { served, forklifts })
}
