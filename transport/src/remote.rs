//! Remote links over zenoh 1.x: key `forkflow/<robot>/<node>/<output>`, payload
//! [`msgs::codec::encode`] of the message.
//!
//! # The network rule
//!
//! Every zenoh config this crate creates comes from [`zenoh_config`]: peer mode, multicast
//! scouting off (neither sending scouts nor answering them), gossip scouting off (peers meet only
//! through the endpoints given), the listen and connect endpoints exactly those of the
//! [`RemoteConfig`] (none by default: zenoh's own default of listening on every interface is
//! replaced). Endpoints are `tls/<ip literal>:<port>` or `tcp/<ip literal>:<port>` only (no host names, so nothing is
//! resolved), and an address outside 127.0.0.0/8 is refused unless the caller sets
//! [`RemoteConfig::allow_off_host`] (a real deployment between machines does; tests and benchmarks
//! never do). An unspecified address (`0.0.0.0`, `[::]`: every interface) is always refused.
//!
//! # Publishing only when someone listens
//!
//! A [`RemotePublisher`] follows zenoh's matching status (a background matching listener): while
//! no remote subscriber matches its key, [`RemotePublisher::publish`] returns
//! [`Published::NoSubscriber`] without encoding anything.
//!
//! # Receiving
//!
//! A [`RemoteSubscriber`] decodes each sample on zenoh's thread into an owned [`msgs::Msg`] and
//! queues it (bounded; a full queue drops its oldest). A payload that does not decode, or decodes
//! to another kind than the link's, is dropped and counted ([`RemoteStats::malformed`]); decoding
//! never panics the process (a panic inside the decoder is caught and counted the same way). Each
//! queued message signals an eventfd, so a process blocks on remote inputs in the same
//! [`crate::Waiter`] as on local ones, or alone with [`RemoteSubscriber::wait`].

use std::collections::VecDeque;
use std::fmt::Debug;
use std::net::{IpAddr, SocketAddr};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};
use msgs::{Msg, MsgKind, MsgRef};
use zenoh::Wait;

use crate::LinkName;
use crate::flat::WireMsg;
use crate::tls::Tls;

/// A remote link could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// A refused endpoint or config value.
    #[error("zenoh config: {0}")]
    Config(String),
    /// zenoh refused an operation.
    #[error("{context}: {detail}")]
    Zenoh {
        /// What was being done.
        context: String,
        /// zenoh's error.
        detail: String,
    },
    /// A message of another kind than the link's.
    #[error("{link}: the link carries `{carries}`, not `{asked}`")]
    WrongKind {
        /// The link.
        link: String,
        /// What it carries.
        carries: String,
        /// What was offered.
        asked: String,
    },
    /// The message could not be encoded.
    #[error("{link}: {detail}")]
    Encode {
        /// The link.
        link: String,
        /// The codec's error.
        detail: String,
    },
    /// The operating system refused (eventfd, poll).
    #[error("{0}")]
    Os(String),
}

fn zen<E: std::fmt::Display>(context: impl Into<String>) -> impl FnOnce(E) -> RemoteError {
    let context = context.into();
    move |e| RemoteError::Zenoh {
        context,
        detail: without_location(&e.to_string()),
    }
}

/// zenoh's errors end with the source file they were raised in (` at /…/orchestrator.rs:447.`):
/// a path of the machine that built the program, not something a user can act on.
fn without_location(detail: &str) -> String {
    match detail.find(" at /") {
        Some(i) => detail[..i].trim_end().to_string(),
        None => detail.to_string(),
    }
}

