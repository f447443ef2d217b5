//! Local links over iceoryx2 0.10: zero copy between processes of one machine.
//!
//! # Layout
//!
//! Each link is two iceoryx2 services named after the link (`forkflow/<robot>/<node>/<output>`):
//!
//! - a publish–subscribe service of byte slices (`[u8]`) with a small user header
//!   ([`LinkHeader`]: a magic number, the kind tag, the length and a sequence number), payload
//!   aligned to 8 bytes. A message link's slices are exactly `size_of` the message's flat block
//!   (`msgs::MsgKind::size_of`); a raw byte link's are up to a maximum length given at creation.
//!   The `msgs` types cannot implement iceoryx2's `ZeroCopySend` here (both are foreign to this
//!   crate, and `msgs` is not to depend on iceoryx2), so the service carries their flat bytes and
//!   the subscriber checks them (size, alignment, tag, and every field with invalid bit patterns:
//!   enum discriminants and `bool`s) before handing out a `&T` into the sample: a corrupt sample
//!   is dropped and counted, not read.
//! - an event service, notified after each send: this is what a subscriber blocks on
//!   ([`LocalSubscriber::wait`], or several inputs at once with [`crate::Waiter`]).
//!
//! A publisher [loans](LocalPublisher::loan) a zeroed block in shared memory and the producer
//! writes the message in place; the subscriber's [`Received::msg`] is a [`MsgRef`] into the very
//! same shared memory. Nothing is copied, encoded or decoded on the way.
//!
//! # Configuration
//!
//! Nothing is read from an iceoryx2 config file: [`LocalConfig`] starts from iceoryx2's built-in
//! defaults and sets the namespace (the file prefix `ff<uid>_<namespace>_` of every shared-memory
//! object in `/dev/shm`) and the root directory (`/tmp/forkflow-iox2-<uid>/`), so links of
//! different users, and of different runs given different namespaces, never meet. Every
//! quality-of-service setting of a link comes from [`LocalQos`]; both ends of a link must use the
//! same one.
//!
//! # Stale resources
//!
//! A process killed with SIGKILL leaves its node, its services and its shared memory behind.
//! [`Local::open`] first removes the resources of every dead node of the namespace (iceoryx2's
//! `Node::blocking_cleanup_dead_nodes`) and reports what it did ([`Local::cleanup`]); opening a
//! service also cleans dead nodes that block it.
//!
//! # Signals
//!
//! iceoryx2's own SIGINT/SIGTERM handling is off (`SignalHandlingMode::Disabled`): the runtime
//! that owns the process decides what a signal means.

use std::cell::{Cell, RefCell};
use std::fmt::Debug;
use std::marker::PhantomData;
use std::mem::size_of;
use std::ops::{Deref, DerefMut};
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use msgs::{MsgKind, MsgRef};

use crate::LinkName;
use crate::flat::{self, BYTES_TAG, FlatMsg};

/// "FFL1": the layout version of [`LinkHeader`] and of the payload.
const MAGIC: u32 = u32::from_le_bytes(*b"FFL1");

/// The alignment of every payload (the most any `msgs` type needs; checked by a test).
const PAYLOAD_ALIGN: usize = 8;

/// The iceoryx2 user header of every sample of a local link.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[type_name("forkflow::LinkHeader")]
pub struct LinkHeader {
    magic: u32,
    tag: u32,
    len: u64,
    seq: u64,
    /// When it was sent: [`crate::monotonic_ns`], one clock for every process of the computer.
    sent_ns: u64,
}

/// A local link could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum LocalError {
    /// The configuration is unusable.
    #[error("local links: {0}")]
    Config(String),
    /// iceoryx2 refused an operation.
    #[error("{context}: {detail}")]
    Iceoryx2 {
        /// What was being done, on which link.
        context: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// A typed operation on a link of another message type.
    #[error("{link}: the link carries `{carries}`, not `{asked}`")]
    WrongKind {
        /// The link.
        link: String,
        /// What it carries.
        carries: String,
        /// What was asked for.
        asked: String,
    },
    /// A raw loan longer than the link's maximum.
    #[error("{link}: {len} bytes asked, the link's maximum is {max}")]
    TooLarge {
        /// The link.
        link: String,
        /// Bytes asked for.
        len: usize,
        /// The link's maximum.
        max: usize,
    },
}

