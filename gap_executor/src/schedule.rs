//! The super-step executor (executor spec §2–§9).
//!
//! A *scope* — the top level, or one visit of a subgraph — runs in super-steps. The frontier
//! starts as the targets of `START`; every node of a frontier that is ready runs concurrently
//! (up to `max_node_workers`); when they are all done, their outgoing static edges and resolved
//! conditional edges make the next frontier. There is no join barrier: a node is queued when any
//! predecessor completes (rule S12 rejects the unsafe shapes). A completed node does not re-run
//! in its scope, except that a *conditional* edge back to a completed node re-opens the loop body
//! it leads to. The number of super-steps per scope is capped (`GAP_ITERATION_CAP`, 10 000).
//!
//! **Errors and cancellation.** Every node gets a child of its step's cancel token. The first
//! error of a step cancels the siblings (cooperative: long tools and scripts check the token),
//! waits for the running ones and fails the step. Inside a subgraph with `on_error`, a failure
//! becomes that exit value; terminal errors (guard limits, cancellation, checkpoint raises) are
//! never caught. Ctrl-C cancels the run token: running nodes stop at their next check, and the
//! recovery calls of the first failure `end` node run with a fresh token, so the robot is left
//! safe and the trace complete.
//!
//! **Routing.** A router returns `route`: a string looked up in its conditional mapping, or a list
//! of `{to, inputs}` entries (Send fan-out) whose copies `T#i` run concurrently and whose results,
//! in entry order, become the router's output.

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::future::BoxFuture;
use futures::stream::{FuturesUnordered, StreamExt};
use gap_core::{CancellationToken, GuardLimits, StreamHandle, ToolContext, ToolError, ToolRegistry, Value, ValueMap};
use indexmap::IndexMap;
use tokio::sync::Semaphore;

use crate::checkpoint::{CheckpointMode, CheckpointResult, Checkpoints, WorldSource};
use crate::error::ExecError;
use crate::resolve::resolve_inputs;
use crate::script::{ScriptLimits, ScriptRuntime};
use crate::stream::{StreamSlot, observation_period, spawn_observation_poller};
use crate::trace::Trace;
use crate::validate::{Adjacency, ValidationContext, validate};
use crate::workflow::{EndStatus, Input, NodeDef, NodeKind, Scope, SubgraphDef, ToolCall, Workflow};

/// Knobs of the executor.
#[derive(Clone, Debug)]
pub struct ExecutorOptions {
    /// Nodes of one super-step that run at once.
    pub max_node_workers: usize,
    /// Super-steps per scope before the run fails as a runaway loop.
    pub visit_cap: u64,
    pub checkpoints: CheckpointMode,
    /// How long streaming nodes get to stop after their scope ends.
    pub stream_grace: Duration,
    /// Observation stream rate unless the workflow or `GAP_OBSERVATION_STREAM_HZ` says otherwise.
    pub observation_hz: f64,
    pub script_limits: ScriptLimits,
    /// Applied to nodes without their own `timeout_s`.
    pub default_node_timeout: Option<Duration>,
    /// Per-run guard limits (over `GAP_MAX_*`).
    pub guard_limits: GuardLimits,
    /// The skill registry the workflow's `skill:` references were resolved with; the
    /// pre-run validation then checks the skill contracts (S4, SK1).
    pub skills: Option<Arc<crate::skills::SkillRegistry>>,
}

impl Default for ExecutorOptions {
    fn default() -> Self {
        ExecutorOptions {
            max_node_workers: 8,
            visit_cap: 10_000,
            checkpoints: CheckpointMode::Off,
            stream_grace: Duration::from_secs(2),
            observation_hz: 10.0,
            script_limits: ScriptLimits::default(),
            default_node_timeout: None,
            guard_limits: GuardLimits::default(),
            skills: None,
        }
    }
}

impl ExecutorOptions {
    /// Defaults overridden by the environment (`GAP_ITERATION_CAP`,
    /// `GAP_PARALLEL_CANCEL_GRACE_S`, `GAP_MAX_*`), read through `lookup`.
    pub fn from_env(lookup: impl Fn(&str) -> Option<String>) -> Self {
        let mut o = ExecutorOptions::default();
        if let Some(cap) = lookup("GAP_ITERATION_CAP").and_then(|v| v.trim().parse().ok()) {
            o.visit_cap = cap;
        }
        if let Some(g) = lookup("GAP_PARALLEL_CANCEL_GRACE_S").and_then(|v| v.trim().parse::<f64>().ok()) {
            o.stream_grace = Duration::from_secs_f64(g.max(0.0));
        }
        o.guard_limits = GuardLimits::from_env(&lookup);
        o
    }
}

/// What a run ended with.
#[derive(Debug)]
pub struct RunOutcome {
    /// A success end node was reached and nothing raised.
    pub success: bool,
    /// `success` / `failure` of the end node reached, if any.
    pub exit_status: Option<EndStatus>,
    pub end_node: Option<String>,
    /// Bound outputs of each subgraph's latest visit.
    pub outputs: IndexMap<String, ValueMap>,
    pub error: Option<ExecError>,
    pub checkpoint_results: Vec<CheckpointResult>,
    pub duration: Duration,
    pub cancelled: bool,
    /// Where a failed run failed: the node of the error, or of the first node error before a
    /// failure end node.
    pub failed_node: Option<String>,
}

/// Runs workflows against a tool registry.
#[derive(Clone)]
pub struct Executor {
    inner: Arc<Inner>,
}