/// Where a zenoh session listens and what it connects to.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RemoteConfig {
    /// Endpoints to listen on, `tls/<ip>:<port>` with [`RemoteConfig::tls`], else
    /// `tcp/<ip>:<port>` (port 0: any free port, see [`RemoteSession::locators`]). Default: none.
    pub listen: Vec<String>,
    /// Endpoints to connect to, written like [`RemoteConfig::listen`]'s. Default: none.
    pub connect: Vec<String>,
    /// Mutual TLS: the certificate this session presents, and the CA whose certificates it takes
    /// from the other end (every link of the session; a router then refuses a session without
    /// such a certificate, and a session refuses a router whose certificate is not of that CA or
    /// not for the address it dialled). Default ([`None`]): plain TCP, which only the transport
    /// benchmark's baseline and what `insecure: true` asks for use.
    pub tls: Option<Tls>,
    /// zenoh's `access_control` section (JSON), for a router: which session may send what into
    /// it. Default ([`None`]): none (everything allowed).
    pub access_control: Option<String>,
    /// Whether zenoh may carry payloads through its shared memory to a peer on the same machine
    /// (the benchmark's `zenoh-shm`). Default: off.
    pub shared_memory: bool,
    /// Whether endpoints outside 127.0.0.0/8 are allowed (a deployment across machines). Default:
    /// off; tests turn it on only for addresses inside network namespaces they made themselves.
    pub allow_off_host: bool,
    /// The session's role. Default: [`Mode::Peer`].
    pub mode: Mode,
    /// A client whose `connect` endpoints are not up yet waits for them in [`RemoteSession::open`]
    /// (retrying) instead of failing at once. Default: off.
    pub wait_to_connect: bool,
    /// The largest message the session takes, bytes (zenoh's `max_message_size`, 1 GiB by
    /// default, which lets a peer make it buffer that much). Default ([`None`]):
    /// [`MAX_REMOTE_MESSAGE_BYTES`]; the transport benchmark's raw payloads ask for more.
    pub max_message_bytes: Option<usize>,
}

/// What a session takes by default: the codec's largest payload ([`msgs::codec::MAX_MESSAGE_BYTES`])
/// and room for zenoh's own framing.
pub const MAX_REMOTE_MESSAGE_BYTES: usize = msgs::codec::MAX_MESSAGE_BYTES + (64 << 10);

/// The role of a zenoh session.
///
/// The process runtime uses two: each machine's supervisor is a [`Mode::Router`] listening on the
/// machine's endpoints and connecting to the other machines' routers, and each node process is a
/// [`Mode::Client`] of its own machine's router (over loopback or the machine's own address).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// A peer (the default; the benchmark and the tests of this crate).
    #[default]
    Peer,
    /// A router: routes between its clients and the other routers it is connected to.
    Router,
    /// A client of the router it connects to.
    Client,
}

impl Mode {
    fn json(self) -> &'static str {
        match self {
            Mode::Peer => "\"peer\"",
            Mode::Router => "\"router\"",
            Mode::Client => "\"client\"",
        }
    }
}

impl RemoteConfig {
    /// Listens on `tcp/127.0.0.1:<port>` (0: a free port).
    pub fn listen_loopback(port: u16) -> Self {
        Self {
            listen: vec![format!("tcp/127.0.0.1:{port}")],
            ..Self::default()
        }
    }

    /// Connects to `tcp/127.0.0.1:<port>`, listens nowhere.
    pub fn connect_loopback(port: u16) -> Self {
        Self {
            connect: vec![format!("tcp/127.0.0.1:{port}")],
            ..Self::default()
        }
    }
}

/// The protocol of an endpoint: `tls/` (mutual TLS) or `tcp/` (plain).
pub fn is_tls(endpoint: &str) -> bool {
    endpoint.starts_with("tls/")
}

/// Parses `tls/<ip>:<port>` or `tcp/<ip>:<port>`, refusing anything else (other protocols, host
/// names, options, unspecified addresses, and off-host addresses unless allowed).
pub fn check_endpoint(
    endpoint: &str,
    allow_off_host: bool,
    listening: bool,
) -> Result<SocketAddr, RemoteError> {
    let bad = |why: &str| RemoteError::Config(format!("endpoint `{endpoint}`: {why}"));
    let rest = endpoint
        .strip_prefix("tls/")
        .or_else(|| endpoint.strip_prefix("tcp/"))
        .ok_or_else(|| {
            bad("only `tls/<ip>:<port>` (mutual TLS) or `tcp/<ip>:<port>` (plain) endpoints are allowed")
        })?;
    let addr: SocketAddr = rest.parse().map_err(|_| {
        bad("expected `tls/<ip literal>:<port>` or `tcp/…` (no host names, no options)")
    })?;
    if addr.ip().is_unspecified() {
        return Err(bad("an unspecified address would use every interface"));
    }
    if !listening && addr.port() == 0 {
        return Err(bad("cannot connect to port 0"));
    }
    let loopback_v4 = matches!(addr.ip(), IpAddr::V4(v4) if v4.octets()[0] == 127);
    if !loopback_v4 && !allow_off_host {
        return Err(bad(
            "outside 127.0.0.0/8; set `allow_off_host` for a deployment across machines",
        ));
    }
    Ok(addr)
}

