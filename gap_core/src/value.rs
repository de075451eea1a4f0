//! The dynamic [`Value`] that flows along graph edges: JSON-like data plus n-d arrays and
//! stream handles.
//!
//! Tools take a [`ValueMap`] of named arguments and return a `Value`. Images and point clouds
//! travel as [`NdArray`]s (raw C-order bytes plus a numpy dtype and shape), so they cross the
//! msgpack wire (openpi, stdio bundles) and land in traces (`.npy`, `.png`) without conversion.

use std::fmt;
use std::sync::Arc;

use indexmap::IndexMap;

use crate::stream::StreamHandle;

/// Named values in insertion order (tool arguments, node outputs, JSON objects).
pub type ValueMap = IndexMap<String, Value>;

/// A dynamically typed value.
#[derive(Clone, Default)]
pub enum Value {
    /// JSON `null`, Rhai `()`.
    #[default]
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Arc<Vec<u8>>),
    List(Vec<Value>),
    Map(ValueMap),
    /// A typed n-dimensional array (images, depth maps, point clouds).
    Array(NdArray),
    /// A live stream (the observation stream or a streaming node's slot); read with `latest()`.
    Stream(StreamHandle),
}

impl Value {
    /// The name of this value's kind, for error messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Null => "null",
            Value::Bool(_) => "bool",
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "string",
            Value::Bytes(_) => "bytes",
            Value::List(_) => "list",
            Value::Map(_) => "map",
            Value::Array(_) => "ndarray",
            Value::Stream(_) => "stream",
        }
    }

    pub fn is_null(&self) -> bool {
        matches!(self, Value::Null)
    }

    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Value::Bool(b) => Some(*b),
            _ => None,
        }
    }

    /// Integers and floats alike, as `f64`.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            Value::Array(a) if a.len() == 1 => a.to_f64_vec().ok().and_then(|v| v.first().copied()),
            _ => None,
        }
    }

    /// Integers, and floats with no fractional part.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Value::Int(i) => Some(*i),
            Value::Float(f) if f.fract() == 0.0 && f.is_finite() => Some(*f as i64),
            _ => None,
        }
    }

    pub fn as_map(&self) -> Option<&ValueMap> {
        match self {
            Value::Map(m) => Some(m),
            _ => None,
        }
    }

    pub fn as_list(&self) -> Option<&[Value]> {
        match self {
            Value::List(l) => Some(l),
            _ => None,
        }
    }

    pub fn as_array(&self) -> Option<&NdArray> {
        match self {
            Value::Array(a) => Some(a),
            _ => None,
        }
    }

    /// A field of a map, or `None`.
    pub fn get(&self, key: &str) -> Option<&Value> {
        self.as_map().and_then(|m| m.get(key))
    }

    /// A list of numbers (a JSON list or a 1-d array) as `f64`s.
    pub fn to_f64_vec(&self) -> Option<Vec<f64>> {
        match self {
            Value::List(items) => items.iter().map(Value::as_f64).collect(),
            Value::Array(a) => a.to_f64_vec().ok(),
            _ => None,
        }
    }

    /// Builds a map value from `(key, value)` pairs.
    pub fn map<K: Into<String>>(pairs: impl IntoIterator<Item = (K, Value)>) -> Value {
        Value::Map(pairs.into_iter().map(|(k, v)| (k.into(), v)).collect())
    }

    /// The Python-`str()`-like form used when a routed value is not a string
    /// (`true` → `"True"`, workflow spec §5).
    pub fn route_key(&self) -> String {
        match self {
            Value::Str(s) => s.clone(),
            Value::Bool(true) => "True".into(),
            Value::Bool(false) => "False".into(),
            Value::Null => "None".into(),
            Value::Int(i) => i.to_string(),
            Value::Float(f) => format_float(*f),
            other => other.to_json().to_string(),
        }
    }

    /// Converts to JSON; arrays become nested lists, bytes a list of numbers, streams a marker string.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value as J;
        match self {
            Value::Null => J::Null,
            Value::Bool(b) => J::Bool(*b),
            Value::Int(i) => J::from(*i),
            Value::Float(f) => serde_json::Number::from_f64(*f).map_or(J::Null, J::Number),
            Value::Str(s) => J::String(s.clone()),
            Value::Bytes(b) => J::Array(b.iter().map(|x| J::from(*x)).collect()),
            Value::List(l) => J::Array(l.iter().map(Value::to_json).collect()),
            Value::Map(m) => J::Object(m.iter().map(|(k, v)| (k.clone(), v.to_json())).collect()),
            Value::Array(a) => a.to_json(),
            Value::Stream(s) => J::String(format!("<stream {}>", s.name())),
        }
    }
}