struct Inner {
    registry: Arc<ToolRegistry>,
    options: ExecutorOptions,
    scripts: ScriptRuntime,
    world: Option<Arc<dyn WorldSource>>,
}

impl Executor {
    pub fn new(registry: Arc<ToolRegistry>, options: ExecutorOptions) -> Self {
        Self::with_world(registry, options, None)
    }

    /// An executor whose checkpoints read world snapshots from `world` (a simulator).
    pub fn with_world(
        registry: Arc<ToolRegistry>,
        options: ExecutorOptions,
        world: Option<Arc<dyn WorldSource>>,
    ) -> Self {
        let scripts = ScriptRuntime::new(options.script_limits);
        Executor { inner: Arc::new(Inner { registry, options, scripts, world }) }
    }

    pub fn registry(&self) -> &Arc<ToolRegistry> {
        &self.inner.registry
    }

    pub fn options(&self) -> &ExecutorOptions {
        &self.inner.options
    }

    /// Validates, then runs `wf` to an end node. Never panics on user input; the trace is
    /// finished (status, error) whatever happens.
    pub async fn execute(
        &self,
        wf: Arc<Workflow>,
        inputs: ValueMap,
        trace: Arc<Trace>,
        cancel: CancellationToken,
    ) -> RunOutcome {
        let started = Instant::now();
        let registry = &self.inner.registry;
        registry.reset_guard_counters();
        registry.set_limits(safety_limits(&wf.meta).or(self.inner.options.guard_limits));
        let names: Vec<String> = inputs.keys().cloned().collect();
        let cx = ValidationContext {
            registry: Some(registry),
            initial_inputs: &names,
            check_scripts: true,
            skills: self.inner.options.skills.as_deref(),
        };
        let issues = validate(&wf, cx);
        for w in issues.warnings() {
            tracing::warn!("{w}");
        }
        if issues.has_errors() {
            let err = ExecError::Invalid(crate::issue::Issues(issues.errors().cloned().collect()));
            trace.finish("invalid", Some(&err.to_string()));
            return RunOutcome::failed(err, started);
        }
        register_topology(&wf, &trace);

        let stream_cancel = cancel.child_token();
        let (observation, poller) = if wants_observation_stream(&wf) && registry.contains("robot.get_observation") {
            let period = observation_period(
                wf.meta.get("observation_stream_hz"),
                std::env::var("GAP_OBSERVATION_STREAM_HZ").ok(),
                self.inner.options.observation_hz,
            );
            let (h, t) = spawn_observation_poller(registry.clone(), period, stream_cancel.clone());
            (Some(h), Some(t))
        } else {
            (None, None)
        };
        let checkpoints = Checkpoints::new(self.inner.options.checkpoints, self.inner.world.clone());
        let run = Arc::new(Run {
            inner: self.inner.clone(),
            wf: wf.clone(),
            trace: trace.clone(),
            initial_inputs: inputs.clone(),
            observation,
            cross: Mutex::new(IndexMap::new()),
            visits: Mutex::new(HashMap::new()),
            checkpoints,
            checkpoint_results: Mutex::new(Vec::new()),
            first_node_error: Mutex::new(None),
        });
        trace.run_event("run_started", None, serde_json::json!({"inputs": inputs.keys().collect::<Vec<_>>()}));

        let mut top_in = inputs;
        top_in.insert("observation_stream".into(), run.observation.clone().map(Value::Stream).unwrap_or_default());
        let (result, _) = run_scope(run.clone(), ScopeId::Top, top_in, cancel.child_token()).await;

        let outcome = match result {
            Ok(ScopeEnd::End(end)) => {
                let (status, recovery) = match &wf.top.nodes[&end].kind {
                    NodeKind::End { status, recovery } => (status.clone(), recovery.clone()),
                    _ => (EndStatus::Failure, vec![]),
                };
                run_recovery(&run, &end, &recovery).await;
                let error = match (&status, run.first_node_error()) {
                    (EndStatus::Failure, Some((_, first))) => Some(ExecError::pipeline(format!(
                        "workflow ended at failure node '{end}' (first node error: {first})"
                    ))),
                    (EndStatus::Failure, None) => {
                        Some(ExecError::pipeline(format!("workflow ended at failure node '{end}'")))
                    }
                    _ => None,
                };
                RunOutcome {
                    success: status == EndStatus::Success,
                    exit_status: Some(status),
                    end_node: Some(end),
                    outputs: IndexMap::new(),
                    error,
                    checkpoint_results: vec![],
                    duration: Duration::ZERO,
                    cancelled: false,
                    failed_node: None,
                }
            }
            Ok(ScopeEnd::Terminal(t)) => {
                let msg = match t {
                    Some(t) => format!("terminal node '{t}' is not type=end"),
                    None => "workflow exited without reaching an end node".to_string(),
                };
                abort_recovery(&run).await;
                RunOutcome::failed(ExecError::pipeline(msg), started)
            }
            Err(e) => {
                abort_recovery(&run).await;
                let cancelled = e.is_cancelled() || cancel.is_cancelled();
                RunOutcome { cancelled, ..RunOutcome::failed(e, started) }
            }
        };
        stream_cancel.cancel();
        if let Some(p) = poller {
            let _ = tokio::time::timeout(Duration::from_secs(2), p).await;
        }
        let failed_node = match (&outcome.error, outcome.success) {
            (_, true) => None,
            (Some(ExecError::Node { node_id, .. }), _) => Some(node_id.clone()),
            _ => run.first_node_error().map(|(node, _)| node),
        };
        let outcome = RunOutcome {
            failed_node,
            outputs: run.cross.lock().unwrap_or_else(|p| p.into_inner()).clone(),
            checkpoint_results: run.checkpoint_results.lock().unwrap_or_else(|p| p.into_inner()).clone(),
            duration: started.elapsed(),
            ..outcome
        };
        let status = match (&outcome.error, outcome.cancelled, &outcome.exit_status) {
            (_, true, _) => "cancelled",
            (None, _, _) => "success",
            (Some(_), _, Some(EndStatus::Failure)) => "failure",
            (Some(_), _, _) => "error",
        };
        trace.finish(status, outcome.error.as_ref().map(|e| e.to_string()).as_deref());
        outcome
    }
}