/// The one place a zenoh config is built (see the module docs for what it guarantees).
pub fn zenoh_config(cfg: &RemoteConfig) -> Result<zenoh::Config, RemoteError> {
    let endpoints = |list: &[String], listening: bool| -> Result<String, RemoteError> {
        let mut out = Vec::with_capacity(list.len());
        for e in list {
            let addr = check_endpoint(e, cfg.allow_off_host, listening)?;
            match (is_tls(e), cfg.tls.is_some()) {
                (true, true) => out.push(format!("\"tls/{addr}\"")),
                (false, false) => out.push(format!("\"tcp/{addr}\"")),
                (true, false) => {
                    return Err(RemoteError::Config(format!(
                        "endpoint `{e}`: a TLS endpoint needs a certificate to present"
                    )));
                }
                (false, true) => {
                    return Err(RemoteError::Config(format!(
                        "endpoint `{e}`: plain TCP on a session with a certificate; write `tls/{addr}`"
                    )));
                }
            }
        }
        Ok(format!("[{}]", out.join(",")))
    };
    let listen = endpoints(&cfg.listen, true)?;
    let connect = endpoints(&cfg.connect, false)?;
    let mut c = zenoh::Config::default();
    let mut set = |key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| RemoteError::Config(format!("{key} = {value}: {e}")))
    };
    set("mode", cfg.mode.json())?;
    set("scouting/multicast/enabled", "false")?;
    set("scouting/multicast/listen", "false")?;
    set("scouting/gossip/enabled", "false")?;
    set("listen/endpoints", &listen)?;
    set("connect/endpoints", &connect)?;
    set("adminspace/enabled", "false")?;
    set(
        "transport/link/rx/max_message_size",
        &cfg.max_message_bytes
            .unwrap_or(MAX_REMOTE_MESSAGE_BYTES)
            .to_string(),
    )?;
    if cfg.wait_to_connect {
        set("connect/timeout_ms", "-1")?;
    }
    if let Some(acl) = &cfg.access_control {
        set("access_control", acl)?;
    }
    if let Some(tls) = &cfg.tls {
        let path = |p: &std::path::Path| -> Result<String, RemoteError> {
            let s = p
                .to_str()
                .ok_or_else(|| RemoteError::Config(format!("{}: not a UTF-8 path", p.display())))?;
            serde_json::to_string(s).map_err(|e| RemoteError::Config(e.to_string()))
        };
        let (ca, cert, key) = (path(&tls.ca)?, path(&tls.cert)?, path(&tls.key)?);
        set("transport/link/tls/root_ca_certificate", &ca)?;
        set("transport/link/tls/listen_certificate", &cert)?;
        set("transport/link/tls/listen_private_key", &key)?;
        set("transport/link/tls/connect_certificate", &cert)?;
        set("transport/link/tls/connect_private_key", &key)?;
        set("transport/link/tls/enable_mtls", "true")?;
        set("transport/link/tls/verify_name_on_connect", "true")?;
        set("transport/link/tls/close_link_on_expiration", "true")?;
    }
    set(
        "transport/shared_memory/enabled",
        if cfg.shared_memory { "true" } else { "false" },
    )?;
    Ok(c)
}

/// A zenoh session opened with [`zenoh_config`].
#[derive(Debug, Clone)]
pub struct RemoteSession {
    session: zenoh::Session,
}

impl RemoteSession {
    /// Opens a session.
    pub fn open(cfg: &RemoteConfig) -> Result<Self, RemoteError> {
        let config = zenoh_config(cfg)?;
        let session = zenoh::open(config)
            .wait()
            .map_err(zen("opening the zenoh session"))?;
        Ok(Self { session })
    }

