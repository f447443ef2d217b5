//! A fleet file (`dataflows/fleet.yml`): the fleet manager on the offboard machine and several
//! forklifts, each running the same forklift graph as its own processes, namespaced by its robot
//! id. `forkflow run FLEET` starts them all on this computer; `--machine offboard` starts only
//! the manager, `--machine <robot>` only that forklift (one truck of a real deployment).
//!
//! ```yaml
//! fleet:                                  # the fleet manager (offboard), as `forkflow fleet`
//!   map: ../maps/factory.geojson
//!   missions: 1                           # per forklift, drawn by `seed`
//!   seed: 7
//!   listen: tcp/127.0.0.1:7460            # where the forklifts reach it
//! forklifts:
//!   graph: fleet_robot.yml                # every forklift's graph
//!   robots: [forklift-1, forklift-2, forklift-3]   # parked at the map's parking places in order
//!   time_limit_s: 900                     # each forklift's run ends at this simulated time
//! ```
//!
//! Each forklift is `forkflow run GRAPH --robot R --listen tcp/127.0.0.1:0 --connect LISTEN`
//! with its graph's `route` node given `home` (its parking place), its `fleet_link` given the
//! manager's endpoint, and its simulated bridge parked at home, sharing one simulated world with
//! the others through the manager's router (`sim_bridge`'s `shared_world`).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use config::{Diagnostics, Source, Spanned};
use flow::{Dataflow, Overrides};
use roadmap::RoadMap;
use serde::Deserialize;

use crate::exit;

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
    pub manager: stack::fleet_manager::FleetArgs,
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
            let o = Overrides {
                robot: Some(id.clone()),
                sets,
                listen: vec!["tcp/127.0.0.1:0".into()],
                connect: vec![listen.clone()],
            };
            (id.clone(), o)
        })
        .collect();
    Ok(FleetFile {
        manager: stack::fleet_manager::FleetArgs {
            map: map_path,
            robots: ids,
            missions: raw.fleet.missions,
            seed: raw.fleet.seed,
            listen,
            for_s: None,
            speed: 1.0,
        },
        graph,
        forklifts,
    })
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

/// `forkflow check` of a fleet file: 0 and a summary, or 2 and every problem.
pub fn check(path: &Path) -> u8 {
    match load(path) {
        Ok(f) => {
            println!(
                "fleet: manager on `{OFFBOARD}` at {}, {} mission(s) each on {}; forklifts {} running {}",
                f.manager.listen,
                f.manager.missions,
                f.manager.map.display(),
                f.manager.robots.join(", "),
                f.graph.display()
            );
            exit::OK
        }
        Err(e) => exit::report(&e),
    }
}

/// `forkflow graph` of a fleet file: a Mermaid flowchart of the manager (offboard) and each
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

/// Prints `line` under `who`'s name.
fn say(out: &Mutex<()>, who: &str, line: &str) {
    let _g = out.lock();
    eprintln!("{who:>10} | {line}");
}

