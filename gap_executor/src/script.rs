//! The sandboxed script runtime: `script` and `router` nodes run Rhai.
//!
//! A script file (`scripts/<name>.rhai`, relative to the workflow directory) defines
//! `fn run(ctx, inputs)` and returns a map. `ctx.tool(name, args)` calls a tool through the
//! registry (guards apply, the call is traced as a sub-call); `ctx.node_id()` and
//! `ctx.cancelled()` are also there. Scripts have no file, network or process access: Rhai ships
//! none, and module imports are disabled. Each call has an operation budget and a wall-time budget
//! (time spent inside `ctx.tool` does not count against it). An error names the file and line.
//!
//! An optional `fn signature()` returning `#{inputs: #{..}, outputs: #{..}}` declares the I/O:
//! inputs not declared are dropped with a warning, and a declared output whose spec is a map with
//! `required: true` (or a plain type string) must be present in the result.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use gap_core::{NdArray, StreamHandle, ToolContext, ToolError, Value, ValueMap};
use rhai::{AST, Dynamic, Engine, EvalAltResult};

use crate::error::ExecError;
use crate::issue::Issue;

/// Budgets of one script call.
#[derive(Clone, Copy, Debug)]
pub struct ScriptLimits {
    pub max_operations: u64,
    pub wall_time: Duration,
}

impl Default for ScriptLimits {
    fn default() -> Self {
        ScriptLimits { max_operations: 50_000_000, wall_time: Duration::from_secs(10) }
    }
}

/// Compiles and runs scripts; compiled ASTs are cached per file.
pub struct ScriptRuntime {
    engine: Engine,
    limits: ScriptLimits,
    cache: Mutex<HashMap<PathBuf, Arc<AST>>>,
}

/// Per-thread budget state read by the engine's progress callback.
struct Budget {
    deadline: Instant,
    cancel: gap_core::CancellationToken,
}

thread_local! {
    static BUDGET: std::cell::RefCell<Option<Budget>> = const { std::cell::RefCell::new(None) };
}

const WALL_TIME_EXCEEDED: &str = "script wall-time budget exceeded";
const CANCELLED: &str = "cancelled";

/// The `ctx` object a script sees.
#[derive(Clone)]
struct ScriptCtx {
    ctx: ToolContext,
    runtime: tokio::runtime::Handle,
    /// A terminal tool error raised inside the script; it is re-raised after the script stops.
    terminal: Arc<Mutex<Option<ToolError>>>,
}

impl ScriptCtx {
    fn call_tool(&mut self, name: &str, args: rhai::Map) -> Result<Dynamic, Box<EvalAltResult>> {
        let args: ValueMap = args.into_iter().map(|(k, v)| (k.to_string(), from_dynamic(v))).collect();
        let started = Instant::now();
        let result = self.runtime.block_on(self.ctx.tool(name, args));
        extend_deadline(started.elapsed());
        match result {
            Ok(v) => Ok(to_dynamic(v)),
            Err(e) if e.is_terminal() => {
                let text = e.to_string();
                *self.terminal.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                Err(Box::new(EvalAltResult::ErrorTerminated(Dynamic::from(text), rhai::Position::NONE)))
            }
            Err(e) => Err(Box::new(EvalAltResult::ErrorRuntime(
                Dynamic::from(format!("{}: {e}", e.type_name())),
                rhai::Position::NONE,
            ))),
        }
    }
}

fn extend_deadline(by: Duration) {
    BUDGET.with(|b| {
        if let Some(b) = b.borrow_mut().as_mut() {
            b.deadline += by;
        }
    });
}

/// The engine every script compiles and runs with: no module imports, bounded operations, call
/// depth, expression depth and data sizes. The validator compiles with the same limits.
fn sandboxed_engine(limits: ScriptLimits) -> Engine {
    let mut engine = Engine::new();
    engine.set_module_resolver(rhai::module_resolvers::DummyModuleResolver::new());
    engine.set_max_operations(limits.max_operations);
    engine.set_max_call_levels(64);
    engine.set_max_expr_depths(128, 64);
    engine.set_max_string_size(16 << 20);
    engine.set_max_array_size(4 << 20);
    engine.set_max_map_size(1 << 20);
    engine
}

/// Result of one script call.
pub struct ScriptOutput {
    pub value: ValueMap,
    /// Inputs the script's signature does not declare (dropped with a warning).
    pub dropped_inputs: Vec<String>,
}

