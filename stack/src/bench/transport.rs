//! The transport benchmark: one-way latency (p50, p99) and throughput of a publisher and a
//! subscriber **in separate processes**, side by side in one run, for 64 B, 4 KB, 64 KB, 1 MB and
//! 4 MB payloads:
//!
//! | transport   | what is measured                                                          |
//! | ----------- | ------------------------------------------------------------------------- |
//! | `floor`     | the bare wake-up of a blocked process by another: an iceoryx2 event (the  |
//! |             | primitive our local link wakes its subscriber with), no payload; the      |
//! |             | stamp travels in a shared 16-byte cell. Measured beside every size.       |
//! | `iceoryx2`  | our local link ([`transport::local`]): a raw byte link, the payload loaned and |
//! |             | written in place, the subscriber blocked in a [`transport::Waiter`]           |
//! | `zenoh-tcp` | zenoh over TCP loopback (shared memory off); zenoh at its best: the payload|
//! |             | built once and shared with every put (no copy on the publisher's side),  |
//! |             | the header in the attachment                                              |
//! | `zenoh-tls` | `zenoh-tcp` over mutual TLS, as every graph's links are: both sides present |
//! |             | a certificate of a CA made for the run ([`transport::tls`])               |
//! | `zenoh-shm` | zenoh over TCP loopback with its shared memory: the payload allocated in  |
//! |             | a zenoh SHM provider, only a reference crosses the socket                 |
//!
//! The publisher writes a `CLOCK_MONOTONIC` reading ([`transport::monotonic_ns`], one clock for every
//! process of the machine) into the first bytes of each payload (zenoh-tcp: its attachment) just
//! before sending; the
//! subscriber reads the clock when the message is in its hands and computes the one-way latency.
//! Latency messages are paced (the subscriber acknowledges each one, and the publisher sleeps
//! [`Options::gap`] before the next, so that the subscriber is blocked when it arrives). The
//! throughput phase sends back to back without loss (iceoryx2: lossless link; zenoh: congestion
//! control *block*) and counts messages per second from the first send to the last receipt; for
//! the floor it is the rate of serial wake-ups (each acknowledged before the next).
//!
//! # The child process
//!
//! The subscriber side runs in a child process: the bench re-executes the current binary
//! ([`std::env::current_exe`]) with the hidden argument [`CHILD_ARG`] and the spec in the
//! environment variable [`CHILD_ENV`]. A binary that runs the bench must call [`main_hook`] first
//! thing in `main`: it runs the child and exits when the process is such a child, and returns
//! otherwise. Everything is bounded: timeouts on every wait, a child deadline, the child killed
//! when its handle drops, and a time budget for the whole run ([`Options::budget`]).

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use zenoh::Wait;

use transport::{
    LinkName, Local, LocalBytesPublisher, LocalConfig, LocalQos, RemoteConfig, RemoteSession,
    Waiter, monotonic_ns,
};

/// The hidden first argument that makes a binary a bench child (see [`main_hook`]).
pub const CHILD_ARG: &str = "__forkflow-transport-bench-child";
/// The environment variable that carries a bench child's spec.
pub const CHILD_ENV: &str = "FORKFLOW_TRANSPORT_BENCH_CHILD";

/// The payload sizes of the benchmark.
pub const SIZES: [usize; 5] = [64, 4 << 10, 64 << 10, 1 << 20, 4 << 20];

/// The benchmark's raw payloads go up to 4 MB, beyond what a forkflow session takes
/// ([`transport::remote::MAX_REMOTE_MESSAGE_BYTES`]): its own sessions take twice the largest.
const BENCH_MESSAGE_BYTES: usize = 8 << 20;

/// Bytes of the header at the start of every payload: sequence number, phase, stamp.
const HEADER: usize = 24;

/// One row of the result.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Row {
    /// `floor`, `iceoryx2`, `zenoh-tcp`, `zenoh-tls` or `zenoh-shm`.
    pub transport: String,
    /// Payload size (for `floor`: the size it was measured beside; it carries none).
    pub bytes: usize,
    /// Median one-way latency, µs.
    pub p50_us: f64,
    /// 99th percentile one-way latency, µs.
    pub p99_us: f64,
    /// Throughput, messages per second.
    pub msgs_per_s: f64,
}

/// A transport of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// The bare wake-up of a blocked process by another (an iceoryx2 event).
    Floor,
    /// Our local link.
    Iceoryx2,
    /// zenoh over TCP loopback.
    ZenohTcp,
    /// zenoh over mutual TLS on loopback.
    ZenohTls,
    /// zenoh over TCP loopback with its shared memory.
    ZenohShm,
}

impl Transport {
    /// Every transport, in the order of the table.
    pub const ALL: [Transport; 5] = [
        Transport::Floor,
        Transport::Iceoryx2,
        Transport::ZenohTcp,
        Transport::ZenohTls,
        Transport::ZenohShm,
    ];

