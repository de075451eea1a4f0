//! How values travel in `CallTool`: JSON text for the small parts, msgpack bytes for the large
//! ones, and the error classes.
//!
//! **The split** ([`split`]). A value is *large* when it is or contains an n-d array
//! (`Value::Array`, any size: JSON would lose its dtype and shape), raw bytes, or a list of at
//! least [`LARGE_LIST`] elements. Then:
//! - a map: its small entries go to the JSON object, its large entries (whole) to a msgpack
//!   map; the receiver merges the msgpack map over the JSON object;
//! - any other large value: JSON `""` and the msgpack bytes hold the whole value;
//! - a small value: JSON only, msgpack empty.
//!
//! [`join`] is the inverse: JSON only → the JSON value; msgpack only → the msgpack value; both
//! → both must be maps, merged (msgpack entries win). `""` JSON with no msgpack is `null` for a
//! result and `{}` for arguments. Arrays use the openpi msgpack convention of
//! [`gap_core::msgpack`].

use gap_core::{FailureKind, ToolError, Value, ValueMap};
use gap_msgs::gap::CallToolResponse;

/// Lists with at least this many elements travel as msgpack.
pub const LARGE_LIST: usize = 100;

/// Whether `v` should travel as msgpack (see the module docs).
pub fn is_large(v: &Value) -> bool {
    match v {
        Value::Array(_) | Value::Bytes(_) => true,
        Value::List(items) => items.len() >= LARGE_LIST || items.iter().any(is_large),
        Value::Map(m) => m.values().any(is_large),
        _ => false,
    }
}

/// Splits a value into JSON text and msgpack bytes (see the module docs).
pub fn split(v: &Value) -> (String, Vec<u8>) {
    match v {
        Value::Map(m) if is_large(v) => {
            let (large, small): (ValueMap, ValueMap) =
                m.iter().map(|(k, v)| (k.clone(), v.clone())).partition(|(_, v)| is_large(v));
            (Value::Map(small).to_json().to_string(), gap_core::msgpack::encode(&Value::Map(large)))
        }
        v if is_large(v) => (String::new(), gap_core::msgpack::encode(v)),
        v => (v.to_json().to_string(), Vec::new()),
    }
}

/// Joins JSON text and msgpack bytes back into one value; `empty` is the value of `""` + none.
pub fn join(json: &str, msgpack: &[u8], empty: Value) -> Result<Value, String> {
    let from_json = if json.trim().is_empty() {
        None
    } else {
        Some(Value::from(serde_json::from_str::<serde_json::Value>(json).map_err(|e| format!("bad JSON: {e}"))?))
    };
    let from_msgpack = if msgpack.is_empty() {
        None
    } else {
        Some(gap_core::msgpack::decode(msgpack).map_err(|e| format!("bad msgpack: {e}"))?)
    };
    Ok(match (from_json, from_msgpack) {
        (None, None) => empty,
        (Some(j), None) => j,
        (None, Some(m)) => m,
        (Some(Value::Map(mut j)), Some(Value::Map(m))) => {
            j.extend(m);
            Value::Map(j)
        }
        (Some(_), Some(_)) => return Err("JSON and msgpack parts given but not both maps".into()),
    })
}

/// Joins request arguments: must be a map; `""` and no msgpack is `{}`.
pub fn join_args(json: &str, msgpack: &[u8]) -> Result<ValueMap, String> {
    match join(json, msgpack, Value::Map(ValueMap::new()))? {
        Value::Map(m) => Ok(m),
        other => Err(format!("arguments must be an object, got {}", other.kind())),
    }
}

/// The response for a tool's result.
pub fn response_for(result: Result<Value, ToolError>) -> CallToolResponse {
    match result {
        Ok(v) => {
            let (json, msgpack) = split(&v);
            CallToolResponse { ok: true, result_json: json, result_msgpack: msgpack.into(), ..Default::default() }
        }
        Err(e) => CallToolResponse::failure(e.type_name(), e.to_string()),
    }
}

