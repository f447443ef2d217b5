//! One ROS 2 node on a zenoh session: its liveliness tokens, a publisher per topic (each sample
//! with its attachment), and the optional scan subscription, whose samples are decoded off the
//! zenoh thread and queued; what cannot be used is dropped and counted, never a panic.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::Serialize;
use transport::remote::RemoteSession;
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};

use crate::cdr;
use crate::names::Name;
use crate::params::Ros2Config;
use crate::rmw::{self, Attachment, EntityKind, NodeInfo, Qos, RosType};

/// The QoS of every topic: reliable, volatile, keep the last 10 (what `ros2 topic echo` asks by
/// default).
pub const QOS: Qos = Qos {
    reliable: true,
    depth: 10,
};

/// Scans queued between two ticks at most; past that the oldest is dropped (and counted): a late
/// scan is worth less than the newest.
pub const SCAN_QUEUE: usize = 16;

/// The scans received and not yet taken, oldest first.
#[derive(Default)]
pub struct ScanQueue(Mutex<VecDeque<cdr::LaserScan>>);

impl ScanQueue {
    /// Queues `scan`; `true` if the oldest had to go for it.
    fn push(&self, scan: cdr::LaserScan) -> bool {
        let mut q = self.0.lock().unwrap_or_else(|p| p.into_inner());
        let full = q.len() >= SCAN_QUEUE;
        if full {
            q.pop_front();
        }
        q.push_back(scan);
        full
    }

    fn pop(&self) -> Option<cdr::LaserScan> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).pop_front()
    }
}

/// One topic's publisher.
pub struct RosPublisher {
    publisher: Publisher<'static>,
    _token: LivelinessToken,
    gid: [u8; 16],
    seq: i64,
}

impl RosPublisher {
    /// Encodes and puts `msg` with its attachment. A failed put (the router gone) is not the
    /// forklift's failure: it is counted by the caller.
    pub fn put<T: Serialize>(&mut self, msg: &T) -> Result<(), String> {
        let payload = cdr::encode(msg).map_err(|e| e.to_string())?;
        self.seq += 1;
        let stamp_ns = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
            .unwrap_or(0);
        let attachment = Attachment {
            seq: self.seq,
            stamp_ns,
            gid: self.gid,
        };
        self.publisher
            .put(payload)
            .attachment(attachment.encode().to_vec())
            .wait()
            .map_err(|e| e.to_string())
    }
}

/// What the scan subscription counted.
#[derive(Debug, Default)]
pub struct InCounts {
    /// Samples on the topic whose key names another type.
    pub wrong_type: AtomicU64,
    /// Payloads that are not a LaserScan in CDR (a wrong length, a bad header, …).
    pub malformed: AtomicU64,
    /// Decoded, then pushed out of a full queue by a newer one.
    pub overflow: AtomicU64,
}

impl InCounts {
    /// Counts one drop; the first of each kind is said on stderr (the rest only counted).
    fn note(&self, counter: &AtomicU64, key: &str, why: &str) {
        if counter.fetch_add(1, Ordering::Relaxed) == 0 {
            eprintln!("ros2_bridge: dropped a sample on {key}: {why} (further ones are counted)");
        }
    }

    /// Every sample dropped.
    pub fn dropped(&self) -> u64 {
        self.wrong_type.load(Ordering::Relaxed)
            + self.malformed.load(Ordering::Relaxed)
            + self.overflow.load(Ordering::Relaxed)
    }
}

/// The scan subscription.
pub struct ScanIn {
    queue: Arc<ScanQueue>,
    /// What it dropped.
    pub counts: Arc<InCounts>,
    _subscriber: Subscriber<()>,
    _token: LivelinessToken,
}

impl ScanIn {
    /// The next scan received, if any.
    pub fn try_recv(&self) -> Option<cdr::LaserScan> {
        self.queue.pop()
    }
}

/// Decides what one sample on the scan topic is: the key must name LaserScan (any hash: the
/// payload is checked field by field), the payload must decode.
fn on_scan_sample(key: &str, payload: &[u8], counts: &InCounts, queue: &ScanQueue) {
    let ty = key.rsplit('/').nth(1);
    if ty != Some(rmw::LASER_SCAN.dds) {
        counts.note(&counts.wrong_type, key, "its key names another type");
        return;
    }
    match cdr::decode::<cdr::LaserScan>(payload) {
        Ok(scan) => {
            if queue.push(scan) {
                counts.note(
                    &counts.overflow,
                    key,
                    "the queue of scans was full: the oldest went",
                );
            }
        }
        Err(e) => counts.note(&counts.malformed, key, &format!("not a LaserScan: {e}")),
    }
}

