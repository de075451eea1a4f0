//! `{{placeholder}}` templating of workflow files (`--set key=value`).
//!
//! Substitution happens on parsed string values, never on raw text, so a value can hold quotes
//! or newlines safely. A string that is *exactly* one placeholder takes the value's JSON type when
//! the value parses as a JSON scalar (`--set steps=300` gives the number 300); a placeholder inside
//! a longer string is interpolated as text. An unfilled placeholder is a load error (`L9`).

use indexmap::IndexMap;
use serde_json::Value as J;

/// Replaces placeholders in every string of `json`; returns `(path, name)` of each one with no value.
pub fn substitute(json: &mut J, values: &IndexMap<String, String>) -> Vec<(String, String)> {
    let mut missing = Vec::new();
    walk(json, "", values, &mut missing);
    missing
}

fn walk(j: &mut J, path: &str, values: &IndexMap<String, String>, missing: &mut Vec<(String, String)>) {
    let child = |key: &str| if path.is_empty() { key.to_string() } else { format!("{path}.{key}") };
    match j {
        J::String(s) => {
            if let Some(new) = fill(s, path, values, missing) {
                *j = new;
            }
        }
        J::Array(items) => {
            for (i, item) in items.iter_mut().enumerate() {
                walk(item, &child(&i.to_string()), values, missing);
            }
        }
        J::Object(map) => {
            for (k, v) in map.iter_mut() {
                walk(v, &child(k), values, missing);
            }
        }
        _ => {}
    }
}

/// The placeholder names in `s`, with their byte ranges.
fn placeholders(s: &str) -> Vec<(std::ops::Range<usize>, String)> {
    let mut found = Vec::new();
    let mut at = 0;
    while let Some(start) = s[at..].find("{{").map(|i| i + at) {
        let Some(end) = s[start + 2..].find("}}").map(|i| i + start + 2) else { break };
        let name = s[start + 2..end].trim();
        if !name.is_empty() && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
            found.push((start..end + 2, name.to_string()));
        }
        at = end + 2;
    }
    found
}

fn fill(s: &str, path: &str, values: &IndexMap<String, String>, missing: &mut Vec<(String, String)>) -> Option<J> {
    let found = placeholders(s);
    if found.is_empty() {
        return None;
    }
    for (_, name) in &found {
        if !values.contains_key(name) {
            missing.push((path.to_string(), name.clone()));
        }
    }
    if found.len() == 1 && found[0].0 == (0..s.len()) {
        let value = values.get(&found[0].1)?;
        return Some(match serde_json::from_str::<J>(value) {
            Ok(scalar @ (J::Number(_) | J::Bool(_) | J::Null)) => scalar,
            _ => J::String(value.clone()),
        });
    }
    let mut out = String::new();
    let mut last = 0;
    for (range, name) in found {
        out.push_str(&s[last..range.start]);
        match values.get(&name) {
            Some(v) => out.push_str(v),
            None => out.push_str(&s[range.clone()]),
        }
        last = range.end;
    }
    out.push_str(&s[last..]);
    Some(J::String(out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn vals(pairs: &[(&str, &str)]) -> IndexMap<String, String> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
    }

    #[test]
    fn whole_placeholder_takes_scalar_type() {
        let mut j = json!({"a": "{{n}}", "b": "pick the {{target}} now", "c": "{{target}}"});
        let missing = substitute(&mut j, &vals(&[("n", "300"), ("target", "ketchup")]));
        assert!(missing.is_empty());
        assert_eq!(j, json!({"a": 300, "b": "pick the ketchup now", "c": "ketchup"}));
    }

    #[test]
    fn missing_placeholders_are_reported_with_paths() {
        let mut j = json!({"nodes": {"x": {"inputs": {"label": "{{target}}"}}}});
        let missing = substitute(&mut j, &IndexMap::new());
        assert_eq!(missing, vec![("nodes.x.inputs.label".to_string(), "target".to_string())]);
    }
}
