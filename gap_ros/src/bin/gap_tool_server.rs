//! A small node that serves test tools over CallTool (`test.echo`, `test.add`, `test.noop`,
//! `test.sleep`, `test.fail`, `test.big`, `test.image`, `test.params`, `test.log`), for gap_ros's tests and
//! benchmark, and as a demo: `gap_tool_server [--ros-args ...]`. Prints `READY <node>` once
//! serving.
//!
//! Parameters (`ros2 param list /gap_tool_server`):
//! - `sleep_scale` (double, 1.0): factor on the `secs` of `test.sleep`; can be set while running;
//! - `max_list_len` (integer, 10000000, read-only): the largest `n` `test.big` accepts;
//! - `use_sim_time`, as on every node.
//! - `managed` (bool, default false): run as a managed (lifecycle) node. It starts
//!   `unconfigured`; `configure` builds the tools, `activate` serves them and publishes their
//!   catalog, `deactivate` withdraws them (services gone, empty catalog), `cleanup` drops them,
//!   `shutdown` ends in `finalized`. Drive it with `ros2 lifecycle set /gap_tool_server
//!   configure` (see docs/lifecycle.md).
//! - `diagnostic_updater.period` (seconds, default 1.0), `diagnostic_updater.use_fqn`: its
//!   `/diagnostics` (status `<node>: tools`: tools served and calls served; managed, also
//!   `<node>: lifecycle`).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use gap_core::stop::StopSignals;
use gap_core::{FailureKind, FnTool, NdArray, Provider, ToolDescriptor, ToolError, ToolRegistry, Value};
use gap_ros::diagnostics::{Diagnostics, DiagnosticsOptions, Status};
use gap_ros::lifecycle::{CallbackReturn, Lifecycle, LifecycleGate, State};
use gap_ros::node::GapNode;
use gap_ros::params::ParamDecl;
use gap_ros::tool_server::{ToolServer, serve_registry, service_mapping_from_env};
use ros2_client::parameters::ParameterValue;
use ros2_client::service::ServiceMapping;
use serde_json::json;

const USAGE: &str =
    "usage: gap_tool_server [--ros-args -r __ns:=/x -r __node:=name -p name:=value --params-file f.yaml]";

fn managed_decl(managed: bool) -> ParamDecl {
    ParamDecl::new("managed", ParameterValue::Boolean(managed))
        .description("Start unconfigured as a lifecycle node; serve the tools only while active")
        .read_only()
}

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
    let log = ToolDescriptor::new("test.log", "Writes `message` to the node's log (stderr and /rosout) at info")
        .with_schema(json!({
            "type": "object", "properties": {"message": {"type": "string"}}, "required": ["message"],
            "additionalProperties": false
        }));
    r.register(
        Arc::new(FnTool::blocking(log, |_, a| {
            let message = a.get("message").and_then(Value::as_str).unwrap_or_default();
            tracing::info!("{message}");
            Ok(Value::Null)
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
    let rosout = gap_ros::rosout::init_logging_from_env();
    match run(rosout).await {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gap_tool_server: {e}");
            std::process::ExitCode::from(2)
        }
    }
}

async fn run(rosout: gap_ros::rosout::Rosout) -> Result<(), Box<dyn std::error::Error>> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let args = gap_ros::args::parse(&argv)?;
    if args.user_args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return Ok(());
    }
    if let Some(other) = args.user_args.first() {
        return Err(format!("unknown argument `{other}`\n{USAGE}").into());
    }
    let params =
        args.parameters_for(&args.namespace_or("/"), args.node_name_or(NODE_NAME), |p| std::fs::read_to_string(p))?;
    let managed = match params.iter().rev().find(|(n, _)| n == "managed").map(|(_, v)| v) {
        None => false,
        Some(ParameterValue::Boolean(b)) => *b,
        Some(other) => return Err(format!("parameter 'managed' must be true or false, not {other:?}").into()),
    };
    let diagnostics_options = DiagnosticsOptions::new("none").with_parameters(&params)?;
    let mut declared = parameters();
    declared.push(managed_decl(managed));
    declared.extend(diagnostics_options.parameters());
    let node = GapNode::with_parameters(NODE_NAME, "/", args, gap_ros::node::domain_id_from_env()?, declared)?;
    let _rosout = rosout.attach(&node)?;
    let mapping = service_mapping_from_env();
    let tools = Arc::new(Mutex::new(Tools::default()));
    let diagnostics = Diagnostics::start(&node, diagnostics_options)?;

    if !managed {
        let registry = Arc::new(registry(&node)?);
        let server = serve_registry(&node, registry.clone(), &[], mapping)?;
        *lock(&tools) = Tools { registry: Some(registry), server: Some(server), serving: true, calls_before: 0 };
        add_tools_status(&diagnostics, &tools, None);
        let stop = StopSignals::install()?;
        println!("READY {}", node.fully_qualified_name());
        stop.stopped().await;
        return Ok(());
    }

    let lifecycle = managed_lifecycle(&node, &tools, mapping).serve(&node, mapping)?;
    let gate = lifecycle.gate();
    add_tools_status(&diagnostics, &tools, Some(gate.clone()));
    diagnostics.add("lifecycle", move || {
        let state = gate.state();
        let status = match state {
            State::Active | State::Inactive | State::Unconfigured => Status::ok(format!("{state}")),
            State::Finalized => Status::warn("finalized: restart the node to use it again"),
            _ => Status::ok(format!("in transition: {state}")),
        };
        status.with("state", state).with("state id", state.id())
    });
    let stop = StopSignals::install()?;
    println!("READY {}", node.fully_qualified_name());
    stop.stopped().await;
    // As rclcpp's LifecycleNode on destruction: shut down unless finalized already.
    if lifecycle.state() != State::Finalized {
        let _ = lifecycle.shutdown().await;
    }
    Ok(())
}