/// The bridge's node on the ROS 2 router.
pub struct RosNode {
    session: RemoteSession,
    info: NodeInfo,
    _token: LivelinessToken,
    next_entity: u32,
}

impl RosNode {
    /// Connects to the router of `cfg` and announces the node.
    pub fn open(cfg: &Ros2Config) -> Result<Self, String> {
        let session = RemoteSession::open(&cfg.session).map_err(|e| e.to_string())?;
        let info = NodeInfo {
            domain: cfg.domain_id,
            zid: session.zenoh().zid().to_string(),
            node_id: 0,
            namespace: cfg.namespace.clone(),
            name: cfg.node_name.clone(),
        };
        let token = declare_token(&session, &rmw::node_token(&info))?;
        Ok(Self {
            session,
            info,
            _token: token,
            next_entity: 1,
        })
    }

    /// The token of the node's next publisher or subscription.
    fn entity(&mut self, kind: EntityKind, topic: &Name, ty: &RosType) -> String {
        let id = self.next_entity;
        self.next_entity += 1;
        rmw::entity_token(&self.info, id, kind, topic, ty, QOS)
    }

    /// A publisher of `ty` on `topic`, announced.
    pub fn publisher(&mut self, topic: &Name, ty: &RosType) -> Result<RosPublisher, String> {
        let key = rmw::data_key(self.info.domain, topic, ty);
        let token_key = self.entity(EntityKind::Publisher, topic, ty);
        let publisher = self
            .session
            .zenoh()
            .declare_publisher(key.clone())
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .wait()
            .map_err(|e| format!("{key}: {e}"))?;
        let token = declare_token(&self.session, &token_key)?;
        Ok(RosPublisher {
            publisher,
            gid: rmw::gid(&token_key),
            _token: token,
            seq: 0,
        })
    }

    /// A subscription to `sensor_msgs/LaserScan` on `topic`, announced.
    pub fn scan_subscription(&mut self, topic: &Name) -> Result<ScanIn, String> {
        let key = rmw::any_type_key(self.info.domain, topic);
        let token_key = self.entity(EntityKind::Subscription, topic, &rmw::LASER_SCAN);
        let queue = Arc::new(ScanQueue::default());
        let counts = Arc::new(InCounts::default());
        let (c, q) = (counts.clone(), queue.clone());
        let subscriber = self
            .session
            .zenoh()
            .declare_subscriber(key.clone())
            .callback(move |sample: zenoh::sample::Sample| {
                let payload = sample.payload().to_bytes();
                on_scan_sample(sample.key_expr().as_str(), &payload, &c, &q);
            })
            .wait()
            .map_err(|e| format!("{key}: {e}"))?;
        let token = declare_token(&self.session, &token_key)?;
        Ok(ScanIn {
            queue,
            counts,
            _subscriber: subscriber,
            _token: token,
        })
    }
}

fn declare_token(session: &RemoteSession, key: &str) -> Result<LivelinessToken, String> {
    session
        .zenoh()
        .liveliness()
        .declare_token(key.to_string())
        .wait()
        .map_err(|e| format!("liveliness token {key}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan_payload(first: f32) -> Vec<u8> {
        cdr::encode(&cdr::LaserScan {
            ranges: vec![first, 1.0],
            range_max: 10.0,
            angle_increment: 0.1,
            ..Default::default()
        })
        .unwrap()
    }

    #[test]
    fn a_sample_of_another_type_or_not_a_scan_is_dropped_and_counted() {
        let q = ScanQueue::default();
        let counts = InCounts::default();
        let good = format!("0/scan/{}/{}", rmw::LASER_SCAN.dds, rmw::LASER_SCAN.hash);
        let string_key = format!("0/scan/{}/{}", rmw::STRING.dds, rmw::STRING.hash);
        on_scan_sample(&string_key, &scan_payload(1.0), &counts, &q);
        assert_eq!(counts.wrong_type.load(Ordering::Relaxed), 1);
        // The LaserScan key on a String's payload: its `ranges` length runs past the end.
        let s = cdr::encode(&cdr::StringMsg {
            data: "hello".into(),
        })
        .unwrap();
        on_scan_sample(&good, &s, &counts, &q);
        assert_eq!(counts.malformed.load(Ordering::Relaxed), 1);
        // One more than the queue holds: the first (oldest) goes, the rest stay in order.
        for i in 0..=SCAN_QUEUE {
            on_scan_sample(&good, &scan_payload(i as f32), &counts, &q);
        }
        assert_eq!(counts.overflow.load(Ordering::Relaxed), 1);
        assert_eq!(counts.dropped(), 3);
        assert_eq!(q.pop().unwrap().ranges, vec![1.0, 1.0]);
        assert_eq!(std::iter::from_fn(|| q.pop()).count(), SCAN_QUEUE - 1);
    }
}