impl RunOutcome {
    fn failed(error: ExecError, started: Instant) -> Self {
        RunOutcome {
            success: false,
            exit_status: None,
            end_node: None,
            outputs: IndexMap::new(),
            error: Some(error),
            checkpoint_results: vec![],
            duration: started.elapsed(),
            cancelled: false,
            failed_node: None,
        }
    }
}

/// `meta.safety_limits: {max_perception_calls, max_planning_calls, max_sim_steps}`.
fn safety_limits(meta: &serde_json::Map<String, serde_json::Value>) -> GuardLimits {
    let limits = meta.get("safety_limits");
    let read = |k: &str| limits.and_then(|l| l.get(k)).and_then(serde_json::Value::as_u64);
    GuardLimits {
        perception: read("max_perception_calls"),
        planning: read("max_planning_calls"),
        sim_step: read("max_sim_steps"),
    }
}

/// The observation stream is polled only when some scope reads it.
fn wants_observation_stream(wf: &Workflow) -> bool {
    let reads = |scope: &Scope| {
        scope
            .nodes
            .values()
            .flat_map(|n| n.inputs.values())
            .flat_map(|i| i.refs())
            .any(|r| r.head == "in" && r.first_key() == Some("observation_stream"))
    };
    reads(&wf.top) || wf.subgraphs.values().any(|sg| sg.inputs.contains_key("observation_stream") || reads(&sg.scope))
}

fn register_topology(wf: &Workflow, trace: &Trace) {
    let scopes = std::iter::once((String::new(), &wf.top))
        .chain(wf.subgraphs.iter().map(|(n, sg)| (format!("{n}."), &sg.scope)));
    let scopes: Vec<(String, &Scope)> = scopes.collect();
    for (prefix, scope) in &scopes {
        for (name, node) in &scope.nodes {
            let (tool, script) = match &node.kind {
                NodeKind::Tool { tool } => (Some(tool.as_str()), None),
                NodeKind::Script { script } | NodeKind::Router { script } => (None, Some(script.as_str())),
                _ => (None, None),
            };
            trace.register_node(&format!("{prefix}{name}"), node.kind.type_name(), tool, script);
        }
    }
    for (prefix, scope) in &scopes {
        let adjacency = Adjacency::of(scope);
        for name in scope.nodes.keys() {
            for &target in adjacency.successors(name).iter().filter(|t| **t != "END") {
                trace.register_edge(&format!("{prefix}{name}"), &format!("{prefix}{target}"));
            }
        }
    }
}

struct Run {
    inner: Arc<Inner>,
    wf: Arc<Workflow>,
    trace: Arc<Trace>,
    initial_inputs: ValueMap,
    observation: Option<StreamHandle>,
    /// Bound outputs per subgraph; the most recently exited subgraph is last.
    cross: Mutex<IndexMap<String, ValueMap>>,
    visits: Mutex<HashMap<String, u32>>,
    checkpoints: Checkpoints,
    checkpoint_results: Mutex<Vec<CheckpointResult>>,
    /// `(node id, message)` of the first node that failed (cancellations aside).
    first_node_error: Mutex<Option<(String, String)>>,
}

impl Run {
    fn first_node_error(&self) -> Option<(String, String)> {
        self.first_node_error.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    fn note_node_error(&self, node_id: &str, e: &ExecError) {
        let mut slot = self.first_node_error.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() && !e.is_cancelled() {
            *slot = Some((node_id.to_string(), e.to_string()));
        }
    }

    fn scope(&self, id: &ScopeId) -> &Scope {
        match id {
            ScopeId::Top => &self.wf.top,
            ScopeId::Sub(name) => &self.wf.subgraphs[name].scope,
        }
    }
}

#[derive(Clone, Debug)]
enum ScopeId {
    Top,
    Sub(String),
}

impl ScopeId {
    fn trace_id(&self, node: &str) -> String {
        match self {
            ScopeId::Top => node.to_string(),
            ScopeId::Sub(sg) => format!("{sg}.{node}"),
        }
    }
}

enum ScopeEnd {
    /// The top level reached this end node.
    End(String),
    /// The frontier emptied; the last node that completed with an edge to END, if any.
    Terminal(Option<String>),
}

/// What a node body produced.
enum NodeOutput {
    Value(Value),
    /// A router asked for Send fan-out.
    Send(Vec<(String, ValueMap)>),
}

struct StreamingTask {
    name: String,
    cancel: CancellationToken,
    task: tokio::task::JoinHandle<()>,
}

fn run_scope(
    run: Arc<Run>,
    id: ScopeId,
    in_values: ValueMap,
    cancel: CancellationToken,
) -> BoxFuture<'static, (Result<ScopeEnd, ExecError>, ValueMap)> {
    Box::pin(async move {
        let mut streaming = Vec::new();
        let mut outputs = ValueMap::new();
        outputs.insert("in".into(), Value::Map(in_values));
        let result = scope_loop(&run, &id, &mut outputs, &cancel, &mut streaming).await;
        stop_streaming(streaming, run.inner.options.stream_grace).await;
        (result, outputs)
    })
}