    /// The name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Transport::Floor => "floor",
            Transport::Iceoryx2 => "iceoryx2",
            Transport::ZenohTcp => "zenoh-tcp",
            Transport::ZenohTls => "zenoh-tls",
            Transport::ZenohShm => "zenoh-shm",
        }
    }

    fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }
}

/// How the benchmark runs.
#[derive(Debug, Clone)]
pub struct Options {
    /// Payload sizes.
    pub sizes: Vec<usize>,
    /// Transports, measured in this order for each size.
    pub transports: Vec<Transport>,
    /// Multiplies the message counts (1.0: 2000 latency samples at 64 B and 4 KB, 1000 at 64 KB,
    /// 300 at 1 MB, 150 at 4 MB; throughput 5000, 5000, 2000, 300, 100).
    pub scale: f64,
    /// Pause before each latency message, so the subscriber is asleep when it arrives.
    pub gap: Duration,
    /// The program and leading arguments that run the child side (default: the current
    /// executable and [`CHILD_ARG`]); the spec goes in [`CHILD_ENV`].
    pub child: Option<(PathBuf, Vec<String>)>,
    /// The run stops starting new rows past this.
    pub budget: Duration,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            sizes: SIZES.to_vec(),
            transports: Transport::ALL.to_vec(),
            scale: 1.0,
            gap: Duration::from_micros(200),
            child: None,
            budget: Duration::from_secs(110),
        }
    }
}

/// The benchmark's result.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// The measured rows, by size then transport.
    pub rows: Vec<Row>,
    /// What could not be measured, and why.
    pub notes: Vec<String>,
    /// Rows that failed (a transport that could not run).
    pub failures: usize,
    /// How long the run took.
    pub elapsed: Duration,
}

impl Report {
    /// The row of `transport` at `bytes`.
    pub fn row(&self, transport: Transport, bytes: usize) -> Option<&Row> {
        self.rows
            .iter()
            .find(|r| r.transport == transport.name() && r.bytes == bytes)
    }

    /// The goals: iceoryx2's p50 within 1.5× of the floor at every size up to 4 MB, and at least
    /// 20× below zenoh over TCP at 1 MB. One line per goal, with the figures.
    pub fn goals(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut worst: Option<(f64, usize)> = None;
        let mut missing = false;
        for r in self.rows.iter().filter(|r| r.transport == "iceoryx2") {
            match self.row(Transport::Floor, r.bytes) {
                Some(f) if f.p50_us > 0.0 => {
                    let ratio = r.p50_us / f.p50_us;
                    if worst.is_none_or(|(w, _)| ratio > w) {
                        worst = Some((ratio, r.bytes));
                    }
                }
                _ => missing = true,
            }
        }
        match worst {
            Some((ratio, bytes)) => out.push(format!(
                "goal iceoryx2 p50 <= 1.5x floor at every size: {} (worst {ratio:.2}x at {}){}",
                if ratio <= 1.5 { "met" } else { "missed" },
                size_name(bytes),
                if missing {
                    ", some sizes not measured"
                } else {
                    ""
                }
            )),
            None => out.push("goal iceoryx2 p50 <= 1.5x floor: not measured".into()),
        }
        let mb = 1 << 20;
        match (
            self.row(Transport::Iceoryx2, mb),
            self.row(Transport::ZenohTcp, mb),
        ) {
            (Some(i), Some(z)) if i.p50_us > 0.0 => {
                let ratio = z.p50_us / i.p50_us;
                out.push(format!(
                    "goal iceoryx2 p50 >= 20x below zenoh-tcp at 1 MB: {} ({ratio:.1}x: {:.1} us vs {:.1} us)",
                    if ratio >= 20.0 { "met" } else { "missed" },
                    i.p50_us,
                    z.p50_us
                ));
            }
            _ => out.push("goal iceoryx2 >= 20x below zenoh-tcp at 1 MB: not measured".into()),
        }
        let kb4 = 4 << 10;
        match (
            self.row(Transport::ZenohTcp, kb4),
            self.row(Transport::ZenohTls, kb4),
        ) {
            (Some(t), Some(s)) if t.p50_us > 0.0 => {
                let ratio = s.p50_us / t.p50_us;
                out.push(format!(
                    "goal mutual TLS adds <= 20% to zenoh's p50 at 4 KB: {} ({:+.0}%: {:.1} us vs {:.1} us)",
                    if ratio <= 1.2 { "met" } else { "missed" },
                    (ratio - 1.0) * 100.0,
                    s.p50_us,
                    t.p50_us
                ));
            }
            _ => {
                out.push("goal mutual TLS adds <= 20% to zenoh's p50 at 4 KB: not measured".into())
            }
        }
        out
    }
}

/// The benchmark could not start.
#[derive(Debug, thiserror::Error)]
#[error("transport bench: {0}")]
pub struct BenchError(String);

fn size_name(bytes: usize) -> String {
    match bytes {
        b if b >= 1 << 20 && b % (1 << 20) == 0 => format!("{} MB", b >> 20),
        b if b >= 1 << 10 && b % (1 << 10) == 0 => format!("{} KB", b >> 10),
        b => format!("{b} B"),
    }
}

