//! How optional settings are written in a configuration file (feature `serde`): an
//! `Option` field is `false` when off, and its value (a number, or a table for a block of
//! settings) when on. TOML has no null, so without this a block that a variant leaves out
//! could not be switched off from a file, and a switched-off block would not survive a round
//! trip through TOML.
//!
//! ```toml
//! heading = false            # no heading observation
//! zero_rate = true           # rest detection on, with its defaults
//! [gravity]                  # gravity on, its defaults with one key changed
//! tau = 2.0
//! gate = false               # no chi-square gate on the gravity innovation
//! ```
//!
//! `true` is accepted for blocks only (the block's defaults, [`Default`]); a scalar setting
//! that is on is its number. A missing key keeps the default, and `null` (JSON, Python's
//! `None`) also reads as off.
//!
//! Used as `#[serde(with = "crate::switch::block")]` and `crate::switch::value`, here and in
//! `triaid-filter` (which re-exports this module as `triaid_filter::switch`).

use core::fmt;
use core::marker::PhantomData;

use serde::de::value::MapAccessDeserializer;
use serde::de::{self, Deserialize, Deserializer, IntoDeserializer, Unexpected, Visitor};
use serde::{Serialize, Serializer};

fn serialize_switch<X: Serialize, S: Serializer>(v: &Option<X>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => x.serialize(s),
        None => s.serialize_bool(false),
    }
}

/// Reads `false`/`null` as `None`, a value as `Some`, and `true` as `on()` when given.
struct Switch<X> {
    on: Option<fn() -> X>,
    _x: PhantomData<X>,
}

impl<'de, X: Deserialize<'de>> Visitor<'de> for Switch<X> {
    type Value = Option<X>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.on.is_some() {
            f.write_str("false (off), true (on, its defaults) or a table of its settings")
        } else {
            f.write_str("false (off) or a value")
        }
    }

    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Self::Value, E> {
        match (v, self.on) {
            (false, _) => Ok(None),
            (true, Some(on)) => Ok(Some(on())),
            (true, None) => Err(E::invalid_value(Unexpected::Bool(true), &self)),
        }
    }

    fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(None)
    }

    fn visit_none<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(None)
    }

    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
        if self.on.is_some() {
            return Err(E::invalid_type(Unexpected::Signed(v), &self));
        }
        X::deserialize(v.into_deserializer()).map(Some)
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
        if self.on.is_some() {
            return Err(E::invalid_type(Unexpected::Unsigned(v), &self));
        }
        X::deserialize(v.into_deserializer()).map(Some)
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
        if self.on.is_some() {
            return Err(E::invalid_type(Unexpected::Float(v), &self));
        }
        X::deserialize(v.into_deserializer()).map(Some)
    }

    fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
        X::deserialize(MapAccessDeserializer::new(map)).map(Some)
    }
}

/// An optional block of settings (a struct): `false`, `true` (its [`Default`]) or a table.
pub mod block {
    use super::*;

    /// Writes `None` as `false`.
    pub fn serialize<X: Serialize, S: Serializer>(v: &Option<X>, s: S) -> Result<S::Ok, S::Error> {
        serialize_switch(v, s)
    }

    /// Reads `false`/`null`, `true` or a table.
    pub fn deserialize<'de, X, D>(d: D) -> Result<Option<X>, D::Error>
    where
        X: Deserialize<'de> + Default,
        D: Deserializer<'de>,
    {
        d.deserialize_any(Switch {
            on: Some(X::default),
            _x: PhantomData,
        })
    }
}

/// An optional number (a gate, a time constant, a limit): `false` or the number.
pub mod value {
    use super::*;

    /// Writes `None` as `false`.
    pub fn serialize<X: Serialize, S: Serializer>(v: &Option<X>, s: S) -> Result<S::Ok, S::Error> {
        serialize_switch(v, s)
    }

    /// Reads `false`/`null` or a number.
    pub fn deserialize<'de, X, D>(d: D) -> Result<Option<X>, D::Error>
    where
        X: Deserialize<'de>,
        D: Deserializer<'de>,
    {
        d.deserialize_any(Switch {
            on: None,
            _x: PhantomData,
        })
    }
}