impl ScriptRuntime {
    pub fn new(limits: ScriptLimits) -> Self {
        let mut engine = sandboxed_engine(limits);
        engine.on_progress(|_ops| {
            BUDGET.with(|b| {
                let b = b.borrow();
                let b = b.as_ref()?;
                if b.cancel.is_cancelled() {
                    Some(Dynamic::from(CANCELLED))
                } else if Instant::now() > b.deadline {
                    Some(Dynamic::from(WALL_TIME_EXCEEDED))
                } else {
                    None
                }
            })
        });
        engine.on_print(|s| tracing::info!(target: "gap::script", "{s}"));
        engine.on_debug(|s, src, pos| tracing::debug!(target: "gap::script", "{}:{pos}: {s}", src.unwrap_or("script")));
        register_api(&mut engine);
        ScriptRuntime { engine, limits, cache: Mutex::new(HashMap::new()) }
    }

    fn ast(&self, file: &Path) -> Result<Arc<AST>, ExecError> {
        let mut cache = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(ast) = cache.get(file) {
            return Ok(ast.clone());
        }
        let text = std::fs::read_to_string(file).map_err(|e| ExecError::Script {
            file: file.display().to_string(),
            line: None,
            message: format!("cannot read script: {e}"),
        })?;
        let ast = self.engine.compile(&text).map_err(|e| ExecError::Script {
            file: file.display().to_string(),
            line: e.position().line(),
            message: e.to_string(),
        })?;
        let ast = Arc::new(ast);
        cache.insert(file.to_path_buf(), ast.clone());
        Ok(ast)
    }

    /// Runs `run(ctx, inputs)` of `file` on the current (blocking) thread.
    pub fn run_blocking(
        &self,
        file: &Path,
        display_name: &str,
        ctx: ToolContext,
        inputs: ValueMap,
        runtime: tokio::runtime::Handle,
    ) -> Result<ScriptOutput, ExecError> {
        let ast = self.ast(file)?;
        let script_err =
            |line: Option<usize>, message: String| ExecError::Script { file: display_name.to_string(), line, message };
        let (inputs, dropped_inputs, required_outputs) =
            apply_signature(&self.engine, &ast, inputs).map_err(|m| script_err(None, m))?;
        let cancel = ctx.cancel_token().clone();
        let terminal = Arc::new(Mutex::new(None));
        let sctx = ScriptCtx { ctx, runtime, terminal: terminal.clone() };
        BUDGET.with(|b| *b.borrow_mut() = Some(Budget { deadline: Instant::now() + self.limits.wall_time, cancel }));
        let input_map: rhai::Map = inputs.into_iter().map(|(k, v)| (k.into(), to_dynamic(v))).collect();
        let mut scope = rhai::Scope::new();
        let options = rhai::CallFnOptions::new().eval_ast(true).rewind_scope(true);
        let result = self.engine.call_fn_with_options::<Dynamic>(options, &mut scope, &ast, "run", (sctx, input_map));
        BUDGET.with(|b| *b.borrow_mut() = None);
        if let Some(e) = terminal.lock().unwrap_or_else(|p| p.into_inner()).take() {
            return Err(ExecError::Tool(e));
        }
        let value = result.map_err(|e| map_eval_error(*e, display_name))?;
        let Value::Map(map) = from_dynamic(value.clone()) else {
            return Err(script_err(None, format!("run() must return a map, returned {}", value.type_name())));
        };
        let missing: Vec<&String> = required_outputs.iter().filter(|k| !map.contains_key(*k)).collect();
        if !missing.is_empty() {
            let names: Vec<&str> = missing.iter().map(|s| s.as_str()).collect();
            return Err(script_err(None, format!("run() did not return required output(s): {}", names.join(", "))));
        }
        Ok(ScriptOutput { value: map, dropped_inputs })
    }
}

/// Drops undeclared inputs and lists required outputs, when the script declares `signature()`.
fn apply_signature(
    engine: &Engine,
    ast: &AST,
    inputs: ValueMap,
) -> Result<(ValueMap, Vec<String>, Vec<String>), String> {
    let Some(sig) = signature(engine, ast)?.map(|v| Signature::from_value(&v)) else {
        return Ok((inputs, vec![], vec![]));
    };
    let (kept, dropped): (ValueMap, ValueMap) =
        inputs.into_iter().partition(|(k, _)| sig.variadic || sig.inputs.contains_key(k));
    let required = sig.outputs.iter().filter(|(_, required)| **required).map(|(k, _)| k.clone()).collect();
    Ok((kept, dropped.into_keys().collect(), required))
}