fn counts(bytes: usize, scale: f64) -> (usize, usize) {
    let (lat, thr) = match bytes {
        b if b <= 4 << 10 => (2000, 5000),
        b if b <= 64 << 10 => (1000, 2000),
        b if b <= 1 << 20 => (300, 300),
        _ => (150, 100),
    };
    let s = |n: usize| ((n as f64 * scale).round() as usize).max(5);
    (s(lat), s(thr))
}

/// Runs the benchmark.
pub fn run(opts: &Options) -> Result<Report, BenchError> {
    let start = Instant::now();
    let (program, args) = match &opts.child {
        Some(c) => c.clone(),
        None => (
            std::env::current_exe().map_err(|e| BenchError(format!("current executable: {e}")))?,
            vec![CHILD_ARG.to_owned()],
        ),
    };
    let ns = format!("bench{}", std::process::id());
    let local_cfg = LocalConfig::new(&ns).map_err(|e| BenchError(e.to_string()))?;
    let mut report = Report::default();
    'sizes: for &bytes in &opts.sizes {
        for &t in &opts.transports {
            if start.elapsed() > opts.budget {
                report.notes.push(format!(
                    "time budget of {:?} spent: {} at {} and the rest not measured",
                    opts.budget,
                    t.name(),
                    size_name(bytes)
                ));
                break 'sizes;
            }
            let (lat, thr) = counts(bytes, opts.scale);
            let one = OneRun {
                transport: t,
                bytes,
                lat,
                thr,
                gap: opts.gap,
                program: &program,
                args: &args,
                local: &local_cfg,
            };
            match one.run() {
                Ok(row) => report.rows.push(row),
                Err(e) => {
                    if t != Transport::ZenohShm {
                        report.failures += 1;
                    }
                    report
                        .notes
                        .push(format!("{} at {}: {e}", t.name(), size_name(bytes)));
                }
            }
        }
    }
    let _ = Local::purge_namespace(&local_cfg);
    let _ = std::fs::remove_file(floor_path(&local_cfg));
    // zenoh's shared-memory segments whose processes are gone (the children's).
    zenoh::shm::cleanup_orphaned_shm_segments();
    report.elapsed = start.elapsed();
    Ok(report)
}

/// For a binary's `main`, first thing: when the process was started as a bench child
/// (first argument [`CHILD_ARG`] and the spec in [`CHILD_ENV`]), runs the child side and exits
/// the process; otherwise returns at once.
pub fn main_hook() {
    if std::env::args().nth(1).as_deref() == Some(CHILD_ARG) {
        let code = match std::env::var(CHILD_ENV) {
            Ok(spec) => child_main(&spec),
            Err(_) => {
                eprintln!("{CHILD_ARG}: no {CHILD_ENV} in the environment");
                2
            }
        };
        std::process::exit(code);
    }
}

/// Runs the child side if [`CHILD_ENV`] is set (for a test harness that re-executes itself);
/// returns its exit code, or `None` when this process is not a bench child.
pub fn child_from_env() -> Option<i32> {
    std::env::var(CHILD_ENV).ok().map(|spec| child_main(&spec))
}

/// `forkflow bench transport [--json]`: runs the benchmark with the default options and prints
/// a table (or, with `json`, one JSON object per row with exactly the keys `transport`, `bytes`,
/// `p50_us`, `p99_us`, `msgs_per_s`; notes and goals then go to stderr). Exit code: 0 when every
/// transport ran (zenoh-shm may be skipped with a note), 1 otherwise.
pub fn run_cli(json: bool) -> u8 {
    let report = match run(&Options::default()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{e}");
            return 1;
        }
    };
    let mut out = std::io::stdout().lock();
    if json {
        for r in &report.rows {
            let _ = match serde_json::to_string(r) {
                Ok(line) => writeln!(out, "{line}"),
                Err(e) => writeln!(std::io::stderr(), "{e}"),
            };
        }
        for line in report.goals().iter().chain(&report.notes) {
            eprintln!("{line}");
        }
    } else {
        let _ = writeln!(out, "{}", table(&report));
    }
    if report.failures == 0 { 0 } else { 1 }
}

/// The report as a text table, with the goals and notes under it.
pub fn table(report: &Report) -> String {
    let mut s = format!(
        "transport benchmark: one-way latency and throughput, publisher and subscriber in separate processes ({:.1} s)\n",
        report.elapsed.as_secs_f64()
    );
    s.push_str(&format!(
        "{:<10} {:>8} {:>10} {:>10} {:>12}\n",
        "transport", "bytes", "p50_us", "p99_us", "msgs_per_s"
    ));
    for r in &report.rows {
        s.push_str(&format!(
            "{:<10} {:>8} {:>10.1} {:>10.1} {:>12.0}\n",
            r.transport,
            size_name(r.bytes),
            r.p50_us,
            r.p99_us,
            r.msgs_per_s
        ));
    }
    s.push_str("floor: the bare wake-up (iceoryx2 event), no payload, measured beside each size; its msgs_per_s is serial wake-ups\n");
    for line in report.goals().iter().chain(&report.notes) {
        s.push_str(line);
        s.push('\n');
    }
    s
}

