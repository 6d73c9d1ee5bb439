//! JSON decoding that reads `null` back as `+∞` where an `f64` is expected.
//!
//! serde_json writes a non-finite float as `null` (JSON has no infinity), and the world uses
//! `+∞` for "no pair" (a minimum separation with fewer than two airborne drones, a clearance
//! without obstacles). A plain `serde_json::from_slice` then refuses to read its own output;
//! [`from_slice`] accepts it. `Option<f64>` fields still read `null` as `None`.
use serde::de::{DeserializeOwned, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};

/// Decodes `bytes`, reading `null` as `+∞` for `f64`/`f32` fields.
pub fn from_slice<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, serde_json::Error> {
    match serde_json::from_slice(bytes) {
        Ok(v) => Ok(v),
        Err(first) => {
            // Slow path only when the fast one failed (typically on a `null` float).
            let value: Value = serde_json::from_slice(bytes).map_err(|_| first)?;
            T::deserialize(Lenient(value))
        }
    }
}

/// Decodes a JSON value with the same rule as [`from_slice`].
pub fn from_value<T: DeserializeOwned>(value: Value) -> Result<T, serde_json::Error> {
    T::deserialize(Lenient(value))
}

struct Lenient(Value);

struct Seq(std::vec::IntoIter<Value>);

struct MapIter {
    iter: serde_json::map::IntoIter,
    value: Option<Value>,
}

impl<'de> SeqAccess<'de> for Seq {
    type Error = serde_json::Error;
    fn next_element_seed<S: DeserializeSeed<'de>>(
        &mut self,
        seed: S,
    ) -> Result<Option<S::Value>, Self::Error> {
        match self.0.next() {
            Some(v) => seed.deserialize(Lenient(v)).map(Some),
            None => Ok(None),
        }
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

impl<'de> MapAccess<'de> for MapIter {
    type Error = serde_json::Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Self::Error> {
        match self.iter.next() {
            Some((k, v)) => {
                self.value = Some(v);
                seed.deserialize(Value::String(k)).map(Some)
            }
            None => Ok(None),
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, Self::Error> {
        let v = self.value.take().unwrap_or(Value::Null);
        seed.deserialize(Lenient(v))
    }
}

fn visit_map<'de, V: Visitor<'de>>(
    m: Map<String, Value>,
    v: V,
) -> Result<V::Value, serde_json::Error> {
    v.visit_map(MapIter {
        iter: m.into_iter(),
        value: None,
    })
}

impl<'de> Deserializer<'de> for Lenient {
    type Error = serde_json::Error;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Array(a) => v.visit_seq(Seq(a.into_iter())),
            Value::Object(m) => visit_map(m, v),
            other => other.deserialize_any(v),
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_f64(f64::INFINITY),
            other => other.deserialize_f64(v),
        }
    }

    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_f32(f32::INFINITY),
            other => other.deserialize_f32(v),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_none(),
            other => v.visit_some(Lenient(other)),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        v: V,
    ) -> Result<V::Value, Self::Error> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Self::Error> {
        self.0.deserialize_enum(name, variants, v)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string
        bytes byte_buf unit unit_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct T {
        a: f64,
        b: Option<f64>,
        c: Vec<[f64; 2]>,
        d: u64,
        e: Option<Box<T>>,
    }

    #[test]
    fn infinity_round_trips_through_null() {
        let t = T {
            a: f64::INFINITY,
            b: None,
            c: vec![[1.5, f64::INFINITY]],
            d: 7,
            e: Some(Box::new(T {
                a: 2.0,
                b: Some(3.0),
                c: vec![],
                d: 0,
                e: None,
            })),
        };
        let s = serde_json::to_vec(&t).unwrap();
        assert!(serde_json::from_slice::<T>(&s).is_err());
        assert_eq!(super::from_slice::<T>(&s).unwrap(), t);
    }
}