fn format_float(f: f64) -> String {
    if f.fract() == 0.0 && f.is_finite() && f.abs() < 1e16 { format!("{f:.1}") } else { f.to_string() }
}

impl From<&serde_json::Value> for Value {
    fn from(j: &serde_json::Value) -> Self {
        use serde_json::Value as J;
        match j {
            J::Null => Value::Null,
            J::Bool(b) => Value::Bool(*b),
            J::Number(n) => match n.as_i64() {
                Some(i) => Value::Int(i),
                None => Value::Float(n.as_f64().unwrap_or(f64::NAN)),
            },
            J::String(s) => Value::Str(s.clone()),
            J::Array(a) => Value::List(a.iter().map(Value::from).collect()),
            J::Object(o) => Value::Map(o.iter().map(|(k, v)| (k.clone(), Value::from(v))).collect()),
        }
    }
}

impl From<serde_json::Value> for Value {
    fn from(j: serde_json::Value) -> Self {
        Value::from(&j)
    }
}

macro_rules! value_from {
    ($($t:ty => $variant:ident as $conv:ty),* $(,)?) => {
        $(impl From<$t> for Value {
            fn from(v: $t) -> Self {
                Value::$variant(<$conv>::from(v))
            }
        })*
    };
}
value_from!(bool => Bool as bool, i32 => Int as i64, i64 => Int as i64, u32 => Int as i64,
    f32 => Float as f64, f64 => Float as f64, String => Str as String, &str => Str as String);

impl From<usize> for Value {
    fn from(v: usize) -> Self {
        Value::Int(i64::try_from(v).unwrap_or(i64::MAX))
    }
}

impl From<Vec<Value>> for Value {
    fn from(v: Vec<Value>) -> Self {
        Value::List(v)
    }
}

impl From<ValueMap> for Value {
    fn from(m: ValueMap) -> Self {
        Value::Map(m)
    }
}

impl From<NdArray> for Value {
    fn from(a: NdArray) -> Self {
        Value::Array(a)
    }
}

impl From<Vec<f64>> for Value {
    fn from(v: Vec<f64>) -> Self {
        Value::List(v.into_iter().map(Value::Float).collect())
    }
}

impl PartialEq for Value {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Value::Null, Value::Null) => true,
            (Value::Bool(a), Value::Bool(b)) => a == b,
            (Value::Int(a), Value::Int(b)) => a == b,
            (Value::Float(a), Value::Float(b)) => a == b,
            (Value::Int(a), Value::Float(b)) | (Value::Float(b), Value::Int(a)) => (*a as f64) == *b,
            (Value::Str(a), Value::Str(b)) => a == b,
            (Value::Bytes(a), Value::Bytes(b)) => a == b,
            (Value::List(a), Value::List(b)) => a == b,
            (Value::Map(a), Value::Map(b)) => a == b,
            (Value::Array(a), Value::Array(b)) => a == b,
            (Value::Stream(a), Value::Stream(b)) => a.same_stream(b),
            _ => false,
        }
    }
}

impl fmt::Debug for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Array(a) => write!(f, "{a:?}"),
            Value::Bytes(b) => write!(f, "<bytes len={}>", b.len()),
            Value::Stream(s) => write!(f, "<stream {}>", s.name()),
            other => write!(f, "{}", other.to_json()),
        }
    }
}

/// Element type of an [`NdArray`], named by its numpy dtype string.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum DType {
    Bool,
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    I64,
    U64,
    F32,
    F64,
}