// ---------------------------------------------------------------------------------------------
// The publisher side (this process).

struct OneRun<'a> {
    transport: Transport,
    bytes: usize,
    lat: usize,
    thr: usize,
    gap: Duration,
    program: &'a PathBuf,
    args: &'a [String],
    local: &'a LocalConfig,
}

/// The phases of a message, in its header.
const WARM: u64 = 0;
const LAT: u64 = 1;
const THR: u64 = 2;

fn link(bytes: usize) -> LinkName {
    LinkName::new("bench", "publisher", &format!("s{bytes}"))
        .expect("letters and digits make a valid link name")
}

fn floor_path(local: &LocalConfig) -> PathBuf {
    PathBuf::from(format!("/dev/shm/{}floor", local.prefix()))
}

fn event_name() -> Result<ServiceName, String> {
    ServiceName::new("forkflow/bench/floor/wake").map_err(|e| format!("{e:?}"))
}

/// Something that sends one message with a header.
trait PubSide {
    fn send(&mut self, seq: u64, phase: u64) -> Result<(), String>;
}

fn write_header(buf: &mut [u8], seq: u64, phase: u64) {
    buf[0..8].copy_from_slice(&seq.to_le_bytes());
    buf[8..16].copy_from_slice(&phase.to_le_bytes());
    // The stamp last, just before the send.
    buf[16..24].copy_from_slice(&monotonic_ns().to_le_bytes());
}

fn read_header(buf: &[u8]) -> Option<(u64, u64, u64)> {
    let word =
        |i: usize| -> Option<u64> { Some(u64::from_le_bytes(buf.get(i..i + 8)?.try_into().ok()?)) };
    Some((word(0)?, word(8)?, word(16)?))
}

struct FloorPub {
    cell: SharedCell,
    notifier: Notifier<ipc::Service>,
    _event: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    _local: Local,
}

impl PubSide for FloorPub {
    fn send(&mut self, seq: u64, phase: u64) -> Result<(), String> {
        self.cell.word(1).store(seq << 2 | phase, Ordering::Relaxed);
        self.cell.word(0).store(monotonic_ns(), Ordering::Release);
        self.notifier
            .notify()
            .map_err(|e| format!("notify: {e:?}"))?;
        Ok(())
    }
}

struct IoxPub {
    publisher: LocalBytesPublisher,
    bytes: usize,
    _local: Local,
}

impl PubSide for IoxPub {
    fn send(&mut self, seq: u64, phase: u64) -> Result<(), String> {
        let mut loan = self.publisher.loan(self.bytes).map_err(|e| e.to_string())?;
        write_header(&mut loan, seq, phase);
        loan.send().map_err(|e| e.to_string())?;
        Ok(())
    }
}

struct ZenohPub {
    publisher: zenoh::pubsub::Publisher<'static>,
    /// Built once; each put shares it (zenoh buffers are reference counted), so no copy is made
    /// on the publisher's side: zenoh at its best.
    payload: zenoh::bytes::ZBytes,
    _session: RemoteSession,
}

impl PubSide for ZenohPub {
    fn send(&mut self, seq: u64, phase: u64) -> Result<(), String> {
        // The header travels as the attachment, so the payload need not be rewritten.
        let mut header = [0u8; HEADER];
        write_header(&mut header, seq, phase);
        self.publisher
            .put(self.payload.clone())
            .attachment(header.to_vec())
            .wait()
            .map_err(|e| e.to_string())
    }
}

/// A directory removed when dropped.
struct TempDir(Option<PathBuf>);

