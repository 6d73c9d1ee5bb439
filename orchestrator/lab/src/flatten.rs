//! Nested JSON objects → dotted `a.b.c` keys: the one walk behind the report's metrics and
//! run tables and the sweep's `results.csv` columns (each formats the leaves its own way).
use serde_json::Value;

/// Appends every leaf of `v` under `prefix` as (`a.b.c`, leaf), in the objects' key order.
/// A non-empty object is descended into; anything else (a scalar, an array, an empty
/// object) is a leaf.
pub fn leaves<'a>(prefix: &str, v: &'a Value, out: &mut Vec<(String, &'a Value)>) {
    match v {
        Value::Object(m) if !m.is_empty() => {
            for (k, x) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(&key, x, out);
            }
        }
        _ => out.push((prefix.to_string(), v)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dotted_keys_and_leaves() {
        let v = serde_json::json!({"a": {"b": 1, "c": {}}, "d": [1, 2], "e": null});
        let mut out = Vec::new();
        leaves("", &v, &mut out);
        let keys: Vec<&str> = out.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["a.b", "a.c", "d", "e"]);
    }
}
