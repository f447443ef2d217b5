//! The bridge's CDR against a third-party encoder's bytes (rosbags, ROS 2 Jazzy's type store:
//! `tests/fixtures/rosbags_jazzy.hex`), each message made from the stack's own by the bridge's
//! conversions; and what a payload from the network that is not the message gets.

use msgs::{Frame, Header, Point2, Pose2, Twist2};
use ros2_bridge::cdr::{self, CdrError};
use ros2_bridge::convert::{self, Frames};

fn fixture(name: &str) -> Vec<u8> {
    let text = include_str!("fixtures/rosbags_jazzy.hex");
    let hex = text
        .lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' '))
        .unwrap_or_else(|| panic!("no fixture `{name}`"));
    (0..hex.len() / 2)
        .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
        .collect()
}

#[test]
fn a_scan_encodes_as_rosbags_encodes_it_and_decodes_back() {
    let mut s: Box<msgs::LaserScan> = msgs::zeroed_box();
    s.header = Header::new(12_500_000_000, 0, Frame::Laser);
    s.angle_min = -1.5;
    s.angle_increment = 1.5;
    s.range_min = 0.05;
    s.range_max = 20.0;
    s.ranges
        .extend_from_slice(&[1.0, f32::INFINITY, 2.5])
        .unwrap();
    let ros = convert::scan(&s, &Frames::default());
    assert_eq!(ros.angle_max, 1.5);
    let bytes = fixture("scan");
    assert_eq!(cdr::encode(&ros).unwrap(), bytes);
    assert_eq!(cdr::decode::<cdr::LaserScan>(&bytes).unwrap(), ros);
    // And back into the stack: the same beams, mounted and stamped as asked.
    let back = convert::from_ros_scan(&ros, Pose2::new(1.0, 0.0, 0.0), None, 7).unwrap();
    assert_eq!(back.header, Header::new(12_500_000_000, 7, Frame::Laser));
    assert_eq!(&back.ranges[..], &s.ranges[..]);
    assert_eq!(back.mount, Pose2::new(1.0, 0.0, 0.0));
}

#[test]
fn odometry_a_costmap_and_a_string_encode_as_rosbags_encodes_them() {
    let o = msgs::Odometry {
        header: Header::new(3_000_000_000, 0, Frame::Map),
        pose: Pose2::new(1.0, 2.0, 0.5),
        twist: Twist2 {
            v: 0.5,
            omega: -0.1,
        },
    };
    let ros = convert::odometry(&o, &Frames::default());
    let bytes = fixture("odom");
    assert_eq!(cdr::encode(&ros).unwrap(), bytes);
    assert_eq!(cdr::decode::<cdr::Odometry>(&bytes).unwrap(), ros);

    let mut g: Box<msgs::CostGrid> = msgs::zeroed_box();
    g.header = Header::new(1_000_000_005, 0, Frame::Map);
    g.origin = Point2::new(-1.0, -2.0);
    g.resolution_m = 0.05;
    g.width = 2;
    g.height = 1;
    g.cells
        .extend_from_slice(&[msgs::cost::FREE, msgs::cost::LETHAL])
        .unwrap();
    assert_eq!(
        cdr::encode(&convert::occupancy(&g, &Frames::default())).unwrap(),
        fixture("grid")
    );

    let hello = cdr::StringMsg {
        data: "hello".into(),
    };
    assert_eq!(cdr::encode(&hello).unwrap(), fixture("string"));
}

#[test]
fn a_payload_that_is_not_the_message_is_an_error_never_a_panic() {
    let bytes = fixture("scan");
    // Big endian, or no header at all.
    let mut be = bytes.clone();
    be[1] = 0;
    assert!(matches!(
        cdr::decode::<cdr::LaserScan>(&be),
        Err(CdrError::Header(_))
    ));
    assert!(matches!(
        cdr::decode::<cdr::LaserScan>(&bytes[..2]),
        Err(CdrError::Header(_))
    ));
    // Cut anywhere: an error.
    for n in 4..bytes.len() {
        assert!(
            cdr::decode::<cdr::LaserScan>(&bytes[..n]).is_err(),
            "cut at {n}"
        );
    }
    // A `ranges` length past the end (the count follows the header, 20 bytes, and seven floats:
    // byte 4 + 20 + 28 = 52 of the payload).
    let mut long = bytes.clone();
    long[52..56].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        cdr::decode::<cdr::LaserScan>(&long),
        Err(CdrError::Body(_))
    ));
    // A message with bytes to spare.
    let mut more = bytes.clone();
    more.extend_from_slice(&[0; 8]);
    assert_eq!(
        cdr::decode::<cdr::LaserScan>(&more),
        Err(CdrError::Trailing(8))
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(msgs::codec::fuzz_cases(2000)))]
    /// Any bytes at all as a scan: a value or an error, never a panic.
    #[test]
    fn random_payloads_never_panic(body in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..256)) {
        let mut p = cdr::CDR_LE.to_vec();
        p.extend_from_slice(&body);
        let _ = cdr::decode::<cdr::LaserScan>(&p);
        let _ = cdr::decode::<cdr::Odometry>(&p);
    }
}