impl Drop for TempDir {
    fn drop(&mut self) {
        if let Some(d) = self.0.take() {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// A CA made for one `zenoh-tls` row (in this user's runtime directory) and the certificates of
/// the publisher and the subscriber.
fn bench_identities(
    dir: &mut TempDir,
) -> Result<(transport::tls::Tls, transport::tls::Tls), String> {
    use std::sync::atomic::AtomicU32;
    static N: AtomicU32 = AtomicU32::new(0);
    let d = transport::private::runtime_dir()?.join(format!(
        "bench-ca-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    dir.0 = Some(d.clone());
    let ca = transport::tls::CertDir::init(&d).map_err(|e| e.to_string())?;
    let role = transport::tls::Role::Robot;
    let publisher = ca
        .issue("bench-pub", role, &[], &[])
        .map_err(|e| e.to_string())?;
    let subscriber = ca
        .issue("bench-sub", role, &[], &[])
        .map_err(|e| e.to_string())?;
    Ok((publisher.tls, subscriber.tls))
}

struct ZenohShmPub {
    publisher: zenoh::pubsub::Publisher<'static>,
    provider: zenoh::shm::ShmProvider<zenoh::shm::PosixShmProviderBackend>,
    bytes: usize,
    _session: RemoteSession,
}

impl PubSide for ZenohShmPub {
    fn send(&mut self, seq: u64, phase: u64) -> Result<(), String> {
        use zenoh::shm::{BlockOn, GarbageCollect};
        let mut buf = self
            .provider
            .alloc(self.bytes)
            .with_policy::<BlockOn<GarbageCollect>>()
            .wait()
            .map_err(|e| format!("shm alloc: {e:?}"))?;
        write_header(&mut buf, seq, phase);
        self.publisher.put(buf).wait().map_err(|e| e.to_string())
    }
}

impl OneRun<'_> {
    fn run(&self) -> Result<Row, String> {
        let mut spec = vec![
            ("transport", self.transport.name().to_owned()),
            ("bytes", self.bytes.to_string()),
            ("lat", self.lat.to_string()),
            ("thr", self.thr.to_string()),
            ("ns", self.local.namespace().to_owned()),
        ];
        // The CA of a `zenoh-tls` row, removed when the row is done.
        let mut ca_dir = TempDir(None);
        let mut side: Box<dyn PubSide> = match self.transport {
            Transport::Floor => {
                let cell = SharedCell::create(&floor_path(self.local))?;
                let local = Local::open(self.local, "bench-floor").map_err(|e| e.to_string())?;
                let event = local
                    .node()
                    .service_builder(&event_name()?)
                    .event()
                    .open_or_create()
                    .map_err(|e| format!("floor event: {e:?}"))?;
                let notifier = event
                    .notifier_builder()
                    .create()
                    .map_err(|e| format!("floor notifier: {e:?}"))?;
                Box::new(FloorPub {
                    cell,
                    notifier,
                    _event: event,
                    _local: local,
                })
            }
            Transport::Iceoryx2 => {
                let local = Local::open(self.local, "bench-pub").map_err(|e| e.to_string())?;
                let publisher = local
                    .bytes_publisher(&link(self.bytes), self.bytes, &bench_qos())
                    .map_err(|e| e.to_string())?;
                Box::new(IoxPub {
                    publisher,
                    bytes: self.bytes,
                    _local: local,
                })
            }
            Transport::ZenohTcp | Transport::ZenohTls | Transport::ZenohShm => {
                let shm = self.transport == Transport::ZenohShm;
                let (tls, proto) = if self.transport == Transport::ZenohTls {
                    let (publisher, subscriber) = bench_identities(&mut ca_dir)?;
                    for (k, v) in [
                        ("ca", &subscriber.ca),
                        ("cert", &subscriber.cert),
                        ("key", &subscriber.key),
                    ] {
                        spec.push((k, v.to_string_lossy().into_owned()));
                    }
                    (Some(publisher), "tls")
                } else {
                    (None, "tcp")
                };
                let session = RemoteSession::open(&RemoteConfig {
                    listen: vec![format!("{proto}/127.0.0.1:0")],
                    shared_memory: shm,
                    max_message_bytes: Some(BENCH_MESSAGE_BYTES),
                    tls,
                    ..RemoteConfig::default()
                })
                .map_err(|e| e.to_string())?;
                let port = session
                    .listen_port()
                    .ok_or("the zenoh session listens on no TCP port")?;
                spec.push(("connect", format!("{proto}/127.0.0.1:{port}")));
                let publisher = session
                    .zenoh()
                    .declare_publisher(link(self.bytes).key())
                    .congestion_control(zenoh::qos::CongestionControl::Block)
                    .wait()
                    .map_err(|e| e.to_string())?;
                if shm {
                    let pool = (self.bytes * 8).max(16 << 20);
                    let provider = zenoh::shm::ShmProviderBuilder::default_backend(pool)
                        .wait()
                        .map_err(|e| format!("zenoh shm provider: {e}"))?;
                    Box::new(ZenohShmPub {
                        publisher,
                        provider,
                        bytes: self.bytes,
                        _session: session,
                    })
                } else {
                    Box::new(ZenohPub {
                        publisher,
                        payload: vec![0xa5; self.bytes].into(),
                        _session: session,
                    })
                }
            }
        };

        let spec: String = spec
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(";");
        let child = ChildGuard::spawn(self.program, self.args, &spec)?;
        match child.line(Duration::from_secs(20))? {
            l if l == "ready" => {}
            l => return Err(format!("child: {l}")),
        }

        // Warm up: until the first message is seen (connections and routes are then up), then a
        // few more.
        let deadline = Instant::now() + Duration::from_secs(15);
        loop {
            side.send(0, WARM)?;
            match child.try_line(Duration::from_millis(200))? {
                Some(l) if l == "a" => break,
                Some(l) => return Err(format!("child: {l}")),
                None if Instant::now() > deadline => {
                    return Err("the subscriber never received a warm-up message".into());
                }
                None => {}
            }
        }
        // Acks of the retried warm-up messages that were still on their way.
        while let Some(l) = child.try_line(Duration::from_millis(200))? {
            if l != "a" {
                return Err(format!("child: {l}"));
            }
        }
        for i in 1..20 {
            side.send(i, WARM)?;
            child.ack()?;
        }

        for i in 0..self.lat as u64 {
            std::thread::sleep(self.gap);
            side.send(i, LAT)?;
            child.ack()?;
        }
        for i in 0..self.thr as u64 {
            side.send(i, THR)?;
            if self.transport == Transport::Floor {
                child.ack()?;
            }
        }
        let result = child.line(Duration::from_secs(60))?;
        let r = parse_result(&result)?;
        if r.lat != self.lat {
            return Err(format!("{} latency samples of {}", r.lat, self.lat));
        }
        if r.thr != self.thr {
            return Err(format!("{} throughput messages of {}", r.thr, self.thr));
        }
        if self.transport == Transport::ZenohShm && r.shm == 0 {
            return Err(
                "no payload arrived in zenoh shared memory (the sessions did not negotiate it)"
                    .into(),
            );
        }
        child.finish(Duration::from_secs(10));
        Ok(Row {
            transport: self.transport.name().to_owned(),
            bytes: self.bytes,
            p50_us: r.p50_ns as f64 / 1000.0,
            p99_us: r.p99_ns as f64 / 1000.0,
            msgs_per_s: if r.span_ns > 0 {
                r.thr as f64 / (r.span_ns as f64 * 1e-9)
            } else {
                0.0
            },
        })
    }
}

fn bench_qos() -> LocalQos {
    LocalQos {
        depth: 8,
        max_borrowed: 2,
        max_subscribers: 1,
        max_publishers: 1,
        lossless: true,
        block_timeout: Duration::from_secs(5),
    }
}

struct ChildResult {
    lat: usize,
    p50_ns: u64,
    p99_ns: u64,
    thr: usize,
    span_ns: u64,
    shm: usize,
}

fn parse_result(line: &str) -> Result<ChildResult, String> {
    let bad = || format!("child: {line}");
    let mut it = line.split_whitespace();
    if it.next() != Some("result") {
        return Err(bad());
    }
    let mut n =
        || -> Result<u64, String> { it.next().and_then(|v| v.parse().ok()).ok_or_else(bad) };
    Ok(ChildResult {
        lat: n()? as usize,
        p50_ns: n()?,
        p99_ns: n()?,
        thr: n()? as usize,
        span_ns: n()?,
        shm: n()? as usize,
    })
}

/// The child process, killed when dropped; its `@@ ` lines come through a channel.
struct ChildGuard {
    child: Child,
    lines: Receiver<String>,
}

impl ChildGuard {
    fn spawn(program: &PathBuf, args: &[String], spec: &str) -> Result<Self, String> {
        let mut child = Command::new(program)
            .args(args)
            .env(CHILD_ENV, spec)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("starting {}: {e}", program.display()))?;
        let stdout = child.stdout.take().ok_or("no stdout of the child")?;
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                // A test harness may print before our marker on the same line.
                if let Some(at) = line.find("@@ ")
                    && tx.send(line[at + 3..].trim_end().to_owned()).is_err()
                {
                    break;
                }
            }
        });
        Ok(Self { child, lines: rx })
    }

