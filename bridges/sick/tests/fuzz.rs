//! Random bytes and mutated telegrams through the decoder and the parser: no panic, every bad
//! frame counted, the decoder's buffer bounded, and no allocation far beyond the payload's size
//! (a counting allocator watches the parse).

use proptest::prelude::*;
use sick::cola::{Frame, FrameDecoder, Framing, ScanData, Telegram};
use sick::convert::{DeviceInfo, from_laser_scan};

#[global_allocator]
static ALLOC: msgs::alloc_watch::Counting = msgs::alloc_watch::Counting;

/// A valid scan telegram of `beams` beams with an RSSI channel.
fn valid(beams: usize, framing: Framing) -> Vec<u8> {
    let mut scan: Box<msgs::LaserScan> = msgs::zeroed_box();
    scan.angle_min = -2.35;
    scan.angle_increment = 0.0087;
    for i in 0..beams {
        let _ = scan.ranges.push(0.5 + i as f32 * 0.01);
    }
    match from_laser_scan(&scan, &DeviceInfo::default()) {
        Ok(d) => d.encode(framing),
        Err(e) => panic!("{e}"),
    }
}

/// Parses `frame`, returning the largest allocation it made.
fn parse_measured(frame: &Frame) -> (Result<Telegram, sick::cola::ParseError>, usize) {
    msgs::alloc_watch::largest_allocation(|| Telegram::parse(frame))
}

fn bound(payload: usize) -> usize {
    // A CoLa-A token index is 16 bytes per token of at least 2 bytes; everything else is at
    // most about 2.5 × the payload.
    8 * payload + 4096
}

const MAX: usize = 4096;

fn run(framing: Option<Framing>, chunks: &[Vec<u8>]) {
    let mut d = match framing {
        Some(f) => FrameDecoder::only(f, MAX),
        None => FrameDecoder::new(MAX),
    };
    let (mut ok, mut bad) = (0u64, 0u64);
    let mut largest_chunk = 0;
    for c in chunks {
        largest_chunk = largest_chunk.max(c.len());
        d.push(c);
        while let Some(f) = d.next_frame() {
            match f {
                Ok(frame) => {
                    ok += 1;
                    assert!(frame.payload.len() <= MAX);
                    let (_, largest) = parse_measured(&frame);
                    assert!(
                        largest <= bound(frame.payload.len()),
                        "{largest} bytes allocated for a {}-byte payload",
                        frame.payload.len()
                    );
                }
                Err(_) => bad += 1,
            }
        }
        assert!(
            d.buffered() <= MAX + 9 + largest_chunk,
            "{} bytes held",
            d.buffered()
        );
    }
    let c = d.counts();
    assert_eq!(c.frames, ok);
    assert_eq!(c.dropped(), bad, "every dropped frame counted: {c:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(msgs::codec::fuzz_cases(256)))]

    #[test]
    fn random_bytes_never_panic_and_stay_bounded(
        chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..600), 0..12),
        which in 0usize..3,
    ) {
        let f = [None, Some(Framing::Binary), Some(Framing::Ascii)][which];
        run(f, &chunks);
        // The same bytes after a CoLa-B start and a plausible length.
        let mut framed = vec![2, 2, 2, 2, 0, 0, 1, 0];
        framed.extend(chunks.concat());
        run(f, &[framed]);
    }

    #[test]
    fn mutated_telegrams_never_panic_and_every_bad_frame_is_counted(
        beams in 1usize..60,
        ascii in any::<bool>(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        cut in any::<prop::sample::Index>(),
        splits in prop::collection::vec(any::<prop::sample::Index>(), 0..4),
    ) {
        let framing = if ascii { Framing::Ascii } else { Framing::Binary };
        let good = valid(beams, framing);
        let mut t = good.clone();
        for (i, b) in &flips {
            let i = i.index(t.len());
            t[i] = *b;
        }
        // Mutated, maybe cut, then a good one: split at random places.
        t.truncate(1 + cut.index(t.len()));
        let stream = [t, good.clone()].concat();
        let mut at: Vec<usize> = splits.iter().map(|s| s.index(stream.len())).collect();
        at.sort_unstable();
        let mut chunks = Vec::new();
        let mut prev = 0;
        for a in at.into_iter().chain([stream.len()]) {
            chunks.push(stream[prev..a].to_vec());
            prev = a;
        }
        run(Some(framing), &chunks);
        run(None, &chunks);
    }

    #[test]
    fn reframed_mutations_of_a_scan_parse_or_fail_without_panic_or_big_allocations(
        beams in 1usize..40,
        ascii in any::<bool>(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
    ) {
        // The framing stays sound (checksum recomputed), so the parser itself meets the lies:
        // counts of 0xFFFF channels or values, flags of 2, cut fields.
        let framing = if ascii { Framing::Ascii } else { Framing::Binary };
        let good = valid(beams, framing);
        let mut payload = match framing {
            Framing::Binary => good[8..good.len() - 1].to_vec(),
            Framing::Ascii => good[1..good.len() - 1].to_vec(),
        };
        for (i, b) in &flips {
            // Past the command name, so that it stays a scan telegram.
            let i = 16 + i.index(payload.len() - 16);
            payload[i] = if ascii { b"0123456789ABCDEF +-"[*b as usize % 19] } else { *b };
        }
        let frame = Frame { framing, payload };
        let (r, largest) = parse_measured(&frame);
        prop_assert!(largest <= bound(frame.payload.len()), "{largest}");
        if let Ok(Telegram::Scan(s)) = r {
            // What parses encodes back to what was parsed.
            let again = Frame { framing, payload: s.payload(framing) };
            let Ok(Telegram::Scan(s2)) = Telegram::parse(&again) else {
                return Err(TestCaseError::fail("a parsed scan did not parse again"));
            };
            prop_assert_eq!(scan_bits(&s), scan_bits(&s2));
        }
    }
}

/// A scan's fields as text (a NaN scale factor prints as `NaN` on both sides).
fn scan_bits(s: &ScanData) -> String {
    format!("{s:?}")
}

#[test]
fn the_counting_allocator_sees_a_scans_values() {
    // The negative control of the bound: parsing 1000 beams allocates their 2000 bytes at once.
    let t = valid(1000, Framing::Binary);
    let frame = Frame {
        framing: Framing::Binary,
        payload: t[8..t.len() - 1].to_vec(),
    };
    let (r, largest) = parse_measured(&frame);
    assert!(matches!(r, Ok(Telegram::Scan(_))));
    assert!(largest >= 2000, "{largest}");
}
