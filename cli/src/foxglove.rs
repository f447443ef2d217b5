//! `forkflow foxglove`: a live Foxglove WebSocket server fed from the zenoh taps, so the Foxglove
//! app shows a running robot: one channel per output key (`forkflow/<robot>/<node>/<output>`),
//! JSON messages with a JSON Schema per type, the same encoding as a recording; and, for the 3D
//! panel, Foxglove's own schemas, as [`runtime::foxglove_views`] makes them (the same as a
//! recording holds): `/tf`, `/<robot>/scan`, `/<robot>/path`, `/<robot>/footprint` and
//! `/<robot>/costmap`. It listens on loopback unless `--host` says otherwise.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use foxglove::messages::{FrameTransform, Grid, LaserScan, PosesInFrame, SceneUpdate};
use foxglove::{Channel, ChannelBuilder, RawChannel, Schema, WebSocketServer};
use runtime::foxglove_views::{View, Views};
use runtime::watch::split_key;

use crate::exit;

/// `forkflow foxglove`.
pub fn run(endpoint: &str, host: &str, port: u16, robot: Option<&str>) -> u8 {
    if host.parse::<std::net::IpAddr>().is_err() {
        eprintln!("error: --host {host}: expected an IP address (127.0.0.1 by default)");
        return exit::BAD_INPUT;
    }
    let w = match crate::watch::connect(endpoint) {
        Ok(w) => w,
        Err(code) => return code,
    };
    let sub = match w.subscribe_outputs(robot) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return exit::FAILED;
        }
    };
    // The user's address is the front's, which speaks both names of the protocol; the SDK's
    // server listens behind it on a loopback port of its own.
    let listener = match std::net::TcpListener::bind((host, port)) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: cannot listen on {host}:{port}: {e}");
            return exit::FAILED;
        }
    };
    let server = match WebSocketServer::new()
        .name("forkflow")
        .bind("127.0.0.1", 0)
        .start_blocking()
    {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: the Foxglove server cannot listen on loopback: {e}");
            return exit::FAILED;
        }
    };
    let backend = std::net::SocketAddr::from(([127, 0, 0, 1], server.port()));
    let front = match crate::foxglove_front::Front::start(listener, backend) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot serve {host}:{port}: {e}");
            return exit::FAILED;
        }
    };
    // Tests and scripts read the port from this line (with --port 0, a free one).
    println!(
        "foxglove: ws://{host}:{} (open it in Foxglove or Lichtblick: subprotocols {} and {}); fed from {endpoint}",
        front.port(),
        crate::foxglove_front::WEBSOCKET_V1,
        crate::foxglove_front::SDK_V1,
    );
    let stop = runtime::node::stop_flag();
    let mut channels: HashMap<String, Arc<RawChannel>> = HashMap::new();
    let mut next_note = Instant::now() + Duration::from_secs(5);
    let mut sent = 0u64;
    let mut views = Views::default();
    let mut panel = Panel::default();
    while !stop.load(Ordering::Relaxed) {
        let Some(seen) = sub.next(Duration::from_millis(200)) else {
            continue;
        };
        let Some((robot, _, _)) = split_key(&seen.key) else {
            continue;
        };
        let Ok(msg) = &seen.msg else { continue };
        let channel = match channels.get(&seen.key) {
            Some(c) => c.clone(),
            None => {
                let kind = msg.kind();
                let schema = Schema::new(
                    format!("forkflow.{kind}"),
                    "jsonschema",
                    runtime::recording::schema_of(kind).into_bytes(),
                );
                match ChannelBuilder::new(seen.key.clone())
                    .message_encoding("json")
                    .schema(schema)
                    .build_raw()
                {
                    Ok(c) => {
                        channels.insert(seen.key.clone(), c.clone());
                        c
                    }
                    Err(e) => {
                        eprintln!("warning: {}: {e}", seen.key);
                        continue;
                    }
                }
            }
        };
        if let Ok(json) = serde_json::to_vec(msg) {
            channel.log(&json);
            sent += 1;
        }
        for (topic, view) in views.show(robot, msg.as_ref()) {
            panel.log(topic, view);
        }
        if Instant::now() >= next_note {
            eprintln!("foxglove: {} channels, {sent} messages", channels.len());
            next_note += Duration::from_secs(5);
        }
    }
    drop(front);
    server.stop().wait_blocking();
    exit::OK
}

/// The 3D panel's typed channels ([`runtime::foxglove_views`]), made as their first message
/// comes.
#[derive(Default)]
struct Panel {
    tf: HashMap<String, Channel<FrameTransform>>,
    scans: HashMap<String, Channel<LaserScan>>,
    paths: HashMap<String, Channel<PosesInFrame>>,
    footprints: HashMap<String, Channel<SceneUpdate>>,
    grids: HashMap<String, Channel<Grid>>,
}

impl Panel {
    fn log(&mut self, topic: String, view: View) {
        fn on<T: foxglove::Encode>(map: &mut HashMap<String, Channel<T>>, topic: String, m: &T) {
            map.entry(topic.clone())
                .or_insert_with(|| Channel::<T>::new(topic))
                .log(m);
        }
        match view {
            View::Tf(m) => on(&mut self.tf, topic, &m),
            View::Scan(m) => on(&mut self.scans, topic, &m),
            View::Path(m) => on(&mut self.paths, topic, &m),
            View::Footprint(m) => on(&mut self.footprints, topic, &m),
            View::Grid(m) => on(&mut self.grids, topic, &m),
        }
    }
}
