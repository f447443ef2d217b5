//! The `LMDscandata` telegram (`sSN` when streamed, `sRA` when polled): every field of SICK's
//! listing for the LMS1xx / LMS5xx / TiM5xx / TiM7xx, parsed and encoded in either framing.
//!
//! Layout after `sSN LMDscandata ` (CoLa-B widths; CoLa-A writes one token per field, and one
//! token per byte of the two-byte status fields):
//!
//! | field | CoLa-B |
//! |---|---|
//! | version, device number | u16, u16 |
//! | serial number | u32 |
//! | device status | 2 × u8 |
//! | telegram counter, scan counter | u16, u16 |
//! | time since start-up, time of transmission, µs | u32, u32 |
//! | digital inputs, digital outputs | 2 × u8, 2 × u8 |
//! | reserved (layer angle on multi-layer devices) | u16 |
//! | scan frequency, 1/100 Hz; measurement frequency, 100 Hz | u32, u32 |
//! | encoders: count, then each position u32 and speed i16 | u16, n × 6 |
//! | 16-bit channels: count, then each [`Channel`] with u16 values | u16, … |
//! | 8-bit channels: count, then each [`Channel`] with u8 values | u16, … |
//! | position: flag, then x, y, z, rotation x, y, z (f32), rotation type u8, name flag u8 | u16, 26 |
//! | device name: flag, then length u8 and characters | u16, … |
//! | comment: flag, then length u8 and characters | u16, … |
//! | time: flag, then year u16, month, day, hour, minute, second u8, µs u32 | u16, 11 |
//! | event: flag, then type (4 chars), encoder position u32, time µs u32, angle i32 | u16, 16 |
//!
//! A channel: name (5 characters), scale factor f32, scale offset f32, start angle i32 in
//! 1/10 000°, angular step u16 in 1/10 000°, value count u16, the values.
//!
//! Every count is checked against what remains of the payload before anything is allocated for
//! it, a flag must be 0 or 1, and nothing may follow the last block.

use super::fields::{AsciiReader, AsciiWriter, BinReader, BinWriter, FieldReader, FieldWriter};
use super::{Framing, ParseError};

/// The channel name of the first echo's distances.
pub const DIST1: [u8; 5] = *b"DIST1";
/// The channel name of the first echo's remission (signal strength).
pub const RSSI1: [u8; 5] = *b"RSSI1";

/// Whether a scan was streamed or polled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanKind {
    /// `sSN`: an event of the stream that `sEN LMDscandata 1` started.
    Event,
    /// `sRA`: the answer to `sRN LMDscandata`.
    Answer,
}

impl ScanKind {
    /// The command type's three letters.
    pub fn code(self) -> &'static [u8; 3] {
        match self {
            ScanKind::Event => b"sSN",
            ScanKind::Answer => b"sRA",
        }
    }
}

/// An encoder's state in a scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Encoder {
    /// Position, ticks.
    pub position: u32,
    /// Speed, ticks/mm as the device reports it.
    pub speed: i16,
}

/// One output channel: its name, scaling, angles and values (`u16` for the 16-bit channels,
/// `u8` for the 8-bit ones).
#[derive(Debug, Clone, PartialEq)]
pub struct Channel<T> {
    /// `DIST1`…`DIST5` (distances), `RSSI1`… (remission), or another content.
    pub name: [u8; 5],
    /// What a value is multiplied by (distances: to millimetres).
    pub scale_factor: f32,
    /// What is added after scaling.
    pub scale_offset: f32,
    /// Angle of the first value, 1/10 000 degree, in the scanner's angles (see
    /// [`crate::convert`]).
    pub start_angle: i32,
    /// Angle between values, 1/10 000 degree.
    pub angular_step: u16,
    /// The values.
    pub values: Vec<T>,
}

impl<T> Channel<T> {
    /// The name as text.
    pub fn name_str(&self) -> &str {
        std::str::from_utf8(&self.name).unwrap_or("?????")
    }
}

/// The optional position block.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Position {
    /// x, y, z as the device was told them.
    pub xyz: [f32; 3],
    /// Rotations about x, y, z.
    pub rotation: [f32; 3],
    /// Kind of rotation: 0 none, 1 pitch, 2 roll, 3 free.
    pub rotation_type: u8,
    /// Whether the device name is sent (a flag inside this block).
    pub transmits_name: u8,
}