fn ice<E: Debug>(context: impl Into<String>) -> impl FnOnce(E) -> LocalError {
    let context = context.into();
    move |e| LocalError::Iceoryx2 {
        context,
        detail: format!("{e:?}"),
    }
}

/// Where the iceoryx2 resources of local links live: a namespace, isolating one set of
/// processes (one robot's runtime, one test, one benchmark run) from every other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LocalConfig {
    namespace: String,
}

impl LocalConfig {
    /// The namespace `namespace`: 1 to 32 ASCII letters, digits, `-` or `_`.
    pub fn new(namespace: &str) -> Result<Self, LocalError> {
        let ok = !namespace.is_empty()
            && namespace.len() <= 32
            && namespace
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if !ok {
            return Err(LocalError::Config(format!(
                "bad namespace `{namespace}`: 1 to 32 ASCII letters, digits, `-` or `_`"
            )));
        }
        Ok(Self {
            namespace: namespace.to_owned(),
        })
    }

    /// The namespace.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// The prefix of every file and shared-memory object of this namespace.
    pub fn prefix(&self) -> String {
        format!("ff{}_{}_", uid(), self.namespace)
    }

    /// The directory under which iceoryx2 keeps the node and service files of this user.
    pub fn root_dir(&self) -> String {
        format!("/tmp/forkflow-iox2-{}/", uid())
    }

    /// The iceoryx2 configuration: iceoryx2's built-in defaults (no file is read), with this
    /// namespace's prefix and root directory. Dead nodes are cleaned explicitly by
    /// [`Local::open`] (so it can report them) and whenever a service is opened.
    pub fn iceoryx2(&self) -> Result<Config, LocalError> {
        let mut config = Config::default();
        config.global.prefix = FileName::new(self.prefix().as_bytes())
            .map_err(ice(format!("prefix of namespace `{}`", self.namespace)))?;
        let root = Path::new(self.root_dir().as_bytes()).map_err(ice("root directory"))?;
        config.global.set_root_path(&root);
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = true;
        config.global.service.cleanup_dead_nodes_on_open = true;
        Ok(config)
    }
}

use crate::private::uid;

/// What [`Local::open`] found and removed of dead nodes (processes that ended without cleaning
/// up, e.g. killed with SIGKILL).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be cleaned (no permission, or cleaned by another process).
    pub failed: u64,
}

/// Quality of service of a local link. Both ends of a link must use the same one.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalQos {
    /// Samples a subscriber buffers before the oldest is dropped (or, when `lossless`, before the
    /// publisher waits). Default 4.
    pub depth: usize,
    /// Samples a subscriber may hold at once (a [`Received`] is one). Default 2.
    pub max_borrowed: usize,
    /// Subscribers of the link. Default 8.
    pub max_subscribers: usize,
    /// Publishers of the link: one, plus its restarted successor while the dead one is being
    /// cleaned. Default 2.
    pub max_publishers: usize,
    /// `false` (default): the newest message wins; a full subscriber buffer drops its oldest
    /// sample (seen as `missed` in [`SubStats`]). `true`: the publisher waits for room, up to
    /// `block_timeout`, then gives up on that subscriber for that message.
    ///
    /// A subscriber connects to a publisher that appeared after it when it next receives, waits
    /// or [connects](LocalSubscriber::connect); until then the publisher can queue `depth`
    /// messages for it and drops what does not fit, lossless or not. Messages still queued when
    /// their publisher goes away are lost to a subscriber that had not connected yet.
    pub lossless: bool,
    /// How long a lossless publisher waits for a full subscriber. Default 1 s.
    pub block_timeout: Duration,
}

impl Default for LocalQos {
    fn default() -> Self {
        Self {
            depth: 4,
            max_borrowed: 2,
            max_subscribers: 8,
            max_publishers: 2,
            lossless: false,
            block_timeout: Duration::from_secs(1),
        }
    }
}

/// One process's access to local links: an iceoryx2 node in a namespace.
#[derive(Debug)]
pub struct Local {
    node: Node<ipc::Service>,
    config: Config,
    cleanup: CleanupReport,
}

