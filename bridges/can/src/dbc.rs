//! A DBC file, parsed by `can-dbc`, and the generic signal codec built on its layout.
//!
//! [`Database`] parses the file once; [`Database::message`] and [`Database::signal`] look a
//! message or a signal up by name — once, at start — and give its layout: a [`MessageLayout`]
//! (id, size) and a [`SignalLayout`] (start bit, length, byte order, signedness, factor, offset,
//! minimum and maximum). Every later encode or decode works from the layout alone, with no name
//! lookup and no allocation.
//!
//! A mistake in a user's DBC is a [`Diagnostic`]: a syntax error at its `file:line:column` (from
//! the parser), a missing signal or a bad layout at the line of its message or signal (found in the
//! text: `can-dbc` keeps no positions), a missing message as `file: message`.

use std::path::Path;

use can_dbc::{ByteOrder as DbcByteOrder, DbcError, MultiplexIndicator, NumericValue, ValueType};
use config::{Diagnostic, Source};

use crate::bus::CanId;

/// How a signal's bits are laid out in the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ByteOrder {
    /// Intel (`@1`): the start bit is the least significant bit; bits ascend through the frame.
    LittleEndian,
    /// Motorola (`@0`): the start bit is the most significant bit (bit 7 of a byte is its most
    /// significant); bits descend within a byte, then continue at bit 7 of the next byte.
    BigEndian,
}

/// Where one signal sits in a frame and how its raw value maps to a physical one.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalLayout {
    /// The signal's name.
    pub name: String,
    /// The start bit as written in the DBC (see [`ByteOrder`]).
    pub start_bit: u16,
    /// Length in bits, 1 to 64.
    pub size: u8,
    /// Byte order.
    pub order: ByteOrder,
    /// Two's complement signed (`-`) or unsigned (`+`).
    pub signed: bool,
    /// physical = raw × factor + offset.
    pub factor: f64,
    /// physical = raw × factor + offset.
    pub offset: f64,
    /// Smallest physical value (the DBC's `[min|max]`; `min == max` means no range).
    pub min: f64,
    /// Largest physical value.
    pub max: f64,
}

/// One message: its id, size and name.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageLayout {
    /// The message's name.
    pub name: String,
    /// The CAN id.
    pub id: CanId,
    /// Data length, bytes.
    pub len: usize,
}

/// A parsed DBC file.
#[derive(Debug, Clone)]
pub struct Database {
    source: Source,
    dbc: can_dbc::Dbc,
}

/// The DBC shipped with this crate (`bridges/can/forklift.dbc`).
pub const SHIPPED_DBC: &str = include_str!("../forklift.dbc");
/// The name errors in the shipped DBC are reported by.
pub const SHIPPED_DBC_NAME: &str = "bridges/can/forklift.dbc";

fn numeric(v: &NumericValue) -> f64 {
    match v {
        NumericValue::Uint(u) => *u as f64,
        NumericValue::Int(i) => *i as f64,
        NumericValue::Double(d) => *d,
    }
}

impl Database {
    /// Parses DBC text; `name` is what errors are reported by.
    pub fn parse(name: &str, text: &str) -> Result<Database, Diagnostic> {
        let source = Source::new(name, text);
        match can_dbc::Dbc::try_from(text) {
            Ok(dbc) => Ok(Database { source, dbc }),
            Err(e) => Err(parse_error(&source, &e)),
        }
    }