/// The optional time block: the device's clock when the scan was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DateTime {
    /// Year.
    pub year: u16,
    /// Month, 1–12.
    pub month: u8,
    /// Day of month, 1–31.
    pub day: u8,
    /// Hour, 0–23.
    pub hour: u8,
    /// Minute, 0–59.
    pub minute: u8,
    /// Second, 0–59.
    pub second: u8,
    /// Microsecond, 0–999 999.
    pub microsecond: u32,
}

/// The optional event block (a fast digital input).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EventInfo {
    /// The event's type, four characters (`FDIN`).
    pub kind: [u8; 4],
    /// Encoder position at the event.
    pub encoder_position: u32,
    /// Time of the event, µs since start-up.
    pub time_us: u32,
    /// Angle of the event, 1/10 000 degree.
    pub angle: i32,
}

/// One `LMDscandata` telegram, every field of it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanData {
    /// Streamed or polled.
    pub kind: ScanKind,
    /// Format version.
    pub version: u16,
    /// Device number.
    pub device_number: u16,
    /// Serial number.
    pub serial_number: u32,
    /// Device status, two bytes (`0 0` ok, `0 1` error; pollution states on some devices).
    pub device_status: [u8; 2],
    /// Telegrams the device finished.
    pub telegram_counter: u16,
    /// Scans the device made.
    pub scan_counter: u16,
    /// Time since start-up at the scan's first value, µs.
    pub time_since_startup_us: u32,
    /// Time since start-up when the scan was handed to the output, µs.
    pub time_of_transmission_us: u32,
    /// Digital inputs, two bytes.
    pub inputs: [u8; 2],
    /// Digital outputs, two bytes.
    pub outputs: [u8; 2],
    /// Reserved (the layer angle on multi-layer devices).
    pub reserved: u16,
    /// Scan frequency, 1/100 Hz.
    pub scan_frequency: u32,
    /// Measurement frequency, 100 Hz.
    pub measurement_frequency: u32,
    /// Encoders.
    pub encoders: Vec<Encoder>,
    /// The 16-bit channels.
    pub channels16: Vec<Channel<u16>>,
    /// The 8-bit channels.
    pub channels8: Vec<Channel<u8>>,
    /// Position, if sent.
    pub position: Option<Position>,
    /// Device name, if sent.
    pub device_name: Option<String>,
    /// Comment, if sent.
    pub comment: Option<String>,
    /// Device time, if sent.
    pub time: Option<DateTime>,
    /// Event, if sent.
    pub event: Option<EventInfo>,
}

impl Default for ScanData {
    fn default() -> Self {
        Self {
            kind: ScanKind::Event,
            version: 1,
            device_number: 0,
            serial_number: 0,
            device_status: [0, 0],
            telegram_counter: 0,
            scan_counter: 0,
            time_since_startup_us: 0,
            time_of_transmission_us: 0,
            inputs: [0, 0],
            outputs: [0, 0],
            reserved: 0,
            scan_frequency: 0,
            measurement_frequency: 0,
            encoders: Vec::new(),
            channels16: Vec::new(),
            channels8: Vec::new(),
            position: None,
            device_name: None,
            comment: None,
            time: None,
            event: None,
        }
    }
}

/// Size of a channel's header in CoLa-B, bytes.
const CHANNEL_HEADER: usize = 5 + 4 + 4 + 4 + 2 + 2;

fn flag(r: &mut dyn FieldReader, field: &'static str) -> Result<bool, ParseError> {
    let at = r.at();
    match r.u16(field)? {
        0 => Ok(false),
        1 => Ok(true),
        v => Err(ParseError::Value {
            at,
            field,
            what: format!("flag {v}, neither 0 nor 1"),
        }),
    }
}

