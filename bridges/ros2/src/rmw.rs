//! How ROS 2's zenoh middleware (rmw_zenoh_cpp, as shipped for Jazzy from 0.2.4 on; Kilted's and
//! Rolling's are the same for these messages) lays out a topic on zenoh — checked against its
//! design document (`docs/design.md`) and sources (`liveliness_utils.cpp`,
//! `attachment_helpers.cpp`, `type_support_common.cpp`):
//!
//! - **data**: each message is a `put` on `<domain>/<topic without its leading '/'>/<DDS type
//!   name>/<type hash>` ([`data_key`]), its payload CDR ([`crate::cdr`]);
//! - **attachment**: every sample carries 33 bytes, the publisher's sequence number (from 1) and
//!   the wall-clock send time as little-endian `i64`s, then its 16-byte GID behind the length byte
//!   `0x10` ([`Attachment`]); a ROS subscriber drops a sample without one;
//! - **graph**: a node and each of its publishers and subscriptions hold a liveliness token
//!   `@ros2_lv/<domain>/<session zid>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/<namespace>/<node>`
//!   `[/<topic>/<type>/<hash>/<qos>]`, every `/` inside a part written `%` ([`node_token`],
//!   [`entity_token`]): what `ros2 node list`, `ros2 topic list` and `ros2 topic echo` read;
//! - **GID**: the xxh3-128 of the entity's token, low half first ([`gid`]).
//!
//! Jazzy's 0.2.0–0.2.3 put the field names into the attachment (77 bytes); a ROS system that old
//! ignores this bridge's samples. Humble (no type hashes) is not spoken.

use crate::names::Name;

/// A ROS 2 message type: its name, its DDS name on the keys, its RIHS01 hash.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `pkg/msg/Name`.
    pub name: &'static str,
    /// `pkg::msg::dds_::Name_`.
    pub dds: &'static str,
    /// `RIHS01_` and the SHA-256 of the type's description (REP 2011), as Jazzy's `ros2 topic
    /// info -v` shows it.
    pub hash: &'static str,
}

macro_rules! ros_type {
    ($c:ident, $pkg:literal, $name:literal, $hash:literal) => {
        #[doc = concat!("`", $pkg, "/msg/", $name, "`.")]
        pub const $c: RosType = RosType {
            name: concat!($pkg, "/msg/", $name),
            dds: concat!($pkg, "::msg::dds_::", $name, "_"),
            hash: concat!("RIHS01_", $hash),
        };
    };
}

ros_type!(
    LASER_SCAN,
    "sensor_msgs",
    "LaserScan",
    "64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"
);
ros_type!(
    ODOMETRY,
    "nav_msgs",
    "Odometry",
    "3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
);
ros_type!(
    PATH,
    "nav_msgs",
    "Path",
    "1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b"
);
ros_type!(
    TWIST,
    "geometry_msgs",
    "Twist",
    "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
);
ros_type!(
    OCCUPANCY_GRID,
    "nav_msgs",
    "OccupancyGrid",
    "8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7"
);
ros_type!(
    TF_MESSAGE,
    "tf2_msgs",
    "TFMessage",
    "e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
);
ros_type!(
    STRING,
    "std_msgs",
    "String",
    "df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
);

/// The key a topic's messages are put on.
pub fn data_key(domain: u32, topic: &Name, ty: &RosType) -> String {
    format!("{domain}/{}/{}/{}", &topic.as_str()[1..], ty.dds, ty.hash)
}

/// The key that matches every message on `topic` whatever type it claims (to count those of the
/// wrong type rather than never see them).
pub fn any_type_key(domain: u32, topic: &Name) -> String {
    format!("{domain}/{}/*/*", &topic.as_str()[1..])
}

/// A name with each `/` written `%` (how a token holds a name in one part).
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The node whose tokens are made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    /// The zenoh session's id as zenoh prints it (`Session::zid().to_string()`).
    pub zid: String,
    /// The node's id within the session.
    pub node_id: u32,
    /// Its namespace.
    pub namespace: Name,
    /// Its name.
    pub name: String,
}

impl NodeInfo {
    fn prefix(&self, entity_id: u32, kind: &str) -> String {
        // No SROS enclave: `%`. The root namespace `/` mangles to `%` too.
        format!(
            "@ros2_lv/{}/{}/{}/{entity_id}/{kind}/%/{}/{}",
            self.domain,
            self.zid,
            self.node_id,
            mangle(self.namespace.as_str()),
            self.name
        )
    }
}

/// The node's own token (entity id = its node id).
pub fn node_token(node: &NodeInfo) -> String {
    node.prefix(node.node_id, "NN")
}

/// A publisher or a subscription.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// `MP`.
    Publisher,
    /// `MS`.
    Subscription,
}

/// The QoS a token states. Written in full (not as rmw_zenoh's "default, left empty" shorthand),
/// so that every Jazzy release reads the same — their default durability changed in 0.2.3.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Keep the last this many.
    pub depth: u32,
}

impl Qos {
    /// `<reliability>:<durability>:<history>,<depth>:<deadline>:<lifespan>:<liveliness>`, rmw's
    /// enum values (reliable 1, best effort 2; volatile 2; keep last 1), durations infinite
    /// (empty).
    pub fn keyexpr(&self) -> String {
        format!(
            "{}:2:1,{}:,:,:,,",
            if self.reliable { 1 } else { 2 },
            self.depth
        )
    }
}

