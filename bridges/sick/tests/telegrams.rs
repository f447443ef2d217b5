//! Telegrams written out by hand from SICK's `LMDscandata` listing, byte by byte, and what the
//! decoder and the parser make of them — whole, corrupted, cut, split and run together.

use msgs::{Frame as MsgFrame, Header, LaserScan, zeroed_box};
use sick::cola::{
    Command, DecodeCounts, Frame, FrameDecoder, FrameError, Framing, Login, ScanKind, Telegram,
};
use sick::convert::{ScanConfig, to_laser_scan};

/// A small `sSN LMDscandata` in CoLa-B: three DIST1 values and an 8-bit RSSI1 channel.
#[rustfmt::skip]
const SCAN: &[u8] = &[
    0x02, 0x02, 0x02, 0x02,             // CoLa-B start
    0x00, 0x00, 0x00, 0x77,             // payload length: 119
    // --- payload ---
    0x73, 0x53, 0x4E, 0x20,             // "sSN "
    0x4C, 0x4D, 0x44, 0x73, 0x63, 0x61, 0x6E, 0x64, 0x61, 0x74, 0x61, 0x20, // "LMDscandata "
    0x00, 0x01,                         // version 1
    0x00, 0x00,                         // device number 0
    0x01, 0x23, 0x45, 0x67,             // serial number 0x01234567
    0x00, 0x00,                         // device status: ok (two bytes)
    0x00, 0x2A,                         // telegram counter 42
    0x00, 0x2B,                         // scan counter 43
    0x00, 0x0F, 0x42, 0x40,             // time since start-up: 1 000 000 µs
    0x00, 0x0F, 0x4A, 0x10,             // time of transmission: 1 002 000 µs
    0x00, 0x00,                         // digital inputs
    0x00, 0x00,                         // digital outputs
    0x00, 0x00,                         // reserved (layer angle)
    0x00, 0x00, 0x09, 0xC4,             // scan frequency 2500 × 1/100 Hz = 25 Hz
    0x00, 0x00, 0x00, 0x1B,             // measurement frequency 27 × 100 Hz
    0x00, 0x00,                         // encoders: none
    0x00, 0x01,                         // 16-bit channels: one
    0x44, 0x49, 0x53, 0x54, 0x31,       //   "DIST1"
    0x3F, 0x80, 0x00, 0x00,             //   scale factor 1.0 (IEEE 754)
    0x00, 0x00, 0x00, 0x00,             //   scale offset 0.0
    0xFF, 0xF9, 0x22, 0x30,             //   start angle −450 000 × 1/10 000° = −45°
    0x13, 0x88,                         //   angular step 5000 × 1/10 000° = 0.5°
    0x00, 0x03,                         //   three values:
    0x03, 0xE8,                         //     1000 mm
    0x00, 0x00,                         //     0: no return
    0x07, 0xD0,                         //     2000 mm
    0x00, 0x01,                         // 8-bit channels: one
    0x52, 0x53, 0x53, 0x49, 0x31,       //   "RSSI1"
    0x3F, 0x80, 0x00, 0x00,             //   scale factor 1.0
    0x00, 0x00, 0x00, 0x00,             //   scale offset 0.0
    0xFF, 0xF9, 0x22, 0x30,             //   start angle −45°
    0x13, 0x88,                         //   angular step 0.5°
    0x00, 0x03,                         //   three values:
    0xC8, 0x00, 0x64,                   //     200, 0, 100
    0x00, 0x00,                         // position: none
    0x00, 0x00,                         // device name: none
    0x00, 0x00,                         // comment: none
    0x00, 0x00,                         // time: none
    0x00, 0x00,                         // event info: none
    // --- end of payload ---
    0x2B,                               // XOR of the 119 payload bytes
];

/// The same scan in CoLa-A: one hexadecimal token per field, without leading zeros.
const SCAN_ASCII: &[u8] = b"\x02sSN LMDscandata 1 0 1234567 0 0 2A 2B F4240 F4A10 0 0 0 0 0 \
9C4 1B 0 1 DIST1 3F800000 0 FFF92230 1388 3 3E8 0 7D0 1 RSSI1 3F800000 0 FFF92230 1388 \
3 C8 0 64 0 0 0 0 0\x03";

fn binary() -> FrameDecoder {
    FrameDecoder::only(Framing::Binary, 4096)
}