impl Local {
    /// Opens the node `node_name` (the dataflow node's id, for diagnostics) in `config`'s
    /// namespace, after removing the resources of every dead node there.
    pub fn open(config: &LocalConfig, node_name: &str) -> Result<Self, LocalError> {
        iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
        // Another user's directory there could read or plant this user's node and service
        // files: made closed, or refused.
        crate::private::private_dir(std::path::Path::new(&config.root_dir()))
            .map_err(LocalError::Config)?;
        let ice_config = config.iceoryx2()?;
        let name = NodeName::new(node_name).map_err(ice(format!("node name `{node_name}`")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&ice_config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(ice(format!("creating iceoryx2 node `{node_name}`")))?;
        let state = node.blocking_cleanup_dead_nodes(Duration::from_millis(500));
        Ok(Self {
            node,
            config: ice_config,
            cleanup: CleanupReport {
                cleaned: state.cleanups,
                failed: state.failed_cleanups,
            },
        })
    }

    /// What opening cleaned up.
    pub fn cleanup(&self) -> CleanupReport {
        self.cleanup
    }

    /// The dead nodes in `config`'s namespace right now (without cleaning them).
    pub fn dead_nodes(config: &LocalConfig) -> Result<usize, LocalError> {
        let ice_config = config.iceoryx2()?;
        let mut dead = 0;
        Node::<ipc::Service>::list(&ice_config, |state| {
            if let NodeState::Dead(_) = state {
                dead += 1;
            }
            CallbackProgression::Continue
        })
        .map_err(ice("listing nodes"))?;
        Ok(dead)
    }

    /// Removes what iceoryx2 keeps of a namespace once no node is left in it (a small global
    /// management segment in `/dev/shm`, and any file of the namespace under the root directory).
    /// Returns the number of files removed, or `None` (and removes nothing) while a node, alive or
    /// dead, is still there. For the end of a run, a test or a benchmark.
    pub fn purge_namespace(config: &LocalConfig) -> Result<Option<usize>, LocalError> {
        let ice_config = config.iceoryx2()?;
        let mut nodes = 0;
        Node::<ipc::Service>::list(&ice_config, |_| {
            nodes += 1;
            CallbackProgression::Continue
        })
        .map_err(ice("listing nodes"))?;
        if nodes > 0 {
            return Ok(None);
        }
        let prefix = config.prefix();
        let mut removed = 0;
        let mut dirs = vec![std::path::PathBuf::from("/dev/shm")];
        let root = std::path::PathBuf::from(config.root_dir());
        dirs.push(root.join("nodes"));
        dirs.push(root.join("services"));
        for dir in dirs {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in entries.flatten() {
                let path = e.path();
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let gone = if path.is_dir() {
                        std::fs::remove_dir_all(&path)
                    } else {
                        std::fs::remove_file(&path)
                    };
                    if gone.is_ok() {
                        removed += 1;
                    }
                } else if path.is_dir() {
                    // A node's own directory (named by its id) holding the namespace's files.
                    removed += remove_prefixed(&path, &prefix);
                    let _ = std::fs::remove_dir(&path); // only if now empty
                }
            }
        }
        Ok(Some(removed))
    }

    /// Whether the publish–subscribe service of `link` exists in `config`'s namespace.
    pub fn link_exists(config: &LocalConfig, link: &LinkName) -> Result<bool, LocalError> {
        let ice_config = config.iceoryx2()?;
        let name = service_name(link)?;
        ipc::Service::does_exist(&name, &ice_config, MessagingPattern::PublishSubscribe)
            .map_err(ice(format!("{link}: looking the service up")))
    }

    /// A publisher of `kind` messages on `link`.
    pub fn publisher(
        &self,
        link: &LinkName,
        kind: MsgKind,
        qos: &LocalQos,
    ) -> Result<LocalPublisher, LocalError> {
        let port = self.pub_port(link, flat::kind_tag(kind), kind.size_of(), qos)?;
        Ok(LocalPublisher { port, kind })
    }

    /// A subscriber of `kind` messages on `link`.
    pub fn subscriber(
        &self,
        link: &LinkName,
        kind: MsgKind,
        qos: &LocalQos,
    ) -> Result<LocalSubscriber, LocalError> {
        let port = self.sub_port(link, flat::kind_tag(kind), qos)?;
        Ok(LocalSubscriber { port, kind })
    }

    /// A publisher of raw byte payloads of at most `max_len` bytes on `link` (the benchmark's, and
    /// anything that is not a `msgs` type).
    pub fn bytes_publisher(
        &self,
        link: &LinkName,
        max_len: usize,
        qos: &LocalQos,
    ) -> Result<LocalBytesPublisher, LocalError> {
        let port = self.pub_port(link, BYTES_TAG, max_len.max(1), qos)?;
        Ok(LocalBytesPublisher { port })
    }

    /// A subscriber of raw byte payloads on `link`.
    pub fn bytes_subscriber(
        &self,
        link: &LinkName,
        qos: &LocalQos,
    ) -> Result<LocalBytesSubscriber, LocalError> {
        let port = self.sub_port(link, BYTES_TAG, qos)?;
        Ok(LocalBytesSubscriber { port })
    }

    fn services(&self, link: &LinkName, qos: &LocalQos) -> Result<Services, LocalError> {
        let name = service_name(link)?;
        let align = Alignment::new(PAYLOAD_ALIGN)
            .ok_or_else(|| LocalError::Config("payload alignment".into()))?;
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<[u8]>()
            .user_header::<LinkHeader>()
            .payload_alignment(align)
            .enable_safe_overflow(!qos.lossless)
            .subscriber_max_buffer_size(qos.depth.max(1))
            .subscriber_max_borrowed_samples(qos.max_borrowed.max(1))
            .max_subscribers(qos.max_subscribers.max(1))
            .max_publishers(qos.max_publishers.max(1))
            .history_size(0)
            .open_or_create()
            .map_err(ice(format!(
                "{link}: opening the publish-subscribe service"
            )))?;
        let event = self
            .node
            .service_builder(&name)
            .event()
            .max_listeners(qos.max_subscribers.max(1))
            .max_notifiers(qos.max_publishers.max(1))
            .open_or_create()
            .map_err(ice(format!("{link}: opening the event service")))?;
        Ok((pubsub, event))
    }

    fn pub_port(
        &self,
        link: &LinkName,
        tag: u32,
        max_len: usize,
        qos: &LocalQos,
    ) -> Result<PubPort, LocalError> {
        let (pubsub, event) = self.services(link, qos)?;
        let builder = pubsub
            .publisher_builder()
            .initial_max_slice_len(max_len)
            .max_loaned_samples(2);
        let builder = if qos.lossless {
            let timeout = qos.block_timeout;
            builder
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(move |info: &BackpressureInfo| {
                    if info.elapsed_time >= timeout {
                        BackpressureAction::DiscardData
                    } else {
                        BackpressureAction::Retry
                    }
                })
        } else {
            builder.backpressure_strategy(BackpressureStrategy::DiscardData)
        };
        let publisher = builder
            .create()
            .map_err(ice(format!("{link}: creating the publisher")))?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(ice(format!("{link}: creating the notifier")))?;
        Ok(PubPort {
            link: link.key(),
            publisher,
            notifier,
            notify: Cell::new(true),
            tag,
            max_len,
            seq: Cell::new(0),
            _pubsub: pubsub,
            _event: event,
        })
    }

    fn sub_port(&self, link: &LinkName, tag: u32, qos: &LocalQos) -> Result<SubPort, LocalError> {
        let (pubsub, event) = self.services(link, qos)?;
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(qos.depth.max(1))
            .create()
            .map_err(ice(format!("{link}: creating the subscriber")))?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(ice(format!("{link}: creating the listener")))?;
        Ok(SubPort {
            link: link.key(),
            subscriber,
            listener,
            tag,
            stats: Cell::new(SubStats::default()),
            last_seq: RefCell::new(Vec::new()),
            _pubsub: pubsub,
            _event: event,
        })
    }

    /// The iceoryx2 configuration in use.
    pub fn iceoryx2_config(&self) -> &Config {
        &self.config
    }

    /// The iceoryx2 node: for measuring its bare primitives beside the links (the transport
    /// benchmark's wake-up floor uses its events).
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }
}