    /// Reads and parses a DBC file.
    pub fn load(path: &Path) -> Result<Database, Diagnostic> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| Diagnostic {
            file: name.clone(),
            line: 0,
            column: 0,
            message: format!("cannot read the DBC file: {e}"),
            snippet: None,
        })?;
        Database::parse(&name, &text)
    }

    /// The DBC shipped with this crate.
    pub fn shipped() -> Result<Database, Diagnostic> {
        Database::parse(SHIPPED_DBC_NAME, SHIPPED_DBC)
    }

    /// The name errors are reported by.
    pub fn name(&self) -> &str {
        self.source.name()
    }

    /// What `can-dbc` parsed.
    pub fn dbc(&self) -> &can_dbc::Dbc {
        &self.dbc
    }

    fn find(&self, name: &str) -> Option<&can_dbc::Message> {
        self.dbc.messages.iter().find(|m| m.name == name)
    }

    /// The message called `name`; an error names what the file has instead.
    pub fn message(&self, name: &str) -> Result<MessageLayout, Diagnostic> {
        let Some(m) = self.find(name) else {
            let have: Vec<&str> = self.dbc.messages.iter().map(|m| m.name.as_str()).collect();
            return Err(Diagnostic {
                file: self.source.name().to_string(),
                line: 0,
                column: 0,
                message: format!(
                    "no message `{name}` in this DBC (it has: {})",
                    if have.is_empty() {
                        "none".to_string()
                    } else {
                        have.join(", ")
                    }
                ),
                snippet: None,
            });
        };
        let (line, col) = self.message_position(m).unwrap_or((1, 1));
        let id = match m.id {
            can_dbc::MessageId::Standard(id) if id <= 0x7FF => CanId::Standard(id),
            can_dbc::MessageId::Extended(id) => CanId::Extended(id),
            can_dbc::MessageId::Standard(id) => {
                return Err(self.source.error_at_line(
                    line,
                    col,
                    format!("message `{name}`: id {id} does not fit 11 bits"),
                ));
            }
        };
        if m.size == 0 || m.size > 8 {
            return Err(self.source.error_at_line(
                line,
                col,
                format!(
                    "message `{name}`: size {} bytes; classic CAN frames carry 1 to 8",
                    m.size
                ),
            ));
        }
        Ok(MessageLayout {
            name: m.name.clone(),
            id,
            len: m.size as usize,
        })
    }

    /// The signal called `name` in `message`, with its layout checked against the message's size.
    pub fn signal(&self, message: &MessageLayout, name: &str) -> Result<SignalLayout, Diagnostic> {
        let Some(m) = self.find(&message.name) else {
            return Err(self.source_error(format!("no message `{}` in this DBC", message.name)));
        };
        let (mline, mcol) = self.message_position(m).unwrap_or((1, 1));
        let Some(s) = m.signals.iter().find(|s| s.name == name) else {
            let have: Vec<&str> = m.signals.iter().map(|s| s.name.as_str()).collect();
            return Err(self.source.error_at_line(
                mline,
                mcol,
                format!(
                    "message `{}` has no signal `{name}` (it has: {})",
                    m.name,
                    if have.is_empty() {
                        "none".to_string()
                    } else {
                        have.join(", ")
                    }
                ),
            ));
        };
        let (line, col) = self.signal_position(m, name).unwrap_or((mline, mcol));
        let err = |what: String| {
            Err(self
                .source
                .error_at_line(line, col, format!("signal `{}.{name}`: {what}", m.name)))
        };
        if s.multiplexer_indicator != MultiplexIndicator::Plain {
            return err("multiplexed signals are not supported".into());
        }
        if self
            .dbc
            .extended_value_type_for_signal(m.id, name)
            .is_some_and(|t| *t != can_dbc::SignalExtendedValueType::SignedOrUnsignedInteger)
        {
            return err("floating-point signals (SIG_VALTYPE_) are not supported".into());
        }
        if s.size == 0 || s.size > 64 {
            return err(format!("length {} bits; 1 to 64 are supported", s.size));
        }
        if !(s.factor.is_finite() && s.factor != 0.0 && s.offset.is_finite()) {
            return err(format!(
                "factor {} and offset {} must be finite, the factor non-zero",
                s.factor, s.offset
            ));
        }
        let order = match s.byte_order {
            DbcByteOrder::LittleEndian => ByteOrder::LittleEndian,
            DbcByteOrder::BigEndian => ByteOrder::BigEndian,
        };
        let frame_bits = message.len as u64 * 8;
        if s.start_bit >= frame_bits {
            return err(format!(
                "start bit {} is outside the {}-byte frame",
                s.start_bit, message.len
            ));
        }
        let layout = SignalLayout {
            name: s.name.clone(),
            start_bit: s.start_bit as u16,
            size: s.size as u8,
            order,
            signed: s.value_type == ValueType::Signed,
            factor: s.factor,
            offset: s.offset,
            min: numeric(&s.min),
            max: numeric(&s.max),
        };
        if layout.bit_positions().any(|p| p as u64 >= frame_bits) {
            return err(format!(
                "{} bits from bit {} ({}) run past the end of the {}-byte frame",
                s.size,
                s.start_bit,
                if order == ByteOrder::LittleEndian {
                    "Intel"
                } else {
                    "Motorola"
                },
                message.len
            ));
        }
        Ok(layout)
    }

    /// A problem with the file as a whole (`file: message`).
    pub fn source_error(&self, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            file: self.source.name().to_string(),
            line: 0,
            column: 0,
            message: message.into(),
            snippet: None,
        }
    }

    /// A problem with message `msg`, at its `BO_` line.
    pub fn message_error(&self, msg: &MessageLayout, message: impl Into<String>) -> Diagnostic {
        match self.find(&msg.name).and_then(|m| self.message_position(m)) {
            Some((line, col)) => self.source.error_at_line(line, col, message),
            None => self.source_error(message),
        }
    }

    /// A problem with signal `name` of `msg`, at its `SG_` line (or its message's).
    pub fn signal_error(
        &self,
        msg: &MessageLayout,
        name: &str,
        what: impl std::fmt::Display,
    ) -> Diagnostic {
        let message = format!("signal `{}.{name}`: {what}", msg.name);
        let Some(m) = self.find(&msg.name) else {
            return self.source_error(message);
        };
        match self
            .signal_position(m, name)
            .or_else(|| self.message_position(m))
        {
            Some((line, col)) => self.source.error_at_line(line, col, message),
            None => self.source_error(message),
        }
    }

    /// Line and column of `BO_ <id> <name>:` for `m` (the parser keeps no positions).
    fn message_position(&self, m: &can_dbc::Message) -> Option<(u32, u32)> {
        self.source
            .text()
            .lines()
            .enumerate()
            .find_map(|(i, line)| {
                let mut t = line.split_whitespace();
                (t.next() == Some("BO_")
                    && t.next() == Some(m.id.raw().to_string().as_str())
                    && t.next().map(|n| n.trim_end_matches(':')) == Some(m.name.as_str()))
                .then(|| (i as u32 + 1, column_of(line, &m.name)))
            })
    }

    /// Line and column of `SG_ <name>` within the block of message `m`.
    fn signal_position(&self, m: &can_dbc::Message, name: &str) -> Option<(u32, u32)> {
        let (mline, _) = self.message_position(m)?;
        self.source
            .text()
            .lines()
            .enumerate()
            .skip(mline as usize)
            .take_while(|(_, l)| l.trim_start().starts_with("SG_"))
            .find_map(|(i, line)| {
                let mut t = line.split_whitespace();
                (t.next() == Some("SG_") && t.next() == Some(name))
                    .then(|| (i as u32 + 1, column_of(line, name)))
            })
    }
}