fn frames(d: &mut FrameDecoder) -> Vec<Result<Frame, FrameError>> {
    std::iter::from_fn(|| d.next_frame()).collect()
}

fn the_scan(frame: &Frame) -> Box<sick::cola::ScanData> {
    match Telegram::parse(frame) {
        Ok(Telegram::Scan(s)) => s,
        other => panic!("not a scan: {other:?}"),
    }
}

fn assert_is_the_hand_scan(s: &sick::cola::ScanData) {
    assert_eq!(s.kind, ScanKind::Event);
    assert_eq!((s.version, s.device_number), (1, 0));
    assert_eq!(s.serial_number, 0x0123_4567);
    assert_eq!(s.device_status, [0, 0]);
    assert_eq!((s.telegram_counter, s.scan_counter), (42, 43));
    assert_eq!(s.time_since_startup_us, 1_000_000);
    assert_eq!(s.time_of_transmission_us, 1_002_000);
    assert_eq!((s.inputs, s.outputs, s.reserved), ([0, 0], [0, 0], 0));
    assert_eq!(s.scan_frequency, 2500);
    assert_eq!(s.measurement_frequency, 27);
    assert!(s.encoders.is_empty());
    assert_eq!(s.channels16.len(), 1);
    let d = &s.channels16[0];
    assert_eq!(d.name_str(), "DIST1");
    assert_eq!((d.scale_factor, d.scale_offset), (1.0, 0.0));
    assert_eq!((d.start_angle, d.angular_step), (-450_000, 5000));
    assert_eq!(d.values, vec![1000, 0, 2000]);
    assert_eq!(s.channels8.len(), 1);
    let r = &s.channels8[0];
    assert_eq!(r.name_str(), "RSSI1");
    assert_eq!((r.start_angle, r.angular_step), (-450_000, 5000));
    assert_eq!(r.values, vec![200, 0, 100]);
    assert_eq!(s.position, None);
    assert_eq!(
        (s.device_name.as_deref(), s.comment.as_deref()),
        (None, None)
    );
    assert_eq!((s.time, s.event), (None, None));
}

#[test]
fn the_hand_written_scan_parses_field_by_field() {
    let mut d = binary();
    d.push(SCAN);
    let got = frames(&mut d);
    assert_eq!(got.len(), 1);
    let frame = got[0].as_ref().unwrap();
    assert_eq!(frame.framing, Framing::Binary);
    assert_eq!(frame.payload.len(), 119);
    assert_is_the_hand_scan(&the_scan(frame));
    assert_eq!(
        d.counts(),
        DecodeCounts {
            frames: 1,
            ..Default::default()
        }
    );
    assert_eq!(d.buffered(), 0);
}

#[test]
fn the_encoder_writes_the_hand_written_bytes() {
    let mut d = binary();
    d.push(SCAN);
    let s = the_scan(&d.next_frame().unwrap().unwrap());
    assert_eq!(s.encode(Framing::Binary), SCAN);
    assert_eq!(s.encode(Framing::Ascii), SCAN_ASCII);
}

#[test]
fn the_ascii_scan_parses_to_the_same_fields() {
    let mut d = FrameDecoder::only(Framing::Ascii, 4096);
    d.push(SCAN_ASCII);
    let f = d.next_frame().unwrap().unwrap();
    assert_eq!(f.framing, Framing::Ascii);
    assert_is_the_hand_scan(&the_scan(&f));
    // Signed decimal is read too: "-450000" for FFF92230, "+3" for 3; and leading zeros.
    let text = String::from_utf8(SCAN_ASCII.to_vec())
        .unwrap()
        .replacen("3F800000 0 FFF92230", "3F800000 00000000 -450000", 1)
        .replacen(" 1388 3 ", " 1388 +3 ", 1);
    let mut d = FrameDecoder::default();
    d.push(text.as_bytes());
    assert_is_the_hand_scan(&the_scan(&d.next_frame().unwrap().unwrap()));
}