/// Removes the files of `dir` whose names start with `prefix`; returns how many.
fn remove_prefixed(dir: &std::path::Path, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .filter(|e| std::fs::remove_file(e.path()).is_ok())
        .count()
}

fn service_name(link: &LinkName) -> Result<ServiceName, LocalError> {
    ServiceName::new(&link.key()).map_err(ice(format!("{link}: service name")))
}

struct PubPort {
    link: String,
    publisher: Publisher<ipc::Service, [u8], LinkHeader>,
    notifier: Notifier<ipc::Service>,
    /// Whether a send notifies the readers' listeners ([`LocalPublisher::set_notify`]).
    notify: Cell<bool>,
    tag: u32,
    max_len: usize,
    seq: Cell<u64>,
    _pubsub: PubSubFactory<ipc::Service, [u8], LinkHeader>,
    _event: EventFactory<ipc::Service>,
}

impl Debug for PubPort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PubPort")
            .field("link", &self.link)
            .field("tag", &self.tag)
            .field("max_len", &self.max_len)
            .field("seq", &self.seq.get())
            .finish_non_exhaustive()
    }
}

impl PubPort {
    /// Loans `len` bytes in shared memory, zeroed when `zero`.
    fn loan(
        &self,
        len: usize,
        zero: bool,
    ) -> Result<SampleMut<ipc::Service, [u8], LinkHeader>, LocalError> {
        if len > self.max_len {
            return Err(LocalError::TooLarge {
                link: self.link.clone(),
                len,
                max: self.max_len,
            });
        }
        let mut sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(ice(format!("{}: loaning {len} bytes", self.link)))?;
        let payload = sample.payload_mut();
        if !(payload.as_ptr() as usize).is_multiple_of(PAYLOAD_ALIGN) {
            return Err(LocalError::Config(format!(
                "{}: iceoryx2 gave a payload misaligned for {PAYLOAD_ALIGN} bytes",
                self.link
            )));
        }
        if zero {
            // SAFETY: `payload` is `len` writable bytes of the loaned chunk.
            unsafe { std::ptr::write_bytes(payload.as_mut_ptr(), 0, payload.len()) };
        }
        // SAFETY: the chunk's bytes are initialized: they were either zeroed just now or are the
        // bytes of a shared-memory mapping (which the kernel zero-fills when the segment is
        // created, and which afterwards hold earlier payloads). `u8` is valid for any byte.
        Ok(unsafe { sample.assume_init() })
    }