fn channels<T>(
    r: &mut dyn FieldReader,
    width: usize,
    count_field: &'static str,
    value: fn(&mut dyn FieldReader) -> Result<T, ParseError>,
) -> Result<Vec<Channel<T>>, ParseError> {
    let n = r.u16(count_field)? as usize;
    r.room(n, CHANNEL_HEADER, count_field)?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let name = r.name5("channel name")?;
        let scale_factor = r.f32("scale factor")?;
        let scale_offset = r.f32("scale offset")?;
        let start_angle = r.i32("start angle")?;
        let angular_step = r.u16("angular step")?;
        let count = r.u16("value count")? as usize;
        r.room(count, width, "channel values")?;
        let mut values = Vec::with_capacity(count);
        for _ in 0..count {
            values.push(value(r)?);
        }
        out.push(Channel {
            name,
            scale_factor,
            scale_offset,
            start_angle,
            angular_step,
            values,
        });
    }
    Ok(out)
}

fn text_block(r: &mut dyn FieldReader, field: &'static str) -> Result<String, ParseError> {
    let len = r.u8(field)? as usize;
    if len == 0 {
        Ok(String::new())
    } else {
        r.text(len, field)
    }
}

impl ScanData {
    /// Parses the fields that follow `<kind> LMDscandata ` in a payload of `framing`.
    pub(crate) fn parse_fields(
        kind: ScanKind,
        framing: Framing,
        payload: &[u8],
        start: usize,
    ) -> Result<Self, ParseError> {
        match framing {
            Framing::Binary => Self::read(kind, &mut BinReader::new(payload, start)),
            Framing::Ascii => Self::read(
                kind,
                &mut AsciiReader::new(payload.get(start..).unwrap_or_default()),
            ),
        }
    }

    fn read(kind: ScanKind, r: &mut dyn FieldReader) -> Result<Self, ParseError> {
        let mut s = ScanData {
            kind,
            version: r.u16("version")?,
            device_number: r.u16("device number")?,
            serial_number: r.u32("serial number")?,
            device_status: [r.u8("device status")?, r.u8("device status")?],
            telegram_counter: r.u16("telegram counter")?,
            scan_counter: r.u16("scan counter")?,
            time_since_startup_us: r.u32("time since start-up")?,
            time_of_transmission_us: r.u32("time of transmission")?,
            inputs: [r.u8("digital inputs")?, r.u8("digital inputs")?],
            outputs: [r.u8("digital outputs")?, r.u8("digital outputs")?],
            reserved: r.u16("reserved")?,
            scan_frequency: r.u32("scan frequency")?,
            measurement_frequency: r.u32("measurement frequency")?,
            ..ScanData::default()
        };
        let n = r.u16("encoder count")? as usize;
        r.room(n, 6, "encoder count")?;
        s.encoders = Vec::with_capacity(n);
        for _ in 0..n {
            s.encoders.push(Encoder {
                position: r.u32("encoder position")?,
                speed: r.i16("encoder speed")?,
            });
        }
        s.channels16 = channels(r, 2, "16-bit channel count", |r| r.u16("16-bit value"))?;
        s.channels8 = channels(r, 1, "8-bit channel count", |r| r.u8("8-bit value"))?;
        if flag(r, "position flag")? {
            s.position = Some(Position {
                xyz: [
                    r.f32("x position")?,
                    r.f32("y position")?,
                    r.f32("z position")?,
                ],
                rotation: [
                    r.f32("x rotation")?,
                    r.f32("y rotation")?,
                    r.f32("z rotation")?,
                ],
                rotation_type: r.u8("rotation type")?,
                transmits_name: r.u8("transmits name")?,
            });
        }
        if flag(r, "device name flag")? {
            s.device_name = Some(text_block(r, "device name")?);
        }
        if flag(r, "comment flag")? {
            s.comment = Some(text_block(r, "comment")?);
        }
        if flag(r, "time flag")? {
            s.time = Some(DateTime {
                year: r.u16("year")?,
                month: r.u8("month")?,
                day: r.u8("day")?,
                hour: r.u8("hour")?,
                minute: r.u8("minute")?,
                second: r.u8("second")?,
                microsecond: r.u32("microsecond")?,
            });
        }
        if flag(r, "event flag")? {
            let t = r.name4("event type")?;
            s.event = Some(EventInfo {
                kind: t,
                encoder_position: r.u32("event encoder position")?,
                time_us: r.u32("event time")?,
                angle: r.i32("event angle")?,
            });
        }
        r.finished()?;
        Ok(s)
    }

