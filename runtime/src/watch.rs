//! Watching running graphs from zenoh, read-only: what `forkflow monitor`, `topics`, `echo` and
//! `hz` are built on. A [`Watcher`] is a zenoh client of one machine's router (the supervisor of
//! a `forkflow run`, on this computer or another); it only subscribes and queries, never
//! publishes into a graph. Subscribing to an output is what makes its node publish it (the taps
//! put only while matched), so watching costs the graph something only while it watches.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use msgs::{Msg, MsgRef};
use transport::{Mode, RemoteConfig, RemoteSession};
use zenoh::Wait;

/// The endpoint `forkflow monitor` and friends connect to by default: the default graph's
/// router, on loopback.
pub const DEFAULT_CONNECT: &str = flow::descriptor::DEFAULT_LISTEN;

/// A read-only zenoh client of a machine's router.
pub struct Watcher {
    session: RemoteSession,
}

/// One message seen on a key.
#[derive(Debug)]
pub struct Seen {
    /// The key it came on.
    pub key: String,
    /// When it arrived.
    pub at: Instant,
    /// The decoded message, or why it did not decode (a foreign or malformed payload).
    pub msg: Result<Msg, String>,
    /// The payload's size, bytes.
    pub bytes: usize,
}

impl Watcher {
    /// Connects to the router at `endpoint` (`tls/<ip>:<port>` presenting `tls`, or plain
    /// `tcp/…`; an address off loopback is the user's own choice, so it is allowed).
    pub fn connect(endpoint: &str, tls: Option<transport::tls::Tls>) -> Result<Watcher, String> {
        let session = RemoteSession::open(&RemoteConfig {
            connect: vec![endpoint.to_string()],
            mode: Mode::Client,
            tls,
            allow_off_host: true,
            ..RemoteConfig::default()
        })
        .map_err(|e| format!("cannot reach a forkflow router at {endpoint}: {e}"))?;
        Ok(Watcher { session })
    }

    /// Every message on `key_expr` for `window` (or until `max` messages), handed to `on` as it
    /// comes; returns how many were seen. `on` returning `false` stops early.
    pub fn watch(
        &self,
        key_expr: &str,
        window: Duration,
        mut on: impl FnMut(Seen) -> bool,
    ) -> Result<usize, String> {
        let sub = self.subscribe(key_expr)?;
        let deadline = Instant::now() + window;
        let mut n = 0;
        while let Some(seen) = sub.next(deadline.saturating_duration_since(Instant::now())) {
            n += 1;
            if !on(seen) {
                break;
            }
        }
        Ok(n)
    }

    /// A subscription to `key_expr` that queues everything it receives (unbounded: the reader
    /// is expected to keep up, as a recorder does) until dropped.
    pub fn subscribe(&self, key_expr: &str) -> Result<Subscription, String> {
        self.subscribe_where(key_expr, |_| true)
    }

    /// A subscription to every node output of `robot` (all robots if `None`):
    /// `forkflow/<robot>/<node>/<output>`, without the health and bookkeeping keys (`@…`).
    pub fn subscribe_outputs(&self, robot: Option<&str>) -> Result<Subscription, String> {
        let r = robot.unwrap_or("*");
        self.subscribe_where(&format!("forkflow/{r}/*/*"), |key| {
            split_key(key).is_some_and(|(_, node, _)| !node.starts_with('@'))
        })
    }

    fn subscribe_where(
        &self,
        key_expr: &str,
        keep: impl Fn(&str) -> bool + Send + Sync + 'static,
    ) -> Result<Subscription, String> {
        let (tx, rx) = std::sync::mpsc::channel();
        let sub = self
            .session
            .zenoh()
            .declare_subscriber(key_expr.to_string())
            .callback(move |sample: zenoh::sample::Sample| {
                let key = sample.key_expr().as_str();
                if !keep(key) {
                    return;
                }
                let bytes = sample.payload().to_bytes();
                let msg = msgs::codec::decode::<Msg>(&bytes).map_err(|e| e.to_string());
                let _ = tx.send(Seen {
                    key: key.to_string(),
                    at: Instant::now(),
                    msg,
                    bytes: bytes.len(),
                });
            })
            .wait()
            .map_err(|e| format!("subscribing to {key_expr}: {e}"))?;
        Ok(Subscription { rx, _sub: sub })
    }

