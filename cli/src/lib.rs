//! The `forkflow` command line: the commands. The registry of built-in operators is
//! [`stack::registry`].
//!
//! `main.rs` only parses and calls [`cli::run`]; every command is a function here.
#![warn(missing_docs)]

pub mod bench_fleet;
pub mod bench_loop;
pub mod bench_monitoring;
pub mod bench_ros2;
pub mod bench_sim;
pub mod certs;
pub mod cli;
pub mod dashboard;
pub mod exit;
pub mod fleet;
pub mod fleet_file;
pub mod foxglove;
pub mod foxglove_front;
pub mod graph;
pub mod record;
pub mod route;
pub mod run;
pub mod sim;
pub mod watch;

pub use stack::registry;

use std::path::PathBuf;
use std::sync::OnceLock;

static TOOL_IDENTITY: OnceLock<(Option<PathBuf>, Option<String>)> = OnceLock::new();

/// Keeps the watching tools' `--certs` and `--identity` for [`tools_tls`].
pub fn set_tool_identity(certs: Option<PathBuf>, identity: Option<String>) {
    let _ = TOOL_IDENTITY.set((certs, identity));
}

/// The certificate a watching tool presents to the router at `endpoint` (none for `tcp/`),
/// saying on stderr when the development CA made it.
pub fn tools_tls(endpoint: &str) -> Result<Option<transport::tls::Tls>, String> {
    let (certs, identity) = TOOL_IDENTITY.get().cloned().unwrap_or_default();
    let (tls, note) = runtime::security::tool_tls(endpoint, certs.as_deref(), identity.as_deref())?;
    if let Some(n) = note {
        eprintln!("[forkflow] {n}");
    }
    Ok(tls)
}
