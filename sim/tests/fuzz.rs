//! A scenario file is the user's: every shipped one with characters changed, or cut short, is
//! read or refused at a place in it — never a panic.

use config::Source;
use proptest::prelude::*;
use sim::Scenario;

fn shipped() -> Vec<(String, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut v = Vec::new();
    // (the routes name a road map of their own, with its own errors)
    for sub in ["", "safety"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap().flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "yml") {
                v.push((
                    p.display().to_string(),
                    std::fs::read_to_string(&p).unwrap(),
                ));
            }
        }
    }
    v.sort();
    v
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(msgs::codec::fuzz_cases(600)))]

    #[test]
    fn a_mangled_scenario_is_refused_with_a_place_or_read(
        which in any::<prop::sample::Index>(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<char>()), 1..4),
        cut in any::<prop::sample::Index>(),
    ) {
        let files = shipped();
        let (name, text) = &files[which.index(files.len())];
        let mut chars: Vec<char> = text.chars().collect();
        for (at, c) in &edits {
            let i = at.index(chars.len());
            chars[i] = *c;
        }
        chars.truncate(cut.index(chars.len() + 1).max(chars.len() / 2));
        let text: String = chars.into_iter().collect();
        if let Err(d) = Scenario::from_source(Source::new(name.clone(), text)) {
            prop_assert!(!d.0.is_empty());
            for e in &d.0 {
                prop_assert_eq!(&e.file, name);
                prop_assert!(!e.message.is_empty());
            }
        }
    }
}
