//! `forkflow foxglove`: a live Foxglove WebSocket server fed from the zenoh taps, so the Foxglove
//! app shows a running robot: one channel per output key (`forkflow/<robot>/<node>/<output>`),
//! JSON messages with a JSON Schema per type, the same encoding as a recording. It listens on
//! loopback unless `--host` says otherwise.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use foxglove::{ChannelBuilder, RawChannel, Schema, WebSocketServer};
use runtime::watch::split_key;

use crate::cli::{EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK};

/// `forkflow foxglove`.
pub fn run(endpoint: &str, host: &str, port: u16, robot: Option<&str>) -> u8 {
    if host.parse::<std::net::IpAddr>().is_err() {
        eprintln!("error: --host {host}: expected an IP address (127.0.0.1 by default)");
        return EXIT_BAD_INPUT;
    }
    let w = match crate::watch::connect(endpoint) {
        Ok(w) => w,
        Err(code) => return code,
    };
    let r = robot.unwrap_or("*");
    let sub = match w.subscribe(&format!("forkflow/{r}/*/*")) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_FAILED;
        }
    };
    let server = match WebSocketServer::new()
        .name("forkflow")
        .bind(host, port)
        .start_blocking()
    {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: cannot listen on {host}:{port}: {e}");
            return EXIT_FAILED;
        }
    };
    // Tests and scripts read the port from this line (with --port 0, a free one).
    println!(
        "foxglove: ws://{host}:{} (open it in the Foxglove app); fed from {endpoint}",
        server.port()
    );
    let stop = runtime::node::stop_flag();
    let mut channels: HashMap<String, Arc<RawChannel>> = HashMap::new();
    let mut next_note = Instant::now() + Duration::from_secs(5);
    let mut sent = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let Some(seen) = sub.next(Duration::from_millis(200)) else {
            continue;
        };
        let Some((_, node, _)) = split_key(&seen.key) else {
            continue;
        };
        let Ok(msg) = &seen.msg else { continue };
        if node.starts_with('@') {
            continue;
        }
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
        if Instant::now() >= next_note {
            eprintln!("foxglove: {} channels, {sent} messages", channels.len());
            next_note += Duration::from_secs(5);
        }
    }
    server.stop().wait_blocking();
    EXIT_OK
}
