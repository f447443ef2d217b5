//! CoLa framing: CoLa-B (`02 02 02 02`, a 4-byte big-endian payload length, the payload, an XOR
//! checksum byte) and CoLa-A (`STX` payload `ETX`), and a streaming decoder that takes the bytes
//! as TCP hands them over.

/// The four start bytes of a CoLa-B telegram.
pub const COLA_B_START: [u8; 4] = [0x02; 4];
/// Start of a CoLa-A telegram.
pub const STX: u8 = 0x02;
/// End of a CoLa-A telegram.
pub const ETX: u8 = 0x03;
/// The payload length the decoder accepts by default, bytes: far above the largest scan the
/// stack can hold (five 16-bit and five 8-bit channels of [`msgs::MAX_BEAMS`] beams take about
/// 31 KB), far below anything that could exhaust memory.
pub const DEFAULT_MAX_PAYLOAD: usize = 64 * 1024;

/// How a telegram is framed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Framing {
    /// CoLa-B: binary fields, length and checksum (the scanners' port 2112).
    #[default]
    Binary,
    /// CoLa-A: ASCII fields separated by spaces, between STX and ETX (port 2111).
    Ascii,
}

/// One telegram's payload, its framing checked and removed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// How it was framed.
    pub framing: Framing,
    /// The payload: command type, name and fields.
    pub payload: Vec<u8>,
}

/// XOR of every byte of `payload`: the CoLa-B checksum.
pub fn checksum(payload: &[u8]) -> u8 {
    payload.iter().fold(0, |acc, b| acc ^ b)
}

/// `payload` framed as `framing` says.
pub fn encode(framing: Framing, payload: &[u8]) -> Vec<u8> {
    match framing {
        Framing::Binary => {
            let mut out = Vec::with_capacity(payload.len() + 9);
            out.extend_from_slice(&COLA_B_START);
            // Payloads are built by this crate, a few KB at most.
            out.extend_from_slice(&(payload.len() as u32).to_be_bytes());
            out.extend_from_slice(payload);
            out.push(checksum(payload));
            out
        }
        Framing::Ascii => {
            let mut out = Vec::with_capacity(payload.len() + 2);
            out.push(STX);
            out.extend_from_slice(payload);
            out.push(ETX);
            out
        }
    }
}

/// Why the decoder dropped a frame (each counted in [`DecodeCounts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The XOR checksum did not match.
    #[error("CoLa-B checksum mismatch: computed {computed:#04x}, telegram says {sent:#04x}")]
    Checksum {
        /// XOR of the payload received.
        computed: u8,
        /// The telegram's checksum byte.
        sent: u8,
    },
    /// The length field is zero or above the bound: refused before anything was allocated.
    #[error("CoLa-B length {length} outside 1..={max}")]
    Length {
        /// The length field.
        length: u32,
        /// The largest accepted.
        max: usize,
    },
    /// A CoLa-A telegram longer than the bound without its ETX.
    #[error("CoLa-A telegram without ETX within {max} bytes")]
    AsciiTooLong {
        /// The largest accepted.
        max: usize,
    },
    /// A CoLa-A telegram cut short: a new STX came before its ETX.
    #[error("CoLa-A telegram cut short by a new STX after {len} bytes")]
    AsciiTruncated {
        /// Bytes of the cut telegram.
        len: usize,
    },
}

/// What the decoder saw, since it was built.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecodeCounts {
    /// Frames whose framing was whole and checked.
    pub frames: u64,
    /// Frames dropped: checksum mismatch.
    pub checksum: u64,
    /// Frames dropped: length field zero or above the bound.
    pub length: u64,
    /// CoLa-A frames dropped: no ETX within the bound, or cut short by a new STX.
    pub ascii: u64,
    /// Bytes skipped while looking for a start (junk, or the rest of a dropped frame).
    pub junk_bytes: u64,
    /// Times bytes were skipped to find a start again.
    pub resyncs: u64,
}

impl DecodeCounts {
    /// Frames dropped for any reason.
    pub fn dropped(&self) -> u64 {
        self.checksum + self.length + self.ascii
    }
}

/// A streaming CoLa decoder: push bytes as they arrive (any split, several telegrams at once),
/// take whole frames out. Bytes before a start are skipped (and counted); a bad frame is dropped,
/// counted and returned as an error, and the decoder looks for the next start inside it (a
/// wrong length must not hide the telegram that follows).
///
/// It holds at most one unfinished frame (bounded by `max_payload` + 9 bytes) plus the bytes of
/// the last push.
#[derive(Debug)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    /// Bytes of `buf` already consumed.
    pos: usize,
    max_payload: usize,
    /// The one framing accepted, or either.
    only: Option<Framing>,
    counts: DecodeCounts,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new(DEFAULT_MAX_PAYLOAD)
    }
}

impl FrameDecoder {
    /// A decoder of either framing accepting payloads of up to `max_payload` bytes (what a
    /// scanner's port does: it answers in the framing it was asked in).
    pub fn new(max_payload: usize) -> Self {
        Self {
            buf: Vec::new(),
            pos: 0,
            max_payload: max_payload.max(1),
            only: None,
            counts: DecodeCounts::default(),
        }
    }

    /// A decoder of `framing` only (a client knows what its port speaks): a stray STX in junk
    /// does not open a CoLa-A frame on a CoLa-B stream.
    pub fn only(framing: Framing, max_payload: usize) -> Self {
        Self {
            only: Some(framing),
            ..Self::new(max_payload)
        }
    }

    /// Appends bytes received.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.pos > 0 && (self.pos >= self.buf.len() / 2 || self.pos == self.buf.len()) {
            self.buf.drain(..self.pos);
            self.pos = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes held, not yet taken out as frames or skipped.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// What it saw so far.
    pub fn counts(&self) -> DecodeCounts {
        self.counts
    }

