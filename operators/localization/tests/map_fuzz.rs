//! A map is the user's file: a PGM and a map YAML with bytes changed or cut short are read or
//! refused at a place — never a panic, and nothing allocated beyond what the header's size says
//! and the data holds.

use config::Source;
use localization::map::{pgm, yaml};
use proptest::prelude::*;

const YAML: &str = "image: site.pgm\nmode: trinary\nresolution: 0.05\norigin: [-1.0, -2.5, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

proptest! {
    #![proptest_config(ProptestConfig::with_cases(msgs::codec::fuzz_cases(2000)))]

    /// A valid small P5 or P2 with bytes flipped or cut, or random bytes: an image whose
    /// pixels are as many as its header says, or an error naming the file.
    #[test]
    fn a_mangled_pgm_is_refused_or_read(
        ascii in any::<bool>(),
        w in 1u32..12,
        h in 1u32..12,
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..4),
        cut in any::<prop::sample::Index>(),
        random in prop::collection::vec(any::<u8>(), 0..64),
        use_random in any::<bool>(),
    ) {
        let pixels: Vec<u8> = (0..w * h).map(|i| (i * 37 % 256) as u8).collect();
        let mut bytes = if use_random {
            random
        } else if ascii {
            let body: Vec<String> = pixels.iter().map(u8::to_string).collect();
            format!("P2\n{w} {h}\n255\n{}\n", body.join(" ")).into_bytes()
        } else {
            pgm::encode_p5(w, h, &pixels)
        };
        if !bytes.is_empty() {
            for (at, x) in &edits {
                let i = at.index(bytes.len());
                bytes[i] ^= x | 1;
            }
        }
        bytes.truncate(cut.index(bytes.len() + 1).max(bytes.len() * 3 / 4));
        match pgm::parse("site.pgm", &bytes) {
            Ok(img) => prop_assert_eq!(img.pixels.len() as u64, u64::from(img.width) * u64::from(img.height)),
            Err(d) => prop_assert_eq!(d.file.as_str(), "site.pgm"),
        }
    }

    /// The map YAML with characters changed or cut: read or refused at a place in it.
    #[test]
    fn a_mangled_map_yaml_is_refused_with_a_place_or_read(
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<char>()), 1..4),
        cut in any::<prop::sample::Index>(),
    ) {
        let mut chars: Vec<char> = YAML.chars().collect();
        for (at, c) in &edits {
            let i = at.index(chars.len());
            chars[i] = *c;
        }
        chars.truncate(cut.index(chars.len() + 1).max(chars.len() / 2));
        let text: String = chars.into_iter().collect();
        match yaml::parse_yaml(&Source::new("site.yaml", text)) {
            Ok(m) => prop_assert!(m.resolution_m > 0.0, "{m:?}"),
            Err(d) => {
                for e in &d.0 {
                    prop_assert_eq!(e.file.as_str(), "site.yaml");
                    prop_assert!(e.line >= 1, "{e:?}");
                }
            }
        }
    }
}