    /// The endpoints the session listens on (with the real port where 0 was asked).
    pub fn locators(&self) -> Vec<String> {
        self.session
            .info()
            .locators()
            .wait()
            .into_iter()
            .map(|l| l.to_string())
            .collect()
    }

    /// The port of the first TCP or TLS endpoint the session listens on.
    pub fn listen_port(&self) -> Option<u16> {
        self.locators().iter().find_map(|l| {
            l.strip_prefix("tcp/")
                .or_else(|| l.strip_prefix("tls/"))
                .and_then(|a| a.parse::<SocketAddr>().ok())
                .map(|a| a.port())
        })
    }

    /// A publisher of `kind` messages on `link` (congestion: drop, never block the producer).
    pub fn publisher(
        &self,
        link: &LinkName,
        kind: MsgKind,
    ) -> Result<RemotePublisher, RemoteError> {
        let key = link.key();
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .wait()
            .map_err(zen(format!("{key}: declaring the publisher")))?;
        let matching = Arc::new(AtomicU8::new(MATCH_UNKNOWN));
        let flag = matching.clone();
        publisher
            .matching_listener()
            .callback(move |status: zenoh::matching::MatchingStatus| {
                let v = if status.matching() {
                    MATCH_YES
                } else {
                    MATCH_NO
                };
                flag.store(v, Ordering::Release);
            })
            .background()
            .wait()
            .map_err(zen(format!("{key}: declaring the matching listener")))?;
        let now = publisher
            .matching_status()
            .wait()
            .map_err(zen(format!("{key}: matching status")))?;
        let v = if now.matching() { MATCH_YES } else { MATCH_NO };
        // Only if the listener has not reported yet (it is newer than this answer).
        let _ = matching.compare_exchange(MATCH_UNKNOWN, v, Ordering::AcqRel, Ordering::Acquire);
        Ok(RemotePublisher {
            key,
            kind,
            publisher,
            matching,
            encoded: AtomicU64::new(0),
            skipped: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
        })
    }

    /// A subscriber of `kind` messages on `link`, queueing at most `depth` (a full queue drops its
    /// oldest message).
    pub fn subscriber(
        &self,
        link: &LinkName,
        kind: MsgKind,
        depth: usize,
    ) -> Result<RemoteSubscriber, RemoteError> {
        let key = link.key();
        let shared = Arc::new(Shared::new(kind, depth.max(1))?);
        let in_callback = shared.clone();
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample: zenoh::sample::Sample| in_callback.on_payload(sample.payload()))
            .wait()
            .map_err(zen(format!("{key}: declaring the subscriber")))?;
        let wake = WakeFd::new(shared.eventfd.as_raw_fd())?;
        Ok(RemoteSubscriber {
            key,
            shared,
            wake,
            _subscriber: subscriber,
        })
    }

    /// The zenoh session itself (tests, and the benchmark's raw rows).
    pub fn zenoh(&self) -> &zenoh::Session {
        &self.session
    }
}

const MATCH_UNKNOWN: u8 = 0;
const MATCH_NO: u8 = 1;
const MATCH_YES: u8 = 2;

/// What [`RemotePublisher::publish`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Published {
    /// Encoded and put, `bytes` long.
    Sent {
        /// The payload's length.
        bytes: usize,
    },
    /// No remote subscriber matches: nothing was encoded.
    NoSubscriber,
}

/// The remote publisher of one output.
#[derive(Debug)]
pub struct RemotePublisher {
    key: String,
    kind: MsgKind,
    publisher: zenoh::pubsub::Publisher<'static>,
    matching: Arc<AtomicU8>,
    encoded: AtomicU64,
    skipped: AtomicU64,
    bytes: AtomicU64,
}

/// Counters of a remote publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RemotePubStats {
    /// Messages encoded (and put).
    pub encoded: u64,
    /// Messages not encoded because no subscriber matched.
    pub skipped: u64,
    /// Payload bytes put.
    pub bytes: u64,
}