/// The typed error for a failed response of `tool`. `error_message` is `"<tool>: <detail>"` as
/// gap servers send it; the prefix is not repeated.
pub fn error_from(tool: &str, error_type: &str, error_message: &str) -> ToolError {
    let detail = error_message.strip_prefix(&format!("{tool}: ")).unwrap_or(error_message).to_string();
    match error_type {
        "ToolArgumentError" | CallToolResponse::ERROR_ARGUMENT => ToolError::argument(tool, detail),
        CallToolResponse::ERROR_UNKNOWN_TOOL => ToolError::UnknownTool { name: tool.to_string(), suggestion: None },
        CallToolResponse::ERROR_BAD_REQUEST => {
            ToolError::failed(tool, format!("the server rejected the request as malformed: {detail}"))
        }
        "ToolError" | "PerceptionFailed" | "PlanningFailed" | "GraspFailed" | "ValidationFailed"
        | "VerificationFailed" => ToolError::of_kind(FailureKind::from_type_name(error_type), tool, detail),
        other => {
            let kind = if other.is_empty() { "an unnamed error" } else { other };
            ToolError::failed(tool, format!("the serving node reported {kind}: {detail}"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gap_core::NdArray;

    #[test]
    fn small_values_are_json_only() {
        let v = Value::map([("x", Value::Int(1)), ("l", Value::List(vec![Value::Int(1); 99]))]);
        let (j, m) = split(&v);
        assert!(m.is_empty());
        assert_eq!(join(&j, &m, Value::Null).unwrap(), v);
    }

    #[test]
    fn large_entries_go_to_msgpack_and_come_back() {
        let img = NdArray::from_u8(vec![2, 2, 3], (0..12).collect()).unwrap();
        let v = Value::map([
            ("image", Value::Array(img)),
            ("label", Value::from("cube")),
            ("big", Value::List(vec![Value::Float(0.5); 100])),
        ]);
        let (j, m) = split(&v);
        assert_eq!(j, r#"{"label":"cube"}"#);
        assert!(!m.is_empty());
        let back = join(&j, &m, Value::Null).unwrap();
        assert_eq!(back.get("image"), v.get("image"));
        assert_eq!(back.get("big"), v.get("big"));
        assert_eq!(back.get("label"), v.get("label"));
        let arr = Value::Array(NdArray::from_f32(vec![1], &[1.0]).unwrap());
        let (j, m) = split(&arr);
        assert_eq!((j.as_str(), join(&j, &m, Value::Null).unwrap()), ("", arr));
    }

    #[test]
    fn join_rejects_bad_input_without_panicking() {
        assert!(join("{", &[], Value::Null).is_err());
        assert!(join("", &[0x92, 0x01], Value::Null).is_err());
        assert!(join("[1]", &gap_core::msgpack::encode(&Value::map([("a", Value::Int(1))])), Value::Null).is_err());
        assert!(join_args("3", &[]).is_err());
        assert_eq!(join_args("", &[]).unwrap(), ValueMap::new());
    }

    #[test]
    fn errors_keep_their_class() {
        let e = ToolError::of_kind(FailureKind::Perception, "perception.detect", "no cube");
        let r = response_for(Err(e.clone()));
        assert_eq!(r.error_type, "PerceptionFailed");
        assert_eq!(error_from("perception.detect", &r.error_type, &r.error_message), e);
        let a = error_from("x.y", "ToolArgumentError", "x.y: missing required parameter 'a'");
        assert_eq!(a, ToolError::argument("x.y", "missing required parameter 'a'"));
        let g = error_from("x.y", "GuardLimitExceeded", "guard limit exceeded");
        assert_eq!(g.type_name(), "ToolError");
        assert!(g.to_string().contains("reported GuardLimitExceeded"), "{g}");
    }
}