async fn scope_loop(
    run: &Arc<Run>,
    id: &ScopeId,
    outputs: &mut ValueMap,
    cancel: &CancellationToken,
    streaming: &mut Vec<StreamingTask>,
) -> Result<ScopeEnd, ExecError> {
    let scope = run.scope(id);
    let statics = static_targets(scope);
    let adjacency = Adjacency::of(scope);
    let mut completed: HashSet<String> = HashSet::new();
    let mut spawned: HashSet<String> = HashSet::new();
    let mut terminal: Option<String> = None;
    let mut frontier = dedup(adjacency.successors("START").iter().filter(|t| **t != "END").map(|t| t.to_string()));
    let mut steps: u64 = 0;
    while !frontier.is_empty() {
        if cancel.is_cancelled() {
            return Err(ToolError::Cancelled.into());
        }
        steps += 1;
        if steps > run.inner.options.visit_cap {
            let where_ = match id {
                ScopeId::Top => "the top level".to_string(),
                ScopeId::Sub(s) => format!("subgraph '{s}'"),
            };
            return Err(ExecError::pipeline(format!(
                "exceeded super-step cap ({}) in {where_}: possible runaway loop (raise GAP_ITERATION_CAP if intended)",
                run.inner.options.visit_cap
            )));
        }
        let mut ready = Vec::new();
        for name in frontier {
            let node = &scope.nodes[&name];
            if node.streaming {
                if spawned.insert(name.clone()) {
                    streaming.push(spawn_streaming(run, id, &name, node, outputs, cancel).await?);
                }
            } else if !completed.contains(&name) {
                ready.push(name);
            }
        }
        let results = run_step(run, id, ready, outputs, cancel).await?;
        let mut queued = Vec::new();
        for (name, value) in results {
            let node = &scope.nodes[&name];
            if node.kind.is_end() {
                outputs.insert(name.clone(), value);
                return Ok(ScopeEnd::End(name));
            }
            let routed = match scope.conditional_edges.get(&name) {
                Some(_) => Some(route(scope, &name, node, &value)?),
                None => None,
            };
            outputs.insert(name.clone(), value);
            completed.insert(name.clone());
            for &target in statics.get(name.as_str()).into_iter().flatten() {
                if target == "END" {
                    terminal = Some(name.clone());
                } else {
                    queued.push(target.to_string());
                }
            }
            match routed {
                Some(t) if t == "END" => terminal = Some(name.clone()),
                Some(t) => {
                    if completed.contains(&t) {
                        reopen(&adjacency, &t, &mut completed);
                    }
                    queued.push(t);
                }
                None => {}
            }
        }
        frontier = dedup(queued.into_iter());
    }
    Ok(ScopeEnd::Terminal(terminal))
}

/// Static edge targets per source node, in edge order (one pass over the edges, so a scope's
/// scheduling does not rescan every edge for every completed node).
fn static_targets(scope: &Scope) -> HashMap<&str, Vec<&str>> {
    let mut targets: HashMap<&str, Vec<&str>> = HashMap::new();
    for (a, b) in &scope.edges {
        targets.entry(a.as_str()).or_default().push(b.as_str());
    }
    targets
}

fn dedup(names: impl Iterator<Item = String>) -> Vec<String> {
    let mut seen = HashSet::new();
    names.filter(|n| seen.insert(n.clone())).collect()
}

/// A conditional edge back to a completed node re-opens everything forward-reachable from it.
fn reopen(adjacency: &Adjacency<'_>, target: &str, completed: &mut HashSet<String>) {
    completed.remove(target);
    for n in adjacency.forward_from(target) {
        completed.remove(n);
    }
}

/// The target a conditional edge sends `node`'s result to.
fn route(scope: &Scope, name: &str, node: &NodeDef, value: &Value) -> Result<String, ExecError> {
    let ce = &scope.conditional_edges[name];
    let routed = match (&node.kind, ce.router_field.as_deref()) {
        (NodeKind::Router { .. }, _) => match value {
            Value::Str(_) => value.clone(),
            Value::List(_) => {
                return Err(ExecError::pipeline(format!(
                    "router '{name}' returned a Send list but has a conditional_edges entry; Send routers use static edges only"
                )));
            }
            other => {
                return Err(ExecError::pipeline(format!(
                    "router '{name}' output is a {}, not a route string",
                    other.kind()
                )));
            }
        },
        (NodeKind::Subgraph { .. }, Some("exit")) => value.get("_exit").cloned().unwrap_or_default(),
        (_, Some(field)) => match value.get(field) {
            Some(v) => v.clone(),
            None => {
                return Err(ExecError::pipeline(format!(
                    "node '{name}' output has no field '{field}' to route on (fields: {})",
                    value.as_map().map(|m| m.keys().cloned().collect::<Vec<_>>().join(", ")).unwrap_or_default()
                )));
            }
        },
        (_, None) => return Err(ExecError::pipeline(format!("node '{name}' has no router_field"))),
    };
    if routed.is_null() {
        return Err(ExecError::pipeline(format!("node '{name}' routed on a null value")));
    }
    let key = routed.route_key();
    ce.mapping.get(&key).cloned().ok_or_else(|| {
        let keys: Vec<&str> = ce.mapping.keys().map(String::as_str).collect();
        ExecError::pipeline(format!(
            "node '{name}' routed on '{key}', which is not in its mapping ({})",
            keys.join(", ")
        ))
    })
}

