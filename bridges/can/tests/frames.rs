//! Every frame of the shipped DBC, encoded and decoded, against bytes written out by hand from
//! the DBC's bit layout. The checksums were computed by an independent bitwise CRC-8/SAE-J1850
//! (poly 0x1D, init 0xFF, xorout 0xFF; check("123456789") = 0x4B) over the two id bytes (low
//! first) and the data bytes before the checksum. (cantools 45.1, loading `forklift.dbc` in strict
//! mode, encodes the same signal values to the same bytes.)

use can_bridge::{
    ByteOrder, CanFrame, CanId, Database, DriveCommand, DriveStatusFrame, ForkAction, ForkCommand,
    ForkStatus, ForkliftCan, FrameError, Payload, Wheel, WheelFeedback, crc8,
};

fn can() -> ForkliftCan {
    ForkliftCan::shipped().unwrap_or_else(|e| panic!("{e}"))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn crc8_is_sae_j1850() {
    // The catalogue's check value: the CRC of ASCII "123456789" is 0x4B. The id bytes come first,
    // so give "12" as the id 0x3231 (low byte '1' = 0x31, high byte '2' = 0x32).
    assert_eq!(crc8(CanId::Standard(0x3231), *b"3456789"), 0x4B);
}

#[test]
fn the_shipped_dbc_parses_with_the_layout_it_documents() {
    let db = Database::shipped().unwrap_or_else(|e| panic!("{e}"));
    let cmd = db.message("DriveCommand").unwrap();
    assert_eq!((cmd.id, cmd.len), (CanId::Standard(0x100), 8));
    let left = db.signal(&cmd, "LeftWheelSpeedCmd").unwrap();
    assert_eq!(
        (left.start_bit, left.size, left.order, left.signed),
        (0, 16, ByteOrder::LittleEndian, true)
    );
    assert_eq!(
        (left.factor, left.offset, left.min, left.max),
        (0.0005, 0.0, -16.0, 16.0)
    );
    let wl = db.message("WheelFeedbackLeft").unwrap();
    let speed = db.signal(&wl, "WheelSpeed").unwrap();
    assert_eq!((speed.start_bit, speed.order), (7, ByteOrder::BigEndian));
    let st = db.message("DriveStatus").unwrap();
    let temp = db.signal(&st, "MotorTemperature").unwrap();
    assert_eq!((temp.factor, temp.offset, temp.signed), (0.5, 20.0, true));
    // The protection is documented in the file itself.
    let text = can_bridge::dbc::SHIPPED_DBC;
    assert!(text.contains("CRC-8/SAE-J1850") && text.contains("4-bit rolling counter"));
}

#[test]
fn drive_command_by_hand() {
    let can = can();
    let cmd = DriveCommand {
        left_radps: -0.5,
        right_radps: 1.234,
        enable: true,
    };
    let f = can.encode(&Payload::DriveCommand(cmd), 5);
    // id 256 (0x100), 8 bytes:
    //   LeftWheelSpeedCmd  0|16@1- ×0.0005: −0.5 → raw −1000 → 0x10000 − 1000 = 0xFC18 → LE: 18 FC
    //   RightWheelSpeedCmd 16|16@1- ×0.0005: 1.234 → raw 2468 = 0x09A4 → LE: A4 09
    //   DriveEnable        32|1@1+: 1 → byte 4 = 0x01
    //   byte 5 unused: 0x00
    //   Counter            48|4@1+: 5 → byte 6 = 0x05
    //   Checksum           56|8: CRC8(00 01 | 18 FC A4 09 01 00 05) = 0x3B
    assert_eq!(f.id(), CanId::Standard(0x100));
    assert_eq!(f.data(), [0x18, 0xFC, 0xA4, 0x09, 0x01, 0x00, 0x05, 0x3B]);
    let (p, ctr) = can.decode(&f).unwrap();
    assert_eq!(ctr, 5);
    let Payload::DriveCommand(d) = p else {
        panic!("{p:?}")
    };
    assert!(close(d.left_radps, -0.5, 1e-12) && close(d.right_radps, 1.234, 1e-12));
    assert!(d.enable);
    // And the hand-written bytes decode to the same.
    let by_hand = CanFrame::new(
        CanId::Standard(0x100),
        &[0x18, 0xFC, 0xA4, 0x09, 0x01, 0x00, 0x05, 0x3B],
    )
    .unwrap();
    assert_eq!(can.decode(&by_hand).unwrap(), (Payload::DriveCommand(d), 5));
}

#[test]
fn setpoints_beyond_the_dbc_range_saturate_at_its_bounds() {
    let can = can();
    let f = can.encode(
        &Payload::DriveCommand(DriveCommand {
            left_radps: 100.0,
            right_radps: f64::NAN,
            enable: false,
        }),
        0,
    );
    // [-16|16]: 100 → 16 → raw 32000 = 0x7D00 → 00 7D; NaN → raw 0.
    assert_eq!(&f.data()[..4], [0x00, 0x7D, 0x00, 0x00]);
}

#[test]
fn wheel_feedback_by_hand_big_endian_speed() {
    let can = can();
    let f = can.encode(
        &Payload::Wheel(
            Wheel::Left,
            WheelFeedback {
                speed_radps: -1.5,
                ticks: 0x1234_5678,
            },
        ),
        10,
    );
    // id 384 (0x180):
    //   WheelSpeed   7|16@0- ×0.001: −1.5 → raw −1500 → 0xFA24; Motorola from bit 7 (byte 0's
    //                MSB): byte 0 = 0xFA (high), byte 1 = 0x24 (low)
    //   EncoderTicks 16|32@1+: 0x12345678 → LE: 78 56 34 12
    //   Counter      48|4: 10 → 0x0A
    //   Checksum     CRC8(80 01 | FA 24 78 56 34 12 0A) = 0xF0
    assert_eq!(f.id(), CanId::Standard(0x180));
    assert_eq!(f.data(), [0xFA, 0x24, 0x78, 0x56, 0x34, 0x12, 0x0A, 0xF0]);
    let (p, ctr) = can.decode(&f).unwrap();
    assert_eq!(ctr, 10);
    let Payload::Wheel(Wheel::Left, w) = p else {
        panic!("{p:?}")
    };
    assert!(close(w.speed_radps, -1.5, 1e-12));
    assert_eq!(w.ticks, 0x1234_5678);

    let f = can.encode(
        &Payload::Wheel(
            Wheel::Right,
            WheelFeedback {
                speed_radps: 2.0,
                ticks: u32::MAX,
            },
        ),
        15,
    );
    // id 385 (0x181): 2.0 → raw 2000 = 0x07D0 → 07 D0 (Motorola); ticks FF FF FF FF;
    // counter 15 → 0x0F; CRC8(81 01 | 07 D0 FF FF FF FF 0F) = 0x61
    assert_eq!(f.id(), CanId::Standard(0x181));
    assert_eq!(f.data(), [0x07, 0xD0, 0xFF, 0xFF, 0xFF, 0xFF, 0x0F, 0x61]);
    let (p, _) = can.decode(&f).unwrap();
    assert_eq!(
        p,
        Payload::Wheel(
            Wheel::Right,
            WheelFeedback {
                speed_radps: 2.0,
                ticks: u32::MAX
            }
        )
    );
}

#[test]
fn drive_status_by_hand_twelve_bit_motorola_and_signed_offset() {
    let can = can();
    let st = DriveStatusFrame {
        drive_fault: false,
        estop: true,
        reset_request: false,
        heartbeat_lost: false,
        drive_enabled: false,
        fault_code: 0,
        battery_v: 47.5,
        soc_pct: 62.5,
        motor_temp_c: 12.5,
    };
    let f = can.encode(&Payload::Status(st), 3);
    // id 512 (0x200):
    //   DriveFault 0|1 = 0, EStop 1|1 = 1, HeartbeatLost 2|1 = 0, DriveEnabled 3|1 = 0
    //                → byte 0 = 0b0000_0010 = 0x02
    //   FaultCode  8|8 = 0 → byte 1 = 0x00
    //   BatteryVoltage 23|12@0+ ×0.02: 47.5 → raw 2375 = 0x947; Motorola from bit 23: byte 2 takes
    //                the top 8 bits (0x94), byte 3's high nibble the low 4 (0x7) → 94 70
    //   StateOfCharge 32|8 ×0.5: 62.5 → raw 125 = 0x7D
    //   MotorTemperature 40|8@1- ×0.5 +20: 12.5 → raw (12.5 − 20)/0.5 = −15 → 0xF1
    //   Counter 48|4: 3 → 0x03
    //   Checksum CRC8(00 02 | 02 00 94 70 7D F1 03) = 0xBF
    assert_eq!(f.id(), CanId::Standard(0x200));
    assert_eq!(f.data(), [0x02, 0x00, 0x94, 0x70, 0x7D, 0xF1, 0x03, 0xBF]);
    let (p, ctr) = can.decode(&f).unwrap();
    assert_eq!(ctr, 3);
    let Payload::Status(d) = p else {
        panic!("{p:?}")
    };
    assert!(d.estop && !d.drive_fault && !d.heartbeat_lost && !d.drive_enabled);
    assert!(close(d.battery_v, 47.5, 1e-9), "{}", d.battery_v);
    assert!(close(d.soc_pct, 62.5, 1e-12) && close(d.motor_temp_c, 12.5, 1e-12));
    // A fault: DriveFault and HeartbeatLost set, code 2; the temperature's most negative raw
    // value −128 reads −128 × 0.5 + 20 = −44 °C.
    let f = CanFrame::new(CanId::Standard(0x200), &{
        let mut d = [0x05, 0x02, 0x00, 0x00, 0x00, 0x80, 0x00, 0x00];
        d[7] = crc8(CanId::Standard(0x200), d[..7].iter().copied());
        d
    })
    .unwrap();
    let (Payload::Status(d), _) = can.decode(&f).unwrap() else {
        panic!()
    };
    assert!(d.drive_fault && d.heartbeat_lost && !d.estop);
    assert_eq!(d.fault_code, 2);
    assert!(close(d.motor_temp_c, -44.0, 1e-12));
    // The reset button: ResetRequest 4|1 = 1 → byte 0 = 0b0001_0000; nothing else set.
    let f = CanFrame::new(CanId::Standard(0x200), &{
        let mut d = [0x10, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00];
        d[7] = crc8(CanId::Standard(0x200), d[..7].iter().copied());
        d
    })
    .unwrap();
    let (Payload::Status(d), _) = can.decode(&f).unwrap() else {
        panic!()
    };
    assert!(d.reset_request && !d.estop && !d.drive_fault && !d.heartbeat_lost);
    let st = DriveStatusFrame {
        reset_request: true,
        ..DriveStatusFrame::default()
    };
    assert_eq!(can.encode(&Payload::Status(st), 0).data()[0], 0x10);
}

#[test]
fn fork_frames_by_hand() {
    let can = can();
    let f = can.encode(
        &Payload::ForkCommand(ForkCommand {
            action: ForkAction::Up,
            speed_mps: 0.2,
        }),
        7,
    );
    // id 272 (0x110), 4 bytes: ForkAction 0|2 = 1 → 0x01; ForkSpeed 8|8 ×0.001: 0.2 → 200 = 0xC8;
    // Counter 16|4: 7 → 0x07; Checksum 24|8: CRC8(10 01 | 01 C8 07) = 0xC6
    assert_eq!(f.id(), CanId::Standard(0x110));
    assert_eq!(f.data(), [0x01, 0xC8, 0x07, 0xC6]);
    let (p, _) = can.decode(&f).unwrap();
    let Payload::ForkCommand(c) = p else {
        panic!("{p:?}")
    };
    assert_eq!(c.action, ForkAction::Up);
    assert!(close(c.speed_mps, 0.2, 1e-12));

    let status = |loaded: bool| {
        Payload::ForkStatus(ForkStatus {
            height_m: 1.234,
            at_bottom: false,
            at_top: false,
            moving: true,
            loaded,
        })
    };
    let f = can.encode(&status(false), 9);
    // id 528 (0x210): ForkHeight 7|16@0+ ×0.001: 1.234 → 1234 = 0x04D2 → Motorola 04 D2;
    // byte 2: AtBottom bit 16 = 0, AtTop bit 17 = 0, Moving bit 18 = 1 (0x04), Counter 20|4 = 9
    // (0x90) → 0x94; Checksum CRC8(10 02 | 04 D2 94) = 0x4F
    assert_eq!(f.id(), CanId::Standard(0x210));
    assert_eq!(f.data(), [0x04, 0xD2, 0x94, 0x4F]);
    let (p, ctr) = can.decode(&f).unwrap();
    assert_eq!(ctr, 9);
    let Payload::ForkStatus(s) = p else {
        panic!("{p:?}")
    };
    assert!(close(s.height_m, 1.234, 1e-12) && s.moving && !s.at_top && !s.at_bottom);
    assert!(!s.loaded);
    // With a bin on the forks: Loaded is bit 19 (0x08 in byte 2) → 0x9C; CRC8(10 02 | 04 D2 9C)
    // = 0xA7.
    let f = can.encode(&status(true), 9);
    assert_eq!(f.data(), [0x04, 0xD2, 0x9C, 0xA7]);
    let (p, _) = can.decode(&f).unwrap();
    assert!(matches!(p, Payload::ForkStatus(s) if s.loaded), "{p:?}");
}

#[test]
fn a_bad_checksum_or_length_or_unknown_id_is_refused_before_any_signal_is_read() {
    let can = can();
    let good = [0x18, 0xFC, 0xA4, 0x09, 0x01, 0x00, 0x05, 0x3B];
    let mut bad = good;
    bad[1] ^= 0x01; // one flipped bit in the left setpoint
    let f = CanFrame::new(CanId::Standard(0x100), &bad).unwrap();
    assert_eq!(
        can.decode(&f),
        Err(FrameError::BadChecksum {
            message: "DriveCommand",
            expected: crc8(CanId::Standard(0x100), bad[..7].iter().copied()),
            got: 0x3B
        })
    );
    let short = CanFrame::new(CanId::Standard(0x100), &good[..7]).unwrap();
    assert_eq!(
        can.decode(&short),
        Err(FrameError::WrongLength {
            message: "DriveCommand",
            expected: 8,
            got: 7
        })
    );
    // The same bytes on another id fail the checksum too: the id is part of it.
    let moved = CanFrame::new(CanId::Standard(0x180), &good).unwrap();
    assert!(matches!(
        can.decode(&moved),
        Err(FrameError::BadChecksum { .. })
    ));
    let unknown = CanFrame::new(CanId::Standard(0x7FF), &good).unwrap();
    assert_eq!(can.decode(&unknown), Err(FrameError::UnknownId(0x7FF)));
}
