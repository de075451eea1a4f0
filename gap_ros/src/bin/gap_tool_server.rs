//! A small node that serves test tools over CallTool (`test.echo`, `test.add`, `test.noop`,
//! `test.sleep`, `test.fail`, `test.big`, `test.image`), for gap_ros's tests and benchmark,
//! and as a demo: `gap_tool_server [--ros-args ...]`. Prints `READY <node>` once serving.

use std::sync::Arc;
use std::time::Duration;

use gap_core::{FailureKind, FnTool, NdArray, Provider, ToolDescriptor, ToolError, ToolRegistry, Value};
use serde_json::json;

fn registry() -> Result<ToolRegistry, Box<dyn std::error::Error>> {
    let mut r = ToolRegistry::new();
    let any = json!({"type": "object", "additionalProperties": true});
    r.register(
        Arc::new(FnTool::new(
            ToolDescriptor::new("test.echo", "Returns its arguments").with_schema(any.clone()),
            |_, a| Box::pin(async move { Ok(Value::Map(a)) }),
        )),
        Provider::Builtin,
    )?;
    r.register(
        Arc::new(FnTool::new(ToolDescriptor::new("test.noop", "Does nothing"), |_, _| {
            Box::pin(async { Ok(Value::Null) })
        })),
        Provider::Builtin,
    )?;
    let add = ToolDescriptor::new("test.add", "a + b").with_schema(json!({
        "type": "object",
        "properties": {"a": {"type": "number"}, "b": {"type": "number"}},
        "required": ["a", "b"], "additionalProperties": false
    }));
    r.register(
        Arc::new(FnTool::blocking(add, |_, a| {
            let x = |k: &str| a.get(k).and_then(Value::as_f64).unwrap_or(0.0);
            Ok(Value::map([("sum", Value::Float(x("a") + x("b")))]))
        })),
        Provider::Builtin,
    )?;
    let sleep = ToolDescriptor::new("test.sleep", "Sleeps `secs` seconds").with_schema(json!({
        "type": "object", "properties": {"secs": {"type": "number"}}, "required": ["secs"], "additionalProperties": false
    }));
    r.register(
        Arc::new(FnTool::new(sleep, |ctx, a| {
            let secs = a.get("secs").and_then(Value::as_f64).unwrap_or(0.0).clamp(0.0, 3600.0);
            Box::pin(async move {
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs_f64(secs)) => Ok(Value::map([("slept", Value::Float(secs))])),
                    _ = ctx.cancel_token().cancelled() => Err(ToolError::Cancelled),
                }
            })
        })),
        Provider::Builtin,
    )?;
    r.register(
        Arc::new(FnTool::blocking(
            ToolDescriptor::new("test.fail", "Always fails with PerceptionFailed")
                .with_tags(["perception", "privileged"]),
            |_, _| Err(ToolError::of_kind(FailureKind::Perception, "test.fail", "no cube in view")),
        )),
        Provider::Builtin,
    )?;
    r.register(
        Arc::new(FnTool::blocking(
            ToolDescriptor::new("test.image", "Inverts a uint8 image").with_schema(json!({
                "type": "object", "properties": {"image": {}}, "required": ["image"], "additionalProperties": false
            })),
            |_, a| {
                let img = a
                    .get("image")
                    .and_then(Value::as_array)
                    .ok_or_else(|| ToolError::argument("test.image", "image must be an n-d array"))?;
                let inverted = img.bytes().iter().map(|b| 255 - b).collect();
                let out = NdArray::from_bytes(img.dtype(), img.shape().to_vec(), inverted)
                    .map_err(|e| ToolError::failed("test.image", e.to_string()))?;
                Ok(Value::map([
                    ("image", Value::Array(out)),
                    ("shape", Value::List(img.shape().iter().map(|d| Value::from(*d)).collect())),
                ]))
            },
        )),
        Provider::Builtin,
    )?;
    r.register(
        Arc::new(FnTool::blocking(
            ToolDescriptor::new("test.big", "A list of n floats").with_schema(json!({
                "type": "object", "properties": {"n": {"type": "integer"}}, "required": ["n"], "additionalProperties": false
            })),
            |_, a| {
                let n = a.get("n").and_then(Value::as_i64).unwrap_or(0).clamp(0, 10_000_000) as usize;
                Ok(Value::map([("values", Value::List((0..n).map(|i| Value::Float(i as f64)).collect())), ("n", Value::from(n))]))
            },
        )),
        Provider::Builtin,
    )?;
    Ok(r)
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    match run().await {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gap_tool_server: {e}");
            std::process::ExitCode::from(2)
        }
    }
}

async fn run() -> Result<(), Box<dyn std::error::Error>> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let args = gap_ros::args::parse(&argv)?;
    let node = gap_ros::node::GapNode::from_env("gap_tool_server", "/", args)?;
    let server = gap_ros::tool_server::serve_registry(
        &node,
        Arc::new(registry()?),
        &[],
        gap_ros::tool_server::service_mapping_from_env(),
    )?;
    println!("READY {}", server.catalog().node);
    tokio::signal::ctrl_c().await?;
    drop(server);
    Ok(())
}