impl DType {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            DType::Bool | DType::U8 | DType::I8 => 1,
            DType::U16 | DType::I16 => 2,
            DType::U32 | DType::I32 | DType::F32 => 4,
            DType::I64 | DType::U64 | DType::F64 => 8,
        }
    }

    /// The little-endian numpy dtype string (`"<f4"`, `"|u1"`).
    pub fn numpy_str(self) -> &'static str {
        match self {
            DType::Bool => "|b1",
            DType::U8 => "|u1",
            DType::I8 => "|i1",
            DType::U16 => "<u2",
            DType::I16 => "<i2",
            DType::U32 => "<u4",
            DType::I32 => "<i4",
            DType::I64 => "<i8",
            DType::U64 => "<u8",
            DType::F32 => "<f4",
            DType::F64 => "<f8",
        }
    }

    /// The short numpy name (`float32`, `uint8`) used in trace summaries.
    pub fn name(self) -> &'static str {
        match self {
            DType::Bool => "bool",
            DType::U8 => "uint8",
            DType::I8 => "int8",
            DType::U16 => "uint16",
            DType::I16 => "int16",
            DType::U32 => "uint32",
            DType::I32 => "int32",
            DType::I64 => "int64",
            DType::U64 => "uint64",
            DType::F32 => "float32",
            DType::F64 => "float64",
        }
    }

    /// Parses a numpy dtype string; accepts `<`, `|`, `=` byte orders and bare names.
    pub fn parse(s: &str) -> Option<DType> {
        let body = s.trim_start_matches(['<', '|', '=']);
        Some(match body {
            "b1" | "bool" | "?" => DType::Bool,
            "u1" | "uint8" | "B" => DType::U8,
            "i1" | "int8" | "b" => DType::I8,
            "u2" | "uint16" => DType::U16,
            "i2" | "int16" => DType::I16,
            "u4" | "uint32" => DType::U32,
            "i4" | "int32" => DType::I32,
            "i8" | "int64" => DType::I64,
            "u8" | "uint64" => DType::U64,
            "f4" | "float32" => DType::F32,
            "f8" | "float64" => DType::F64,
            _ => return None,
        })
    }
}

/// Why an [`NdArray`] could not be built or read.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[non_exhaustive]
pub enum ArrayError {
    #[error("array data has {actual} bytes, but shape {shape:?} of {dtype} needs {expected}")]
    SizeMismatch { shape: Vec<usize>, dtype: &'static str, expected: usize, actual: usize },
    #[error("unsupported dtype {0:?}")]
    UnsupportedDtype(String),
}

/// An n-d array: raw little-endian C-order bytes, a dtype and a shape.
///
/// The data is shared (`Arc`), so passing an image along many edges never copies it.
#[derive(Clone, PartialEq)]
pub struct NdArray {
    dtype: DType,
    shape: Vec<usize>,
    data: Arc<Vec<u8>>,
}

impl NdArray {
    /// Wraps raw bytes; fails when their length does not match the shape.
    pub fn from_bytes(dtype: DType, shape: Vec<usize>, data: Vec<u8>) -> Result<Self, ArrayError> {
        let expected = shape.iter().product::<usize>() * dtype.size();
        if expected != data.len() {
            return Err(ArrayError::SizeMismatch { shape, dtype: dtype.name(), expected, actual: data.len() });
        }
        Ok(NdArray { dtype, shape, data: Arc::new(data) })
    }

    pub fn from_u8(shape: Vec<usize>, data: Vec<u8>) -> Result<Self, ArrayError> {
        Self::from_bytes(DType::U8, shape, data)
    }

    pub fn from_f32(shape: Vec<usize>, data: &[f32]) -> Result<Self, ArrayError> {
        Self::from_bytes(DType::F32, shape, data.iter().flat_map(|x| x.to_le_bytes()).collect())
    }

    pub fn from_f64(shape: Vec<usize>, data: &[f64]) -> Result<Self, ArrayError> {
        Self::from_bytes(DType::F64, shape, data.iter().flat_map(|x| x.to_le_bytes()).collect())
    }

    pub fn from_i32(shape: Vec<usize>, data: &[i32]) -> Result<Self, ArrayError> {
        Self::from_bytes(DType::I32, shape, data.iter().flat_map(|x| x.to_le_bytes()).collect())
    }