/// 1-based column of the first whole-word occurrence of `word` in `line` (1 if absent).
fn column_of(line: &str, word: &str) -> u32 {
    line.match_indices(word)
        .find(|(i, _)| {
            let before = line[..*i].chars().next_back();
            let after = line[i + word.len()..].chars().next();
            let ident = |c: Option<char>| c.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_');
            !ident(before) && !ident(after)
        })
        .map(|(i, _)| line[..i].chars().count() as u32 + 1)
        .unwrap_or(1)
}

fn parse_error(source: &Source, e: &DbcError) -> Diagnostic {
    match e {
        DbcError::Pest(p) => {
            let (line, col) = match p.line_col {
                pest::error::LineColLocation::Pos((l, c)) => (l, c),
                pest::error::LineColLocation::Span((l, c), _) => (l, c),
            };
            source.error_at_line(
                line as u32,
                col as u32,
                format!("not valid DBC: {}", p.variant.message()),
            )
        }
        // The parser's other errors carry no position: the line is the first whose inclusion
        // makes the file fail to parse.
        other => source.error_at_line(
            first_failing_line(source.text()),
            1,
            format!("not valid DBC: {other}"),
        ),
    }
}

/// The first line (1-based) such that the file's lines up to it no longer parse, found by
/// bisection over whole-line prefixes (DBC is written a statement a line); the last line if
/// every prefix parses.
fn first_failing_line(text: &str) -> u32 {
    let ends: Vec<usize> = text
        .match_indices('\n')
        .map(|(i, _)| i + 1)
        .chain(std::iter::once(text.len()))
        .collect();
    let fails = |k: usize| can_dbc::Dbc::try_from(&text[..ends[k - 1]]).is_err();
    // Invariant: the first `lo` lines parse (0 lines trivially), the first `hi` do not.
    let (mut lo, mut hi) = (0, ends.len());
    if !fails(hi) {
        return hi as u32;
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if fails(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi as u32
}

impl SignalLayout {
    /// The frame bit positions (byte × 8 + bit, bit 0 the least significant of its byte) that hold
    /// the signal, from its least significant bit to its most significant.
    pub fn bit_positions(&self) -> impl Iterator<Item = u16> + use<> {
        let (n, start, order) = (self.size as u16, self.start_bit, self.order);
        // Motorola bits, numbered most significant first through the frame (byte 0 bit 7 is 0):
        // the signal's most significant bit is number `m`, its next ones follow contiguously.
        let m = (start / 8) * 8 + (7 - start % 8);
        (0..n).map(move |i| match order {
            ByteOrder::LittleEndian => start + i,
            ByteOrder::BigEndian => {
                let k = m + (n - 1 - i);
                (k / 8) * 8 + (7 - k % 8)
            }
        })
    }

    /// The raw bits of the signal in `data`, unsigned (bits outside `data` read as 0).
    pub fn raw_bits(&self, data: &[u8]) -> u64 {
        let mut raw = 0u64;
        for (i, p) in self.bit_positions().enumerate() {
            let byte = data.get(p as usize / 8).copied().unwrap_or(0);
            raw |= u64::from((byte >> (p % 8)) & 1) << i;
        }
        raw
    }

    /// The raw value: the bits, sign-extended when the signal is signed.
    pub fn raw(&self, data: &[u8]) -> i128 {
        let bits = self.raw_bits(data);
        if self.signed && self.size < 128 && (bits >> (self.size - 1)) & 1 == 1 {
            bits as i128 - (1i128 << self.size)
        } else {
            bits as i128
        }
    }

    /// The physical value: raw × factor + offset.
    pub fn decode(&self, data: &[u8]) -> f64 {
        self.raw(data) as f64 * self.factor + self.offset
    }

    /// Whether the signal (a 1-bit flag, say) is non-zero.
    pub fn decode_bool(&self, data: &[u8]) -> bool {
        self.raw_bits(data) != 0
    }

    /// The smallest and largest raw values the signal's bits hold.
    pub fn raw_range(&self) -> (i128, i128) {
        let n = self.size as u32;
        if self.signed {
            (-(1i128 << (n - 1)), (1i128 << (n - 1)) - 1)
        } else {
            (0, (1i128 << n) - 1)
        }
    }

    /// Writes the raw bits `raw` (two's complement for negatives, truncated to the signal's
    /// length) into `data`; other bits are kept.
    pub fn write_raw(&self, data: &mut [u8], raw: i128) {
        let bits = raw as u128 as u64;
        for (i, p) in self.bit_positions().enumerate() {
            if let Some(byte) = data.get_mut(p as usize / 8) {
                let mask = 1u8 << (p % 8);
                if (bits >> i) & 1 == 1 {
                    *byte |= mask;
                } else {
                    *byte &= !mask;
                }
            }
        }
    }

    /// Encodes the physical `value`: clamped to `[min, max]` (when the DBC gives a range), rounded
    /// to the nearest raw step, clamped to what the bits hold; a non-finite value encodes the
    /// offset's raw value (0 for most signals). Returns the physical value actually written.
    pub fn encode(&self, data: &mut [u8], value: f64) -> f64 {
        let mut v = if value.is_finite() {
            value
        } else {
            self.offset
        };
        if self.min < self.max {
            v = v.clamp(self.min, self.max);
        }
        let (lo, hi) = self.raw_range();
        let raw_f = ((v - self.offset) / self.factor).round();
        let raw = if raw_f.is_finite() {
            (raw_f.clamp(lo as f64, hi as f64)) as i128
        } else {
            0
        };
        self.write_raw(data, raw);
        raw as f64 * self.factor + self.offset
    }

    /// Encodes a flag as raw 1 or 0.
    pub fn encode_bool(&self, data: &mut [u8], on: bool) {
        self.write_raw(data, i128::from(on));
    }

    /// The byte index this signal fills, if it is exactly one whole byte (a checksum).
    pub fn whole_byte(&self) -> Option<usize> {
        let aligned = match self.order {
            ByteOrder::LittleEndian => self.start_bit.is_multiple_of(8),
            ByteOrder::BigEndian => self.start_bit % 8 == 7,
        };
        (self.size == 8 && aligned).then_some(self.start_bit as usize / 8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A signal's `start|size` run together (`20|4` → `2004`) is not a syntax error to the
    /// grammar but a structural one, which the parser reports without a position: it is placed
    /// at its line all the same.
    #[test]
    fn a_structural_error_is_placed_at_its_line() {
        let bad = " SG_ Counter : 2004@1+ (1,0) [0|15]";
        let text = SHIPPED_DBC.replacen(" SG_ Counter : 20|4@1+ (1,0) [0|15]", bad, 1);
        assert_ne!(
            text, SHIPPED_DBC,
            "the line to break is in the shipped file"
        );
        let line = text.lines().position(|l| l.starts_with(bad)).unwrap() as u32 + 1;
        let e = Database::parse("x.dbc", &text).err().unwrap();
        assert!(e.message.contains("not valid DBC"), "{e:?}");
        assert_eq!(
            (e.file.as_str(), e.line, e.column),
            ("x.dbc", line, 1),
            "{e:?}"
        );
    }

    fn sig(start: u16, size: u8, order: ByteOrder, signed: bool) -> SignalLayout {
        SignalLayout {
            name: "s".into(),
            start_bit: start,
            size,
            order,
            signed,
            factor: 1.0,
            offset: 0.0,
            min: 0.0,
            max: 0.0,
        }
    }

    #[test]
    fn motorola_bits_walk_down_then_to_the_next_byte() {
        // 12 bits from bit 23: byte 2 bits 7..0 (MSB first), then byte 3 bits 7..4.
        let s = sig(23, 12, ByteOrder::BigEndian, false);
        let lsb_first: Vec<u16> = s.bit_positions().collect();
        assert_eq!(lsb_first, [28, 29, 30, 31, 16, 17, 18, 19, 20, 21, 22, 23]);
    }

    #[test]
    fn signed_raw_values_sign_extend() {
        let s = sig(0, 4, ByteOrder::LittleEndian, true);
        assert_eq!(s.raw(&[0x0F]), -1);
        assert_eq!(s.raw(&[0x08]), -8);
        assert_eq!(s.raw(&[0x07]), 7);
        let mut d = [0xF0u8];
        s.write_raw(&mut d, -2);
        assert_eq!(d, [0xFE]); // the other nibble is kept
    }

    #[test]
    fn column_of_finds_whole_words() {
        assert_eq!(column_of(" SG_ Counter : 48|4", "Counter"), 6);
        assert_eq!(column_of("BO_ 1 AB: 8 X", "AB"), 7);
        assert_eq!(column_of("BO_ 1 XAB AB: 8", "AB"), 11);
    }
}
