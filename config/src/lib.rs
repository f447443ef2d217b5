//! Located YAML: every file a user writes (dataflow, scenario, map) is parsed through here, so every
//! mistake in it is reported as `file:line:column: what was expected`, with the line quoted.
//!
//! Parse with [`Source::parse`]; keep positions through validation with [`Spanned`] fields and
//! report semantic errors with [`Source::error_at`]. A part of a document (a node's parameters) can
//! be parsed later, into a type chosen then, with [`Source::parse_at`]: its errors still point at
//! the right line of the original file.
#![warn(missing_docs)]

use std::fmt;
use std::marker::PhantomData;
use std::path::Path;

use serde::Deserialize;
use serde::de::{
    self, DeserializeOwned, DeserializeSeed, IgnoredAny, MapAccess, SeqAccess, Visitor,
};

pub use serde_saphyr::{Location, Spanned};

/// One located problem in a file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    /// The file as the user named it.
    pub file: String,
    /// 1-based line (0 when the problem has no position, e.g. the file cannot be read).
    pub line: u32,
    /// 1-based column.
    pub column: u32,
    /// What is wrong, and what was expected.
    pub message: String,
    /// The offending line with a caret under the column, if known.
    pub snippet: Option<String>,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.file, self.message)?;
        } else {
            write!(
                f,
                "{}:{}:{}: {}",
                self.file, self.line, self.column, self.message
            )?;
        }
        if let Some(s) = &self.snippet {
            write!(f, "\n{s}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostic {}

/// Every problem found in one pass over a file (validation reports them all at once).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}

impl From<Diagnostic> for Diagnostics {
    fn from(d: Diagnostic) -> Self {
        Diagnostics(vec![d])
    }
}

/// A step of a path into a document, for [`Source::parse_at`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seg<'a> {
    /// The value of a mapping key.
    Key(&'a str),
    /// The element of a sequence at an index.
    Index(usize),
}

/// The text of a YAML file and the name to report it by.
#[derive(Debug, Clone)]
pub struct Source {
    name: String,
    text: String,
}

impl Source {
    /// A source from text in memory.
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            text: text.into(),
        }
    }

    /// Reads a file; an unreadable file is a diagnostic without a position.
    pub fn read(path: &Path) -> Result<Self, Diagnostic> {
        let name = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(text) => Ok(Self { name, text }),
            Err(e) => Err(Diagnostic {
                file: name,
                line: 0,
                column: 0,
                message: format!("cannot read: {e}"),
                snippet: None,
            }),
        }
    }

    /// The name the file is reported by.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Parses the whole document as a `T`.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T, Diagnostic> {
        serde_saphyr::from_str::<T>(&self.text).map_err(|e| self.yaml_diagnostic(&e))
    }

    /// Parses the value found by following `path` from the document's root, as a `T`; `Ok(None)`
    /// if the path does not exist. Errors point into the original file.
    pub fn parse_at<T: DeserializeOwned>(&self, path: &[Seg<'_>]) -> Result<Option<T>, Diagnostic> {
        serde_saphyr::with_deserializer_from_str(&self.text, |de| {
            SubSeed::<T> {
                path,
                _t: PhantomData,
            }
            .deserialize(de)
        })
        .map_err(|e| self.yaml_diagnostic(&e))
    }

    /// A diagnostic at `loc` (from a [`Spanned`] value).
    pub fn error_at(&self, loc: Location, message: impl Into<String>) -> Diagnostic {
        self.error_at_line(loc.line() as u32, loc.column() as u32, message)
    }

    /// A diagnostic at a given line and column.
    pub fn error_at_line(&self, line: u32, column: u32, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            file: self.name.clone(),
            line,
            column,
            message: message.into(),
            snippet: self.snippet(line, column),
        }
    }

    /// A diagnostic about the file as a whole (line 1, column 1).
    pub fn error(&self, message: impl Into<String>) -> Diagnostic {
        self.error_at_line(1, 1, message)
    }

    fn snippet(&self, line: u32, column: u32) -> Option<String> {
        if line == 0 {
            return None;
        }
        let text = self.text.lines().nth(line as usize - 1)?;
        let num = line.to_string();
        let pad = " ".repeat(num.len());
        let caret_at = text
            .chars()
            .take(column.saturating_sub(1) as usize)
            .map(|c| if c == '\t' { '\t' } else { ' ' });
        Some(format!(
            "{pad} |\n{num} | {text}\n{pad} | {}^",
            caret_at.collect::<String>()
        ))
    }

    fn yaml_diagnostic(&self, e: &serde_saphyr::Error) -> Diagnostic {
        let raw = e.without_snippet().to_string();
        // serde-saphyr appends " at line L, column C"; the position goes in front instead.
        let message = match raw.rfind(" at line ") {
            Some(i) => raw[..i].to_string(),
            None => raw,
        };
        match e.location() {
            Some(loc) if loc.line() > 0 => self.error_at(loc, message),
            _ => self.error(message),
        }
    }
}