    pub fn dtype(&self) -> DType {
        self.dtype
    }

    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    pub fn bytes(&self) -> &[u8] {
        &self.data
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every element converted to `f64`, in C order.
    pub fn to_f64_vec(&self) -> Result<Vec<f64>, ArrayError> {
        let d = &self.data[..];
        let chunks = |n: usize| d.chunks_exact(n);
        Ok(match self.dtype {
            DType::Bool | DType::U8 => d.iter().map(|&x| f64::from(x)).collect(),
            DType::I8 => d.iter().map(|&x| f64::from(x as i8)).collect(),
            DType::U16 => chunks(2).map(|c| f64::from(u16::from_le_bytes([c[0], c[1]]))).collect(),
            DType::I16 => chunks(2).map(|c| f64::from(i16::from_le_bytes([c[0], c[1]]))).collect(),
            DType::U32 => chunks(4).map(|c| f64::from(u32::from_le_bytes(arr4(c)))).collect(),
            DType::I32 => chunks(4).map(|c| f64::from(i32::from_le_bytes(arr4(c)))).collect(),
            DType::F32 => chunks(4).map(|c| f64::from(f32::from_le_bytes(arr4(c)))).collect(),
            DType::I64 => chunks(8).map(|c| i64::from_le_bytes(arr8(c)) as f64).collect(),
            DType::U64 => chunks(8).map(|c| u64::from_le_bytes(arr8(c)) as f64).collect(),
            DType::F64 => chunks(8).map(|c| f64::from_le_bytes(arr8(c))).collect(),
        })
    }

    /// Every element as `f32` (convenience for images and point clouds).
    pub fn to_f32_vec(&self) -> Result<Vec<f32>, ArrayError> {
        match self.dtype {
            DType::F32 => Ok(self.data.chunks_exact(4).map(|c| f32::from_le_bytes(arr4(c))).collect()),
            _ => Ok(self.to_f64_vec()?.into_iter().map(|x| x as f32).collect()),
        }
    }

    /// Nested JSON lists in C order.
    pub fn to_json(&self) -> serde_json::Value {
        let flat = self.to_f64_vec().unwrap_or_default();
        let integral = !matches!(self.dtype, DType::F32 | DType::F64);
        let scalar = |x: f64| -> serde_json::Value {
            if self.dtype == DType::Bool {
                serde_json::Value::Bool(x != 0.0)
            } else if integral {
                serde_json::Value::from(x as i64)
            } else {
                serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number)
            }
        };
        fn nest(shape: &[usize], flat: &[f64], scalar: &dyn Fn(f64) -> serde_json::Value) -> serde_json::Value {
            match shape {
                [] => flat.first().map_or(serde_json::Value::Null, |x| scalar(*x)),
                [n] => serde_json::Value::Array(flat.iter().take(*n).map(|x| scalar(*x)).collect()),
                [n, rest @ ..] => {
                    let stride: usize = rest.iter().product();
                    serde_json::Value::Array(
                        (0..*n).map(|i| nest(rest, flat.get(i * stride..).unwrap_or(&[]), scalar)).collect(),
                    )
                }
            }
        }
        nest(&self.shape, &flat, &scalar)
    }
}

fn arr4(c: &[u8]) -> [u8; 4] {
    [c[0], c[1], c[2], c[3]]
}

fn arr8(c: &[u8]) -> [u8; 8] {
    [c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]
}

impl fmt::Debug for NdArray {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let dims: Vec<String> = self.shape.iter().map(usize::to_string).collect();
        let tuple = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
        write!(f, "<ndarray shape={tuple} dtype={}>", self.dtype.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_summary_matches_numpy_repr() {
        let a = NdArray::from_u8(vec![2, 3, 3], vec![0; 18]).unwrap();
        assert_eq!(format!("{a:?}"), "<ndarray shape=(2, 3, 3) dtype=uint8>");
        let b = NdArray::from_f32(vec![4], &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(format!("{b:?}"), "<ndarray shape=(4,) dtype=float32>");
    }

    #[test]
    fn array_rejects_wrong_size() {
        let err = NdArray::from_bytes(DType::F32, vec![2, 2], vec![0; 8]).unwrap_err();
        assert!(matches!(err, ArrayError::SizeMismatch { expected: 16, actual: 8, .. }));
    }

    #[test]
    fn array_to_json_nests_c_order() {
        let a = NdArray::from_i32(vec![2, 2], &[1, 2, 3, 4]).unwrap();
        assert_eq!(a.to_json(), serde_json::json!([[1, 2], [3, 4]]));
    }

    #[test]
    fn route_key_follows_python_str() {
        assert_eq!(Value::Bool(true).route_key(), "True");
        assert_eq!(Value::Int(3).route_key(), "3");
        assert_eq!(Value::Float(2.0).route_key(), "2.0");
        assert_eq!(Value::from("x").route_key(), "x");
    }

    #[test]
    fn json_round_trip_keeps_numbers_typed() {
        let j = serde_json::json!({"a": 1, "b": 1.5, "c": [true, null, "s"]});
        let v = Value::from(&j);
        assert_eq!(v.get("a"), Some(&Value::Int(1)));
        assert_eq!(v.to_json(), j);
    }

    #[test]
    fn dtype_strings_round_trip() {
        for d in [DType::Bool, DType::U8, DType::I32, DType::I64, DType::F32, DType::F64] {
            assert_eq!(DType::parse(d.numpy_str()), Some(d));
            assert_eq!(DType::parse(d.name()), Some(d));
        }
    }
}