    /// The keys of the liveliness tokens alive under `key_expr` now.
    pub fn alive(&self, key_expr: &str, timeout: Duration) -> Result<Vec<String>, String> {
        let replies = self
            .session
            .zenoh()
            .liveliness()
            .get(key_expr.to_string())
            .timeout(timeout)
            .wait()
            .map_err(|e| format!("asking who is alive under {key_expr}: {e}"))?;
        let mut keys = Vec::new();
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                keys.push(sample.key_expr().as_str().to_string());
            }
        }
        keys.sort();
        keys.dedup();
        Ok(keys)
    }

    /// The answers of the queryables under `key_expr`, as JSON (malformed ones skipped).
    pub fn query(
        &self,
        key_expr: &str,
        timeout: Duration,
    ) -> Result<Vec<serde_json::Value>, String> {
        let replies = self
            .session
            .zenoh()
            .get(key_expr.to_string())
            .timeout(timeout)
            .wait()
            .map_err(|e| format!("querying {key_expr}: {e}"))?;
        let mut out = Vec::new();
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result()
                && let Ok(v) = serde_json::from_slice(&sample.payload().to_bytes())
            {
                out.push(v);
            }
        }
        Ok(out)
    }
}

/// What [`Watcher::subscribe`] returns.
pub struct Subscription {
    rx: std::sync::mpsc::Receiver<Seen>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Subscription {
    /// The next message, waiting at most `timeout`.
    pub fn next(&self, timeout: Duration) -> Option<Seen> {
        self.rx.recv_timeout(timeout).ok()
    }
}

/// The robot and node of a key `forkflow/<robot>/<node>/<output>` (or `…/@health/<node>`).
pub fn split_key(key: &str) -> Option<(&str, &str, &str)> {
    let mut parts = key.strip_prefix("forkflow/")?.splitn(3, '/');
    Some((parts.next()?, parts.next()?, parts.next()?))
}

/// Rates of the keys seen in a window: `forkflow topics`.
#[derive(Debug, Default)]
pub struct Rates {
    keys: BTreeMap<String, KeyRate>,
}

/// What was seen on one key.
#[derive(Debug, Clone)]
pub struct KeyRate {
    /// Messages seen.
    pub count: u64,
    /// The message type (or `malformed`).
    pub kind: String,
    /// Bytes seen.
    pub bytes: u64,
    first: Instant,
    last: Instant,
}

impl KeyRate {
    /// Messages per second between the first and the last (0 with fewer than two).
    pub fn hz(&self) -> f64 {
        let span = self.last.duration_since(self.first).as_secs_f64();
        if self.count < 2 || span <= 0.0 {
            0.0
        } else {
            (self.count - 1) as f64 / span
        }
    }
}

impl Rates {
    /// Counts one message.
    pub fn add(&mut self, seen: &Seen) {
        let kind = match &seen.msg {
            Ok(m) => m.kind().to_string(),
            Err(_) => "malformed".to_string(),
        };
        let e = self.keys.entry(seen.key.clone()).or_insert(KeyRate {
            count: 0,
            kind,
            bytes: 0,
            first: seen.at,
            last: seen.at,
        });
        e.count += 1;
        e.bytes += seen.bytes as u64;
        e.last = seen.at;
    }