const NODE_NAME: &str = "gap_tool_server";

/// The tools and their server, as the lifecycle moves.
#[derive(Default)]
struct Tools {
    /// Built by `configure`, dropped by `cleanup`/`shutdown`.
    registry: Option<Arc<ToolRegistry>>,
    /// Serving, or withdrawn (kept for its catalog publisher, which holds the empty catalog).
    server: Option<ToolServer>,
    serving: bool,
    /// Calls served by servers already dropped.
    calls_before: u64,
}

impl Tools {
    fn calls_served(&self) -> u64 {
        self.calls_before + self.server.as_ref().map_or(0, ToolServer::calls_served)
    }

    fn replace_server(&mut self, server: Option<ToolServer>) {
        if let Some(old) = self.server.take() {
            self.calls_before += old.calls_served();
        }
        self.server = server;
    }

    fn withdraw(&mut self) -> Result<(), gap_ros::tool_server::ServeError> {
        if let (true, Some(server)) = (self.serving, self.server.as_mut()) {
            self.serving = false;
            server.withdraw()?;
        }
        Ok(())
    }

    /// cleanup/shutdown: withdraw if serving, then drop everything.
    fn drop_all(&mut self) -> Result<(), gap_ros::tool_server::ServeError> {
        let withdrawn = self.withdraw();
        self.replace_server(None);
        self.registry = None;
        withdrawn
    }
}

fn lock(tools: &Mutex<Tools>) -> std::sync::MutexGuard<'_, Tools> {
    tools.lock().unwrap_or_else(|p| p.into_inner())
}

/// Reports `<node>: tools`: how many are served and how many calls they answered.
fn add_tools_status(diagnostics: &Diagnostics, tools: &Arc<Mutex<Tools>>, gate: Option<LifecycleGate>) {
    let tools = tools.clone();
    diagnostics.add("tools", move || {
        let t = lock(&tools);
        let served = if t.serving { t.server.as_ref().map_or(0, |s| s.catalog().tools.len()) } else { 0 };
        let status = match (&gate, t.serving) {
            (_, true) => Status::ok(format!("serving {served} tools")),
            (Some(gate), false) => Status::ok(format!("not serving: the node is {}", gate.state())),
            (None, false) => Status::error("not serving"),
        };
        status.with("tools served", served).with("calls served", t.calls_served())
    });
}

fn result(what: &str, r: Result<(), String>) -> CallbackReturn {
    match r {
        Ok(()) => CallbackReturn::Success,
        Err(e) => {
            tracing::error!("{what}: {e}");
            CallbackReturn::Failure
        }
    }
}

fn managed_lifecycle(node: &GapNode, tools: &Arc<Mutex<Tools>>, mapping: ServiceMapping) -> Lifecycle {
    let (t_configure, t_activate, t_deactivate, t_cleanup, t_shutdown) =
        (tools.clone(), tools.clone(), tools.clone(), tools.clone(), tools.clone());
    let node = node.clone();
    let configure_node = node.clone();
    Lifecycle::new()
        .on_configure(move |_| {
            let (tools, node) = (t_configure.clone(), configure_node.clone());
            async move {
                result(
                    "configure",
                    registry(&node).map(|r| lock(&tools).registry = Some(Arc::new(r))).map_err(|e| e.to_string()),
                )
            }
        })
        .on_activate(move |_| {
            let (tools, node) = (t_activate.clone(), node.clone());
            async move {
                let mut t = lock(&tools);
                let Some(registry) = t.registry.clone() else {
                    return result("activate", Err("no tools: not configured".into()));
                };
                let served = serve_registry(&node, registry, &[], mapping).map_err(|e| e.to_string());
                result(
                    "activate",
                    served.map(|server| {
                        t.replace_server(Some(server));
                        t.serving = true;
                    }),
                )
            }
        })
        .on_deactivate(move |_| {
            let tools = t_deactivate.clone();
            async move { result("deactivate", lock(&tools).withdraw().map_err(|e| e.to_string())) }
        })
        .on_cleanup(move |_| {
            let tools = t_cleanup.clone();
            async move { result("cleanup", lock(&tools).drop_all().map_err(|e| e.to_string())) }
        })
        .on_shutdown(move |_| {
            let tools = t_shutdown.clone();
            async move { result("shutdown", lock(&tools).drop_all().map_err(|e| e.to_string())) }
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/nodes.md lists every parameter the node declares.
    #[test]
    fn the_node_reference_lists_every_parameter() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/nodes.md")).unwrap_or_default();
        let mut decls = parameters();
        decls.push(managed_decl(false));
        decls.extend(DiagnosticsOptions::new("").parameters());
        decls.push(ParamDecl::use_sim_time());
        assert!(decls.iter().all(|d| !d.description.is_empty()), "every parameter has a description");
        let unlisted = gap_ros::testing::unlisted_parameters(&doc, NODE_NAME, &decls);
        assert!(unlisted.is_empty(), "docs/nodes.md does not list {NODE_NAME}'s {unlisted:?}");
    }
}
