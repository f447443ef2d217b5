//! SICK's CoLa telegrams: the framing ([`frame`]), the commands the driver sends, the answers the
//! scanner gives, and the `LMDscandata` scan telegram ([`ScanData`]).
//!
//! A payload is a three-letter command type (`sRN` read, `sWN` write, `sMN` method, `sEN` event
//! subscription; answers `sRA`, `sWA`, `sAN`, `sEA`, `sSN`, `sFA` for an error), a space, the
//! command's name, then its fields: after one more space in CoLa-B, binary and big-endian; in
//! CoLa-A, each as a space-separated token.

mod fields;
pub mod frame;
mod scandata;

pub use frame::{
    DEFAULT_MAX_PAYLOAD, DecodeCounts, Frame, FrameDecoder, FrameError, Framing, checksum,
};
pub use scandata::{
    Channel, DIST1, DateTime, Encoder, EventInfo, Position, RSSI1, ScanData, ScanKind,
};

use fields::{AsciiReader, AsciiWriter, BinReader, BinWriter, FieldReader, FieldWriter};

/// Why a payload could not be read. `at` is a byte offset in the payload (CoLa-B) or a token
/// index after the command name (CoLa-A).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    /// A field, or the values a count announced, would run past the end.
    #[error("at {at}: {field} needs {need} more bytes (or tokens), {left} left")]
    Truncated {
        /// Where.
        at: usize,
        /// The field.
        field: &'static str,
        /// What it needs.
        need: usize,
        /// What is left.
        left: usize,
    },
    /// A field holds a value it cannot have.
    #[error("at {at}: {field}: {what}")]
    Value {
        /// Where.
        at: usize,
        /// The field.
        field: &'static str,
        /// What is wrong.
        what: String,
    },
    /// Bytes (tokens) after the last field.
    #[error("at {at}: {left} bytes (or tokens) after the last field")]
    Trailing {
        /// Where the last field ended.
        at: usize,
        /// How many follow.
        left: usize,
    },
    /// Not a command type, space and name.
    #[error("not a CoLa command: {0}")]
    NotCommand(String),
}

/// A user level of `SetAccessMode` and the hash of its password.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Login {
    /// The user level (3: authorised client, 4: service).
    pub level: u8,
    /// The password's 32-bit hash, as SICK documents it for the level.
    pub hash: u32,
}

/// A request from a client to the scanner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// `sMN SetAccessMode <level> <hash>`: log in.
    Login(Login),
    /// `sEN LMDscandata 1` (start streaming scans) or `0` (stop).
    Stream(bool),
    /// `sRN LMDscandata`: the last scan, once.
    Poll,
}

/// A telegram, read from its payload.
#[derive(Debug, Clone, PartialEq)]
pub enum Telegram {
    /// A scan (`sSN` or `sRA LMDscandata`).
    Scan(Box<ScanData>),
    /// A request (what the emulator receives).
    Request(Command),
    /// `sAN SetAccessMode`: whether the login was accepted.
    LoginReply(bool),
    /// `sEA LMDscandata`: whether streaming is now on.
    StreamReply(bool),
    /// `sFA`: the device refused the last request; the rest of the payload, printable.
    Refused(String),
    /// Anything else: the command type and name.
    Other(String),
}

fn printable(b: &[u8]) -> String {
    b.iter()
        .map(|&c| {
            if (0x20..0x7f).contains(&c) {
                (c as char).to_string()
            } else {
                format!("\\x{c:02x}")
            }
        })
        .collect()
}

