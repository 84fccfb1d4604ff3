//! A serde deserializer over a parsed [`toml::Value`] that records the dotted
//! key path of the value being deserialized, so that every error (missing
//! field, unknown field, wrong type) can name the offending key, e.g.
//! `materials.steel.density` or `bodies[1].radius`.
//!
//! It exists because `toml` itself reports positions (line/column) but not
//! key paths, and because scenes may be modified by command-line overrides
//! after parsing, at which point no source positions exist any more.

use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, MapAccess, SeqAccess};
use std::fmt;
use toml::Value;

/// A deserialization error together with the key path it happened at.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DeError {
    /// Dotted key path of the offending key; `None` until it is known.
    pub(crate) key: Option<String>,
    /// The serde error message (e.g. "missing field `density`").
    pub(crate) message: String,
    /// Set for "missing field" errors: the name of the missing field, which is
    /// appended to the path of the table that lacks it.
    missing: Option<&'static str>,
}

impl DeError {
    /// Attaches `path` as the error's key unless a (deeper) key is known already.
    fn at(mut self, path: &str) -> Self {
        if self.key.is_none() {
            self.key = Some(match self.missing {
                Some(field) => join_key(path, field),
                None => path.to_owned(),
            });
        }
        self
    }
}

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for DeError {}

impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        DeError {
            key: None,
            message: msg.to_string(),
            missing: None,
        }
    }

    fn missing_field(field: &'static str) -> Self {
        DeError {
            key: None,
            message: format!("missing field `{field}`"),
            missing: Some(field),
        }
    }
}

/// Appends `key` to the dotted `path`, quoting it when it is not a bare TOML key.
pub(crate) fn join_key(path: &str, key: &str) -> String {
    let bare = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    let key = if bare {
        key.to_owned()
    } else {
        format!("{key:?}")
    };
    if path.is_empty() {
        key
    } else {
        format!("{path}.{key}")
    }
}

/// Deserializes `T` from a TOML value, tracking key paths for errors.
pub(crate) fn from_value<T: DeserializeOwned>(value: &Value) -> Result<T, DeError> {
    T::deserialize(ValueDe {
        value,
        path: String::new(),
    })
}

struct ValueDe<'a> {
    value: &'a Value,
    path: String,
}

struct ExpectedLen(usize);

impl de::Expected for ExpectedLen {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of {} elements", self.0)
    }
}

impl<'de> de::Deserializer<'de> for ValueDe<'_> {
    type Error = DeError;

    fn deserialize_any<V: de::Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let ValueDe { value, path } = self;
        let result = match value {
            Value::String(s) => visitor.visit_str(s),
            Value::Integer(i) => visitor.visit_i64(*i),
            Value::Float(x) => visitor.visit_f64(*x),
            Value::Boolean(b) => visitor.visit_bool(*b),
            Value::Datetime(d) => visitor.visit_string(d.to_string()),
            Value::Array(items) => {
                let mut seq = SeqDe {
                    items: items.iter(),
                    path: &path,
                    index: 0,
                };
                visitor.visit_seq(&mut seq).and_then(|v| {
                    let rest = seq.items.len();
                    if rest == 0 {
                        Ok(v)
                    } else {
                        Err(de::Error::invalid_length(
                            seq.index + rest,
                            &ExpectedLen(seq.index),
                        ))
                    }
                })
            }
            Value::Table(table) => visitor.visit_map(MapDe {
                iter: table.iter(),
                path: &path,
                pending: None,
            }),
        };
        result.map_err(|e| e.at(&path))
    }

    fn deserialize_option<V: de::Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_some(self)
    }

    fn deserialize_newtype_struct<V: de::Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_enum<V: de::Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        match self.value {
            Value::String(s) => visitor
                .visit_enum(s.as_str().into_deserializer())
                .map_err(|e: DeError| e.at(&self.path)),
            _ => self.deserialize_any(visitor),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct seq tuple tuple_struct map struct
        identifier ignored_any
    }
}

struct SeqDe<'a, 'p> {
    items: std::slice::Iter<'a, Value>,
    path: &'p str,
    index: usize,
}

impl<'de> SeqAccess<'de> for SeqDe<'_, '_> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        let Some(value) = self.items.next() else {
            return Ok(None);
        };
        let path = format!("{}[{}]", self.path, self.index);
        self.index += 1;
        seed.deserialize(ValueDe { value, path }).map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.items.len())
    }
}

struct MapDe<'a, 'p> {
    iter: toml::map::Iter<'a>,
    path: &'p str,
    pending: Option<(String, &'a Value)>,
}

impl<'de> MapAccess<'de> for MapDe<'_, '_> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        let Some((key, value)) = self.iter.next() else {
            return Ok(None);
        };
        let child = join_key(self.path, key);
        let result = seed
            .deserialize(key.as_str().into_deserializer())
            .map_err(|e: DeError| e.at(&child));
        self.pending = Some((child, value));
        result.map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        let (path, value) = self
            .pending
            .take()
            .ok_or_else(|| <DeError as de::Error>::custom("map value requested before its key"))?;
        seed.deserialize(ValueDe { value, path })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        x: f64,
        v: [f64; 3],
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        items: Vec<Inner>,
        #[serde(default)]
        opt: Option<u32>,
    }

    fn err(text: &str) -> DeError {
        let value: Value = toml::from_str(text).unwrap();
        from_value::<Outer>(&value).unwrap_err()
    }

    #[test]
    fn paths_are_tracked() {
        let e = err("[[items]]\nx = 1\nv = [1, 2, 3]\n[[items]]\nx = 'a'\nv = [1,2,3]");
        assert_eq!(e.key.as_deref(), Some("items[1].x"));
        let e = err("[[items]]\nx = 1\nv = [1, 2, true]");
        assert_eq!(e.key.as_deref(), Some("items[0].v[2]"));
        let e = err("[[items]]\nx = 1\nv = [1, 2, 3, 4]");
        assert_eq!(e.key.as_deref(), Some("items[0].v"));
        assert!(e.message.contains("invalid length 4"), "{}", e.message);
        let e = err("[[items]]\nx = 1");
        assert_eq!(e.key.as_deref(), Some("items[0].v"));
        let e = err("[[items]]\nx = 1\nv = [1, 2, 3]\nbogus = 2");
        assert_eq!(e.key.as_deref(), Some("items[0].bogus"));
        let e = err("items = []\nopt = -1");
        assert_eq!(e.key.as_deref(), Some("opt"));
        let e = err("opt = 1");
        assert_eq!(e.key.as_deref(), Some("items"));
    }

    #[test]
    fn keys_are_quoted_when_needed() {
        assert_eq!(join_key("", "a"), "a");
        assert_eq!(join_key("a", "b_c-1"), "a.b_c-1");
        assert_eq!(join_key("a", "b.c"), "a.\"b.c\"");
    }
}
