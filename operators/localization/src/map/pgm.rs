//! Netpbm greyscale images: P5 (binary, 8- or 16-bit) and P2 (ASCII), read and written.
//!
//! The header is `magic width height maxval`, separated by whitespace, with `#` comments to the
//! end of a line; P5's pixels follow after exactly one whitespace byte (two bytes, big-endian,
//! per pixel when `maxval > 255`), P2's are decimal numbers. Row 0 of the image is its top.
//! Every refusal is a [`Diagnostic`] naming the file and, for text, the line and column.

use config::Diagnostic;

/// A greyscale image as read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pgm {
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// The value of white.
    pub maxval: u16,
    /// Row-major pixels, row 0 at the top, each at most `maxval`.
    pub pixels: Vec<u16>,
}

/// A position in the file: byte offset, 1-based line and column.
#[derive(Debug, Clone, Copy)]
struct Pos {
    at: usize,
    line: u32,
    column: u32,
}

struct Reader<'a> {
    name: &'a str,
    bytes: &'a [u8],
    pos: Pos,
}

impl<'a> Reader<'a> {
    fn err(&self, at: Pos, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            file: self.name.to_string(),
            line: at.line,
            column: at.column,
            message: message.into(),
            snippet: None,
        }
    }

    fn bump(&mut self) {
        if let Some(&b) = self.bytes.get(self.pos.at) {
            self.pos.at += 1;
            if b == b'\n' {
                self.pos.line += 1;
                self.pos.column = 1;
            } else {
                self.pos.column += 1;
            }
        }
    }

    /// Skips whitespace and comments.
    fn skip_blank(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos.at) {
            if b.is_ascii_whitespace() {
                self.bump();
            } else if b == b'#' {
                while let Some(&c) = self.bytes.get(self.pos.at) {
                    if c == b'\n' {
                        break;
                    }
                    self.bump();
                }
            } else {
                break;
            }
        }
    }

    /// The next whitespace-delimited token and where it starts (`None` at the end).
    fn token(&mut self) -> Option<(Pos, &'a [u8])> {
        self.skip_blank();
        let start = self.pos;
        while let Some(&b) = self.bytes.get(self.pos.at) {
            if b.is_ascii_whitespace() || b == b'#' {
                break;
            }
            self.bump();
        }
        (self.pos.at > start.at).then(|| (start, &self.bytes[start.at..self.pos.at]))
    }

    /// A decimal number of the header named `what`, in `1..=max`.
    fn number(&mut self, what: &str, max: u64) -> Result<u64, Diagnostic> {
        let Some((at, tok)) = self.token() else {
            return Err(self.err(
                self.pos,
                format!("PGM header ends before its {what} (expected `P5|P2 width height maxval`)"),
            ));
        };
        let text = String::from_utf8_lossy(tok);
        match text.parse::<u64>() {
            Ok(v) if (1..=max).contains(&v) => Ok(v),
            Ok(v) => Err(self.err(at, format!("PGM {what} must be 1 to {max}, got {v}"))),
            Err(_) => Err(self.err(
                at,
                format!("PGM {what} must be a whole number, got `{text}`"),
            )),
        }
    }
}