/// Runs one super-step; results come back in submission order. The first error cancels the rest.
async fn run_step(
    run: &Arc<Run>,
    id: &ScopeId,
    ready: Vec<String>,
    outputs: &ValueMap,
    cancel: &CancellationToken,
) -> Result<Vec<(String, Value)>, ExecError> {
    let step_cancel = cancel.child_token();
    let scope = run.scope(id);
    if ready.len() == 1 {
        let name = ready.into_iter().next().unwrap_or_default();
        let node = &scope.nodes[&name];
        let value = visit_node(run.clone(), id.clone(), name.clone(), node.clone(), outputs, step_cancel).await?;
        let value = finish_send(run, id, &name, value, outputs, cancel).await?;
        return Ok(vec![(name, value)]);
    }
    let semaphore = Arc::new(Semaphore::new(run.inner.options.max_node_workers.max(1)));
    let mut pending = FuturesUnordered::new();
    for (index, name) in ready.iter().enumerate() {
        let node = scope.nodes[name].clone();
        let fut = visit_node(run.clone(), id.clone(), name.clone(), node, outputs, step_cancel.child_token());
        let semaphore = semaphore.clone();
        let step_cancel = step_cancel.clone();
        let handle = tokio::spawn(async move {
            let _permit = semaphore.acquire_owned().await;
            if step_cancel.is_cancelled() {
                return Err(ExecError::from(ToolError::Cancelled));
            }
            fut.await
        });
        pending.push(async move { (index, handle.await) });
    }
    let mut results: Vec<Option<NodeOutput>> = (0..ready.len()).map(|_| None).collect();
    let mut first_error: Option<ExecError> = None;
    while let Some((index, joined)) = pending.next().await {
        let result = joined.unwrap_or_else(|e| Err(ExecError::pipeline(format!("node task panicked: {e}"))));
        match result {
            Ok(v) => results[index] = Some(v),
            Err(e) => {
                if first_error.is_none() || first_error.as_ref().is_some_and(|f| f.is_cancelled() && !e.is_cancelled())
                {
                    first_error = Some(e);
                }
                step_cancel.cancel();
            }
        }
    }
    if let Some(e) = first_error {
        return Err(e);
    }
    let mut out = Vec::with_capacity(ready.len());
    for (name, value) in ready.into_iter().zip(results) {
        let value = value.ok_or_else(|| ExecError::pipeline("a node finished without a result"))?;
        let value = finish_send(run, id, &name, value, outputs, cancel).await?;
        out.push((name, value));
    }
    Ok(out)
}