/// The value of `fn signature()`, if the script defines it.
pub fn signature(engine: &Engine, ast: &AST) -> Result<Option<Value>, String> {
    if !ast.iter_functions().any(|f| f.name == "signature" && f.params.is_empty()) {
        return Ok(None);
    }
    let mut scope = rhai::Scope::new();
    let v = engine
        .call_fn_with_options::<Dynamic>(rhai::CallFnOptions::new().eval_ast(false), &mut scope, ast, "signature", ())
        .map_err(|e| format!("signature() failed: {e}"))?;
    Ok(Some(from_dynamic(v)))
}

/// The key of a signature's inputs that accepts any other input (a variadic keyword parameter).
pub const VARIADIC_INPUT: &str = "**";

/// What a script's `fn signature()` declares, for the runtime and the validator (SK3, SK4).
///
/// An input or output spec is a type string (`"Se3Pose"`) or a map (`#{type: "str", required:
/// false}`). Outputs are required unless their map says `required: false`. Inputs are required
/// unless their map says `required: false` or has a `default`, or their type is optional
/// (`"Optional[str]"`, `"str | None"`). An input named `"**"` accepts any input.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Signature {
    /// Declared inputs and whether each is required (the variadic entry excluded).
    pub inputs: indexmap::IndexMap<String, bool>,
    /// Whether the signature declares `"**"`.
    pub variadic: bool,
    /// Declared outputs and whether each is required.
    pub outputs: indexmap::IndexMap<String, bool>,
}

fn optional_type(ty: &str) -> bool {
    let ty = ty.trim();
    ty.starts_with("Optional[") || ty.split('|').skip(1).any(|part| part.trim() == "None")
}

impl Signature {
    /// Reads the value `signature()` returned.
    pub fn from_value(v: &Value) -> Signature {
        let entries = |key: &str| v.get(key).and_then(Value::as_map).cloned().unwrap_or_default();
        let mut sig = Signature::default();
        for (name, spec) in entries("inputs") {
            if name == VARIADIC_INPUT {
                sig.variadic = true;
                continue;
            }
            let required = match &spec {
                Value::Map(m) => {
                    m.get("required").and_then(Value::as_bool).unwrap_or(!m.contains_key("default"))
                        && !m.get("type").and_then(Value::as_str).is_some_and(optional_type)
                }
                Value::Str(ty) => !optional_type(ty),
                _ => true,
            };
            sig.inputs.insert(name, required);
        }
        for (name, spec) in entries("outputs") {
            let required = match &spec {
                Value::Map(m) => m.get("required").and_then(Value::as_bool).unwrap_or(true),
                _ => true,
            };
            sig.outputs.insert(name, required);
        }
        sig
    }
}

/// Compiles `file` and evaluates its `signature()`: `Ok(None)` when it declares none.
pub fn read_signature(file: &Path) -> Result<Option<Signature>, String> {
    let text = std::fs::read_to_string(file).map_err(|e| format!("cannot read {}: {e}", file.display()))?;
    let engine = sandboxed_engine(ScriptLimits::default());
    let ast = engine.compile(&text).map_err(|e| {
        let line = e.position().line().map(|l| format!(":{l}")).unwrap_or_default();
        format!("{}{line}: {}", file.display(), e.0)
    })?;
    Ok(signature(&engine, &ast)?.map(|v| Signature::from_value(&v)))
}

fn map_eval_error(mut err: EvalAltResult, file: &str) -> ExecError {
    while let EvalAltResult::ErrorInFunctionCall(_, _, inner, _) = err {
        err = *inner;
    }
    let line = err.position().line();
    let message = match &err {
        EvalAltResult::ErrorTerminated(token, _) if token.to_string() == CANCELLED => {
            return ExecError::Tool(ToolError::Cancelled);
        }
        EvalAltResult::ErrorTerminated(token, _) => token.to_string(),
        EvalAltResult::ErrorRuntime(value, _) => value.to_string(),
        EvalAltResult::ErrorTooManyOperations(_) => "script operation budget exceeded".to_string(),
        other => other.to_string(),
    };
    ExecError::Script { file: file.to_string(), line, message }
}

