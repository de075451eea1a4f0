//! msgpack encoding of [`Value`], byte-compatible with `msgpack-numpy` as openpi uses it.
//!
//! Ordinary map keys are msgpack **str**. An n-d array is a map whose keys are msgpack **bin**:
//! `{b"__ndarray__": true, b"data": <raw C-order bytes>, b"dtype": "<f4", b"shape": [..]}`; a
//! numpy scalar is `{b"__npgeneric__": true, b"data": <value>, b"dtype": ".."}` and decodes to a
//! plain number. The same codec serves the openpi websocket protocol and stdio tool bundles.

use std::sync::Arc;

use rmpv::Value as M;

use crate::value::{DType, NdArray, Value, ValueMap};

/// Why bytes could not be decoded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MsgpackError {
    #[error("malformed msgpack: {0}")]
    Decode(String),
    #[error("malformed ndarray: {0}")]
    Array(String),
}

/// Encodes a value as msgpack bytes.
pub fn encode(v: &Value) -> Vec<u8> {
    let mut out = Vec::new();
    // Writing into a Vec cannot fail.
    let _ = rmpv::encode::write_value(&mut out, &to_msgpack(v));
    out
}

/// Decodes msgpack bytes into a value.
pub fn decode(bytes: &[u8]) -> Result<Value, MsgpackError> {
    let mut cursor = bytes;
    let m = rmpv::decode::read_value(&mut cursor).map_err(|e| MsgpackError::Decode(e.to_string()))?;
    from_msgpack(m)
}

fn bin_key(k: &str) -> M {
    M::Binary(k.as_bytes().to_vec())
}

/// Converts to an `rmpv` value.
pub fn to_msgpack(v: &Value) -> M {
    match v {
        Value::Null => M::Nil,
        Value::Bool(b) => M::Boolean(*b),
        Value::Int(i) => M::from(*i),
        Value::Float(f) => M::F64(*f),
        Value::Str(s) => M::from(s.as_str()),
        Value::Bytes(b) => M::Binary(b.as_ref().clone()),
        Value::List(l) => M::Array(l.iter().map(to_msgpack).collect()),
        Value::Map(m) => M::Map(m.iter().map(|(k, v)| (M::from(k.as_str()), to_msgpack(v))).collect()),
        Value::Array(a) => M::Map(vec![
            (bin_key("__ndarray__"), M::Boolean(true)),
            (bin_key("data"), M::Binary(a.bytes().to_vec())),
            (bin_key("dtype"), M::from(a.dtype().numpy_str())),
            (bin_key("shape"), M::Array(a.shape().iter().map(|d| M::from(*d as u64)).collect())),
        ]),
        Value::Stream(s) => M::from(format!("<stream {}>", s.name())),
    }
}

fn key_text(k: &M) -> Option<String> {
    match k {
        M::String(s) => s.as_str().map(str::to_string),
        M::Binary(b) => String::from_utf8(b.clone()).ok(),
        other => Some(other.to_string()),
    }
}

/// Converts from an `rmpv` value, decoding ndarray and numpy-scalar maps.
pub fn from_msgpack(m: M) -> Result<Value, MsgpackError> {
    Ok(match m {
        M::Nil => Value::Null,
        M::Boolean(b) => Value::Bool(b),
        M::Integer(i) => match i.as_i64() {
            Some(v) => Value::Int(v),
            None => Value::Float(i.as_u64().map(|u| u as f64).unwrap_or(f64::NAN)),
        },
        M::F32(f) => Value::Float(f64::from(f)),
        M::F64(f) => Value::Float(f),
        M::String(s) => Value::Str(s.into_str().unwrap_or_default()),
        M::Binary(b) => Value::Bytes(Arc::new(b)),
        M::Array(a) => Value::List(a.into_iter().map(from_msgpack).collect::<Result<_, _>>()?),
        M::Map(entries) => {
            let mut map: Vec<(String, M)> = Vec::with_capacity(entries.len());
            for (k, v) in entries {
                map.push((key_text(&k).unwrap_or_default(), v));
            }
            let flag = |name: &str| map.iter().any(|(k, v)| k == name && v.as_bool() == Some(true));
            if flag("__ndarray__") {
                return decode_ndarray(map).map(Value::Array);
            }
            if flag("__npgeneric__") {
                let data = map.into_iter().find(|(k, _)| k == "data").map(|(_, v)| v).unwrap_or(M::Nil);
                return from_msgpack(data);
            }
            let mut out = ValueMap::with_capacity(map.len());
            for (k, v) in map {
                out.insert(k, from_msgpack(v)?);
            }
            Value::Map(out)
        }
        M::Ext(tag, data) => {
            Value::map([("ext_type", Value::Int(i64::from(tag))), ("data", Value::Bytes(Arc::new(data)))])
        }
    })
}

