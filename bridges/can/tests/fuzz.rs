//! What comes off the bus and out of a user's DBC file is not trusted: random frames on every
//! id the protocol knows, and the shipped DBC with bytes flipped or cut, are refused or read —
//! never a panic.

use can_bridge::dbc::SHIPPED_DBC;
use can_bridge::{CanFrame, Database, ForkliftCan, MessageKind};
use proptest::prelude::*;

fn can() -> ForkliftCan {
    ForkliftCan::shipped().unwrap_or_else(|e| panic!("{e}"))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(msgs::codec::fuzz_cases(3000)))]

    /// A frame of any length and content on each of the protocol's ids (and on none of them):
    /// decoded with its counter, or refused with a reason.
    #[test]
    fn random_frames_are_refused_or_decoded(
        which in 0usize..=MessageKind::ALL.len(),
        data in prop::collection::vec(any::<u8>(), 0..=8),
    ) {
        let can = can();
        let id = match MessageKind::ALL.get(which) {
            Some(&k) => can.message(k).id,
            None => can_bridge::CanId::Standard(0x7FF),
        };
        let frame = CanFrame::new(id, &data).unwrap();
        match can.decode(&frame) {
            Ok((payload, counter)) => {
                prop_assert_eq!(payload.kind(), MessageKind::ALL[which]);
                prop_assert!(counter < 16);
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    /// The shipped DBC with bytes flipped, or cut short: parsed and checked, or refused at a
    /// place in the file — never a panic.
    #[test]
    fn a_mangled_dbc_is_refused_with_a_place_or_read(
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
        cut in any::<prop::sample::Index>(),
    ) {
        let mut bytes = SHIPPED_DBC.as_bytes().to_vec();
        for (at, x) in &edits {
            let i = at.index(bytes.len());
            // printable ASCII, so that the parser, not UTF-8, meets the damage
            bytes[i] = b' ' + (x % 95);
        }
        bytes.truncate(cut.index(bytes.len() + 1).max(bytes.len() / 2));
        let text = String::from_utf8(bytes).unwrap();
        match Database::parse("mangled.dbc", &text) {
            Ok(db) => {
                if let Err(errs) = ForkliftCan::new(&db) {
                    prop_assert!(errs.0.iter().all(|d| d.file == "mangled.dbc"));
                }
            }
            Err(d) => {
                prop_assert_eq!(d.file.as_str(), "mangled.dbc");
                prop_assert!(d.line >= 1, "{d:?}");
            }
        }
    }
}