/// Validator hook (R1–R3): the script exists, compiles and defines `run(ctx, inputs)`.
pub fn check_script(dir: &Path, script: &str, path: &str) -> Result<(), Issue> {
    let relative = Path::new(script);
    if relative.is_absolute() || relative.components().any(|c| matches!(c, std::path::Component::ParentDir)) {
        return Err(Issue::error(
            "R1",
            path,
            format!("script path '{script}' must be relative and stay inside the workflow directory"),
        ));
    }
    let file = dir.join(script);
    let text = std::fs::read_to_string(&file).map_err(|e| {
        Issue::error("R1", path, format!("script '{script}' cannot be read from {}: {e}", dir.display()))
    })?;
    let engine = sandboxed_engine(ScriptLimits::default());
    let ast = engine.compile(&text).map_err(|e| {
        let line = e.position().line().map(|l| format!(":{l}")).unwrap_or_default();
        Issue::error("R2", path, format!("{script}{line}: {}", e.0))
    })?;
    if !ast.iter_functions().any(|f| f.name == "run" && f.params.len() == 2) {
        return Err(Issue::error("R3", path, format!("{script} must define `fn run(ctx, inputs)`")));
    }
    Ok(())
}

/// Converts a graph value into a Rhai value.
pub fn to_dynamic(v: Value) -> Dynamic {
    match v {
        Value::Null => Dynamic::UNIT,
        Value::Bool(b) => b.into(),
        Value::Int(i) => i.into(),
        Value::Float(f) => f.into(),
        Value::Str(s) => s.into(),
        Value::Bytes(b) => Dynamic::from_blob(b.as_ref().clone()),
        Value::List(l) => Dynamic::from_array(l.into_iter().map(to_dynamic).collect()),
        Value::Map(m) => Dynamic::from_map(m.into_iter().map(|(k, v)| (k.into(), to_dynamic(v))).collect()),
        Value::Array(a) => Dynamic::from(a),
        Value::Stream(s) => Dynamic::from(s),
    }
}

/// Converts a Rhai value back into a graph value.
pub fn from_dynamic(d: Dynamic) -> Value {
    if d.is_unit() {
        return Value::Null;
    }
    if let Ok(b) = d.as_bool() {
        return Value::Bool(b);
    }
    if let Ok(i) = d.as_int() {
        return Value::Int(i);
    }
    if let Ok(f) = d.as_float() {
        return Value::Float(f);
    }
    if d.is_string() || d.is_char() {
        return Value::Str(d.to_string());
    }
    if d.is_array() {
        return Value::List(d.cast::<rhai::Array>().into_iter().map(from_dynamic).collect());
    }
    if d.is_map() {
        return Value::Map(d.cast::<rhai::Map>().into_iter().map(|(k, v)| (k.to_string(), from_dynamic(v))).collect());
    }
    if d.is_blob() {
        return Value::Bytes(Arc::new(d.cast::<rhai::Blob>()));
    }
    if d.is::<NdArray>() {
        return Value::Array(d.cast::<NdArray>());
    }
    if d.is::<StreamHandle>() {
        return Value::Stream(d.cast::<StreamHandle>());
    }
    Value::Str(d.to_string())
}

