//! Every message type survives the wire codec unchanged; bad bytes are refused, not trusted.

use msgs::*;
use proptest::prelude::*;

fn header() -> impl Strategy<Value = Header> {
    (any::<u64>(), any::<u64>(), 0u32..4).prop_map(|(s, q, f)| {
        let frame = [Frame::Map, Frame::Odom, Frame::Base, Frame::Laser][f as usize];
        Header::new(s, q, frame)
    })
}

fn f64s() -> impl Strategy<Value = f64> {
    -1e6f64..1e6
}

fn point() -> impl Strategy<Value = Point2> {
    (f64s(), f64s()).prop_map(|(x, y)| Point2::new(x, y))
}

fn pose() -> impl Strategy<Value = Pose2> {
    (f64s(), f64s(), -4.0f64..4.0).prop_map(|(x, y, a)| Pose2::new(x, y, a))
}

fn text<const N: usize>() -> impl Strategy<Value = Text<N>> {
    "[a-z é→]{0,40}".prop_map(|s| Text::<N>::new(&s))
}

fn any_msg() -> impl Strategy<Value = Msg> {
    prop_oneof![
        (
            header(),
            any::<u64>(),
            f64s(),
            proptest::collection::vec(0u32..100_000, 0..=msgs::MAX_FLEET_PATH),
        )
            .prop_map(|(h, grant, limit, nodes)| {
                let mut o = msgs::zeroed_box::<msgs::FleetOrders>();
                o.header = h;
                o.grant = grant;
                o.limit_m = limit;
                o.pick_at = nodes.first().copied().unwrap_or(msgs::NO_TASK);
                o.drop_at = msgs::NO_TASK;
                let _ = o.nodes.extend_from_slice(&nodes);
                let _ = o.edges.extend_from_slice(&nodes[nodes.len().min(1)..]);
                Msg::from(o)
            }),
        (header(), any::<u64>(), f64s(), any::<bool>()).prop_map(|(h, grant, along, done)| {
            Msg::from(msgs::FleetProgress {
                header: h,
                grant,
                along_m: along,
                done: done.into(),
                tasks_done: 2,
            })
        }),
        (header(), f64s(), f64s(), any::<u64>()).prop_map(|(h, v, w, n)| {
            Msg::from(msgs::SafetyStatus {
                header: h,
                action: msgs::SafetyAction::Capped,
                reason: msgs::SafetyReason::WarningField,
                v_in_mps: v,
                omega_in_rps: w,
                v_out_mps: v * 0.5,
                omega_out_rps: w * 0.5,
                field_m: 1.25,
                stops: n,
                caps: n / 2,
            })
        }),
        (header(), 0u32..3, any::<u32>(), -1.0e3f64..1.0e3).prop_map(|(h, st, beams, x)| {
            Msg::from(msgs::LocalizationStatus {
                header: h,
                state: match st {
                    0 => msgs::LocalizationState::Initializing,
                    1 => msgs::LocalizationState::Tracking,
                    _ => msgs::LocalizationState::Lost,
                },
                beams,
                quality: x.abs() / 1.0e3,
                poor_for_s: x.abs(),
                var_x: x * x,
                var_y: x.abs(),
                cov_xy: x,
                var_yaw: x * x / 7.0,
            })
        }),
        (header(), any::<bool>(), any::<bool>()).prop_map(|(h, on, reset)| {
            Msg::from(msgs::EmergencyStop {
                header: h,
                engaged: on.into(),
                reset: reset.into(),
            })
        }),
        (header(), any::<bool>(), any::<bool>()).prop_map(|(h, up, bin)| Msg::from(msgs::Forks {
            header: h,
            lifted: up.into(),
            loaded: bin.into(),
        })),
        (header(), pose(), f64s(), f64s()).prop_map(|(h, p, v, w)| Msg::from(Odometry {
            header: h,
            pose: p,
            twist: Twist2 { v, omega: w }
        })),
        (
            header(),
            pose(),
            prop::collection::vec(0.0f32..30.0, 0..1100)
        )
            .prop_map(|(h, m, r)| {
                let mut s = zeroed_box::<LaserScan>();
                s.header = h;
                s.mount = m;
                s.angle_min = -2.35;
                s.angle_increment = 0.004363;
                s.range_min = 0.05;
                s.range_max = 20.0;
                s.ranges.extend_from_slice(&r).unwrap();
                Msg::from(s)
            }),
        (
            header(),
            point(),
            prop::collection::vec(point(), 0..300),
            prop::collection::vec(point(), 0..300)
        )
            .prop_map(|(h, s, a, b)| {
                let mut m = zeroed_box::<ObstaclePoints>();
                m.header = h;
                m.sensor = s;
                m.hits.extend_from_slice(&a).unwrap();
                m.free.extend_from_slice(&b).unwrap();
                Msg::from(m)
            }),
        (header(), point(), 1u32..120, 1u32..120, any::<u8>()).prop_map(|(h, o, w, ht, fill)| {
            let mut g = zeroed_box::<CostGrid>();
            g.header = h;
            g.origin = o;
            g.resolution_m = 0.05;
            g.width = w;
            g.height = ht;
            g.cells.resize((w * ht) as usize, fill).unwrap();
            g.cells[0] = cost::LETHAL;
            Msg::from(g)
        }),
        (
            header(),
            point(),
            0u32..5000,
            prop::collection::vec(point(), 0..500),
            prop::option::of(-3.0f64..3.0),
        )
            .prop_map(|(h, t, e, pts, turn)| {
                let mut p = zeroed_box::<Path>();
                p.header = h;
                p.target = t;
                p.expansions = e;
                p.turn_first = turn.is_some();
                p.turn_yaw_rad = turn.unwrap_or(0.0);
                p.status = PlanStatus::SubTarget;
                p.points.extend_from_slice(&pts).unwrap();
                Msg::from(p)
            }),
        (
            header(),
            prop::collection::vec(point(), 2..10),
            0.5f64..5.0,
            point(),
            any::<bool>()
        )
            .prop_map(|(h, c, w, g, l)| {
                Msg::from(Mission {
                    header: h,
                    id: 7,
                    corridor: Corridor {
                        centre: FixedVec::from_slice(&c).unwrap(),
                        width_m: w,
                    },
                    goal: g,
                    cruise_mps: 1.0,
                    direction: if l {
                        Direction::Reverse
                    } else {
                        Direction::Forward
                    },
                    loaded: l,
                    goal_tolerance_m: if l { 0.04 } else { 0.0 },
                })
            }),
        (header(), f64s(), f64s()).prop_map(|(h, v, w)| Msg::from(DriveCmd {
            header: h,
            v_mps: v,
            omega_rps: w,
            status: DriveStatus::SafetyStop
        })),
        (header(), text::<96>()).prop_map(|(h, c)| Msg::from(FsmState {
            header: h,
            state: NavState::Avoid,
            previous: NavState::Move,
            cause: c,
            mission_id: 3,
            rotate_rps: 0.25
        })),
        (header(), text::<32>(), any::<u64>(), text::<128>()).prop_map(|(h, n, k, e)| Msg::from(
            Health {
                header: h,
                node: n,
                msgs_in: k,
                msgs_out: k / 2,
                restarts: 1,
                last_error: e,
                pid: 4242,
                loop_p50_us: (k % 1000) as u32,
                loop_p99_us: (k % 5000) as u32,
                loop_samples: k / 3,
                rejected: k % 7,
                dropped: k % 11,
                stops: k / 5,
                caps: k / 13,
                malformed: k % 17,
                overflowed: k % 19,
            }
        )),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn every_message_round_trips(m in any_msg()) {
        let bytes = codec::encode(&m).unwrap();
        let back: Msg = codec::decode(&bytes).unwrap();
        prop_assert_eq!(&back, &m);
        // Only the used part is encoded: far less than the flat capacity of big messages.
        prop_assert!(bytes.len() <= m.kind().size_of() + 16);
    }

    #[test]
    fn a_truncated_payload_is_an_error_not_a_panic(m in any_msg(), cut in 1usize..64) {
        let bytes = codec::encode(&m).unwrap();
        let cut = cut.min(bytes.len());
        prop_assert!(codec::decode::<Msg>(&bytes[..bytes.len() - cut]).is_err());
    }
}

#[test]
fn every_kind_is_covered_by_a_name() {
    for k in MsgKind::ALL {
        assert_eq!(MsgKind::from_name(k.name()), Some(*k));
    }
    assert_eq!(MsgKind::ALL.len(), 15);
}

#[test]
fn trailing_bytes_and_overfull_payloads_are_refused() {
    let m = Msg::from(DriveCmd::default());
    let mut bytes = codec::encode(&m).unwrap();
    bytes.push(0);
    let e = codec::decode::<Msg>(&bytes).unwrap_err();
    assert!(e.reason.contains("1 trailing bytes"), "{e}");
    // A corridor of 65 points does not fit the fixed capacity of 64: refused on decode.
    let pts: Vec<(f64, f64)> = (0..65).map(|i| (i as f64, 0.0)).collect();
    let bytes = codec::encode(&pts).unwrap();
    assert!(codec::decode::<FixedVec<Point2, MAX_CORRIDOR_POINTS>>(&bytes).is_err());
    assert!(codec::decode::<FixedVec<Point2, 65>>(&bytes).is_ok());
}

#[test]
fn large_messages_are_flat_blocks() {
    // No pointer inside: the size is the full fixed capacity, so they can live in shared memory.
    assert!(std::mem::size_of::<CostGrid>() >= MAX_GRID_CELLS);
    assert!(std::mem::size_of::<LaserScan>() >= MAX_BEAMS * 4);
    let g = zeroed_box::<CostGrid>();
    assert_eq!(g.cells.len(), 0);
}

/// The largest messages, at full capacity, fit [`codec::MAX_MESSAGE_BYTES`] and come back whole.
#[test]
fn every_message_at_full_capacity_fits_the_payload_bound() {
    let mut grid = zeroed_box::<CostGrid>();
    grid.width = 400;
    grid.height = 400;
    for i in 0..MAX_GRID_CELLS {
        grid.cells.push((i % 251) as u8).unwrap();
    }
    let mut scan = zeroed_box::<LaserScan>();
    let mut points = zeroed_box::<ObstaclePoints>();
    let mut path = zeroed_box::<Path>();
    for i in 0..MAX_BEAMS {
        scan.ranges.push(i as f32 * 0.01).unwrap();
        points.hits.push(Point2::new(i as f64, 1.0)).unwrap();
        points.free.push(Point2::new(1.0, i as f64)).unwrap();
    }
    for i in 0..MAX_PATH_POINTS {
        path.points.push(Point2::new(0.1 * i as f64, -0.1)).unwrap();
    }
    let mut largest = 0;
    for m in [
        Msg::from(grid),
        Msg::from(scan),
        Msg::from(points),
        Msg::from(path),
    ] {
        let bytes = codec::encode(&m).unwrap();
        largest = largest.max(bytes.len());
        assert_eq!(codec::decode::<Msg>(&bytes).unwrap(), m);
    }
    // The grid: 160 000 cells and a little.
    assert!(
        largest > 160_000 && largest * 6 < codec::MAX_MESSAGE_BYTES,
        "{largest}"
    );
}

/// A payload that claims more items than the message holds is refused on the claim, before the
/// items are read (or room made for them): cut short after it, the error is the count, not the
/// missing bytes. And a payload beyond the bound is refused whole.
#[test]
fn a_claim_beyond_capacity_is_refused_before_anything_is_read() {
    #[derive(serde::Serialize)]
    struct PathShape {
        header: Header,
        status: PlanStatus,
        expansions: u32,
        target: Point2,
        turn_first: bool,
        turn_yaw_rad: f64,
        points: Vec<Point2>,
    }
    // `Msg`'s variants in order: the path is the fifth.
    #[derive(serde::Serialize)]
    #[allow(dead_code)] // only the fifth is made; the others hold its place
    enum Shape {
        A(()),
        B(()),
        C(()),
        D(()),
        Path(PathShape),
    }
    let claim = |n: usize| {
        codec::encode(&Shape::Path(PathShape {
            header: Header::default(),
            status: PlanStatus::Found,
            expansions: 1,
            target: Point2::new(1.0, 2.0),
            turn_first: false,
            turn_yaw_rad: 0.0,
            points: vec![Point2::new(0.5, 0.5); n],
        }))
        .unwrap()
    };
    // The shape is the message's: at capacity it decodes.
    assert!(codec::decode::<Msg>(&claim(MAX_PATH_POINTS)).is_ok());
    let bytes = claim(MAX_PATH_POINTS + 1);
    let e = codec::decode::<Msg>(&bytes[..80]).unwrap_err();
    assert!(e.reason.contains("at most 2048 items"), "{e}");
    let e = codec::decode::<Msg>(&vec![0u8; codec::MAX_MESSAGE_BYTES + 1]).unwrap_err();
    assert!(!e.reason.is_empty());
}

/// Flips, cuts and grows `bytes` as `edits` say: the fuzzing of every decoder of the project
/// starts from valid bytes so that it gets past the first checks.
fn mutate(
    mut bytes: Vec<u8>,
    edits: &[(prop::sample::Index, u8)],
    cut: prop::sample::Index,
) -> Vec<u8> {
    if !bytes.is_empty() {
        for (at, x) in edits {
            let i = at.index(bytes.len());
            bytes[i] ^= x | 1;
        }
    }
    bytes.truncate(cut.index(bytes.len() + 1));
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(msgs::codec::fuzz_cases(2000)))]

    /// Random bytes off the network: refused or decoded, never a panic.
    #[test]
    fn random_bytes_are_refused_or_decoded_never_a_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..2048)
    ) {
        if let Ok(m) = codec::decode::<Msg>(&bytes) {
            // What is decoded is a whole message again.
            prop_assert!(codec::encode(&m).is_ok());
        }
    }

    /// Every kind's bytes with bytes flipped, cut short or grown: refused or decoded, never a
    /// panic; what decodes re-encodes and decodes to itself.
    #[test]
    fn mutated_messages_of_every_kind_are_refused_or_decoded(
        m in any_msg(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in any::<prop::sample::Index>(),
        tail in prop::collection::vec(any::<u8>(), 0..12),
    ) {
        let mut bytes = mutate(codec::encode(&m).unwrap(), &edits, cut);
        bytes.extend_from_slice(&tail);
        if let Ok(back) = codec::decode::<Msg>(&bytes) {
            // (compared as bytes: a flipped bit may make a NaN, which equals nothing)
            let again = codec::encode(&back).unwrap();
            let third = codec::encode(&codec::decode::<Msg>(&again).unwrap()).unwrap();
            prop_assert_eq!(third, again);
        }
    }
}