impl RemotePublisher {
    /// Encodes and puts `msg` if a remote subscriber matches; otherwise does nothing (no encode).
    pub fn publish(&self, msg: MsgRef<'_>) -> Result<Published, RemoteError> {
        if msg.kind() != self.kind {
            return Err(RemoteError::WrongKind {
                link: self.key.clone(),
                carries: self.kind.to_string(),
                asked: msg.kind().to_string(),
            });
        }
        if !self.has_subscribers() {
            self.skipped.fetch_add(1, Ordering::Relaxed);
            return Ok(Published::NoSubscriber);
        }
        let payload = msgs::codec::encode(&WireMsg(msg)).map_err(|e| RemoteError::Encode {
            link: self.key.clone(),
            detail: e.to_string(),
        })?;
        self.encoded.fetch_add(1, Ordering::Relaxed);
        let bytes = payload.len();
        self.publisher
            .put(payload)
            .wait()
            .map_err(zen(format!("{}: put", self.key)))?;
        self.bytes.fetch_add(bytes as u64, Ordering::Relaxed);
        Ok(Published::Sent { bytes })
    }

    /// Whether a remote subscriber matches the key right now.
    pub fn has_subscribers(&self) -> bool {
        self.matching.load(Ordering::Acquire) != MATCH_NO
    }

    /// Counters.
    pub fn stats(&self) -> RemotePubStats {
        RemotePubStats {
            encoded: self.encoded.load(Ordering::Relaxed),
            skipped: self.skipped.load(Ordering::Relaxed),
            bytes: self.bytes.load(Ordering::Relaxed),
        }
    }

    /// The key.
    pub fn key(&self) -> &str {
        &self.key
    }
}

/// Counters of a remote subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RemoteStats {
    /// Messages queued.
    pub received: u64,
    /// Payloads dropped: not decodable, or of another kind than the link's.
    pub malformed: u64,
    /// Messages dropped from a full queue (the oldest go first).
    pub overflowed: u64,
}

struct Shared {
    kind: MsgKind,
    depth: usize,
    queue: Mutex<VecDeque<Msg>>,
    eventfd: OwnedFd,
    received: AtomicU64,
    malformed: AtomicU64,
    overflowed: AtomicU64,
}

impl Shared {
    fn new(kind: MsgKind, depth: usize) -> Result<Self, RemoteError> {
        // SAFETY: eventfd has no memory preconditions; the result is checked.
        let fd = unsafe { libc::eventfd(0, libc::EFD_CLOEXEC | libc::EFD_NONBLOCK) };
        if fd < 0 {
            return Err(RemoteError::Os(format!(
                "eventfd: {}",
                std::io::Error::last_os_error()
            )));
        }
        Ok(Self {
            kind,
            depth,
            queue: Mutex::new(VecDeque::with_capacity(depth)),
            // SAFETY: `fd` is a fresh, valid descriptor owned by nobody else.
            eventfd: unsafe { OwnedFd::from_raw_fd(fd) },
            received: AtomicU64::new(0),
            malformed: AtomicU64::new(0),
            overflowed: AtomicU64::new(0),
        })
    }

    /// On zenoh's thread: decode, check, queue, signal.
    fn on_payload(&self, payload: &zenoh::bytes::ZBytes) {
        let bytes = payload.to_bytes();
        let decoded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            msgs::codec::decode::<Msg>(&bytes)
        }));
        let msg = match decoded {
            Ok(Ok(m)) if m.kind() == self.kind => m,
            _ => {
                self.malformed.fetch_add(1, Ordering::Relaxed);
                return;
            }
        };
        {
            let mut q = match self.queue.lock() {
                Ok(q) => q,
                Err(poisoned) => poisoned.into_inner(),
            };
            if q.len() >= self.depth {
                q.pop_front();
                self.overflowed.fetch_add(1, Ordering::Relaxed);
            }
            q.push_back(msg);
        }
        self.received.fetch_add(1, Ordering::Relaxed);
        let one: u64 = 1;
        // SAFETY: writes 8 bytes from a live u64 to our eventfd. A full counter (EAGAIN) still
        // leaves it readable, which is all a wake-up needs.
        let _ = unsafe {
            libc::write(
                self.eventfd.as_raw_fd(),
                (&one as *const u64).cast(),
                size_of::<u64>(),
            )
        };
    }

    fn pop(&self) -> Option<Msg> {
        let mut q = match self.queue.lock() {
            Ok(q) => q,
            Err(poisoned) => poisoned.into_inner(),
        };
        q.pop_front()
    }

    /// Resets the eventfd (non-blocking).
    fn consume(&self) {
        let mut v: u64 = 0;
        // SAFETY: reads at most 8 bytes into a live u64; EAGAIN when nothing is pending.
        let _ = unsafe {
            libc::read(
                self.eventfd.as_raw_fd(),
                (&mut v as *mut u64).cast(),
                size_of::<u64>(),
            )
        };
    }
}