/// Turns a router's Send request into the list of its copies' results.
async fn finish_send(
    run: &Arc<Run>,
    id: &ScopeId,
    router: &str,
    output: NodeOutput,
    outputs: &ValueMap,
    cancel: &CancellationToken,
) -> Result<Value, ExecError> {
    let entries = match output {
        NodeOutput::Value(v) => return Ok(v),
        NodeOutput::Send(entries) => entries,
    };
    let scope = run.scope(id);
    let step_cancel = cancel.child_token();
    let semaphore = Arc::new(Semaphore::new(run.inner.options.max_node_workers.max(1)));
    let mut pending = FuturesUnordered::new();
    for (i, (target, extra)) in entries.iter().enumerate() {
        let Some(node) = scope.nodes.get(target) else {
            return Err(ExecError::pipeline(format!(
                "router '{router}' sent to '{target}', which is not a node of this scope"
            ))
            .at_node(&id.trace_id(router)));
        };
        let mut node = node.clone();
        for (k, v) in extra {
            node.inputs.insert(k.clone(), crate::workflow::Input::Literal(v.clone()));
        }
        let copy = format!("{target}#{i}");
        let (tool, script) = match &node.kind {
            NodeKind::Tool { tool } => (Some(tool.clone()), None),
            NodeKind::Script { script } | NodeKind::Router { script } => (None, Some(script.clone())),
            _ => (None, None),
        };
        run.trace.register_node(&id.trace_id(&copy), node.kind.type_name(), tool.as_deref(), script.as_deref());
        let fut = visit_node(run.clone(), id.clone(), copy, node, outputs, step_cancel.child_token());
        let semaphore = semaphore.clone();
        pending.push(async move {
            let _permit = semaphore.acquire_owned().await;
            (i, tokio::spawn(fut).await)
        });
    }
    let mut results: Vec<Value> = vec![Value::Null; entries.len()];
    let mut first_error = None;
    while let Some((i, joined)) = pending.next().await {
        match joined.unwrap_or_else(|e| Err(ExecError::pipeline(format!("node task panicked: {e}")))) {
            Ok(NodeOutput::Value(v)) => results[i] = v,
            Ok(NodeOutput::Send(_)) => {
                first_error.get_or_insert(ExecError::pipeline("a Send copy cannot itself fan out"));
                step_cancel.cancel();
            }
            Err(e) => {
                first_error.get_or_insert(e);
                step_cancel.cancel();
            }
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(Value::List(results)),
    }
}

/// One visit of one node: resolve inputs, run the body (with timeout), trace everything.
fn visit_node(
    run: Arc<Run>,
    id: ScopeId,
    name: String,
    node: NodeDef,
    outputs: &ValueMap,
    cancel: CancellationToken,
) -> BoxFuture<'static, Result<NodeOutput, ExecError>> {
    let trace_id = id.trace_id(&name);
    let trace = run.trace.clone();
    let visit = trace.node_started(&trace_id);
    // Inputs are resolved before the body is spawned, so bodies never borrow the scope.
    let resolving = {
        let outputs = referenced_outputs(&node, outputs);
        let inputs = node.inputs.clone();
        let trace = trace.clone();
        let trace_id = trace_id.clone();
        async move { resolve_inputs(&inputs, &outputs, (&trace, &trace_id)).await }
    };
    Box::pin(async move {
        let result = async {
            let inputs = match &node.kind {
                NodeKind::Subgraph { .. } | NodeKind::Noop | NodeKind::End { .. } => ValueMap::new(),
                _ => resolving.await?,
            };
            trace.inputs_recorded(&trace_id, visit, &inputs);
            if let NodeKind::Tool { tool } = &node.kind {
                trace.request_recorded(&trace_id, tool);
            }
            let timeout = node.timeout_s.map(Duration::from_secs_f64).or(run.inner.options.default_node_timeout);
            let mut body = Box::pin(node_body(
                run.clone(),
                id.clone(),
                name.clone(),
                trace_id.clone(),
                node.clone(),
                inputs,
                cancel.clone(),
            ));
            match timeout {
                Some(limit) => match tokio::time::timeout(limit, &mut body).await {
                    Ok(r) => r,
                    Err(_) => {
                        // Let a cooperative tool see the cancellation and stop cleanly.
                        cancel.cancel();
                        let _ = tokio::time::timeout(run.inner.options.stream_grace, body).await;
                        Err(ExecError::Timeout { secs: limit.as_secs_f64() })
                    }
                },
                None => body.await,
            }
        }
        .await;
        match result {
            Ok(out) => {
                let recorded = match &out {
                    NodeOutput::Value(v) => v.clone(),
                    NodeOutput::Send(entries) => Value::List(
                        entries.iter().map(|(to, _)| Value::map([("to", Value::from(to.as_str()))])).collect(),
                    ),
                };
                trace.output_recorded(&trace_id, visit, &recorded);
                trace.node_finished(&trace_id, None);
                Ok(out)
            }
            Err(e) => {
                let e = match e {
                    // A failed subgraph's inner node already carries its own id.
                    e @ ExecError::Node { .. } if matches!(node.kind, NodeKind::Subgraph { .. }) => e,
                    e => e.at_node(&trace_id),
                };
                if !matches!(node.kind, NodeKind::Subgraph { .. }) {
                    run.note_node_error(&trace_id, &e);
                }
                trace.node_finished(&trace_id, Some(&e.to_string()));
                Err(e)
            }
        }
    })
}

/// The scope outputs that `node`'s input refs read (by head), copied for its body. Copying the
/// whole scope instead would make every visit cost O(scope size): quadratic over a long chain.
fn referenced_outputs(node: &NodeDef, outputs: &ValueMap) -> ValueMap {
    let mut copied = ValueMap::new();
    if matches!(node.kind, NodeKind::Subgraph { .. } | NodeKind::Noop | NodeKind::End { .. }) {
        return copied;
    }
    for r in node.inputs.values().flat_map(Input::refs) {
        if copied.contains_key(&r.head) {
            continue;
        }
        if let Some((k, v)) = outputs.get_key_value(&r.head) {
            copied.insert(k.clone(), v.clone());
        }
    }
    copied
}

fn node_context(run: &Run, trace_id: &str, cancel: CancellationToken) -> ToolContext {
    ToolContext::new(trace_id, run.inner.registry.clone(), cancel).with_recorder(run.trace.clone())
}

async fn node_body(
    run: Arc<Run>,
    id: ScopeId,
    name: String,
    trace_id: String,
    node: NodeDef,
    inputs: ValueMap,
    cancel: CancellationToken,
) -> Result<NodeOutput, ExecError> {
    match &node.kind {
        NodeKind::Tool { tool } => {
            let ctx = node_context(&run, &trace_id, cancel);
            Ok(NodeOutput::Value(run.inner.registry.call(ctx, tool, inputs).await?))
        }
        NodeKind::Script { script } => {
            let ctx = node_context(&run, &trace_id, cancel);
            Ok(NodeOutput::Value(Value::Map(run_script(&run, &id, script, ctx, inputs).await?)))
        }
        NodeKind::Router { script } => {
            let ctx = node_context(&run, &trace_id, cancel);
            let mut out = run_script(&run, &id, script, ctx, inputs).await?;
            match out.swap_remove("route") {
                Some(Value::Str(s)) => Ok(NodeOutput::Value(Value::Str(s))),
                Some(Value::List(entries)) => Ok(NodeOutput::Send(send_entries(&name, entries)?)),
                Some(other) => Err(ExecError::pipeline(format!(
                    "router '{name}' returned route of type {}; expected a string or a list of {{to, inputs}}",
                    other.kind()
                ))),
                None => Err(ExecError::pipeline(format!("router '{name}' returned no 'route'"))),
            }
        }
        NodeKind::Subgraph { subgraph } => Ok(NodeOutput::Value(run_subgraph(&run, subgraph, cancel).await?)),
        NodeKind::Noop => Ok(NodeOutput::Value(Value::Map(ValueMap::new()))),
        NodeKind::End { status, .. } => {
            let _ = id;
            Ok(NodeOutput::Value(Value::map([("_end", Value::Bool(true)), ("status", Value::from(status.as_str()))])))
        }
    }
}