struct SubSeed<'p, T> {
    path: &'p [Seg<'p>],
    _t: PhantomData<T>,
}

impl<'de, T: DeserializeOwned> DeserializeSeed<'de> for SubSeed<'_, T> {
    type Value = Option<T>;

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Option<T>, D::Error> {
        match self.path.split_first() {
            None => T::deserialize(d).map(Some),
            Some((Seg::Key(k), rest)) => d.deserialize_map(KeyVisitor::<T> {
                key: k,
                rest,
                _t: PhantomData,
            }),
            Some((Seg::Index(i), rest)) => d.deserialize_seq(IndexVisitor::<T> {
                index: *i,
                rest,
                _t: PhantomData,
            }),
        }
    }
}

struct KeyVisitor<'p, T> {
    key: &'p str,
    rest: &'p [Seg<'p>],
    _t: PhantomData<T>,
}

impl<'de, T: DeserializeOwned> Visitor<'de> for KeyVisitor<'_, T> {
    type Value = Option<T>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a mapping with `{}`", self.key)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Option<T>, A::Error> {
        let mut found = None;
        while let Some(k) = map.next_key::<String>()? {
            if k == self.key && found.is_none() {
                found = map.next_value_seed(SubSeed::<T> {
                    path: self.rest,
                    _t: PhantomData,
                })?;
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(found)
    }
    // A key whose value is not a mapping (e.g. `params:` left empty) has nothing below it.
    fn visit_unit<E: de::Error>(self) -> Result<Option<T>, E> {
        Ok(None)
    }
}

struct IndexVisitor<'p, T> {
    index: usize,
    rest: &'p [Seg<'p>],
    _t: PhantomData<T>,
}

impl<'de, T: DeserializeOwned> Visitor<'de> for IndexVisitor<'_, T> {
    type Value = Option<T>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a sequence with an element {}", self.index)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Option<T>, A::Error> {
        let mut found = None;
        let mut i = 0;
        loop {
            if i == self.index {
                match seq.next_element_seed(SubSeed::<T> {
                    path: self.rest,
                    _t: PhantomData,
                })? {
                    Some(v) => found = v,
                    None => break,
                }
            } else if seq.next_element::<IgnoredAny>()?.is_none() {
                break;
            }
            i += 1;
        }
        Ok(found)
    }
}

/// Deserializes `T` from an empty mapping: the defaults of a parameter struct whose fields all
/// have `#[serde(default)]`.
pub fn from_empty<T: DeserializeOwned>() -> Result<T, String> {
    T::deserialize(serde_json::Value::Object(Default::default())).map_err(|e| e.to_string())
}

/// A list that may be written as one item: `x` or `[x, y]`.
#[derive(Debug, Clone, PartialEq)]
pub struct OneOrMany<T>(pub Vec<T>);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for OneOrMany<T> {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw<T> {
            Many(Vec<T>),
            One(T),
        }
        Ok(match Raw::deserialize(d)? {
            Raw::Many(v) => OneOrMany(v),
            Raw::One(x) => OneOrMany(vec![x]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct P {
        gain: f64,
    }

    #[test]
    fn unknown_key_is_located() {
        let src = Source::new("f.yml", "a:\n  gain: 1\n  bogus: 2\n");
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Doc {
            a: P,
        }
        let e = src.parse::<Doc>().unwrap_err();
        assert_eq!((e.line, e.column), (3, 3));
        assert!(e.message.contains("unknown field `bogus`"), "{e}");
        assert!(
            e.to_string()
                .starts_with("f.yml:3:3: unknown field `bogus`"),
            "{e}"
        );
        assert!(e.to_string().contains("3 |   bogus: 2\n  |   ^"), "{e}");
    }

    #[test]
    fn parse_at_finds_a_nested_value_and_locates_its_errors() {
        let text = "x: 1\nnodes:\n  - id: a\n    params: { gain: 2.5 }\n  - id: b\n    params:\n      gain: 1\n      other: 3\n";
        let src = Source::new("g.yml", text);
        let p: P = src
            .parse_at(&[Seg::Key("nodes"), Seg::Index(0), Seg::Key("params")])
            .unwrap()
            .unwrap();
        assert_eq!(p.gain, 2.5);
        let e = src
            .parse_at::<P>(&[Seg::Key("nodes"), Seg::Index(1), Seg::Key("params")])
            .unwrap_err();
        assert_eq!((e.line, e.column), (8, 7), "{e}");
        let none = src
            .parse_at::<P>(&[Seg::Key("nodes"), Seg::Index(5), Seg::Key("params")])
            .unwrap();
        assert!(none.is_none());
    }

    #[test]
    fn syntax_error_is_located() {
        let src = Source::new("s.yml", "nodes: [\n  - id: a\n");
        let e = src.parse::<serde_json::Value>().unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.column >= 1);
    }
}
