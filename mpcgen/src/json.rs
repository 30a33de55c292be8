//! Strict JSON reading: a [`serde_json::Value`] in which an object never
//! repeats a key.
//!
//! JSON (RFC 8259) only says that names *should* be unique, and
//! `serde_json` keeps the last of repeated keys, so a second `"horizon"`
//! would silently replace the first. A spec must mean one thing, so a
//! repeated key is an error naming its JSON path (`weights.q`,
//! `model.discrete.a[1]` style, as the spec validation names keys).

use std::cell::RefCell;
use std::fmt;

use serde::de::{DeserializeSeed, Error as _, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Number, Value};
use thiserror::Error;

/// Why bytes are not strict JSON.
#[derive(Debug, Error)]
pub enum StrictJsonError {
    /// Not JSON at all (or nested deeper than `serde_json`'s limit of 128).
    #[error("malformed JSON at line {line} column {column}: {0}", line = .0.line(), column = .0.column())]
    Malformed(serde_json::Error),
    /// An object repeats a key.
    #[error("duplicate key at line {line} column {column} (each key may appear once)")]
    DuplicateKey {
        /// JSON path of the repeated key.
        path: String,
        /// Line of the repetition (from 1).
        line: usize,
        /// Column of the repetition (from 1).
        column: usize,
    },
}

/// Parses `bytes` as one JSON value whose objects have unique keys.
pub fn parse_strict(bytes: &[u8]) -> Result<Value, StrictJsonError> {
    let duplicate = RefCell::new(None);
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let seed = Seed {
        at: &Segment {
            parent: None,
            step: Step::Root,
        },
        duplicate: &duplicate,
    };
    let parsed = seed.deserialize(&mut de).and_then(|v| de.end().map(|()| v));
    parsed.map_err(|e| match duplicate.into_inner() {
        Some(path) => StrictJsonError::DuplicateKey {
            path,
            line: e.line(),
            column: e.column(),
        },
        None => StrictJsonError::Malformed(e),
    })
}

/// One step of a JSON path.
#[derive(Clone, Copy)]
enum Step<'a> {
    Root,
    Key(&'a str),
    Index(usize),
}

/// A JSON path as a chain of steps to the root, rendered only when a
/// duplicate is found (building a string per array element would cost an
/// allocation per number of a large matrix).
struct Segment<'a> {
    parent: Option<&'a Segment<'a>>,
    step: Step<'a>,
}

impl fmt::Display for Segment<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(p) = self.parent {
            p.fmt(f)?;
        }
        match self.step {
            Step::Root => Ok(()),
            Step::Key(k) if matches!(self.parent.map(|p| p.step), None | Some(Step::Root)) => {
                write!(f, "{k}")
            }
            Step::Key(k) => write!(f, ".{k}"),
            Step::Index(i) => write!(f, "[{i}]"),
        }
    }
}

struct Seed<'a> {
    at: &'a Segment<'a>,
    duplicate: &'a RefCell<Option<String>>,
}

impl<'de> DeserializeSeed<'de> for Seed<'_> {
    type Value = Value;

    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Seed<'_> {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Value, E> {
        Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| E::custom("non-finite number"))
    }

    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_string()))
    }

    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }

    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut out = Vec::new();
        loop {
            let at = Segment {
                parent: Some(self.at),
                step: Step::Index(out.len()),
            };
            let seed = Seed {
                at: &at,
                duplicate: self.duplicate,
            };
            match seq.next_element_seed(seed)? {
                Some(v) => out.push(v),
                None => return Ok(Value::Array(out)),
            }
        }
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut out = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            let at = Segment {
                parent: Some(self.at),
                step: Step::Key(&key),
            };
            if out.contains_key(&key) {
                *self.duplicate.borrow_mut() = Some(at.to_string());
                return Err(A::Error::custom("duplicate key"));
            }
            let value = map.next_value_seed(Seed {
                at: &at,
                duplicate: self.duplicate,
            })?;
            out.insert(key, value);
        }
        Ok(Value::Object(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unique_keys_parse_as_serde_json_does() {
        let text = br#"{"a": [1, -2, 2.5, null, true, "s"], "b": {"c": {}}, "d": []}"#;
        let ours = parse_strict(text).unwrap();
        let theirs: Value = serde_json::from_slice(text).unwrap();
        assert_eq!(ours, theirs);
    }

    #[test]
    fn a_repeated_key_is_named_by_its_path() {
        let cases: &[(&str, &str)] = &[
            (r#"{"horizon": 5, "horizon": 6}"#, "horizon"),
            (
                r#"{"weights": {"q": [1], "r": [1], "q": [2]}}"#,
                "weights.q",
            ),
            (r#"{"m": {"a": [[1], [{"x": 1, "x": 2}]]}}"#, "m.a[1][0].x"),
            (r#"[{"k": 1}, {"k": 1, "k": 1}]"#, "[1].k"),
        ];
        for (text, path) in cases {
            match parse_strict(text.as_bytes()) {
                Err(StrictJsonError::DuplicateKey { path: p, line, .. }) => {
                    assert_eq!((p.as_str(), line), (*path, 1), "{text}");
                }
                other => panic!("{text}: expected a duplicate key, got {other:?}"),
            }
        }
    }

    #[test]
    fn malformed_and_trailing_input_is_refused() {
        for text in ["{", "[1,]", "{} {}", "", "1e400"] {
            assert!(
                matches!(
                    parse_strict(text.as_bytes()),
                    Err(StrictJsonError::Malformed(_))
                ),
                "{text}"
            );
        }
        // Deep nesting stops at serde_json's recursion limit, not the stack.
        let deep = "[".repeat(100_000);
        assert!(matches!(
            parse_strict(deep.as_bytes()),
            Err(StrictJsonError::Malformed(_))
        ));
    }
}