fn send_entries(router: &str, entries: Vec<Value>) -> Result<Vec<(String, ValueMap)>, ExecError> {
    entries
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            let to = e.get("to").and_then(Value::as_str).map(str::to_string);
            match to {
                Some(to) => Ok((to, e.get("inputs").and_then(Value::as_map).cloned().unwrap_or_default())),
                None => Err(ExecError::pipeline(format!("router '{router}': Send entry {i} is not a map with 'to'"))),
            }
        })
        .collect()
}

async fn run_script(
    run: &Arc<Run>,
    id: &ScopeId,
    script: &str,
    ctx: ToolContext,
    inputs: ValueMap,
) -> Result<ValueMap, ExecError> {
    let subgraph = match id {
        ScopeId::Top => None,
        ScopeId::Sub(name) => Some(name.as_str()),
    };
    let file: PathBuf = run.wf.scope_dir(subgraph).join(script);
    let run2 = run.clone();
    let script_name = script.to_string();
    let handle = tokio::runtime::Handle::current();
    let out =
        tokio::task::spawn_blocking(move || run2.inner.scripts.run_blocking(&file, &script_name, ctx, inputs, handle))
            .await
            .map_err(|e| ExecError::pipeline(format!("script task panicked: {e}")))??;
    if !out.dropped_inputs.is_empty() {
        tracing::warn!("{script}: inputs not declared by signature() dropped: {}", out.dropped_inputs.join(", "));
    }
    Ok(out.value)
}

/// Executor spec §6–§7: bind inputs, run the inner scope, compute the exit, bind outputs,
/// check postconditions.
async fn run_subgraph(run: &Arc<Run>, name: &str, cancel: CancellationToken) -> Result<Value, ExecError> {
    let sg: &SubgraphDef = &run.wf.subgraphs[name];
    let started = Instant::now();
    let in_values = bind_subgraph_inputs(run, name, sg)?;
    let visit_index = {
        let mut v = run.visits.lock().unwrap_or_else(|p| p.into_inner());
        let e = v.entry(name.to_string()).or_insert(0);
        *e += 1;
        *e - 1
    };
    let (scope_result, inner_outputs) =
        run_scope(run.clone(), ScopeId::Sub(name.to_string()), in_values, cancel.clone()).await;
    let scope_result = scope_result.and_then(|end| match end {
        ScopeEnd::Terminal(t) => Ok(t),
        ScopeEnd::End(e) => Err(ExecError::pipeline(format!("end node '{e}' inside subgraph '{name}'"))),
    });
    let (exit, error_path) = match scope_result {
        Ok(terminal) => {
            let exit = match &sg.exit.router_field {
                None => terminal.clone().unwrap_or_default(),
                Some(field) => {
                    let t = terminal.as_deref().unwrap_or_default();
                    let out = inner_outputs.get(t).ok_or_else(|| {
                        ExecError::pipeline(format!(
                            "subgraph '{name}' ended without a terminal output to read exit field '{field}' from"
                        ))
                    })?;
                    out.get(field).map(Value::route_key).ok_or_else(|| {
                        ExecError::pipeline(format!(
                            "subgraph '{name}': terminal '{t}' output has no exit field '{field}'"
                        ))
                    })?
                }
            };
            (exit, false)
        }
        Err(e) if e.is_terminal() || sg.on_error.is_none() => return Err(e),
        Err(e) => {
            tracing::info!("subgraph '{name}' failed, taking on_error exit: {e}");
            (sg.on_error.clone().unwrap_or_default(), true)
        }
    };
    let allowed = sg.exit.success_values.iter().chain(sg.on_error.iter()).any(|v| *v == exit);
    if !allowed {
        return Err(ExecError::pipeline(format!(
            "subgraph '{name}' exited with '{exit}', which is not in success_values ({}) or on_error",
            sg.exit.success_values.join(", ")
        )));
    }
    let mut bound = ValueMap::new();
    for (out_name, r) in &sg.outputs {
        match crate::resolve::resolve_ref(r, &inner_outputs, (&run.trace, name)).await {
            Ok(v) => {
                bound.insert(out_name.clone(), v);
            }
            Err(e) => tracing::debug!("subgraph '{name}' output '{out_name}' unbound: {e}"),
        }
    }
    {
        let mut cross = run.cross.lock().unwrap_or_else(|p| p.into_inner());
        cross.shift_remove(name);
        cross.insert(name.to_string(), bound.clone());
    }
    if !error_path {
        let results = run.checkpoints.evaluate(name, &run.wf.checkpoints_dir(name), &bound, &run.trace).await;
        let failed: Vec<String> = results.iter().filter(|r| !r.passed).map(|r| r.describe()).collect();
        run.checkpoint_results.lock().unwrap_or_else(|p| p.into_inner()).extend(results);
        if !failed.is_empty() {
            match run.checkpoints.mode() {
                CheckpointMode::Raise => {
                    return Err(ExecError::Verification(format!("subgraph '{name}': {}", failed.join("; "))));
                }
                _ => tracing::warn!("checkpoints failed after subgraph '{name}': {}", failed.join("; ")),
            }
        }
    }
    run.trace.run_event(
        "subgraph_exited",
        Some(name),
        serde_json::json!({"sg_name": name, "visit_index": visit_index, "exit_value": exit, "error_path": error_path, "elapsed_s": started.elapsed().as_secs_f64(), "bound_outputs": bound.keys().collect::<Vec<_>>()}),
    );
    bound.insert("_exit".into(), Value::Str(exit));
    Ok(Value::Map(bound))
}