    fn try_line(&self, timeout: Duration) -> Result<Option<String>, String> {
        match self.lines.recv_timeout(timeout) {
            Ok(l) => Ok(Some(l)),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Ok(None),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                Err("the child ended early".into())
            }
        }
    }

    fn line(&self, timeout: Duration) -> Result<String, String> {
        self.try_line(timeout)?
            .ok_or_else(|| format!("no answer from the child within {timeout:?}"))
    }

    fn ack(&self) -> Result<(), String> {
        match self.line(Duration::from_secs(10))? {
            l if l == "a" => Ok(()),
            l => Err(format!("child: {l}")),
        }
    }

    fn finish(mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// 4 KiB of shared memory in a file under /dev/shm, holding two atomic words (the floor's
/// stamp and its sequence number).
struct SharedCell {
    ptr: *mut u8,
    path: Option<PathBuf>,
}

const CELL_LEN: usize = 4096;

impl SharedCell {
    fn map(path: &PathBuf, create: bool) -> Result<Self, String> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(create)
            .truncate(false)
            .open(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if create {
            file.set_len(CELL_LEN as u64)
                .map_err(|e| format!("{}: {e}", path.display()))?;
        }
        use std::os::fd::AsRawFd;
        // SAFETY: maps CELL_LEN bytes of a file we just opened read-write (and sized when
        // creating); the result is checked. The mapping outlives the file descriptor.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                CELL_LEN,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(format!(
                "mmap {}: {}",
                path.display(),
                std::io::Error::last_os_error()
            ));
        }
        Ok(Self {
            ptr: ptr.cast(),
            path: create.then(|| path.clone()),
        })
    }

    fn create(path: &PathBuf) -> Result<Self, String> {
        Self::map(path, true)
    }

    fn open(path: &PathBuf) -> Result<Self, String> {
        Self::map(path, false)
    }

    fn word(&self, i: usize) -> &AtomicU64 {
        assert!(i < 2);
        // SAFETY: the mapping is CELL_LEN (>= 16) bytes, page-aligned, alive as long as `self`,
        // and only ever accessed through these atomics.
        unsafe { &*(self.ptr.add(i * 8) as *const AtomicU64) }
    }
}

