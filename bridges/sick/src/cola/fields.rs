//! Reading and writing the fields of a telegram in either framing: CoLa-B packs each field
//! big-endian at its fixed width, CoLa-A writes each as one space-separated token (hexadecimal
//! without leading zeros, or signed decimal with a `+`/`-` sign).

use super::ParseError;

/// A telegram's fields, read in order.
pub(crate) trait FieldReader {
    /// Where the reader is (byte offset in the payload, or token index), for errors.
    fn at(&self) -> usize;
    /// Checks that `items` fields of `bytes` bytes each can still be there, before anything is
    /// allocated for them.
    fn room(&self, items: usize, bytes: usize, field: &'static str) -> Result<(), ParseError>;
    fn u8(&mut self, field: &'static str) -> Result<u8, ParseError>;
    fn u16(&mut self, field: &'static str) -> Result<u16, ParseError>;
    fn u32(&mut self, field: &'static str) -> Result<u32, ParseError>;
    fn i32(&mut self, field: &'static str) -> Result<i32, ParseError> {
        // Two's complement in both framings (CoLa-A writes -45° as FFF92230).
        self.u32(field).map(|v| v as i32)
    }
    fn i16(&mut self, field: &'static str) -> Result<i16, ParseError> {
        self.u16(field).map(|v| v as i16)
    }
    fn f32(&mut self, field: &'static str) -> Result<f32, ParseError> {
        // IEEE 754 bits in both framings (CoLa-A: 3F800000 for 1.0).
        self.u32(field).map(f32::from_bits)
    }
    /// Fixed-width characters (a channel name `DIST1`, an event type `FDIN`): `out.len()` of them.
    fn chars(&mut self, out: &mut [u8], field: &'static str) -> Result<(), ParseError>;
    /// A five-character channel name.
    fn name5(&mut self, field: &'static str) -> Result<[u8; 5], ParseError> {
        let mut b = [0; 5];
        self.chars(&mut b, field)?;
        Ok(b)
    }
    /// A four-character name.
    fn name4(&mut self, field: &'static str) -> Result<[u8; 4], ParseError> {
        let mut b = [0; 4];
        self.chars(&mut b, field)?;
        Ok(b)
    }
    /// A text of `len` characters (binary) or one token (ASCII).
    fn text(&mut self, len: usize, field: &'static str) -> Result<String, ParseError>;
    /// Whether everything was read.
    fn finished(&self) -> Result<(), ParseError>;
}

/// Fields of a CoLa-B payload.
pub(crate) struct BinReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> BinReader<'a> {
    pub(crate) fn new(buf: &'a [u8], pos: usize) -> Self {
        Self { buf, pos }
    }

    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], ParseError> {
        self.room(1, N, field)?;
        let mut b = [0; N];
        b.copy_from_slice(&self.buf[self.pos..self.pos + N]);
        self.pos += N;
        Ok(b)
    }
}

impl FieldReader for BinReader<'_> {
    fn at(&self) -> usize {
        self.pos
    }
    fn room(&self, items: usize, bytes: usize, field: &'static str) -> Result<(), ParseError> {
        let left = self.buf.len() - self.pos;
        match items.checked_mul(bytes) {
            Some(need) if need <= left => Ok(()),
            need => Err(ParseError::Truncated {
                at: self.pos,
                field,
                need: need.unwrap_or(usize::MAX),
                left,
            }),
        }
    }
    fn u8(&mut self, field: &'static str) -> Result<u8, ParseError> {
        self.take::<1>(field).map(|b| b[0])
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, ParseError> {
        self.take(field).map(u16::from_be_bytes)
    }
    fn u32(&mut self, field: &'static str) -> Result<u32, ParseError> {
        self.take(field).map(u32::from_be_bytes)
    }
    fn chars(&mut self, out: &mut [u8], field: &'static str) -> Result<(), ParseError> {
        self.room(out.len(), 1, field)?;
        out.copy_from_slice(&self.buf[self.pos..self.pos + out.len()]);
        self.pos += out.len();
        Ok(())
    }
    fn text(&mut self, len: usize, field: &'static str) -> Result<String, ParseError> {
        self.room(len, 1, field)?;
        let at = self.pos;
        let s = &self.buf[at..at + len];
        self.pos += len;
        if !s.iter().all(|b| (0x20..0x7f).contains(b)) {
            return Err(ParseError::Value {
                at,
                field,
                what: "not printable ASCII".into(),
            });
        }
        Ok(s.iter().map(|&b| b as char).collect())
    }
    fn finished(&self) -> Result<(), ParseError> {
        let left = self.buf.len() - self.pos;
        if left == 0 {
            Ok(())
        } else {
            Err(ParseError::Trailing { at: self.pos, left })
        }
    }
}

/// Fields of a CoLa-A payload, one token each.
pub(crate) struct AsciiReader<'a> {
    tokens: Vec<&'a [u8]>,
    next: usize,
}

impl<'a> AsciiReader<'a> {
    /// The fields of `rest` (the payload after the command name).
    pub(crate) fn new(rest: &'a [u8]) -> Self {
        Self {
            tokens: rest
                .split(|&b| b == b' ')
                .filter(|t| !t.is_empty())
                .collect(),
            next: 0,
        }
    }

    fn token(&mut self, field: &'static str) -> Result<&'a [u8], ParseError> {
        self.room(1, 1, field)?;
        let t = self.tokens[self.next];
        self.next += 1;
        Ok(t)
    }

    /// A number: hexadecimal, or decimal with a sign; `max` bounds an unsigned value, and a
    /// signed one is taken as two's complement of `bits`.
    fn number(&mut self, field: &'static str, bits: u32) -> Result<u32, ParseError> {
        let at = self.next;
        let t = self.token(field)?;
        let bad = |what: &str| ParseError::Value {
            at,
            field,
            what: format!("`{}`: {what}", String::from_utf8_lossy(t)),
        };
        let s = std::str::from_utf8(t).map_err(|_| bad("not ASCII"))?;
        let max = if bits == 32 {
            u32::MAX as i64
        } else {
            (1i64 << bits) - 1
        };
        let v: i64 = match s.as_bytes().first() {
            Some(b'+') | Some(b'-') => {
                let v: i64 = s.parse().map_err(|_| bad("not a signed decimal"))?;
                let half = (max + 1) / 2;
                if v < -half || v > max {
                    return Err(bad("out of range"));
                }
                if v < 0 { v + max + 1 } else { v }
            }
            _ => {
                if s.len() > 8 {
                    return Err(bad("too many hex digits"));
                }
                let v = i64::from_str_radix(s, 16).map_err(|_| bad("not hexadecimal"))?;
                if v > max {
                    return Err(bad("out of range"));
                }
                v
            }
        };
        Ok(v as u32)
    }
}

impl FieldReader for AsciiReader<'_> {
    fn at(&self) -> usize {
        self.next
    }
    fn room(&self, items: usize, _bytes: usize, field: &'static str) -> Result<(), ParseError> {
        let left = self.tokens.len() - self.next;
        if items <= left {
            Ok(())
        } else {
            Err(ParseError::Truncated {
                at: self.next,
                field,
                need: items,
                left,
            })
        }
    }
    fn u8(&mut self, field: &'static str) -> Result<u8, ParseError> {
        self.number(field, 8).map(|v| v as u8)
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, ParseError> {
        self.number(field, 16).map(|v| v as u16)
    }
    fn u32(&mut self, field: &'static str) -> Result<u32, ParseError> {
        self.number(field, 32)
    }
    fn chars(&mut self, out: &mut [u8], field: &'static str) -> Result<(), ParseError> {
        let at = self.next;
        let t = self.token(field)?;
        if t.len() != out.len() {
            return Err(ParseError::Value {
                at,
                field,
                what: format!(
                    "`{}` is not {} characters",
                    String::from_utf8_lossy(t),
                    out.len()
                ),
            });
        }
        out.copy_from_slice(t);
        Ok(())
    }
    fn text(&mut self, _len: usize, field: &'static str) -> Result<String, ParseError> {
        let t = self.token(field)?;
        Ok(String::from_utf8_lossy(t).into_owned())
    }
    fn finished(&self) -> Result<(), ParseError> {
        let left = self.tokens.len() - self.next;
        if left == 0 {
            Ok(())
        } else {
            Err(ParseError::Trailing {
                at: self.next,
                left,
            })
        }
    }
}

/// A telegram's fields, written in order.
pub(crate) trait FieldWriter {
    fn u8(&mut self, v: u8);
    fn u16(&mut self, v: u16);
    fn u32(&mut self, v: u32);
    fn i32(&mut self, v: i32) {
        self.u32(v as u32)
    }
    fn i16(&mut self, v: i16) {
        self.u16(v as u16)
    }
    fn f32(&mut self, v: f32) {
        self.u32(v.to_bits())
    }
    /// Fixed-width characters.
    fn chars(&mut self, v: &[u8]);
    /// A text, its length written before it (truncated to 255 characters).
    fn text(&mut self, v: &str);
}

/// Writes CoLa-B fields.
pub(crate) struct BinWriter<'a>(pub(crate) &'a mut Vec<u8>);

impl FieldWriter for BinWriter<'_> {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_be_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_be_bytes());
    }
    fn chars(&mut self, v: &[u8]) {
        self.0.extend_from_slice(v);
    }
    fn text(&mut self, v: &str) {
        let b = &v.as_bytes()[..v.len().min(255)];
        self.0.push(b.len() as u8);
        self.0.extend_from_slice(b);
    }
}

/// Writes CoLa-A fields: a space, then the token.
pub(crate) struct AsciiWriter<'a>(pub(crate) &'a mut Vec<u8>);

impl AsciiWriter<'_> {
    fn hex(&mut self, v: u32) {
        self.0.push(b' ');
        self.0.extend_from_slice(format!("{v:X}").as_bytes());
    }
}

impl FieldWriter for AsciiWriter<'_> {
    fn u8(&mut self, v: u8) {
        self.hex(v.into());
    }
    fn u16(&mut self, v: u16) {
        self.hex(v.into());
    }
    fn u32(&mut self, v: u32) {
        self.hex(v);
    }
    fn chars(&mut self, v: &[u8]) {
        self.0.push(b' ');
        self.0.extend_from_slice(v);
    }
    fn text(&mut self, v: &str) {
        // One token: spaces would split it.
        let t: String = v
            .chars()
            .filter(|c| c.is_ascii_graphic())
            .take(255)
            .collect();
        self.hex(t.len() as u32);
        if !t.is_empty() {
            self.0.push(b' ');
            self.0.extend_from_slice(t.as_bytes());
        }
    }
}