    /// The keys, sorted, with what was seen on each.
    pub fn keys(&self) -> impl Iterator<Item = (&String, &KeyRate)> {
        self.keys.iter()
    }
}

/// One robot as `forkflow monitor` sees it.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RobotView {
    /// Its id.
    pub robot: String,
    /// The machines whose supervisors are alive.
    pub machines: Vec<String>,
    /// Every node its supervisors run, alive or not.
    pub nodes: Vec<NodeView>,
    /// Nodes a supervisor runs whose liveliness token is gone (crashed, restarting, stalled).
    pub lost_nodes: Vec<String>,
    /// The FSM's latest state, if its output was seen.
    pub fsm: Option<FsmView>,
    /// The latest pose, if seen.
    pub pose: Option<PoseView>,
    /// The control loop's latency as the bridge measures it (median and 99th percentile, µs).
    pub loop_latency_us: Option<(u32, u32)>,
}

/// One node of a [`RobotView`].
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct NodeView {
    /// Its id.
    pub node: String,
    /// The machine it runs on (from its supervisor), if known.
    pub machine: Option<String>,
    /// Whether its liveliness token is alive.
    pub alive: bool,
    /// Its latest health message, if one came.
    pub msgs_in: Option<u64>,
    /// Messages it sent.
    pub msgs_out: Option<u64>,
    /// Times it was restarted.
    pub restarts: Option<u32>,
    /// Its last error (empty: none).
    pub last_error: Option<String>,
    /// Its process id.
    pub pid: Option<u32>,
    /// Inputs its operator refused.
    pub rejected: Option<u64>,
    /// Messages or frames its operator dropped on arrival.
    pub dropped: Option<u64>,
    /// Cycles its operator stopped the forklift for safety.
    pub stops: Option<u64>,
    /// Cycles its operator slowed the forklift (a limit, a warning field).
    pub caps: Option<u64>,
    /// Payloads its inputs dropped as malformed.
    pub malformed: Option<u64>,
    /// Messages its inputs lost to a full queue or an overflowed buffer.
    pub overflowed: Option<u64>,
}

/// The FSM's state in a [`RobotView`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct FsmView {
    /// The state.
    pub state: String,
    /// The state before.
    pub previous: String,
    /// Why it changed.
    pub cause: String,
    /// Graph time of the message, s.
    pub t_s: f64,
}

/// The pose in a [`RobotView`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct PoseView {
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Heading, rad.
    pub yaw: f64,
    /// Forward speed, m/s.
    pub v: f64,
    /// Yaw rate, rad/s.
    pub omega: f64,
    /// Graph time, s.
    pub t_s: f64,
}