    fn send(
        &self,
        mut sample: SampleMut<ipc::Service, [u8], LinkHeader>,
    ) -> Result<usize, LocalError> {
        let seq = self.seq.get();
        *sample.user_header_mut() = LinkHeader {
            magic: MAGIC,
            tag: self.tag,
            len: sample.payload().len() as u64,
            seq,
            sent_ns: crate::monotonic_ns(),
        };
        let reached = sample
            .send()
            .map_err(ice(format!("{}: sending", self.link)))?;
        self.seq.set(seq + 1);
        if self.notify.get() {
            self.notifier
                .notify()
                .map_err(ice(format!("{}: notifying", self.link)))?;
        }
        Ok(reached)
    }
}

/// The publisher of one output: messages of one kind, written in place in shared memory.
#[derive(Debug)]
pub struct LocalPublisher {
    port: PubPort,
    kind: MsgKind,
}

impl LocalPublisher {
    /// Loans a zeroed `T` in shared memory: write the message through the [`Loan`] (it derefs to
    /// `&mut T`) and [`Loan::send`] it. No copy is made of it, here or at the subscriber.
    pub fn loan<T: FlatMsg>(&self) -> Result<Loan<'_, T>, LocalError> {
        self.loan_zeroed(true)
    }

    /// [`LocalPublisher::loan`], the block zeroed first only when `zero`: a block not zeroed
    /// must be overwritten whole ([`Loan::overwrite`]) before it is read.
    fn loan_zeroed<T: FlatMsg>(&self, zero: bool) -> Result<Loan<'_, T>, LocalError> {
        if T::KIND != self.kind {
            return Err(LocalError::WrongKind {
                link: self.port.link.clone(),
                carries: self.kind.to_string(),
                asked: T::KIND.to_string(),
            });
        }
        let sample = self.port.loan(size_of::<T>(), zero)?;
        Ok(Loan {
            sample,
            port: &self.port,
            _t: PhantomData,
        })
    }

    /// Sends `m` copied into a block (the copy writes every byte of it: no zeroing first).
    fn send_overwritten<T: FlatMsg>(&self, m: &T) -> Result<usize, LocalError> {
        let mut loan = self.loan_zeroed::<T>(false)?;
        loan.overwrite(m);
        loan.send()
    }

    /// Sends a copy of `msg` (one copy into shared memory, for a producer that did not build
    /// the message in a loan). Returns the number of subscribers reached.
    pub fn send_copy(&self, msg: MsgRef<'_>) -> Result<usize, LocalError> {
        macro_rules! copy {
            ($($variant:ident),*) => {
                match msg {
                    $( MsgRef::$variant(m) => self.send_overwritten(m), )*
                }
            };
        }
        copy!(
            Odometry,
            Scan,
            Points,
            Grid,
            Path,
            Mission,
            DriveCmd,
            FsmState,
            Health,
            Forks,
            FleetOrders,
            FleetProgress,
            Safety,
            EmergencyStop,
            Localization
        )
    }

    /// The kind of message the link carries.
    pub fn kind(&self) -> MsgKind {
        self.kind
    }

    /// Messages sent so far (the next sequence number).
    pub fn sent(&self) -> u64 {
        self.port.seq.get()
    }

    /// Whether a send wakes the readers (on by default). Off only where every reader runs on
    /// the sender's own thread, which then drains them itself after sending: a wake-up through
    /// the kernel would only wake that thread again. A reader waiting in another thread or
    /// process would not wake.
    pub fn set_notify(&self, on: bool) {
        self.port.notify.set(on);
    }
}