/// Reads a P5 or P2 image from `bytes`; `name` is the file as the user named it.
pub fn parse(name: &str, bytes: &[u8]) -> Result<Pgm, Diagnostic> {
    let mut r = Reader {
        name,
        bytes,
        pos: Pos {
            at: 0,
            line: 1,
            column: 1,
        },
    };
    let start = r.pos;
    let binary = match r.token() {
        Some((_, b"P5")) => true,
        Some((_, b"P2")) => false,
        Some((at, t)) if t.starts_with(b"\x89PNG") => {
            return Err(r.err(at, "a PNG image: only PGM images (P5 or P2) are read"));
        }
        Some((at, t)) => {
            return Err(r.err(
                at,
                format!(
                    "not a PGM image: it starts with `{}`, not `P5` or `P2`",
                    String::from_utf8_lossy(&t[..t.len().min(8)])
                ),
            ));
        }
        None => return Err(r.err(start, "empty file: not a PGM image")),
    };
    let width = r.number("width", u64::from(u32::MAX))?;
    let height = r.number("height", u64::from(u32::MAX))?;
    let size_at = r.pos;
    let maxval = r.number("maxval", u64::from(u16::MAX))? as u16;
    let n = width * height;
    if n > super::MAX_CELLS {
        return Err(r.err(
            size_at,
            format!(
                "PGM image of {width} × {height} pixels is larger than the {} a map may hold",
                super::MAX_CELLS
            ),
        ));
    }
    let n = n as usize;
    let (width, height) = (width as u32, height as u32);
    let mut pixels = Vec::with_capacity(n);
    if binary {
        // Exactly one whitespace byte ends the header.
        match bytes.get(r.pos.at) {
            Some(b) if b.is_ascii_whitespace() => r.bump(),
            _ => {
                return Err(r.err(
                    r.pos,
                    "PGM header must end with one whitespace character after maxval",
                ));
            }
        }
        let data = &bytes[r.pos.at..];
        let per = if maxval > 255 { 2 } else { 1 };
        if data.len() != n * per {
            return Err(Diagnostic {
                file: name.to_string(),
                line: 0,
                column: 0,
                message: format!(
                    "PGM image of {width} × {height} pixels needs {} bytes of data after its header (byte {} on), the file has {}",
                    n * per,
                    r.pos.at,
                    data.len()
                ),
                snippet: None,
            });
        }
        if per == 1 {
            pixels.extend(data.iter().map(|&b| u16::from(b)));
        } else {
            pixels.extend(
                data.chunks_exact(2)
                    .map(|c| u16::from_be_bytes([c[0], c[1]])),
            );
        }
        if let Some(i) = pixels.iter().position(|&p| p > maxval) {
            return Err(Diagnostic {
                file: name.to_string(),
                line: 0,
                column: 0,
                message: format!(
                    "PGM pixel {} (row {}, column {}) is {}, above maxval {maxval}",
                    i,
                    i / width as usize,
                    i % width as usize,
                    pixels[i]
                ),
                snippet: None,
            });
        }
    } else {
        while let Some((at, tok)) = r.token() {
            if pixels.len() == n {
                return Err(r.err(
                    at,
                    format!("PGM image of {width} × {height} pixels has more than {n} values"),
                ));
            }
            let text = String::from_utf8_lossy(tok);
            match text.parse::<u32>() {
                Ok(v) if v <= u32::from(maxval) => pixels.push(v as u16),
                Ok(v) => {
                    return Err(r.err(at, format!("PGM pixel {v} is above maxval {maxval}")));
                }
                Err(_) => {
                    return Err(r.err(
                        at,
                        format!("PGM pixel must be a whole number, got `{text}`"),
                    ));
                }
            }
        }
        if pixels.len() != n {
            return Err(r.err(
                r.pos,
                format!(
                    "PGM image of {width} × {height} pixels needs {n} values, the file has {}",
                    pixels.len()
                ),
            ));
        }
    }
    Ok(Pgm {
        width,
        height,
        maxval,
        pixels,
    })
}

/// An 8-bit P5 image of `pixels` (row-major, row 0 at the top).
pub fn encode_p5(width: u32, height: u32, pixels: &[u8]) -> Vec<u8> {
    let mut out = format!("P5\n# forkflow map\n{width} {height}\n255\n").into_bytes();
    out.extend_from_slice(pixels);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p5_and_p2_with_comments_read_the_same() {
        let mut p5 = b"P5 # binary\n# a comment line\n3 2\n255\n".to_vec();
        p5.extend_from_slice(&[0, 128, 255, 10, 20, 30]);
        let a = parse("a.pgm", &p5).unwrap();
        let b = parse("b.pgm", b"P2\n3 2 # size\n255\n0 128 255\n10 20\n30\n").unwrap();
        assert_eq!(a, b);
        assert_eq!(a.pixels, vec![0, 128, 255, 10, 20, 30]);
        assert_eq!((a.width, a.height, a.maxval), (3, 2, 255));
    }

    #[test]
    fn sixteen_bit_p5_is_big_endian() {
        let mut p5 = b"P5 1 2 1000\n".to_vec();
        p5.extend_from_slice(&[0x03, 0xE8, 0x00, 0x01]);
        assert_eq!(parse("w.pgm", &p5).unwrap().pixels, vec![1000, 1]);
    }

    #[test]
    fn what_was_written_reads_back() {
        let img = encode_p5(2, 2, &[0, 205, 254, 7]);
        let p = parse("x.pgm", &img).unwrap();
        assert_eq!(p.pixels, vec![0, 205, 254, 7]);
    }
}
