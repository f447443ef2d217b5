//! The dataflow file as written: serde structs that keep every value's position.

use std::collections::BTreeMap;
use std::fmt;

use config::Spanned;
use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};

use super::Restart;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDataflow {
    #[serde(default)]
    pub(super) robot: Option<Spanned<String>>,
    #[serde(default)]
    pub(super) machines: Option<Vec<RawMachine>>,
    pub(super) nodes: Spanned<Vec<RawNode>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMachine {
    pub(super) name: Spanned<String>,
    #[serde(default)]
    pub(super) zenoh: Option<RawZenoh>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawZenoh {
    #[serde(default)]
    pub(super) listen: Vec<Spanned<String>>,
    #[serde(default)]
    pub(super) connect: Vec<Spanned<String>>,
    #[serde(default)]
    pub(super) certs: Option<Spanned<String>>,
    #[serde(default)]
    pub(super) identity: Option<Spanned<String>>,
    #[serde(default)]
    pub(super) insecure: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawNode {
    pub(super) id: Spanned<String>,
    #[serde(default)]
    pub(super) operator: Option<Spanned<String>>,
    #[serde(default)]
    pub(super) executable: Option<Spanned<String>>,
    #[serde(default)]
    pub(super) args: Vec<String>,
    #[serde(default)]
    pub(super) machine: Option<Spanned<String>>,
    #[serde(default)]
    pub(super) params: Option<Spanned<serde_json::Value>>,
    #[serde(default)]
    pub(super) inputs: BTreeMap<String, Spanned<RawInput>>,
    #[serde(default)]
    pub(super) outputs: Option<Spanned<RawOutputs>>,
    #[serde(default)]
    pub(super) restart: Option<Spanned<Restart>>,
    #[serde(default)]
    pub(super) process: Option<Spanned<String>>,
}

#[derive(Debug)]
pub(super) struct RawInput {
    pub(super) from: String,
    pub(super) delay: u32,
}

impl<'de> Deserialize<'de> for RawInput {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawInput;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("`<node>/<output>` or `{ from: <node>/<output>, delay: <ticks> }`")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawInput, E> {
                Ok(RawInput {
                    from: v.to_string(),
                    delay: 0,
                })
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawInput, A::Error> {
                let (mut from, mut delay) = (None, 0);
                while let Some(k) = map.next_key::<String>()? {
                    match k.as_str() {
                        "from" => from = Some(map.next_value::<String>()?),
                        "delay" => delay = map.next_value::<u32>()?,
                        other => return Err(de::Error::unknown_field(other, &["from", "delay"])),
                    }
                }
                let from = from.ok_or_else(|| de::Error::missing_field("from"))?;
                Ok(RawInput { from, delay })
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug)]
pub(super) enum RawOutputs {
    Names(Vec<String>),
    Typed(Vec<(String, String)>),
}

impl<'de> Deserialize<'de> for RawOutputs {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawOutputs;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a list of output names, or a mapping `name: message type`")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawOutputs, A::Error> {
                let mut v = Vec::new();
                while let Some(s) = seq.next_element::<String>()? {
                    v.push(s);
                }
                Ok(RawOutputs::Names(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawOutputs, A::Error> {
                let mut v = Vec::new();
                while let Some((k, t)) = map.next_entry::<String, String>()? {
                    v.push((k, t));
                }
                Ok(RawOutputs::Typed(v))
            }
            fn visit_unit<E: de::Error>(self) -> Result<RawOutputs, E> {
                Ok(RawOutputs::Names(Vec::new()))
            }
        }
        d.deserialize_any(V)
    }
}