/// A message being written in place in shared memory; derefs to `&mut T`. Dropping it without
/// [`Loan::send`] returns the block to the publisher.
pub struct Loan<'p, T: FlatMsg> {
    sample: SampleMut<ipc::Service, [u8], LinkHeader>,
    port: &'p PubPort,
    _t: PhantomData<T>,
}

impl<T: FlatMsg> Loan<'_, T> {
    /// Writes `src` over the whole block, byte for byte, without reading what was there.
    fn overwrite(&mut self, src: &T) {
        let payload = self.sample.payload_mut();
        debug_assert_eq!(payload.len(), size_of::<T>());
        // SAFETY: the payload is `size_of::<T>()` writable bytes (loaned so), and `src` is a
        // `T`, valid for as many bytes of reading; the two cannot overlap (the block is ours
        // until sent). No reference to the block's old bytes as a `T` is made.
        unsafe {
            std::ptr::copy_nonoverlapping(
                (src as *const T).cast::<u8>(),
                payload.as_mut_ptr(),
                size_of::<T>(),
            )
        };
    }

    /// Sends the message; returns the number of subscribers it reached.
    pub fn send(self) -> Result<usize, LocalError> {
        self.port.send(self.sample)
    }

    /// The address range of the block in shared memory (for checks and tests).
    pub fn shm_range(&self) -> std::ops::Range<usize> {
        let p = self.sample.payload();
        let start = p.as_ptr() as usize;
        start..start + p.len()
    }
}

impl<T: FlatMsg> Deref for Loan<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        // SAFETY: the payload is exactly one `T` (loaned with `size_of::<T>()` bytes), aligned to
        // PAYLOAD_ALIGN >= align_of::<T>() (checked at loan), zeroed at loan (a valid `T`:
        // `T: Zeroable`) and since then only written through `&mut T`, so still a valid `T`. It is
        // exclusively ours until sent.
        unsafe { &*(self.sample.payload().as_ptr() as *const T) }
    }
}

impl<T: FlatMsg> DerefMut for Loan<'_, T> {
    fn deref_mut(&mut self) -> &mut T {
        // SAFETY: as in `deref`; `&mut self` makes the borrow exclusive.
        unsafe { &mut *(self.sample.payload_mut().as_mut_ptr() as *mut T) }
    }
}

/// The publisher of a raw byte link.
#[derive(Debug)]
pub struct LocalBytesPublisher {
    port: PubPort,
}

impl LocalBytesPublisher {
    /// Loans `len` bytes in shared memory, **not cleared** (they hold an earlier payload or
    /// zeros): write what the subscriber needs, then [`BytesLoan::send`].
    pub fn loan(&self, len: usize) -> Result<BytesLoan<'_>, LocalError> {
        let sample = self.port.loan(len, false)?;
        Ok(BytesLoan {
            sample,
            port: &self.port,
        })
    }

    /// The longest payload the link takes.
    pub fn max_len(&self) -> usize {
        self.port.max_len
    }
}

/// Raw bytes being written in place in shared memory; derefs to `&mut [u8]`.
pub struct BytesLoan<'p> {
    sample: SampleMut<ipc::Service, [u8], LinkHeader>,
    port: &'p PubPort,
}

impl BytesLoan<'_> {
    /// Sends the bytes; returns the number of subscribers reached.
    pub fn send(self) -> Result<usize, LocalError> {
        self.port.send(self.sample)
    }
}

impl Deref for BytesLoan<'_> {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        self.sample.payload()
    }
}

impl DerefMut for BytesLoan<'_> {
    fn deref_mut(&mut self) -> &mut [u8] {
        self.sample.payload_mut()
    }
}