/// A publisher's or subscription's token.
pub fn entity_token(
    node: &NodeInfo,
    entity_id: u32,
    kind: EntityKind,
    topic: &Name,
    ty: &RosType,
    qos: Qos,
) -> String {
    let kind = match kind {
        EntityKind::Publisher => "MP",
        EntityKind::Subscription => "MS",
    };
    format!(
        "{}/{}/{}/{}/{}",
        node.prefix(entity_id, kind),
        mangle(topic.as_str()),
        ty.dds,
        ty.hash,
        qos.keyexpr()
    )
}

/// An entity's GID: xxh3-128 of its token's bytes, the low 64 bits first, little endian.
pub fn gid(token: &str) -> [u8; 16] {
    xxhash_rust::xxh3::xxh3_128(token.as_bytes()).to_le_bytes()
}

/// The attachment of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number, from 1.
    pub seq: i64,
    /// When it was sent, ns since the UNIX epoch.
    pub stamp_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

/// Bytes of an encoded [`Attachment`].
pub const ATTACHMENT_BYTES: usize = 33;

/// Why bytes are not an attachment.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AttachmentError {
    /// Shorter than [`ATTACHMENT_BYTES`].
    #[error("{0} bytes (an attachment has {ATTACHMENT_BYTES})")]
    Short(usize),
    /// The GID's length byte is not 16.
    #[error("GID length {0} (16 expected)")]
    GidLength(u8),
}

impl Attachment {
    /// zenoh-ext's serialization of `(i64, i64, [u8; 16])`: the numbers little endian, the array
    /// behind its LEB128 length.
    pub fn encode(&self) -> [u8; ATTACHMENT_BYTES] {
        let mut b = [0u8; ATTACHMENT_BYTES];
        b[..8].copy_from_slice(&self.seq.to_le_bytes());
        b[8..16].copy_from_slice(&self.stamp_ns.to_le_bytes());
        b[16] = 16;
        b[17..].copy_from_slice(&self.gid);
        b
    }

    /// Reads one (bytes past the 33rd are ignored, as rmw_zenoh ignores them).
    pub fn decode(b: &[u8]) -> Result<Self, AttachmentError> {
        if b.len() < ATTACHMENT_BYTES {
            return Err(AttachmentError::Short(b.len()));
        }
        if b[16] != 16 {
            return Err(AttachmentError::GidLength(b[16]));
        }
        let i64_at = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&b[i..i + 8]);
            i64::from_le_bytes(a)
        };
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&b[17..33]);
        Ok(Self {
            seq: i64_at(0),
            stamp_ns: i64_at(8),
            gid,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }

    /// design.md's talker: domain 2, root namespace, `/chatter`, keep last 7. The data key and the
    /// token as the document prints them (the QoS in the bridge's explicit form).
    #[test]
    fn keys_and_tokens_are_laid_out_as_rmw_zenohs_design_document_shows() {
        let root = Name::namespace("/").unwrap();
        let chatter = Name::topic("chatter", &root).unwrap();
        assert_eq!(
            data_key(0, &chatter, &STRING),
            "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        let ns = Name::namespace("/robot1").unwrap();
        assert!(
            data_key(0, &Name::topic("chatter", &ns).unwrap(), &STRING)
                .starts_with("0/robot1/chatter/std_msgs::msg::dds_::String_/")
        );
        let talker = NodeInfo {
            domain: 2,
            zid: "8b20917502ee955ac4476e0266340d5c".into(),
            node_id: 0,
            namespace: root,
            name: "talker".into(),
        };
        assert_eq!(
            node_token(&talker),
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/0/NN/%/%/talker"
        );
        let qos = Qos {
            reliable: true,
            depth: 7,
        };
        assert_eq!(qos.keyexpr(), "1:2:1,7:,:,:,,");
        assert_eq!(
            entity_token(&talker, 10, EntityKind::Publisher, &chatter, &STRING, qos),
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/1:2:1,7:,:,:,,"
        );
        let ns_node = NodeInfo {
            namespace: Name::namespace("/forklift_1").unwrap(),
            ..talker
        };
        assert!(node_token(&ns_node).ends_with("/NN/%/%forklift_1/talker"));
    }

    /// A sample a Jazzy talker (rmw_zenoh_cpp 0.2.13) sent: its token, and the attachment it put,
    /// `03…00 dca5f02d39ace818 10 31b1bb10e2fda68e3b7018e216540748` — whose GID is the hash of
    /// that token.
    #[test]
    fn the_gid_and_the_attachment_match_a_jazzy_talkers_own_bytes() {
        let token = "@ros2_lv/87/78cf7f7f723020cd89f943acf3eb2710/0/11/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,";
        assert_eq!(hex(&gid(token)), "31b1bb10e2fda68e3b7018e216540748");
        let wire = "0300000000000000dca5f02d39ace8181031b1bb10e2fda68e3b7018e216540748";
        let bytes: Vec<u8> = (0..wire.len() / 2)
            .map(|i| u8::from_str_radix(&wire[2 * i..2 * i + 2], 16).unwrap())
            .collect();
        let a = Attachment::decode(&bytes).unwrap();
        assert_eq!(a.seq, 3);
        assert_eq!(a.stamp_ns, 1_794_873_813_091_001_820);
        assert_eq!(a.gid, gid(token));
        assert_eq!(hex(&a.encode()), wire);
        assert_eq!(
            Attachment::decode(&bytes[..32]),
            Err(AttachmentError::Short(32))
        );
        let mut bad = bytes.clone();
        bad[16] = 24;
        assert_eq!(
            Attachment::decode(&bad),
            Err(AttachmentError::GidLength(24))
        );
    }
}