fn decode_ndarray(map: Vec<(String, M)>) -> Result<NdArray, MsgpackError> {
    let field = |name: &str| map.iter().find(|(k, _)| k == name).map(|(_, v)| v);
    let bad = |why: &str| MsgpackError::Array(why.to_string());
    let dtype_text = field("dtype").and_then(|d| d.as_str()).ok_or_else(|| bad("missing dtype"))?;
    let dtype =
        DType::parse(dtype_text).ok_or_else(|| MsgpackError::Array(format!("unsupported dtype {dtype_text:?}")))?;
    let shape: Vec<usize> = field("shape")
        .and_then(|s| s.as_array())
        .ok_or_else(|| bad("missing shape"))?
        .iter()
        .map(|d| d.as_u64().map(|d| d as usize).ok_or_else(|| bad("shape entries must be non-negative integers")))
        .collect::<Result<_, _>>()?;
    let data = match field("data") {
        Some(M::Binary(b)) => b.clone(),
        Some(M::String(s)) => s.as_bytes().to_vec(),
        _ => return Err(bad("missing data bytes")),
    };
    let data = if dtype_text.starts_with('>') { swap_bytes(data, dtype.size()) } else { data };
    NdArray::from_bytes(dtype, shape, data).map_err(|e| MsgpackError::Array(e.to_string()))
}

fn swap_bytes(mut data: Vec<u8>, size: usize) -> Vec<u8> {
    if size > 1 {
        for chunk in data.chunks_exact_mut(size) {
            chunk.reverse();
        }
    }
    data
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ndarray_uses_bin_keys_and_str_dtype() {
        let a = NdArray::from_f32(vec![2], &[1.0, 2.0]).unwrap();
        let bytes = encode(&Value::Array(a.clone()));
        let mut cursor = &bytes[..];
        let m = rmpv::decode::read_value(&mut cursor).unwrap();
        let entries = m.as_map().unwrap();
        assert!(entries.iter().all(|(k, _)| matches!(k, M::Binary(_))));
        let dtype = entries.iter().find(|(k, _)| k.as_slice() == Some(b"dtype")).unwrap();
        assert!(matches!(dtype.1, M::String(_)));
        assert_eq!(decode(&bytes).unwrap(), Value::Array(a));
    }

    #[test]
    fn round_trip_nested() {
        let v = Value::map([
            ("prompt", Value::from("pick")),
            ("state", Value::Array(NdArray::from_f64(vec![3], &[1.0, 2.0, 3.0]).unwrap())),
            ("list", Value::List(vec![Value::Int(-3), Value::Bool(true), Value::Null])),
        ]);
        assert_eq!(decode(&encode(&v)).unwrap(), v);
    }

    #[test]
    fn npgeneric_decodes_to_scalar() {
        let m = M::Map(vec![
            (bin_key("__npgeneric__"), M::Boolean(true)),
            (bin_key("data"), M::F64(0.5)),
            (bin_key("dtype"), M::from("<f8")),
        ]);
        assert_eq!(from_msgpack(m).unwrap(), Value::Float(0.5));
    }

    #[test]
    fn bad_arrays_are_errors_not_panics() {
        let m = M::Map(vec![
            (bin_key("__ndarray__"), M::Boolean(true)),
            (bin_key("data"), M::Binary(vec![0; 3])),
            (bin_key("dtype"), M::from("<f4")),
            (bin_key("shape"), M::Array(vec![M::from(2)])),
        ]);
        assert!(from_msgpack(m).is_err());
        assert!(decode(&[0x92, 0x01]).is_err(), "a truncated array is an error");
    }
}