fn bind_subgraph_inputs(run: &Run, name: &str, sg: &SubgraphDef) -> Result<ValueMap, ExecError> {
    let cross = run.cross.lock().unwrap_or_else(|p| p.into_inner());
    let mut bound = ValueMap::new();
    for input in sg.inputs.keys() {
        let value = if input == "observation_stream" {
            run.observation.clone().map(Value::Stream)
        } else {
            cross
                .values()
                .rev()
                .find_map(|outs| outs.get(input).cloned())
                .or_else(|| run.initial_inputs.get(input).cloned())
        };
        match value {
            Some(v) if !v.is_null() => {
                bound.insert(input.clone(), v);
            }
            _ if input == "observation_stream" => {
                return Err(ExecError::pipeline(format!(
                    "subgraph '{name}' needs the observation stream, but the connector offers no robot.get_observation"
                )));
            }
            _ => {
                return Err(ExecError::pipeline(format!("subgraph '{name}' input '{input}' has no upstream producer")));
            }
        }
    }
    Ok(bound)
}

async fn spawn_streaming(
    run: &Arc<Run>,
    id: &ScopeId,
    name: &str,
    node: &NodeDef,
    outputs: &mut ValueMap,
    cancel: &CancellationToken,
) -> Result<StreamingTask, ExecError> {
    // Qualified like every other node (the reference uses the bare name), so two subgraphs may
    // each have a streaming node of the same name.
    let trace_id = id.trace_id(name);
    let slot = StreamSlot::new(name);
    let inputs =
        resolve_inputs(&node.inputs, outputs, (&run.trace, &trace_id)).await.map_err(|e| e.at_node(&trace_id))?;
    outputs.insert(name.to_string(), Value::Stream(slot.handle()));
    let token = cancel.child_token();
    let run2 = run.clone();
    let node = node.clone();
    let id = id.clone();
    let task_token = token.clone();
    let task = tokio::spawn(async move {
        let trace = run2.trace.clone();
        let visit = trace.node_started(&trace_id);
        trace.inputs_recorded(&trace_id, visit, &inputs);
        let ctx = ToolContext::new(trace_id.as_str(), run2.inner.registry.clone(), task_token)
            .with_recorder(trace.clone())
            .with_publisher(slot.clone());
        let result = match &node.kind {
            NodeKind::Tool { tool } => run2.inner.registry.call(ctx, tool, inputs).await.map_err(ExecError::from),
            NodeKind::Script { script } => run_script(&run2, &id, script, ctx, inputs).await.map(Value::Map),
            _ => Err(ExecError::pipeline("only tool and script nodes stream")),
        };
        match result {
            Ok(v) => {
                trace.output_recorded(&trace_id, visit, &v);
                trace.node_finished(&trace_id, None);
            }
            Err(e) if e.is_cancelled() => trace.node_finished(&trace_id, None),
            Err(e) => {
                let e = e.at_node(&trace_id);
                slot.fail(e.to_string());
                trace.node_finished(&trace_id, Some(&e.to_string()));
            }
        }
    });
    Ok(StreamingTask { name: name.to_string(), cancel: token, task })
}

async fn stop_streaming(tasks: Vec<StreamingTask>, grace: Duration) {
    for t in &tasks {
        t.cancel.cancel();
    }
    for t in tasks {
        let abort = t.task.abort_handle();
        if tokio::time::timeout(grace, t.task).await.is_err() {
            tracing::warn!(
                "streaming node '{}' did not stop within {:.1} s; cancelling it",
                t.name,
                grace.as_secs_f64()
            );
            abort.abort();
        }
    }
}

/// Runs an end node's recovery calls, best effort, in order.
async fn run_recovery(run: &Arc<Run>, end: &str, calls: &[ToolCall]) {
    if calls.is_empty() {
        return;
    }
    let node_id = format!("{end}.recovery");
    run.trace.register_node(&node_id, "recovery", None, None);
    let visit = run.trace.node_started(&node_id);
    let _ = visit;
    // A fresh token: recovery runs even after Ctrl-C cancelled the run.
    let ctx = ToolContext::new(node_id.as_str(), run.inner.registry.clone(), CancellationToken::new())
        .with_recorder(run.trace.clone());
    let mut failures = Vec::new();
    for call in calls {
        if let Err(e) = ctx.tool(&call.tool, call.inputs.clone()).await {
            tracing::warn!("recovery call {} failed: {e}", call.tool);
            failures.push(format!("{}: {e}", call.tool));
        }
    }
    run.trace.node_finished(&node_id, if failures.is_empty() { None } else { Some(failures.join("; ")) }.as_deref());
}

/// When a run aborts without reaching an end node, the first failure end node with recovery
/// calls provides them.
async fn abort_recovery(run: &Arc<Run>) {
    let handler = run.wf.top.nodes.iter().find_map(|(name, n)| match &n.kind {
        NodeKind::End { status: EndStatus::Failure, recovery } if !recovery.is_empty() => {
            Some((name.clone(), recovery.clone()))
        }
        _ => None,
    });
    if let Some((end, calls)) = handler {
        tracing::info!("run aborted; running recovery of '{end}'");
        run_recovery(run, &end, &calls).await;
    }
}
