//! The key path written at a place of a scenario file (`forest.density`,
//! `obstacles[2].radius_m`), for messages about a value of the wrong type: toml's error knows
//! the path but keeps it private, so the text is walked again, untyped, on that error only.
use std::fmt;

use serde::de::{DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use toml::Spanned;

/// The path of the last key written at or before byte `offset` of `text` (the key whose
/// value is there), or `None` when the text cannot be walked (it is not valid TOML).
pub(crate) fn key_at(text: &str, offset: usize) -> Option<String> {
    let mut keys = Vec::new();
    Walk {
        path: String::new(),
        keys: &mut keys,
    }
    .deserialize(toml::Deserializer::parse(text).ok()?)
    .ok()?;
    keys.into_iter()
        .filter(|(start, _)| *start <= offset)
        .max_by_key(|(start, _)| *start)
        .map(|(_, path)| path)
}

/// Records `(offset of the key, its path)` for every key under `path`.
struct Walk<'a> {
    path: String,
    keys: &'a mut Vec<(usize, String)>,
}

impl<'de> DeserializeSeed<'de> for Walk<'_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Walk<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any TOML value")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        while let Some(key) = map.next_key::<Spanned<String>>()? {
            let path = if self.path.is_empty() {
                key.get_ref().clone()
            } else {
                format!("{}.{}", self.path, key.get_ref())
            };
            self.keys.push((key.span().start, path.clone()));
            map.next_value_seed(Walk {
                path,
                keys: &mut *self.keys,
            })?;
        }
        Ok(())
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        for i in 0.. {
            let element = Walk {
                path: format!("{}[{i}]", self.path),
                keys: &mut *self.keys,
            };
            if seq.next_element_seed(element)?.is_none() {
                break;
            }
        }
        Ok(())
    }

    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }

    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }

    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }

    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }

    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::key_at;

    #[test]
    fn names_the_key_of_the_value_at_an_offset() {
        let text = "seed = 1\n[forest]\ndensity = \"dense\"\n[[obstacles]]\nkind = \"x\"\n\
                    [[obstacles]]\nradius_m = [1, 2]\n[drones.start_region]\nmin_m = 1\n";
        let at = |needle: &str| key_at(text, text.find(needle).expect(needle));
        assert_eq!(at("1\n").as_deref(), Some("seed"));
        assert_eq!(at("\"dense\"").as_deref(), Some("forest.density"));
        assert_eq!(at("[1, 2]").as_deref(), Some("obstacles[1].radius_m"));
        assert_eq!(
            key_at(text, text.len()).as_deref(),
            Some("drones.start_region.min_m")
        );
        // Before the first key, and in a text that is not TOML: no path.
        assert_eq!(key_at("\nseed = 1", 0), None);
        assert_eq!(key_at("[forest", 3), None);
    }
}
