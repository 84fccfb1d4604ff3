//! The values of the models' scene keys ([`Values`]) and the serde pieces with which a section's
//! (de)serialisation hands those keys to the models: a section lists its own fields with the registry's keys
//! ([`fields`]), reads a field's name with [`FieldSeed`] (an unknown name is refused with serde's
//! `unknown field` error over the whole list), reads a model key's value with [`Values::read`] and writes the
//! values back with [`Values::write`].

use super::{Key, Model, REGISTRY};
use serde::de::{self, DeserializeSeed, MapAccess, Visitor};
use serde::ser::SerializeStruct;
use serde::{Deserializer, Serialize, Serializer};
use std::fmt;

/// A model key's value; its type is that of the key's default ([`Key::default`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    F64(f64),
    Bool(bool),
}

impl Serialize for Value {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            Value::F64(v) => s.serialize_f64(v),
            Value::Bool(v) => s.serialize_bool(v),
        }
    }
}

/// The models' keys of TOML section `section`, in [`REGISTRY`] order and each model's key order.
pub fn section_keys(section: &str) -> impl Iterator<Item = (&'static Model, &'static Key)> + '_ {
    REGISTRY
        .iter()
        .filter(move |m| m.section == section)
        .flat_map(|m| m.keys.iter().map(move |k| (*m, k)))
}

/// The values of the models' keys of one section, in [`section_keys`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct Values {
    section: &'static str,
    values: Vec<Value>,
}

impl Values {
    /// The defaults of section `section`'s model keys.
    pub fn defaults(section: &'static str) -> Self {
        Values {
            section,
            values: section_keys(section).map(|(_, k)| k.default).collect(),
        }
    }

    /// The position of model `m`'s key `key` among the section's values.
    fn position(&self, m: &Model, key: &str) -> usize {
        section_keys(self.section)
            .position(|(n, k)| n.name == m.name && k.name == key)
            .unwrap_or_else(|| {
                panic!(
                    "`{}.{key}` is not a key of model `{}`",
                    self.section, m.name
                )
            })
    }

    /// The value of model `m`'s key `key`.
    pub fn get(&self, m: &Model, key: &str) -> Value {
        self.values[self.position(m, key)]
    }

    /// The value of model `m`'s number key `key`.
    pub fn f64(&self, m: &Model, key: &str) -> f64 {
        match self.get(m, key) {
            Value::F64(v) => v,
            other => panic!("`{}.{key}` is not a number: {other:?}", self.section),
        }
    }

    /// The value of model `m`'s boolean key `key`.
    pub fn bool(&self, m: &Model, key: &str) -> bool {
        match self.get(m, key) {
            Value::Bool(v) => v,
            other => panic!("`{}.{key}` is not a boolean: {other:?}", self.section),
        }
    }

    /// Sets model `m`'s key `key` (of the default's type).
    pub fn set(&mut self, m: &Model, key: &str, value: Value) {
        let i = self.position(m, key);
        assert_eq!(
            std::mem::discriminant(&self.values[i]),
            std::mem::discriminant(&value),
            "`{}.{key}`: {value:?} is not of the key's type",
            self.section
        );
        self.values[i] = value;
    }

    /// These values with model `m`'s key `key` set to `value`.
    pub fn with(mut self, m: &Model, key: &str, value: Value) -> Self {
        self.set(m, key, value);
        self
    }

    /// Reads the value of the `i`-th model key (in [`section_keys`] order) from `map`, as the key's type.
    pub fn read<'de, A: MapAccess<'de>>(&mut self, i: usize, map: &mut A) -> Result<(), A::Error> {
        self.values[i] = match self.values[i] {
            Value::F64(_) => Value::F64(map.next_value()?),
            Value::Bool(_) => Value::Bool(map.next_value()?),
        };
        Ok(())
    }

    /// Writes the model keys, in [`section_keys`] order, as fields of `s`.
    pub fn write<S: SerializeStruct>(&self, s: &mut S) -> Result<(), S::Error> {
        for ((_, k), v) in section_keys(self.section).zip(&self.values) {
            s.serialize_field(k.name, v)?;
        }
        Ok(())
    }

    /// The number of model keys.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// There are no model keys.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

/// The field names of a section whose own fields are `head`, then the models' keys of `section`, then `tail`.
pub fn fields(head: &[&'static str], section: &str, tail: &[&'static str]) -> Vec<&'static str> {
    let models = section_keys(section).map(|(_, k)| k.name);
    head.iter()
        .copied()
        .chain(models)
        .chain(tail.iter().copied())
        .collect()
}

/// Reads a field name as its position in `0`, refusing a name not in the list with serde's `unknown field` error
/// (which lists the fields in order).
pub struct FieldSeed(pub &'static [&'static str]);

impl<'de> DeserializeSeed<'de> for FieldSeed {
    type Value = usize;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<usize, D::Error> {
        d.deserialize_identifier(self)
    }
}

impl<'de> Visitor<'de> for FieldSeed {
    type Value = usize;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("field identifier")
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<usize, E> {
        self.0
            .iter()
            .position(|f| *f == v)
            .ok_or_else(|| E::unknown_field(v, self.0))
    }
}