/// The eventfd of a remote subscriber, as something an iceoryx2 `WaitSet` can wait on.
#[derive(Debug)]
pub(crate) struct WakeFd {
    fd: FileDescriptor,
}

impl WakeFd {
    fn new(raw: i32) -> Result<Self, RemoteError> {
        let fd = FileDescriptor::non_owning_new(raw)
            .ok_or_else(|| RemoteError::Os("eventfd is not a valid descriptor".into()))?;
        Ok(Self { fd })
    }
}

impl FileDescriptorBased for WakeFd {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for WakeFd {}

/// The remote subscriber of one input.
///
/// Use: drain with [`try_recv`](Self::try_recv) until `None`, then block in
/// [`wait`](Self::wait) (or wait on several inputs with [`crate::Waiter`]).
pub struct RemoteSubscriber {
    key: String,
    shared: Arc<Shared>,
    pub(crate) wake: WakeFd,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl Debug for RemoteSubscriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteSubscriber")
            .field("key", &self.key)
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

impl RemoteSubscriber {
    /// The oldest queued message, if any (never blocks).
    pub fn try_recv(&self) -> Option<Msg> {
        self.shared.pop()
    }

    /// Blocks until a message is queued or `timeout` passes; `true` if woken by a message.
    pub fn wait(&self, timeout: Duration) -> Result<bool, RemoteError> {
        let mut pfd = libc::pollfd {
            fd: self.shared.eventfd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: one valid pollfd.
        let rc = unsafe { libc::poll(&mut pfd, 1, ms) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(RemoteError::Os(format!("poll: {e}")));
        }
        if rc > 0 {
            self.shared.consume();
        }
        Ok(rc > 0)
    }

    /// Consumes a pending wake-up without blocking.
    pub(crate) fn consume_notifications(&self) {
        self.shared.consume();
    }

    /// Whether a message is queued.
    pub(crate) fn has_queued(&self) -> bool {
        match self.shared.queue.lock() {
            Ok(q) => !q.is_empty(),
            Err(poisoned) => !poisoned.into_inner().is_empty(),
        }
    }

    /// Counters.
    pub fn stats(&self) -> RemoteStats {
        RemoteStats {
            received: self.shared.received.load(Ordering::Relaxed),
            malformed: self.shared.malformed.load(Ordering::Relaxed),
            overflowed: self.shared.overflowed.load(Ordering::Relaxed),
        }
    }

    /// The key.
    pub fn key(&self) -> &str {
        &self.key
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every endpoint in a JSON list value of the config.
    fn endpoints(c: &zenoh::Config, key: &str) -> Vec<String> {
        let json = c.get_json(key).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        v.as_array()
            .unwrap_or_else(|| panic!("{key} is not a list: {json}"))
            .iter()
            .map(|e| e.as_str().unwrap().to_owned())
            .collect()
    }

    fn assert_loopback_only(c: &zenoh::Config) {
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json("scouting/multicast/listen").unwrap(), "false");
        assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "false");
        for key in ["listen/endpoints", "connect/endpoints"] {
            for e in endpoints(c, key) {
                let rest = e.strip_prefix("tcp/").or_else(|| e.strip_prefix("tls/"));
                let addr: SocketAddr = rest.unwrap().parse().unwrap();
                match addr.ip() {
                    IpAddr::V4(v4) => assert_eq!(v4.octets()[0], 127, "{key}: {e}"),
                    IpAddr::V6(_) => panic!("{key}: {e} is not in 127.0.0.0/8"),
                }
            }
        }
    }