impl Drop for SharedCell {
    fn drop(&mut self) {
        // SAFETY: unmaps exactly the mapping made in `map`.
        unsafe { libc::munmap(self.ptr.cast(), CELL_LEN) };
        if let Some(p) = &self.path {
            let _ = std::fs::remove_file(p);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The subscriber side (the child process).

/// What the child records.
#[derive(Default)]
struct Recorder {
    lat: Vec<u64>,
    thr: usize,
    thr_first_stamp: Option<u64>,
    thr_last_recv: u64,
    shm: usize,
}

enum Seen {
    /// Acknowledge it.
    Ack,
    /// Throughput message, no ack.
    Quiet,
}

impl Recorder {
    fn record(&mut self, phase: u64, stamp: u64, now: u64) -> Seen {
        match phase {
            LAT => {
                self.lat.push(now.saturating_sub(stamp));
                Seen::Ack
            }
            THR => {
                self.thr += 1;
                self.thr_first_stamp.get_or_insert(stamp);
                self.thr_last_recv = now;
                Seen::Quiet
            }
            _ => Seen::Ack,
        }
    }

    fn result(&mut self) -> String {
        self.lat.sort_unstable();
        let pct = |p: usize| -> u64 {
            if self.lat.is_empty() {
                return 0;
            }
            let i = (self.lat.len() * p / 100).min(self.lat.len() - 1);
            self.lat[i]
        };
        let span = self
            .thr_first_stamp
            .map(|s| self.thr_last_recv.saturating_sub(s))
            .unwrap_or(0);
        format!(
            "result {} {} {} {} {} {}",
            self.lat.len(),
            pct(50),
            pct(99),
            self.thr,
            span,
            self.shm
        )
    }
}

fn tell(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "@@ {line}");
    let _ = out.flush();
}

/// A zenoh sample as the child's callback saw it: phase, stamp, receipt time, whether it was
/// in shared memory, length.
type Arrival = (u64, u64, u64, bool, usize);

/// The child side; returns the process exit code.
fn child_main(spec: &str) -> i32 {
    match child_run(spec) {
        Ok(()) => 0,
        Err(e) => {
            tell(&format!("error {e}"));
            1
        }
    }
}

fn child_run(spec: &str) -> Result<(), String> {
    let kv: HashMap<&str, &str> = spec.split(';').filter_map(|p| p.split_once('=')).collect();
    let get = |k: &str| {
        kv.get(k)
            .copied()
            .ok_or_else(|| format!("spec without `{k}`"))
    };
    let num = |k: &str| -> Result<usize, String> {
        get(k)?
            .parse()
            .map_err(|_| format!("bad `{k}` in the spec"))
    };
    let transport =
        Transport::from_name(get("transport")?).ok_or("unknown transport in the spec")?;
    let bytes = num("bytes")?;
    let lat = num("lat")?;
    let thr = num("thr")?;
    let local_cfg = LocalConfig::new(get("ns")?).map_err(|e| e.to_string())?;
    let deadline = Instant::now() + Duration::from_secs(90);
    let mut rec = Recorder::default();
    let done = |rec: &Recorder| rec.lat.len() >= lat && rec.thr >= thr;

    match transport {
        Transport::Floor => {
            let cell = SharedCell::open(&floor_path(&local_cfg))?;
            let local = Local::open(&local_cfg, "bench-floor-sub").map_err(|e| e.to_string())?;
            let event = local
                .node()
                .service_builder(&event_name()?)
                .event()
                .open_or_create()
                .map_err(|e| format!("floor event: {e:?}"))?;
            let listener: Listener<ipc::Service> = event
                .listener_builder()
                .create()
                .map_err(|e| format!("floor listener: {e:?}"))?;
            tell("ready");
            while !done(&rec) {
                if Instant::now() > deadline {
                    return Err("deadline passed".into());
                }
                let n = listener
                    .timed_wait(|_| {}, Duration::from_millis(100))
                    .map_err(|e| format!("wait: {e:?}"))?;
                if n == 0 {
                    continue;
                }
                let now = monotonic_ns();
                let stamp = cell.word(0).load(Ordering::Acquire);
                let phase = cell.word(1).load(Ordering::Relaxed) & 3;
                let _ = rec.record(phase, stamp, now);
                tell("a");
            }
        }
        Transport::Iceoryx2 => {
            let local = Local::open(&local_cfg, "bench-sub").map_err(|e| e.to_string())?;
            let sub = local
                .bytes_subscriber(&link(bytes), &bench_qos())
                .map_err(|e| e.to_string())?;
            let waiter = Waiter::new().map_err(|e| e.to_string())?;
            let mut inputs = waiter.list();
            inputs.add_local_bytes(&sub).map_err(|e| e.to_string())?;
            sub.connect().map_err(|e| e.to_string())?;
            tell("ready");
            let mut failure = None;
            while !done(&rec) {
                if Instant::now() > deadline {
                    return Err("deadline passed".into());
                }
                inputs
                    .wait(Duration::from_millis(100), |_| {
                        loop {
                            match sub.receive() {
                                Ok(Some(sample)) => {
                                    let now = monotonic_ns();
                                    let Some((_, phase, stamp)) = read_header(&sample) else {
                                        failure = Some("a payload without header".to_owned());
                                        break;
                                    };
                                    if sample.len() != bytes {
                                        failure =
                                            Some(format!("{} bytes, not {bytes}", sample.len()));
                                    }
                                    drop(sample);
                                    if let Seen::Ack = rec.record(phase, stamp, now) {
                                        tell("a");
                                    }
                                }
                                Ok(None) => break,
                                Err(e) => {
                                    failure = Some(e.to_string());
                                    break;
                                }
                            }
                        }
                    })
                    .map_err(|e| e.to_string())?;
                if let Some(f) = failure.take() {
                    return Err(f);
                }
            }
        }
        Transport::ZenohTcp | Transport::ZenohTls | Transport::ZenohShm => {
            let shm = transport == Transport::ZenohShm;
            let endpoint = get("connect")?;
            let tls = if transport == Transport::ZenohTls {
                Some(transport::tls::Tls {
                    ca: get("ca")?.into(),
                    cert: get("cert")?.into(),
                    key: get("key")?.into(),
                })
            } else {
                None
            };
            let session = RemoteSession::open(&RemoteConfig {
                connect: vec![endpoint.to_owned()],
                shared_memory: shm,
                max_message_bytes: Some(BENCH_MESSAGE_BYTES),
                tls,
                ..RemoteConfig::default()
            })
            .map_err(|e| e.to_string())?;
            let (tx, rx): (Sender<Arrival>, _) = channel();
            let _sub = session
                .zenoh()
                .declare_subscriber(link(bytes).key())
                .callback(move |sample: zenoh::sample::Sample| {
                    let now = monotonic_ns();
                    let payload = sample.payload();
                    let in_shm = payload.as_shm().is_some();
                    // The header: in the attachment (zenoh-tcp) or at the start of the
                    // payload (zenoh-shm).
                    let attachment = sample.attachment().map(|a| a.to_bytes());
                    let first = match &attachment {
                        Some(a) => &a[..],
                        None => payload.slices().next().unwrap_or(&[]),
                    };
                    if let Some((_, phase, stamp)) = read_header(first) {
                        let _ = tx.send((phase, stamp, now, in_shm, payload.len()));
                    }
                })
                .wait()
                .map_err(|e| e.to_string())?;
            tell("ready");
            while !done(&rec) {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return Err("deadline passed".into());
                }
                let Ok((phase, stamp, now, in_shm, len)) =
                    rx.recv_timeout(left.min(Duration::from_millis(200)))
                else {
                    continue;
                };
                if len != bytes {
                    return Err(format!("{len} bytes, not {bytes}"));
                }
                if in_shm && phase != WARM {
                    rec.shm += 1;
                }
                if let Seen::Ack = rec.record(phase, stamp, now) {
                    tell("a");
                }
            }
        }
    }
    tell(&rec.result());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_bounded_and_scaled() {
        assert_eq!(counts(64, 1.0), (2000, 5000));
        assert_eq!(counts(4 << 20, 1.0), (150, 100));
        assert_eq!(counts(4 << 20, 0.01), (5, 5));
    }

    #[test]
    fn percentiles_and_rates() {
        let mut r = Recorder::default();
        for i in 0..100 {
            r.record(LAT, 0, 1000 * (i + 1));
        }
        r.record(THR, 10, 20);
        r.record(THR, 30, 1_000_000_010);
        let res = parse_result(&r.result()).unwrap();
        assert_eq!((res.lat, res.p50_ns, res.p99_ns), (100, 51_000, 100_000));
        assert_eq!((res.thr, res.span_ns), (2, 1_000_000_000));
    }

    #[test]
    fn goals_read_the_rows() {
        let row = |t: &str, bytes, p50| Row {
            transport: t.into(),
            bytes,
            p50_us: p50,
            p99_us: p50,
            msgs_per_s: 1.0,
        };
        let report = Report {
            rows: vec![
                row("floor", 1 << 20, 10.0),
                row("iceoryx2", 1 << 20, 12.0),
                row("zenoh-tcp", 1 << 20, 300.0),
            ],
            ..Report::default()
        };
        let g = report.goals();
        assert!(g[0].contains("met") && g[0].contains("1.20x"), "{g:?}");
        assert!(g[1].contains("met") && g[1].contains("25.0x"), "{g:?}");
        let json = serde_json::to_value(&report.rows[0]).unwrap();
        let keys: Vec<_> = json.as_object().unwrap().keys().cloned().collect();
        assert_eq!(
            keys,
            ["bytes", "msgs_per_s", "p50_us", "p99_us", "transport"]
        );
    }
}