/// Counters of a subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SubStats {
    /// Samples handed out.
    pub received: u64,
    /// Samples dropped as malformed (wrong magic, kind, size, alignment or field values).
    pub malformed: u64,
    /// Messages the subscriber never saw (gaps in a publisher's sequence numbers: the buffer
    /// overflowed, newest wins).
    pub missed: u64,
}

pub(crate) struct SubPort {
    link: String,
    subscriber: Subscriber<ipc::Service, [u8], LinkHeader>,
    pub(crate) listener: Listener<ipc::Service>,
    tag: u32,
    stats: Cell<SubStats>,
    last_seq: RefCell<Vec<(iceoryx2::identifiers::UniquePublisherId, u64)>>,
    _pubsub: PubSubFactory<ipc::Service, [u8], LinkHeader>,
    _event: EventFactory<ipc::Service>,
}

impl Debug for SubPort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SubPort")
            .field("link", &self.link)
            .field("tag", &self.tag)
            .field("stats", &self.stats.get())
            .finish_non_exhaustive()
    }
}

type RawSample = Sample<ipc::Service, [u8], LinkHeader>;

/// The two iceoryx2 services of a link.
type Services = (
    PubSubFactory<ipc::Service, [u8], LinkHeader>,
    EventFactory<ipc::Service>,
);

impl SubPort {
    /// The next sample that passes `check`, dropping (and counting) those that do not.
    fn receive(
        &self,
        check: impl Fn(&RawSample) -> Result<(), &'static str>,
    ) -> Result<Option<RawSample>, LocalError> {
        loop {
            let Some(sample) = self
                .subscriber
                .receive()
                .map_err(ice(format!("{}: receiving", self.link)))?
            else {
                return Ok(None);
            };
            let mut stats = self.stats.get();
            let h = *sample.user_header();
            let ok = if h.magic != MAGIC {
                Err("bad magic")
            } else if h.tag != self.tag {
                Err("wrong message kind")
            } else if h.len != sample.payload().len() as u64 {
                Err("length mismatch")
            } else {
                check(&sample)
            };
            if ok.is_err() {
                stats.malformed += 1;
                self.stats.set(stats);
                continue;
            }
            stats.received += 1;
            stats.missed += self.track(sample.origin(), h.seq);
            self.stats.set(stats);
            return Ok(Some(sample));
        }
    }

    /// Records `seq` from `origin`; returns how many of its messages were skipped.
    fn track(&self, origin: iceoryx2::identifiers::UniquePublisherId, seq: u64) -> u64 {
        let mut last = self.last_seq.borrow_mut();
        match last.iter_mut().find(|(o, _)| *o == origin) {
            Some((_, prev)) => {
                let missed = seq.saturating_sub(*prev + 1);
                *prev = seq;
                missed
            }
            None => {
                if last.len() >= 8 {
                    last.remove(0);
                }
                last.push((origin, seq));
                0
            }
        }
    }

    fn connect(&self) -> Result<(), LocalError> {
        self.subscriber
            .update_connections()
            .map_err(ice(format!("{}: connecting to publishers", self.link)))
    }

    fn wait(&self, timeout: Duration) -> Result<bool, LocalError> {
        self.connect()?;
        let n = self
            .listener
            .timed_wait(|_| {}, timeout)
            .map_err(ice(format!("{}: waiting", self.link)))?;
        Ok(n > 0)
    }

    /// Whether a sample is waiting (without receiving it).
    pub(crate) fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(true)
    }

    /// Consumes pending notifications without blocking.
    pub(crate) fn consume_notifications(&self) {
        // A failure here only means a spurious wake-up later.
        let _ = self.listener.try_wait(|_| {});
    }
}

/// The subscriber of one input: messages of one kind, read in place from shared memory.
///
/// Use: drain with [`receive`](Self::receive) until `None`, then block in
/// [`wait`](Self::wait) (or wait on several inputs with [`crate::Waiter`]).
#[derive(Debug)]
pub struct LocalSubscriber {
    pub(crate) port: SubPort,
    kind: MsgKind,
}

impl LocalSubscriber {
    /// The next message, if one is waiting (never blocks). Malformed samples are dropped and
    /// counted ([`stats`](Self::stats)).
    pub fn receive(&self) -> Result<Option<Received>, LocalError> {
        let kind = self.kind;
        let sample = self
            .port
            .receive(|s| flat::view(kind, s.payload()).map(|_| ()))?;
        Ok(sample.map(|sample| Received { sample, kind }))
    }

