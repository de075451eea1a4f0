//! `$ref` resolution inside one scope (workflow spec §7).

use std::time::Duration;

use gap_core::{Value, ValueMap};
use indexmap::IndexMap;

use crate::error::ExecError;
use crate::trace::{Trace, epoch_secs};
use crate::workflow::{Input, RefPath, Segment};

/// How long `latest()` waits for a streaming node's first value.
pub const STREAM_FIRST_VALUE_TIMEOUT: Duration = Duration::from_secs(60);

/// Resolves every input of a node against the scope's outputs.
pub async fn resolve_inputs(
    inputs: &IndexMap<String, Input>,
    outputs: &ValueMap,
    reader: (&Trace, &str),
) -> Result<ValueMap, ExecError> {
    let mut resolved = ValueMap::with_capacity(inputs.len());
    for (k, input) in inputs {
        resolved.insert(k.clone(), resolve_input(input, outputs, reader).await?);
    }
    Ok(resolved)
}

async fn resolve_input(input: &Input, outputs: &ValueMap, reader: (&Trace, &str)) -> Result<Value, ExecError> {
    match input {
        Input::Literal(v) => Ok(v.clone()),
        Input::Ref(r) => resolve_ref(r, outputs, reader).await,
        Input::List(items) => {
            let mut out = Vec::with_capacity(items.len());
            for item in items {
                out.push(Box::pin(resolve_input(item, outputs, reader)).await?);
            }
            Ok(Value::List(out))
        }
    }
}

/// Resolves one ref. A stream at the head is read with `latest()` first (the read is traced).
pub async fn resolve_ref(r: &RefPath, outputs: &ValueMap, (trace, node): (&Trace, &str)) -> Result<Value, ExecError> {
    let head = outputs.get(&r.head).ok_or_else(|| {
        ExecError::pipeline(format!(
            "$ref '{}': unknown node '{}' in current scope (it has not run yet)",
            r.raw, r.head
        ))
    })?;
    let mut current = match head {
        Value::Stream(s) => {
            let (v, _) = s.latest_with_age(STREAM_FIRST_VALUE_TIMEOUT).await?;
            trace.stream_read(node, s.name(), &v, epoch_secs());
            v
        }
        other => other.clone(),
    };
    for (i, seg) in r.segments.iter().enumerate() {
        current = step(current, seg).map_err(|why| {
            ExecError::pipeline(format!("$ref '{}': at segment {} ({}): {why}", r.raw, i + 1, seg_text(seg)))
        })?;
    }
    Ok(current)
}

fn seg_text(seg: &Segment) -> String {
    match seg {
        Segment::Index(i) => i.to_string(),
        Segment::Key(k) => k.clone(),
    }
}

fn step(value: Value, seg: &Segment) -> Result<Value, String> {
    match (seg, value) {
        (Segment::Index(i), Value::List(mut items)) => {
            let len = items.len() as i64;
            let idx = if *i < 0 { len + i } else { *i };
            if idx < 0 || idx >= len {
                return Err(format!("index {i} out of range for a list of {len}"));
            }
            Ok(items.swap_remove(idx as usize))
        }
        (Segment::Index(i), other) => Err(format!("index {i} applied to a {}, not a list", other.kind())),
        (Segment::Key(k), Value::Map(mut m)) => m.swap_remove(k).ok_or_else(|| {
            let keys: Vec<&str> = m.keys().map(String::as_str).collect();
            format!("no field '{k}' (fields: {})", keys.join(", "))
        }),
        (Segment::Key(k), Value::Null) => Err(format!("field '{k}' of null")),
        (Segment::Key(k), other) => Err(format!("field '{k}' of a {}", other.kind())),
    }
}