#[test]
fn the_hand_written_scan_as_a_message() {
    let mut d = binary();
    d.push(SCAN);
    let s = the_scan(&d.next_frame().unwrap().unwrap());
    let mut m: Box<LaserScan> = zeroed_box();
    let cfg = ScanConfig {
        mount: msgs::Pose2::new(0.4, 0.0, 0.0),
        ..ScanConfig::default()
    };
    to_laser_scan(&s, &cfg, Header::new(7, 3, MsgFrame::Laser), &mut m).unwrap();
    // −45° in the scanner's angles is −135° from ahead; 0.5° apart.
    assert!((f64::from(m.angle_min) + 135f64.to_radians()).abs() < 1e-6);
    assert!((f64::from(m.angle_increment) - 0.5f64.to_radians()).abs() < 1e-7);
    assert_eq!(&m.ranges[..], &[1.0, f32::INFINITY, 2.0]);
    assert_eq!(m.mount, cfg.mount);
    assert_eq!(m.header, Header::new(7, 3, MsgFrame::Laser));
    assert_eq!((m.range_min, m.range_max), (0.05, 20.0));
}

#[test]
fn a_checksum_error_drops_the_frame_and_counts_it() {
    let mut bad = SCAN.to_vec();
    *bad.last_mut().unwrap() = 0x2C;
    let mut d = binary();
    d.push(&bad);
    assert_eq!(
        frames(&mut d),
        vec![Err(FrameError::Checksum {
            computed: 0x2B,
            sent: 0x2C
        })]
    );
    assert_eq!(d.counts().checksum, 1);
    assert_eq!(d.counts().frames, 0);
    // A flipped payload byte: the same.
    let mut bad = SCAN.to_vec();
    bad[60] ^= 0x10;
    let mut d = binary();
    d.push(&bad);
    assert!(matches!(
        frames(&mut d)[..],
        [Err(FrameError::Checksum { .. })]
    ));
}

#[test]
fn a_wrong_length_is_dropped_and_the_next_telegram_still_comes_through() {
    // One byte short: the checksum is taken on the last payload byte (0x00) and fails.
    let mut bad = SCAN.to_vec();
    bad[7] = 0x76;
    let mut d = binary();
    d.push(&bad);
    d.push(SCAN);
    let got = frames(&mut d);
    assert_eq!(
        got[0],
        Err(FrameError::Checksum {
            computed: 0x2B,
            sent: 0x00
        })
    );
    assert_eq!(got.len(), 2, "{got:?}");
    assert_is_the_hand_scan(&the_scan(got[1].as_ref().unwrap()));
    assert_eq!(d.counts().checksum, 1);
    assert_eq!(d.counts().frames, 1);

    // An absurd length is refused at once, from the 8 header bytes alone: nothing waits for
    // (or allocates) 4 GB.
    let mut d = binary();
    d.push(&[2, 2, 2, 2, 0xFF, 0xFF, 0xFF, 0xFF]);
    assert_eq!(
        d.next_frame(),
        Some(Err(FrameError::Length {
            length: u32::MAX,
            max: 4096
        }))
    );
    assert_eq!(d.counts().length, 1);
    // Zero is no telegram either.
    let mut d = binary();
    d.push(&[2, 2, 2, 2, 0, 0, 0, 0, 0]);
    assert!(matches!(
        d.next_frame(),
        Some(Err(FrameError::Length { length: 0, .. }))
    ));
}

#[test]
fn a_truncated_telegram_is_dropped_and_the_next_one_is_found() {
    let mut d = binary();
    d.push(&SCAN[..60]);
    assert_eq!(d.next_frame(), None, "waits for the rest");
    d.push(SCAN);
    let got = frames(&mut d);
    // The cut one claimed 128 bytes, took the next one's first 68, failed its checksum; the
    // next one is found inside.
    assert!(
        matches!(got[0], Err(FrameError::Checksum { .. })),
        "{got:?}"
    );
    assert_eq!(got.len(), 2);
    assert_is_the_hand_scan(&the_scan(got[1].as_ref().unwrap()));
    assert_eq!(d.counts().dropped(), 1);
    assert_eq!(
        d.counts().junk_bytes,
        60,
        "the cut telegram's bytes skipped"
    );

    // A telegram whose payload is complete in framing but cut in its fields is a parse error.
    let payload = &SCAN[8..8 + 100];
    let frame = Frame {
        framing: Framing::Binary,
        payload: payload.to_vec(),
    };
    let e = Telegram::parse(&frame).unwrap_err();
    assert!(e.to_string().contains("needs"), "{e}");
}