    /// Blocks until a publisher notifies (a message was sent) or `timeout` passes; `true` if
    /// notified. Consumes the notification: drain with `receive` afterwards.
    pub fn wait(&self, timeout: Duration) -> Result<bool, LocalError> {
        self.port.wait(timeout)
    }

    /// Connects to the publishers that appeared since the last receive or wait (so that a
    /// lossless link is lossless from the first message; see [`LocalQos::lossless`]).
    pub fn connect(&self) -> Result<(), LocalError> {
        self.port.connect()
    }

    /// The kind of message the link carries.
    pub fn kind(&self) -> MsgKind {
        self.kind
    }

    /// Counters.
    pub fn stats(&self) -> SubStats {
        self.port.stats.get()
    }
}

/// A received message, in shared memory until dropped.
pub struct Received {
    sample: RawSample,
    kind: MsgKind,
}

impl Received {
    /// The message, borrowed in place from the shared-memory sample (no copy).
    pub fn msg(&self) -> MsgRef<'_> {
        // SAFETY: the payload passed `flat::view` for this kind when it was received, and a
        // received sample is read-only for its whole life (the publisher no longer writes it).
        unsafe { flat::view_unchecked(self.kind, self.sample.payload()) }
    }

    /// The publisher's sequence number of this message.
    pub fn seq(&self) -> u64 {
        self.sample.user_header().seq
    }

    /// When the publisher sent it ([`crate::monotonic_ns`]): the time since is how long the
    /// message took to reach its reader, the wake-up included.
    pub fn sent_ns(&self) -> u64 {
        self.sample.user_header().sent_ns
    }

    /// The address range of the sample's payload in shared memory (for checks and tests).
    pub fn shm_range(&self) -> std::ops::Range<usize> {
        let p = self.sample.payload();
        let start = p.as_ptr() as usize;
        start..start + p.len()
    }
}

impl Debug for Received {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Received")
            .field("kind", &self.kind)
            .field("seq", &self.seq())
            .finish_non_exhaustive()
    }
}

/// The subscriber of a raw byte link.
#[derive(Debug)]
pub struct LocalBytesSubscriber {
    pub(crate) port: SubPort,
}

impl LocalBytesSubscriber {
    /// The next payload, if one is waiting (never blocks).
    pub fn receive(&self) -> Result<Option<ReceivedBytes>, LocalError> {
        let sample = self.port.receive(|_| Ok(()))?;
        Ok(sample.map(|sample| ReceivedBytes { sample }))
    }

    /// Blocks until notified or `timeout` passes; see [`LocalSubscriber::wait`].
    pub fn wait(&self, timeout: Duration) -> Result<bool, LocalError> {
        self.port.wait(timeout)
    }

    /// See [`LocalSubscriber::connect`].
    pub fn connect(&self) -> Result<(), LocalError> {
        self.port.connect()
    }

    /// Counters.
    pub fn stats(&self) -> SubStats {
        self.port.stats.get()
    }
}

/// A received raw payload, in shared memory until dropped; derefs to `&[u8]`.
pub struct ReceivedBytes {
    sample: RawSample,
}

impl ReceivedBytes {
    /// The publisher's sequence number of this payload.
    pub fn seq(&self) -> u64 {
        self.sample.user_header().seq
    }
}

impl Deref for ReceivedBytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        self.sample.payload()
    }
}

impl Debug for ReceivedBytes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReceivedBytes")
            .field("len", &self.len())
            .field("seq", &self.seq())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_reads_no_file_and_names_the_namespace() {
        let c = LocalConfig::new("unit").unwrap();
        let ice = c.iceoryx2().unwrap();
        assert!(c.prefix().ends_with("_unit_"));
        assert_eq!(ice.global.prefix.as_bytes(), c.prefix().as_bytes());
        assert_eq!(ice.global.root_path().as_bytes(), c.root_dir().as_bytes());
        assert!(!ice.global.node.cleanup_dead_nodes_on_creation);
        assert!(LocalConfig::new("a/b").is_err());
        assert!(LocalConfig::new("").is_err());
    }

    #[test]
    fn alignment_covers_every_message() {
        for k in MsgKind::ALL {
            assert!(flat::align_of_kind(*k) <= PAYLOAD_ALIGN, "{k}");
        }
    }
}
