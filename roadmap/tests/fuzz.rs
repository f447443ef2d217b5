//! A road map is the user's file: the shipped one with characters changed, or cut short, is
//! read and checked or refused at a place in it — never a panic.

use config::Source;
use proptest::prelude::*;
use roadmap::RoadMap;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(msgs::codec::fuzz_cases(400)))]

    #[test]
    fn a_mangled_road_map_is_refused_with_a_place_or_read(
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<char>()), 1..4),
        cut in any::<prop::sample::Index>(),
    ) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../maps/factory.geojson");
        let text = std::fs::read_to_string(path).unwrap();
        let mut chars: Vec<char> = text.chars().collect();
        for (at, c) in &edits {
            let i = at.index(chars.len());
            chars[i] = *c;
        }
        chars.truncate(cut.index(chars.len() + 1).max(chars.len() * 3 / 4));
        let text: String = chars.into_iter().collect();
        if let Err(d) = RoadMap::from_source(&Source::new("factory.geojson", text)) {
            prop_assert!(!d.0.is_empty());
            for e in &d.0 {
                prop_assert_eq!(e.file.as_str(), "factory.geojson");
                prop_assert!(!e.message.is_empty());
            }
        }
    }
}