/// A snapshot of every robot reachable from `w` (or only `robot`), gathered over `window`: the
/// supervisors' node lists, the nodes' liveliness and health, the FSM's state and the pose.
pub fn snapshot(
    w: &Watcher,
    robot: Option<&str>,
    window: Duration,
) -> Result<Vec<RobotView>, String> {
    let r = robot.unwrap_or("*");
    let q = Duration::from_millis(500).min(window);
    let mut robots: BTreeMap<String, RobotView> = BTreeMap::new();
    fn entry<'a>(robots: &'a mut BTreeMap<String, RobotView>, name: &str) -> &'a mut RobotView {
        robots.entry(name.to_string()).or_insert_with(|| RobotView {
            robot: name.to_string(),
            ..RobotView::default()
        })
    }
    for key in w.alive(&crate::machine_key(r, "*"), q)? {
        if let Some((robot, _, machine)) = split_key(&key) {
            let machine = machine.trim_start_matches("@machine/").to_string();
            entry(&mut robots, robot).machines.push(machine);
        }
    }
    for v in w.query(&format!("{}/nodes", crate::machine_key(r, "*")), q)? {
        let (Some(robot), Some(machine), Some(nodes)) = (
            v["robot"].as_str(),
            v["machine"].as_str(),
            v["nodes"].as_array(),
        ) else {
            continue;
        };
        let rv = entry(&mut robots, robot);
        for n in nodes.iter().filter_map(|n| n.as_str()) {
            rv.nodes.push(NodeView {
                node: n.to_string(),
                machine: Some(machine.to_string()),
                ..NodeView::default()
            });
        }
    }
    for key in w.alive(&crate::health_key(r, "*"), q)? {
        if let Some((robot, _, node)) = split_key(&key) {
            let node = node.trim_start_matches("@health/");
            let rv = entry(&mut robots, robot);
            match rv.nodes.iter_mut().find(|n| n.node == node) {
                Some(n) => n.alive = true,
                None => rv.nodes.push(NodeView {
                    node: node.to_string(),
                    alive: true,
                    ..NodeView::default()
                }),
            }
        }
    }
    // Health comes once a second; the FSM's state and the pose every cycle.
    let started = Instant::now();
    let mut best_loop = 0u64;
    let mut want_health: usize = robots
        .values()
        .map(|r| r.nodes.iter().filter(|n| n.alive).count())
        .sum();
    for key_expr in [
        crate::health_key(r, "*"),
        format!("forkflow/{r}/*/state"),
        format!("forkflow/{r}/*/pose"),
    ] {
        let left = window
            .saturating_sub(started.elapsed())
            .max(Duration::from_millis(200));
        let health = key_expr.contains("@health");
        w.watch(
            &key_expr,
            if health {
                left
            } else {
                left.min(Duration::from_millis(300))
            },
            |seen| {
                let Some((robot, node, _)) = split_key(&seen.key) else {
                    return true;
                };
                let rv = entry(&mut robots, robot);
                match seen.msg.as_ref().map(Msg::as_ref) {
                    Ok(MsgRef::Health(h)) => {
                        let name = h.node.as_str().to_string();
                        let n = match rv.nodes.iter_mut().position(|n| n.node == name) {
                            Some(i) => &mut rv.nodes[i],
                            None => {
                                rv.nodes.push(NodeView {
                                    node: name.clone(),
                                    ..NodeView::default()
                                });
                                let last = rv.nodes.len() - 1;
                                &mut rv.nodes[last]
                            }
                        };
                        let first = n.msgs_in.is_none();
                        n.msgs_in = Some(h.msgs_in);
                        n.msgs_out = Some(h.msgs_out);
                        n.restarts = Some(h.restarts);
                        n.last_error = Some(h.last_error.as_str().to_string());
                        n.pid = Some(h.pid);
                        n.rejected = Some(h.rejected);
                        n.dropped = Some(h.dropped);
                        n.stops = Some(h.stops);
                        n.caps = Some(h.caps);
                        n.malformed = Some(h.malformed);
                        n.overflowed = Some(h.overflowed);
                        // The loop as the node that sees most of them measures it (the bridge).
                        if h.loop_samples > 0 && h.loop_samples >= best_loop {
                            best_loop = h.loop_samples;
                            rv.loop_latency_us = Some((h.loop_p50_us, h.loop_p99_us));
                        }
                        if first {
                            want_health = want_health.saturating_sub(1);
                        }
                        want_health > 0
                    }
                    Ok(MsgRef::FsmState(s)) => {
                        rv.fsm = Some(FsmView {
                            state: format!("{:?}", s.state),
                            previous: format!("{:?}", s.previous),
                            cause: s.cause.as_str().to_string(),
                            t_s: s.header.stamp_ns as f64 * 1e-9,
                        });
                        false
                    }
                    Ok(MsgRef::Odometry(o)) if node != "@health" => {
                        rv.pose = Some(PoseView {
                            x: o.pose.x,
                            y: o.pose.y,
                            yaw: o.pose.yaw,
                            v: o.twist.v,
                            omega: o.twist.omega,
                            t_s: o.header.stamp_ns as f64 * 1e-9,
                        });
                        false
                    }
                    _ => true,
                }
            },
        )?;
    }
    for rv in robots.values_mut() {
        rv.machines.sort();
        rv.machines.dedup();
        rv.nodes.sort_by(|a, b| a.node.cmp(&b.node));
        rv.lost_nodes = rv
            .nodes
            .iter()
            .filter(|n| !n.alive)
            .map(|n| n.node.clone())
            .collect();
    }
    Ok(robots.into_values().collect())
}
