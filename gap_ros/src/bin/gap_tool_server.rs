//! A small node that serves test tools over CallTool (`test.echo`, `test.add`, `test.noop`,
//! `test.sleep`, `test.fail`, `test.big`, `test.image`, `test.params`), for gap_ros's tests and
//! benchmark, and as a demo: `gap_tool_server [--ros-args ...]`. Prints `READY <node>` once
//! serving.
//!
//! Parameters (`ros2 param list /gap_tool_server`):
//! - `sleep_scale` (double, 1.0): factor on the `secs` of `test.sleep`; can be set while running;
//! - `max_list_len` (integer, 10000000, read-only): the largest `n` `test.big` accepts;
//! - `use_sim_time`, as on every node.

use std::sync::Arc;
use std::time::Duration;

use gap_core::{FailureKind, FnTool, NdArray, Provider, ToolDescriptor, ToolError, ToolRegistry, Value};
use gap_ros::node::GapNode;
use gap_ros::params::ParamDecl;
use ros2_client::parameters::ParameterValue;
use serde_json::json;

const USAGE: &str =
    "usage: gap_tool_server [--ros-args -r __ns:=/x -r __node:=name -p name:=value --params-file f.yaml]";

/// The node's parameters.
fn parameters() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new("sleep_scale", ParameterValue::Double(1.0))
            .description("Factor applied to the `secs` argument of test.sleep")
            .constraints(">= 0"),
        ParamDecl::new("max_list_len", ParameterValue::Integer(10_000_000))
            .description("The largest `n` test.big accepts")
            .read_only(),
    ]
}

/// A parameter value as a tool result value.
fn param_json(v: &ParameterValue) -> serde_json::Value {
    use ParameterValue as P;
    match v {
        P::NotSet => serde_json::Value::Null,
        P::Boolean(b) => json!(b),
        P::Integer(i) => json!(i),
        P::Double(d) => json!(d),
        P::String(s) => json!(s),
        P::ByteArray(a) => json!(a),
        P::BooleanArray(a) => json!(a),
        P::IntegerArray(a) => json!(a),
        P::DoubleArray(a) => json!(a),
        P::StringArray(a) => json!(a),
    }
}

fn registry(node: &GapNode) -> Result<ToolRegistry, Box<dyn std::error::Error>> {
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
    let n = node.clone();
    r.register(
        Arc::new(FnTool::new(sleep, move |ctx, a| {
            let scale = match n.parameter("sleep_scale") {
                Some(ParameterValue::Double(s)) => s,
                _ => 1.0,
            };
            let secs = (a.get("secs").and_then(Value::as_f64).unwrap_or(0.0) * scale).clamp(0.0, 3600.0);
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
    let big_node = node.clone();
    r.register(
        Arc::new(FnTool::blocking(
            ToolDescriptor::new("test.big", "A list of n floats").with_schema(json!({
                "type": "object", "properties": {"n": {"type": "integer"}}, "required": ["n"], "additionalProperties": false
            })),
            move |_, a| {
                let max = match big_node.parameter("max_list_len") {
                    Some(ParameterValue::Integer(m)) => m.max(0),
                    _ => 0,
                };
                let n = a.get("n").and_then(Value::as_i64).unwrap_or(0).clamp(0, max) as usize;
                Ok(Value::map([("values", Value::List((0..n).map(|i| Value::Float(i as f64)).collect())), ("n", Value::from(n))]))
            },
        )),
        Provider::Builtin,
    )?;
    let n = node.clone();
    r.register(
        Arc::new(FnTool::blocking(
            ToolDescriptor::new("test.params", "The node's parameters and values"),
            move |_, _| {
                let values: serde_json::Map<String, serde_json::Value> = n
                    .parameter_decls()
                    .map(|d| {
                        (d.name.clone(), n.parameter(&d.name).as_ref().map_or(serde_json::Value::Null, param_json))
                    })
                    .collect();
                Ok(Value::from(serde_json::Value::Object(values)))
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
    if args.user_args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return Ok(());
    }
    if let Some(other) = args.user_args.first() {
        return Err(format!("unknown argument `{other}`\n{USAGE}").into());
    }
    let domain = gap_ros::node::domain_id_from_env()?;
    let node = GapNode::with_parameters("gap_tool_server", "/", args, domain, parameters())?;
    let server = gap_ros::tool_server::serve_registry(
        &node,
        Arc::new(registry(&node)?),
        &[],
        gap_ros::tool_server::service_mapping_from_env(),
    )?;
    println!("READY {}", server.catalog().node);
    tokio::signal::ctrl_c().await?;
    drop(server);
    Ok(())
}