#[test]
fn junk_before_the_start_is_skipped_and_counted() {
    let junk = b"\x00\xFFhello\x02\x02\x03 world";
    let mut d = binary();
    d.push(junk);
    d.push(SCAN);
    let got = frames(&mut d);
    assert_eq!(got.len(), 1);
    assert_is_the_hand_scan(&the_scan(got[0].as_ref().unwrap()));
    assert_eq!(d.counts().junk_bytes, junk.len() as u64);
    assert_eq!(d.counts().dropped(), 0);
}

#[test]
fn two_telegrams_in_one_read() {
    let stream = Command::Stream(true).encode(Framing::Binary);
    let mut d = binary();
    d.push(&[SCAN, &stream].concat());
    let got = frames(&mut d);
    assert_eq!(got.len(), 2);
    assert_is_the_hand_scan(&the_scan(got[0].as_ref().unwrap()));
    assert_eq!(
        Telegram::parse(got[1].as_ref().unwrap()),
        Ok(Telegram::Request(Command::Stream(true)))
    );
    // The listing's own example of that request: 17 bytes, checksum 0x33.
    assert_eq!(
        stream,
        [
            2, 2, 2, 2, 0, 0, 0, 0x11, 0x73, 0x45, 0x4E, 0x20, 0x4C, 0x4D, 0x44, 0x73, 0x63, 0x61,
            0x6E, 0x64, 0x61, 0x74, 0x61, 0x20, 0x01, 0x33
        ]
    );
}

#[test]
fn a_telegram_split_across_reads_at_every_byte() {
    for cut in 1..SCAN.len() {
        let mut d = binary();
        d.push(&SCAN[..cut]);
        assert_eq!(d.next_frame(), None, "cut at {cut}");
        d.push(&SCAN[cut..]);
        let got = frames(&mut d);
        assert_eq!(got.len(), 1, "cut at {cut}");
        assert_is_the_hand_scan(&the_scan(got[0].as_ref().unwrap()));
        assert_eq!(d.counts().junk_bytes, 0);
    }
    // One byte at a time.
    let mut d = binary();
    let mut n = 0;
    for b in SCAN.iter().chain(SCAN) {
        d.push(std::slice::from_ref(b));
        while let Some(f) = d.next_frame() {
            assert_is_the_hand_scan(&the_scan(&f.unwrap()));
            n += 1;
        }
    }
    assert_eq!(n, 2);
}

#[test]
fn the_login_telegram() {
    // sMN SetAccessMode, level 3, hash F4724744: 18 name bytes + 1 level + 4 hash = 23 = 0x17.
    let t = Command::Login(Login {
        level: 3,
        hash: 0xF472_4744,
    })
    .encode(Framing::Binary);
    let mut want = vec![2, 2, 2, 2, 0, 0, 0, 0x17];
    want.extend_from_slice(b"sMN SetAccessMode ");
    want.extend_from_slice(&[0x03, 0xF4, 0x72, 0x47, 0x44]);
    let x = want[8..].iter().fold(0u8, |a, b| a ^ b);
    want.push(x);
    assert_eq!(t, want);
    assert_eq!(
        Command::Poll.encode(Framing::Ascii),
        b"\x02sRN LMDscandata\x03"
    );
}

#[test]
fn scan_fields_that_lie_are_refused_where_they_lie() {
    // The DIST1 count says 0xFFFF values: refused before 128 KB are read or allocated.
    let mut p = SCAN[8..8 + 119].to_vec();
    // The count is at payload offset 16 + 36 + 2 + 2 + 19 = 75.
    assert_eq!(&p[75..77], &[0x00, 0x03]);
    p[75] = 0xFF;
    p[76] = 0xFF;
    let e = Telegram::parse(&Frame {
        framing: Framing::Binary,
        payload: p,
    })
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "at 77: channel values needs 131070 more bytes (or tokens), 42 left"
    );
    // A flag that is neither 0 nor 1.
    let mut p = SCAN[8..8 + 119].to_vec();
    p[110] = 0x02; // the position flag (payload bytes 109–110), low byte
    let e = Telegram::parse(&Frame {
        framing: Framing::Binary,
        payload: p,
    })
    .unwrap_err();
    assert!(e.to_string().contains("position flag: flag 2"), "{e}");
    // A byte after the event flag.
    let mut p = SCAN[8..8 + 119].to_vec();
    p.push(0);
    let e = Telegram::parse(&Frame {
        framing: Framing::Binary,
        payload: p,
    })
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "at 119: 1 bytes (or tokens) after the last field"
    );
}