impl Telegram {
    /// Reads a frame's payload.
    pub fn parse(frame: &Frame) -> Result<Self, ParseError> {
        let p = &frame.payload;
        let ty = p
            .get(..3)
            .ok_or_else(|| ParseError::NotCommand(printable(p)))?;
        if ty == b"sFA" {
            return Ok(Telegram::Refused(printable(&p[3..])));
        }
        if p.get(3) != Some(&b' ') {
            return Err(ParseError::NotCommand(printable(&p[..p.len().min(40)])));
        }
        let rest = &p[4..];
        let name_len = rest.iter().position(|&b| b == b' ').unwrap_or(rest.len());
        let name = &rest[..name_len];
        // Where the fields start: after the space that ends the name (CoLa-B fields follow it
        // at once; CoLa-A tokens are split on spaces anyway).
        let start = (4 + name_len + 1).min(p.len());
        let mut reader: Box<dyn FieldReader> = match frame.framing {
            Framing::Binary => Box::new(BinReader::new(p, start)),
            Framing::Ascii => Box::new(AsciiReader::new(&p[start..])),
        };
        let r = reader.as_mut();
        let t = match (ty, name) {
            (b"sSN", b"LMDscandata") | (b"sRA", b"LMDscandata") => {
                let kind = if ty == b"sSN" {
                    ScanKind::Event
                } else {
                    ScanKind::Answer
                };
                return ScanData::parse_fields(kind, frame.framing, p, start)
                    .map(|s| Telegram::Scan(Box::new(s)));
            }
            (b"sAN", b"SetAccessMode") => Telegram::LoginReply(r.u8("access mode result")? == 1),
            (b"sEA", b"LMDscandata") => Telegram::StreamReply(r.u8("stream state")? == 1),
            (b"sMN", b"SetAccessMode") => Telegram::Request(Command::Login(Login {
                level: r.u8("user level")?,
                hash: r.u32("password hash")?,
            })),
            (b"sEN", b"LMDscandata") => {
                let at = r.at();
                match r.u8("stream state")? {
                    0 => Telegram::Request(Command::Stream(false)),
                    1 => Telegram::Request(Command::Stream(true)),
                    v => {
                        return Err(ParseError::Value {
                            at,
                            field: "stream state",
                            what: format!("{v}, neither 0 nor 1"),
                        });
                    }
                }
            }
            (b"sRN", b"LMDscandata") => Telegram::Request(Command::Poll),
            _ => {
                return Ok(Telegram::Other(printable(
                    &p[..(4 + name_len).min(p.len())],
                )));
            }
        };
        r.finished()?;
        Ok(t)
    }
}

fn payload(framing: Framing, head: &str, fields: impl FnOnce(&mut dyn FieldWriter)) -> Vec<u8> {
    let mut out = head.as_bytes().to_vec();
    match framing {
        Framing::Binary => {
            out.push(b' ');
            fields(&mut BinWriter(&mut out));
        }
        Framing::Ascii => fields(&mut AsciiWriter(&mut out)),
    }
    out
}

impl Command {
    /// The payload of the request in `framing`.
    pub fn payload(&self, framing: Framing) -> Vec<u8> {
        match *self {
            Command::Login(l) => payload(framing, "sMN SetAccessMode", |w| {
                w.u8(l.level);
                w.u32(l.hash);
            }),
            Command::Stream(on) => payload(framing, "sEN LMDscandata", |w| w.u8(on.into())),
            // No fields, and no space after the name.
            Command::Poll => b"sRN LMDscandata".to_vec(),
        }
    }

    /// The whole telegram, framed.
    pub fn encode(&self, framing: Framing) -> Vec<u8> {
        frame::encode(framing, &self.payload(framing))
    }
}

/// `sAN SetAccessMode <1|0>`: the scanner's answer to a login, framed.
pub fn encode_login_reply(framing: Framing, ok: bool) -> Vec<u8> {
    frame::encode(
        framing,
        &payload(framing, "sAN SetAccessMode", |w| w.u8(ok.into())),
    )
}

/// `sEA LMDscandata <1|0>`: the scanner's answer to `sEN LMDscandata`, framed.
pub fn encode_stream_reply(framing: Framing, on: bool) -> Vec<u8> {
    frame::encode(
        framing,
        &payload(framing, "sEA LMDscandata", |w| w.u8(on.into())),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_read_back_in_both_framings() {
        for f in [Framing::Binary, Framing::Ascii] {
            for c in [
                Command::Login(Login {
                    level: 3,
                    hash: 0xF472_4744,
                }),
                Command::Stream(true),
                Command::Stream(false),
                Command::Poll,
            ] {
                let frame = Frame {
                    framing: f,
                    payload: c.payload(f),
                };
                assert_eq!(Telegram::parse(&frame), Ok(Telegram::Request(c)), "{f:?}");
            }
        }
    }

    #[test]
    fn the_ascii_login_is_the_documented_text() {
        let l = Command::Login(Login {
            level: 3,
            hash: 0xF472_4744,
        });
        assert_eq!(l.payload(Framing::Ascii), b"sMN SetAccessMode 3 F4724744");
        assert_eq!(
            Command::Stream(true).payload(Framing::Ascii),
            b"sEN LMDscandata 1"
        );
    }
}