fn register_api(engine: &mut Engine) {
    engine
        .register_type_with_name::<ScriptCtx>("Ctx")
        .register_fn("tool", |c: &mut ScriptCtx, name: &str, args: rhai::Map| c.call_tool(name, args))
        .register_fn("tool", |c: &mut ScriptCtx, name: &str| c.call_tool(name, rhai::Map::new()))
        .register_fn("node_id", |c: &mut ScriptCtx| c.ctx.node_id().to_string())
        .register_fn("cancelled", |c: &mut ScriptCtx| c.ctx.cancel_token().is_cancelled())
        .register_fn("publish", |c: &mut ScriptCtx, v: Dynamic| -> Result<(), Box<EvalAltResult>> {
            c.ctx.publish(from_dynamic(v)).map_err(|e| e.to_string().into())
        })
        .register_fn("sleep", |c: &mut ScriptCtx, secs: f64| -> Result<(), Box<EvalAltResult>> {
            let cancel = c.ctx.cancel_token().clone();
            let started = Instant::now();
            let cancelled = c.runtime.block_on(async move {
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs_f64(secs.max(0.0))) => false,
                    _ = cancel.cancelled() => true,
                }
            });
            extend_deadline(started.elapsed());
            if cancelled {
                Err(Box::new(EvalAltResult::ErrorTerminated(Dynamic::from(CANCELLED), rhai::Position::NONE)))
            } else {
                Ok(())
            }
        });
    engine
        .register_type_with_name::<NdArray>("NdArray")
        .register_get("shape", |a: &mut NdArray| {
            a.shape().iter().map(|d| Dynamic::from(*d as i64)).collect::<rhai::Array>()
        })
        .register_get("dtype", |a: &mut NdArray| a.dtype().name().to_string())
        .register_fn("len", |a: &mut NdArray| a.len() as i64)
        .register_fn("to_list", |a: &mut NdArray| to_dynamic(Value::from(&a.to_json())))
        .register_fn("to_string", |a: &mut NdArray| format!("{a:?}"));
    engine
        .register_type_with_name::<StreamHandle>("Stream")
        .register_fn("latest", |s: &mut StreamHandle| -> Result<Dynamic, Box<EvalAltResult>> {
            let handle = tokio::runtime::Handle::try_current().map_err(|e| e.to_string())?;
            let v = handle.block_on(s.latest(Duration::from_secs(60))).map_err(|e| e.to_string())?;
            Ok(to_dynamic(v))
        })
        .register_fn("to_string", |s: &mut StreamHandle| format!("{s:?}"));
}

/// Runs one script's `run(ctx, inputs)` outside a graph, against `registry` — for unit tests of
/// skill scripts with [`gap_core::testing::FakeTools`]. Same sandbox and budgets as in a run.
pub async fn run_script_file(
    file: &Path,
    inputs: ValueMap,
    registry: std::sync::Arc<gap_core::ToolRegistry>,
) -> Result<ValueMap, ExecError> {
    let file = file.to_path_buf();
    let name = file.display().to_string();
    let ctx = ToolContext::new("test.script", registry, gap_core::CancellationToken::new());
    let handle = tokio::runtime::Handle::current();
    tokio::task::spawn_blocking(move || {
        ScriptRuntime::new(ScriptLimits::default()).run_blocking(&file, &name, ctx, inputs, handle).map(|o| o.value)
    })
    .await
    .map_err(|e| ExecError::pipeline(format!("script task panicked: {e}")))?
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signature_required_optional_and_variadic_inputs() {
        let v = Value::from(serde_json::json!({
            "inputs": {
                "obb": "OrientedBoundingBox",
                "camera": "Optional[str]",
                "target": "str | None",
                "speed": {"type": "float", "default": 0.1},
                "mode": {"type": "str", "required": false},
                "hand": {"type": "Se3Pose"},
                "**": "Any"
            },
            "outputs": {"pose": "Se3Pose", "debug": {"type": "dict", "required": false}}
        }));
        let sig = Signature::from_value(&v);
        let required: Vec<&str> = sig.inputs.iter().filter(|(_, r)| **r).map(|(k, _)| k.as_str()).collect();
        assert_eq!(required, ["obb", "hand"]);
        assert_eq!(sig.inputs.len(), 6, "the variadic entry is not an input");
        assert!(sig.variadic);
        assert_eq!(sig.outputs.get("pose"), Some(&true));
        assert_eq!(sig.outputs.get("debug"), Some(&false));
        assert_eq!(Signature::from_value(&Value::Null), Signature::default());
    }

    #[test]
    fn read_signature_of_files() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("s.rhai");
        std::fs::write(&file, "fn signature() { #{inputs: #{a: \"int\"}} }\nfn run(ctx, inputs) { #{} }\n").unwrap();
        let sig = read_signature(&file).unwrap().unwrap();
        assert_eq!(sig.inputs.get("a"), Some(&true));
        std::fs::write(&file, "fn run(ctx, inputs) { #{} }\n").unwrap();
        assert_eq!(read_signature(&file).unwrap(), None);
        std::fs::write(&file, "fn signature() { #{ \n").unwrap();
        assert!(read_signature(&file).unwrap_err().contains("s.rhai"));
        assert!(read_signature(&dir.path().join("missing.rhai")).unwrap_err().contains("cannot read"));
    }
}