    #[test]
    fn zenoh_error_texts_lose_their_source_location() {
        assert_eq!(
            without_location(
                "Unable to connect to any of [Single(tcp/127.0.0.1:7457)]!  at /src/zenoh-1.10.2/src/net/runtime/orchestrator.rs:447."
            ),
            "Unable to connect to any of [Single(tcp/127.0.0.1:7457)]!"
        );
        assert_eq!(without_location("plain"), "plain");
    }

    #[test]
    fn every_config_turns_multicast_off_and_stays_on_loopback() {
        let configs = [
            RemoteConfig::default(),
            RemoteConfig::listen_loopback(0),
            RemoteConfig::listen_loopback(7457),
            RemoteConfig::connect_loopback(7457),
            RemoteConfig {
                listen: vec!["tcp/127.0.0.1:0".into()],
                connect: vec!["tcp/127.0.0.2:7458".into()],
                shared_memory: true,
                allow_off_host: false,
                mode: Mode::Peer,
                wait_to_connect: true,
                max_message_bytes: Some(4096),
                tls: None,
                access_control: None,
            },
            RemoteConfig {
                listen: vec!["tls/127.0.0.1:0".into()],
                connect: vec!["tls/127.0.0.2:7458".into()],
                tls: Some(crate::tls::Tls {
                    ca: "ca.pem".into(),
                    cert: "a.pem".into(),
                    key: "a.key".into(),
                }),
                ..RemoteConfig::default()
            },
        ];
        for cfg in &configs {
            let c = zenoh_config(cfg).unwrap();
            assert_loopback_only(&c);
            assert_eq!(c.get_json("mode").unwrap(), "\"peer\"");
            let timeout = c.get_json("connect/timeout_ms").unwrap();
            assert_eq!(timeout == "-1", cfg.wait_to_connect, "{timeout}");
        }
        // The runtime's roles: multicast off in every one of them too.
        for (mode, name) in [(Mode::Router, "\"router\""), (Mode::Client, "\"client\"")] {
            let c = zenoh_config(&RemoteConfig {
                mode,
                ..RemoteConfig::connect_loopback(7457)
            })
            .unwrap();
            assert_loopback_only(&c);
            assert_eq!(c.get_json("mode").unwrap(), name);
        }
        // The default listens nowhere (not zenoh's own default of every interface).
        let c = zenoh_config(&RemoteConfig::default()).unwrap();
        assert!(endpoints(&c, "listen/endpoints").is_empty());
        assert!(endpoints(&c, "connect/endpoints").is_empty());
        assert_eq!(
            c.get_json("transport/shared_memory/enabled").unwrap(),
            "false"
        );
    }

    #[test]
    fn off_host_and_odd_endpoints_are_refused() {
        for (e, listening) in [
            ("tcp/10.0.0.1:7457", false),
            ("tcp/192.168.1.2:7457", true),
            ("tcp/[::1]:7457", false),
            ("tcp/0.0.0.0:7457", true),
            ("tcp/[::]:0", true),
            ("tcp/localhost:7457", false),
            ("udp/127.0.0.1:7457", false),
            ("tcp/127.0.0.1:7457#iface=lo", false),
            ("tcp/127.0.0.1:0", false),
            ("tcp/224.0.0.224:7446", true),
        ] {
            assert!(check_endpoint(e, false, listening).is_err(), "{e} accepted");
            let cfg = if listening {
                RemoteConfig {
                    listen: vec![e.into()],
                    ..RemoteConfig::default()
                }
            } else {
                RemoteConfig {
                    connect: vec![e.into()],
                    ..RemoteConfig::default()
                }
            };
            assert!(zenoh_config(&cfg).is_err(), "{e} accepted in a config");
        }
        // Allowed explicitly, an off-host address passes (a deployment); every interface never.
        assert!(check_endpoint("tcp/10.0.0.1:7457", true, false).is_ok());
        assert!(check_endpoint("tcp/0.0.0.0:7457", true, true).is_err());
    }
}