/// `forkflow run FLEET [--machine M]`: returns the exit code (0 every mission done and nothing
/// touched, 1 otherwise, 2 bad input).
pub fn run(path: &Path, machine: Option<&str>, speed: f64, tick_ms: u64, json: bool) -> u8 {
    if let Err(code) = crate::run::check_speed(speed, tick_ms) {
        return code;
    }
    let mut file = match load(path) {
        Ok(f) => f,
        Err(e) => return exit::report(&e),
    };
    file.manager.speed = speed;
    match machine {
        Some(OFFBOARD) => return crate::fleet::run(&file.manager),
        Some(m) => {
            let Some((_, o)) = file.forklifts.iter().find(|(id, _)| id == m) else {
                let mut known = vec![OFFBOARD.to_string()];
                known.extend(file.forklifts.iter().map(|(id, _)| id.clone()));
                eprintln!(
                    "error: no machine `{m}` in {} (machines: {})",
                    path.display(),
                    known.join(", ")
                );
                return exit::BAD_INPUT;
            };
            return crate::run::run_graph_file(&file.graph, None, speed, tick_ms, json, None, o);
        }
        None => {}
    }
    let Ok(program) = std::env::current_exe() else {
        eprintln!("error: cannot find the forkflow program to start the forklifts with");
        return exit::FAILED;
    };
    let map = match RoadMap::load(&file.manager.map) {
        Ok(m) => m,
        Err(e) => return exit::report(&e),
    };
    let out = Arc::new(Mutex::new(()));
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, stop.clone());
    }
    // The manager first, so the forklifts find it listening.
    let (tx, rx) = std::sync::mpsc::channel();
    let manager = {
        let (args, stop, out) = (file.manager.clone(), stop.clone(), out.clone());
        std::thread::spawn(move || {
            let mut ready = |p: Option<u16>| {
                let _ = tx.send(p);
            };
            stack::fleet_manager::serve(&map, &args, &stop, &mut ready, &mut |l| {
                say(&out, "fleet", l)
            })
        })
    };
    if rx.recv().is_err() {
        return match manager.join() {
            Ok(Err(e)) => {
                eprintln!("error: {}: {e}", file.manager.map.display());
                exit::BAD_INPUT
            }
            _ => exit::FAILED,
        };
    }
    say(
        &out,
        "fleet",
        &format!(
            "listening on {} for {}",
            file.manager.listen,
            file.manager.robots.join(", ")
        ),
    );
    let mut children = Vec::new();
    for (id, o) in &file.forklifts {
        let mut c = Command::new(&program);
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
                    let (out, id) = (out.clone(), id.clone());
                    std::thread::spawn(move || {
                        for line in BufReader::new(e).lines().map_while(Result::ok) {
                            say(&out, &id, &line);
                        }
                    })
                });
                children.push((id.clone(), child, err));
            }
            Err(e) => {
                eprintln!("error: starting forklift {id}: {e}");
                stop.store(true, Ordering::Relaxed);
            }
        }
    }
    let mut reports = Vec::new();
    for (id, mut child, err) in children {
        let mut text = String::new();
        if let Some(mut o) = child.stdout.take() {
            let _ = std::io::Read::read_to_string(&mut o, &mut text);
        }
        let status = child.wait();
        if let Some(e) = err {
            let _ = e.join();
        }
        let report: Option<serde_json::Value> = text
            .lines()
            .rev()
            .find_map(|l| serde_json::from_str(l).ok());
        reports.push((id, status.ok().and_then(|s| s.code()), report));
    }
    // Every forklift has ended (its time limit): the manager has nothing more to wait for.
    stop.store(true, Ordering::Relaxed);
    let served = match manager.join() {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            eprintln!("error: fleet manager: {e}");
            return exit::FAILED;
        }
        Err(_) => {
            eprintln!("error: the fleet manager failed");
            return exit::FAILED;
        }
    };
    let mut all = served.done;
    for (k, (id, code, report)) in reports.iter().enumerate() {
        let done = served.missions_done.get(k).copied().unwrap_or(0);
        let ok = *code == Some(0) && done == file.manager.missions;
        all &= ok;
        match report {
            Some(r) if json => {
                let mut r = r.clone();
                if let Some(m) = r.as_object_mut() {
                    m.insert("robot".into(), id.clone().into());
                    m.insert("missions".into(), file.manager.missions.into());
                    m.insert("missions_done".into(), done.into());
                    m.insert("success".into(), ok.into());
                }
                println!("{r}");
            }
            Some(r) => {
                let m = |k: &str| r[k].as_f64().map_or("—".to_string(), |x| format!("{x:.3}"));
                println!(
                    "{id}: {} — {done}/{} missions; {} collision steps, {} corridor violations, {:.1} m driven, min clearance {} m, closest forklift {} m",
                    if ok { "success" } else { "FAILED" },
                    file.manager.missions,
                    r["collisions"],
                    r["corridor_violations"],
                    r["distance_m"].as_f64().unwrap_or(0.0),
                    m("min_clearance_m"),
                    m("closest_forklift_m"),
                )
            }
            None => println!(
                "{id}: FAILED — no report (exit {code:?}), {done}/{} missions",
                file.manager.missions
            ),
        }
    }
    if all { exit::OK } else { exit::FAILED }
}