    /// Forgets every byte held (after a reconnection); the counts stay.
    pub fn reset(&mut self) {
        self.buf.clear();
        self.pos = 0;
    }

    fn skip(&mut self, n: usize) {
        if n > 0 {
            self.counts.junk_bytes += n as u64;
            self.counts.resyncs += 1;
            self.pos += n;
        }
    }

    /// The next whole frame, a frame dropped (its error), or `None` until more bytes come.
    pub fn next_frame(&mut self) -> Option<Result<Frame, FrameError>> {
        match self.only {
            Some(Framing::Binary) => {
                let rest = &self.buf[self.pos..];
                match rest.windows(4).position(|w| w == COLA_B_START) {
                    Some(i) => self.skip(i),
                    None => {
                        // Keep a tail of STX bytes: it may be the start of the next telegram.
                        let tail = rest.iter().rev().take(3).take_while(|&&b| b == STX).count();
                        let n = rest.len() - tail;
                        self.skip(n);
                        return None;
                    }
                }
                self.binary()
            }
            Some(Framing::Ascii) => {
                let rest = &self.buf[self.pos..];
                let Some(i) = rest.iter().position(|&b| b == STX) else {
                    let n = rest.len();
                    self.skip(n);
                    return None;
                };
                self.skip(i);
                self.ascii()
            }
            None => {
                let rest = &self.buf[self.pos..];
                let Some(i) = rest.iter().position(|&b| b == STX) else {
                    let n = rest.len();
                    self.skip(n);
                    return None;
                };
                self.skip(i);
                let rest = &self.buf[self.pos..];
                // `02 02 02 02` opens CoLa-B; `02` followed by anything else, CoLa-A.
                let lead = rest.iter().take(4).take_while(|&&b| b == STX).count();
                if lead < 4 && lead == rest.len() {
                    None // all STX so far: wait to know which framing
                } else if lead == 4 {
                    self.binary()
                } else {
                    self.ascii()
                }
            }
        }
    }

    /// A CoLa-A telegram at `pos` (its payload is printable: no STX, no ETX inside).
    fn ascii(&mut self) -> Option<Result<Frame, FrameError>> {
        let body = &self.buf[self.pos + 1..];
        match body.iter().position(|&b| b == ETX || b == STX) {
            Some(i) if body[i] == ETX => {
                let payload = body[..i].to_vec();
                self.pos += i + 2;
                self.counts.frames += 1;
                Some(Ok(Frame {
                    framing: Framing::Ascii,
                    payload,
                }))
            }
            Some(i) => {
                // A new STX before the ETX: the telegram was cut; restart at the new STX.
                self.counts.ascii += 1;
                self.pos += i + 1;
                Some(Err(FrameError::AsciiTruncated { len: i }))
            }
            None if body.len() > self.max_payload => {
                self.counts.ascii += 1;
                let n = body.len() + 1;
                self.skip(n);
                Some(Err(FrameError::AsciiTooLong {
                    max: self.max_payload,
                }))
            }
            None => None,
        }
    }

    /// After a bad CoLa-B frame: look for the next start past this one's first byte (binary
    /// only: the next `02 02 02 02`), or past its whole start (either framing: a lone STX
    /// inside would open a CoLa-A frame).
    fn resync(&mut self) {
        let n = if self.only == Some(Framing::Binary) {
            1
        } else {
            4
        };
        self.skip(n);
    }

    fn binary(&mut self) -> Option<Result<Frame, FrameError>> {
        let rest = &self.buf[self.pos..];
        if rest.len() < 8 {
            return None;
        }
        let length = u32::from_be_bytes([rest[4], rest[5], rest[6], rest[7]]);
        if length == 0 || length as usize > self.max_payload {
            // Refused before waiting for (or allocating) anything; look again one byte on.
            self.counts.length += 1;
            self.resync();
            return Some(Err(FrameError::Length {
                length,
                max: self.max_payload,
            }));
        }
        let len = length as usize;
        if rest.len() < 8 + len + 1 {
            return None;
        }
        let payload = &rest[8..8 + len];
        let (computed, sent) = (checksum(payload), rest[8 + len]);
        if computed != sent {
            // The length may be what was wrong: look for the next start from here, so that a
            // telegram inside what this one claimed is not lost.
            self.counts.checksum += 1;
            self.resync();
            return Some(Err(FrameError::Checksum { computed, sent }));
        }
        let payload = payload.to_vec();
        self.pos += 8 + len + 1;
        self.counts.frames += 1;
        Some(Ok(Frame {
            framing: Framing::Binary,
            payload,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_listing_example_of_sen_lmdscandata_1_has_checksum_0x33() {
        // sEN LMDscandata 1, CoLa-B, as printed in SICK's telegram tables: length 0x11, XOR 0x33.
        let payload = b"sEN LMDscandata \x01";
        assert_eq!(payload.len(), 0x11);
        assert_eq!(checksum(payload), 0x33);
        let t = encode(Framing::Binary, payload);
        assert_eq!(&t[..8], &[2, 2, 2, 2, 0, 0, 0, 0x11]);
        assert_eq!(t[t.len() - 1], 0x33);
    }

    #[test]
    fn a_lone_stx_waits_and_an_ascii_frame_comes_out_whole() {
        let mut d = FrameDecoder::default();
        d.push(&[STX]);
        assert_eq!(d.next_frame(), None);
        d.push(b"sEA LMDscandata 1\x03");
        let f = d.next_frame().unwrap().unwrap();
        assert_eq!(f.framing, Framing::Ascii);
        assert_eq!(f.payload, b"sEA LMDscandata 1");
        assert_eq!(d.buffered(), 0);
    }
}