    /// The payload of this telegram in `framing` (without the framing).
    pub fn payload(&self, framing: Framing) -> Vec<u8> {
        let mut out = Vec::with_capacity(
            64 + self
                .channels16
                .iter()
                .map(|c| CHANNEL_HEADER + 2 * c.values.len())
                .chain(
                    self.channels8
                        .iter()
                        .map(|c| CHANNEL_HEADER + c.values.len()),
                )
                .sum::<usize>(),
        );
        out.extend_from_slice(self.kind.code());
        out.extend_from_slice(b" LMDscandata");
        match framing {
            Framing::Binary => {
                out.push(b' ');
                self.write(&mut BinWriter(&mut out));
            }
            Framing::Ascii => self.write(&mut AsciiWriter(&mut out)),
        }
        out
    }

    /// The whole telegram, framed.
    pub fn encode(&self, framing: Framing) -> Vec<u8> {
        super::frame::encode(framing, &self.payload(framing))
    }

    fn write(&self, w: &mut dyn FieldWriter) {
        w.u16(self.version);
        w.u16(self.device_number);
        w.u32(self.serial_number);
        w.u8(self.device_status[0]);
        w.u8(self.device_status[1]);
        w.u16(self.telegram_counter);
        w.u16(self.scan_counter);
        w.u32(self.time_since_startup_us);
        w.u32(self.time_of_transmission_us);
        w.u8(self.inputs[0]);
        w.u8(self.inputs[1]);
        w.u8(self.outputs[0]);
        w.u8(self.outputs[1]);
        w.u16(self.reserved);
        w.u32(self.scan_frequency);
        w.u32(self.measurement_frequency);
        w.u16(self.encoders.len().min(u16::MAX as usize) as u16);
        for e in self.encoders.iter().take(u16::MAX as usize) {
            w.u32(e.position);
            w.i16(e.speed);
        }
        fn head<T>(w: &mut dyn FieldWriter, c: &Channel<T>) -> usize {
            let n = c.values.len().min(u16::MAX as usize);
            w.chars(&c.name);
            w.f32(c.scale_factor);
            w.f32(c.scale_offset);
            w.i32(c.start_angle);
            w.u16(c.angular_step);
            w.u16(n as u16);
            n
        }
        w.u16(self.channels16.len().min(u16::MAX as usize) as u16);
        for c in self.channels16.iter().take(u16::MAX as usize) {
            let n = head(w, c);
            c.values.iter().take(n).for_each(|&v| w.u16(v));
        }
        w.u16(self.channels8.len().min(u16::MAX as usize) as u16);
        for c in self.channels8.iter().take(u16::MAX as usize) {
            let n = head(w, c);
            c.values.iter().take(n).for_each(|&v| w.u8(v));
        }
        match &self.position {
            None => w.u16(0),
            Some(p) => {
                w.u16(1);
                p.xyz.iter().chain(&p.rotation).for_each(|&v| w.f32(v));
                w.u8(p.rotation_type);
                w.u8(p.transmits_name);
            }
        }
        for t in [&self.device_name, &self.comment] {
            match t {
                None => w.u16(0),
                Some(t) => {
                    w.u16(1);
                    w.text(t);
                }
            }
        }
        match &self.time {
            None => w.u16(0),
            Some(t) => {
                w.u16(1);
                w.u16(t.year);
                for v in [t.month, t.day, t.hour, t.minute, t.second] {
                    w.u8(v);
                }
                w.u32(t.microsecond);
            }
        }
        match &self.event {
            None => w.u16(0),
            Some(e) => {
                w.u16(1);
                w.chars(&e.kind);
                w.u32(e.encoder_position);
                w.u32(e.time_us);
                w.i32(e.angle);
            }
        }
    }

    /// The first 16-bit channel called `name`.
    pub fn channel16(&self, name: &[u8; 5]) -> Option<&Channel<u16>> {
        self.channels16.iter().find(|c| &c.name == name)
    }

    /// The first 8-bit channel called `name`.
    pub fn channel8(&self, name: &[u8; 5]) -> Option<&Channel<u8>> {
        self.channels8.iter().find(|c| &c.name == name)
    }
}
