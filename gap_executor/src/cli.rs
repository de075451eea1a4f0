//! The command line of `run_graph` (and `gap run`, which embeds the same [`RunArgs`]).
//!
//! Exit codes: 0 the run succeeded (or, with `--validate-only`, the workflow is valid); 1 the run
//! failed or the workflow is invalid; 2 a usage error. The last line printed says the status and
//! the trace directory. The first Ctrl-C cancels the run (running nodes stop at their next check,
//! recovery calls run, the trace is finished); a second one exits at once.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use gap_core::world::WorldSource;
use gap_core::{CancellationToken, ToolRegistry, Value, ValueMap};
use indexmap::IndexMap;

use crate::bundle::{StdioBundle, read_manifest};
use crate::checkpoint::CheckpointMode;
use crate::schedule::{Executor, ExecutorOptions, RunOutcome};
use crate::skills::SkillRegistry;
use crate::skills::refs::{inline_skill_refs, skill_ref};
use crate::trace::{Event, RunObserver, Trace};
use crate::validate::{ValidationContext, validate};
use crate::workflow::{self, Workflow};

/// Arguments of a graph run.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Workflow file (JSON or YAML) or workflow directory.
    pub workflow: PathBuf,
    /// Initial input reachable as `in.<key>` (value parsed as JSON, else taken as a string).
    #[arg(long = "inputs", value_name = "KEY=VALUE")]
    pub inputs: Vec<String>,
    /// Fills a `{{key}}` placeholder of the workflow file.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A skill registry directory (with `skills/`, `tools/`, `policies/`); repeatable. Replaces
    /// `GAP_SKILLS_PATH`, the user registries and the shipped `skills/` (see docs/skills.md).
    #[arg(long = "skills", visible_alias = "registry", value_name = "PATH")]
    pub skills: Vec<PathBuf>,
    /// Loads a stdio-msgpack tool bundle directory (repeatable).
    #[arg(long = "tools", value_name = "DIR")]
    pub tools: Vec<PathBuf>,
    /// Runs on the embedded simulator: FAMILY[/TASK][:SEED], e.g. tabletop/pick_place/3:7.
    #[arg(long, value_name = "FAMILY/TASK[:SEED]")]
    pub sim: Option<String>,
    /// Where the trace goes (default `outputs/run_<YYYYMMDD_HHMMSS>`).
    #[arg(long, value_name = "DIR", conflicts_with = "no_trace")]
    pub trace_dir: Option<PathBuf>,
    /// Writes no trace.
    #[arg(long)]
    pub no_trace: bool,
    /// Loads and validates, then exits.
    #[arg(long)]
    pub validate_only: bool,
    /// What failing checkpoints do.
    #[arg(long, default_value = "warn", value_parser = ["off", "warn", "raise"])]
    pub checkpoints: String,
    /// Prints the result as one JSON object (last line).
    #[arg(long)]
    pub json: bool,
    /// Prints no per-node progress.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Attaches the embedded simulator for a `--sim` spec: registers its tools and returns its world
/// source. The binaries pass `gap_connector_sim::attach`; the library never links a connector.
pub type AttachSim = fn(&str, &mut ToolRegistry) -> Result<Arc<dyn WorldSource>, String>;

/// Why the command stopped early.
#[derive(Debug)]
pub enum CliError {
    /// Bad arguments: exit 2.
    Usage(String),
    /// The workflow is invalid or could not be loaded or set up: exit 1.
    Failed(String),
}

/// Parses `KEY=VALUE` pairs.
pub fn parse_pairs(pairs: &[String], flag: &str) -> Result<IndexMap<String, String>, CliError> {
    pairs
        .iter()
        .map(|p| match p.split_once('=') {
            Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.to_string())),
            _ => Err(CliError::Usage(format!("{flag} expects KEY=VALUE, got '{p}'"))),
        })
        .collect()
}

/// `--inputs` values: JSON when they parse as JSON, strings otherwise.
pub fn parse_inputs(pairs: &[String]) -> Result<ValueMap, CliError> {
    Ok(parse_pairs(pairs, "--inputs")?
        .into_iter()
        .map(|(k, v)| {
            let value = serde_json::from_str::<serde_json::Value>(&v).map(Value::from).unwrap_or(Value::Str(v));
            (k, value)
        })
        .collect())
}

fn default_trace_dir() -> PathBuf {
    let stamp = chrono::Local::now().format("%Y%m%d_%H%M%S");
    let base = PathBuf::from("outputs").join(format!("run_{stamp}"));
    if !base.exists() {
        return base;
    }
    (1..).map(|i| PathBuf::from("outputs").join(format!("run_{stamp}_{i}"))).find(|p| !p.exists()).unwrap_or(base)
}

/// Prints one line per finished node to stderr.
struct ConsoleObserver;

impl RunObserver for ConsoleObserver {
    fn on_event(&self, e: &Event) {
        let name = e.node_name.as_deref().unwrap_or("");
        let line = match e.event_type.as_str() {
            "node_finished" => {
                let ms = e.detail.get("duration_ms").and_then(|d| d.as_f64()).unwrap_or(0.0);
                let mark = if e.status.as_deref() == Some("ok") { "ok " } else { "ERR" };
                format!("  [{mark}] {name} ({ms:.0} ms)")
            }
            "error_recorded" => format!("        {}", e.detail.get("error").and_then(|v| v.as_str()).unwrap_or("")),
            "subgraph_exited" => {
                format!("  -> {name} exit '{}'", e.detail.get("exit_value").and_then(|v| v.as_str()).unwrap_or(""))
            }
            "checkpoint_evaluated" => {
                let passed = e.detail.get("passed").and_then(|v| v.as_bool()).unwrap_or(false);
                format!(
                    "  checkpoint {} {}",
                    e.detail.get("name").and_then(|v| v.as_str()).unwrap_or(""),
                    if passed { "passed" } else { "FAILED" }
                )
            }
            _ => return,
        };
        let _ = writeln!(std::io::stderr(), "{line}");
    }
}

/// Loads the workflow with its placeholders and inlines its `skill:` references.
pub fn load(args: &RunArgs) -> Result<(Workflow, Option<Arc<SkillRegistry>>), CliError> {
    let placeholders = parse_pairs(&args.set, "--set")?;
    let invalid =
        |issues: crate::Issues| CliError::Failed(format!("{} is invalid:\n{issues}", args.workflow.display()));
    let mut wf = workflow::load_path(&args.workflow, &placeholders).map_err(invalid)?;
    let skills = skill_registry(&args.skills, uses_skill_refs(&wf))?;
    if let Some(skills) = &skills {
        let issues = inline_skill_refs(&mut wf, skills);
        if issues.has_errors() {
            return Err(invalid(issues));
        }
    }
    Ok((wf, skills))
}

fn uses_skill_refs(wf: &Workflow) -> bool {
    wf.top
        .nodes
        .values()
        .any(|n| matches!(&n.kind, workflow::NodeKind::Subgraph { subgraph } if skill_ref(subgraph).is_some()))
}

/// The skill registry of a run. A discovery error fails the run only when the workflow needs
/// skills (`needed`); otherwise it is a warning and the run goes on without one.
fn skill_registry(flags: &[PathBuf], needed: bool) -> Result<Option<Arc<SkillRegistry>>, CliError> {
    match SkillRegistry::from_env(flags) {
        Ok(reg) => {
            for w in &reg.warnings {
                tracing::warn!("{w}");
            }
            Ok(Some(Arc::new(reg)))
        }
        Err(e) if needed => Err(CliError::Failed(format!("skill registry: {e}"))),
        Err(e) => {
            tracing::warn!("skill registry: {e}");
            Ok(None)
        }
    }
}

/// Everything a run needs besides the workflow: tools, bundles, a world source.
pub struct Setup {
    pub registry: Arc<ToolRegistry>,
    pub world: Option<Arc<dyn WorldSource>>,
    pub bundles: Vec<Arc<StdioBundle>>,
}

/// Builds the registry: the simulator (if `--sim`), then every `--tools` bundle.
pub async fn setup(args: &RunArgs, attach_sim: Option<AttachSim>, registry: ToolRegistry) -> Result<Setup, CliError> {
    build_registry(args.sim.as_deref(), &args.tools, attach_sim, registry).await
}

/// [`setup`] from its parts: a `--sim` spec and `--tools` bundle directories (also used by
/// `gap tools list`).
pub async fn build_registry(
    sim: Option<&str>,
    tools: &[PathBuf],
    attach_sim: Option<AttachSim>,
    mut registry: ToolRegistry,
) -> Result<Setup, CliError> {
    let world = match sim {
        Some(spec) => {
            let attach = attach_sim.ok_or_else(|| {
                CliError::Usage(
                    "--sim needs the embedded simulator; this build has none (enable the 'sim' feature)".into(),
                )
            })?;
            Some(attach(spec, &mut registry).map_err(|e| CliError::Failed(format!("--sim {spec}: {e}")))?)
        }
        None => None,
    };
    let mut bundles = Vec::new();
    for dir in tools {
        let manifest = read_manifest(dir).map_err(|e| CliError::Failed(e.to_string()))?;
        let bundle = StdioBundle::start(&manifest).await.map_err(|e| CliError::Failed(e.to_string()))?;
        bundle.register(&mut registry).map_err(|e| CliError::Failed(e.to_string()))?;
        bundles.push(bundle);
    }
    Ok(Setup { registry: Arc::new(registry), world, bundles })
}

/// Runs the command; returns the process exit code.
pub async fn run(args: RunArgs, attach_sim: Option<AttachSim>, registry: ToolRegistry) -> u8 {
    match run_inner(&args, attach_sim, registry).await {
        Ok(code) => code,
        Err(CliError::Usage(m)) => {
            eprintln!("error: {m}");
            2
        }
        Err(CliError::Failed(m)) => {
            eprintln!("error: {m}");
            if args.json {
                println!("{}", serde_json::json!({"status": "error", "success": false, "error": m}));
            } else {
                println!("status: error");
            }
            1
        }
    }
}

async fn run_inner(args: &RunArgs, attach_sim: Option<AttachSim>, registry: ToolRegistry) -> Result<u8, CliError> {
    let mode: CheckpointMode = args.checkpoints.parse().map_err(CliError::Usage)?;
    let inputs = parse_inputs(&args.inputs)?;
    let (wf, skills) = load(args)?;
    let setup = setup(args, attach_sim, registry).await?;
    let code = if args.validate_only {
        validate_only(args, &wf, &setup, &inputs, skills.as_deref())
    } else {
        execute(args, wf, &setup, inputs, mode, skills).await
    };
    for b in &setup.bundles {
        b.shutdown().await;
    }
    code
}

fn validate_only(
    args: &RunArgs,
    wf: &Workflow,
    setup: &Setup,
    inputs: &ValueMap,
    skills: Option<&SkillRegistry>,
) -> Result<u8, CliError> {
    let names: Vec<String> = inputs.keys().cloned().collect();
    let issues = validate(
        wf,
        ValidationContext { registry: Some(&setup.registry), initial_inputs: &names, check_scripts: true, skills },
    );
    if !issues.0.is_empty() {
        eprintln!("{issues}");
    }
    let valid = !issues.has_errors();
    if args.json {
        let list: Vec<_> = issues
            .0
            .iter()
            .map(|i| serde_json::json!({"code": i.code, "severity": i.severity, "path": i.path, "message": i.message}))
            .collect();
        println!(
            "{}",
            serde_json::json!({"status": if valid { "valid" } else { "invalid" }, "success": valid, "issues": list})
        );
    } else {
        println!(
            "status: {} ({} errors, {} warnings)",
            if valid { "valid" } else { "invalid" },
            issues.errors().count(),
            issues.warnings().count()
        );
    }
    Ok(if valid { 0 } else { 1 })
}

async fn execute(
    args: &RunArgs,
    wf: Workflow,
    setup: &Setup,
    inputs: ValueMap,
    mode: CheckpointMode,
    skills: Option<Arc<SkillRegistry>>,
) -> Result<u8, CliError> {
    let observers: Vec<Arc<dyn RunObserver>> = if args.quiet { vec![] } else { vec![Arc::new(ConsoleObserver)] };
    let trace_dir = (!args.no_trace).then(|| args.trace_dir.clone().unwrap_or_else(default_trace_dir));
    let trace = match &trace_dir {
        Some(dir) => Trace::create(dir, &wf, observers)
            .map_err(|e| CliError::Failed(format!("cannot write the trace to {}: {e}", dir.display())))?,
        None => Trace::in_memory(observers),
    };
    let trace = Arc::new(trace);
    let options = ExecutorOptions { checkpoints: mode, skills, ..ExecutorOptions::from_env(|k| std::env::var(k).ok()) };
    let executor = Executor::with_world(setup.registry.clone(), options, setup.world.clone());
    let cancel = CancellationToken::new();
    let ctrl_c = tokio::spawn(watch_ctrl_c(cancel.clone(), trace.clone()));
    let outcome = executor.execute(Arc::new(wf), inputs, trace.clone(), cancel).await;
    ctrl_c.abort();
    let task_check = match &args.sim {
        Some(_) => check_task_success(&setup.registry).await,
        None => None,
    };
    report(args, &outcome, trace_dir.as_deref(), task_check.as_ref());
    Ok(if outcome.success { 0 } else { 1 })
}

async fn watch_ctrl_c(cancel: CancellationToken, trace: Arc<Trace>) {
    if tokio::signal::ctrl_c().await.is_ok() {
        eprintln!("interrupted: cancelling the run (recovery runs; press Ctrl-C again to exit now)");
        cancel.cancel();
        if tokio::signal::ctrl_c().await.is_ok() {
            trace.finish("cancelled", Some("interrupted twice"));
            #[allow(
                clippy::disallowed_methods,
                reason = "a second Ctrl-C must stop the process even if a tool ignores cancellation"
            )]
            std::process::exit(130);
        }
    }
}

/// The simulator's own verdict on the task (`sim.check_success`), independent of the end node.
async fn check_task_success(registry: &Arc<ToolRegistry>) -> Option<Value> {
    if !registry.contains("sim.check_success") {
        return None;
    }
    let ctx = gap_core::ToolContext::new("run_graph.check_success", registry.clone(), CancellationToken::new());
    match registry.call(ctx, "sim.check_success", ValueMap::new()).await {
        Ok(v) => Some(v),
        Err(e) => {
            eprintln!("warning: sim.check_success failed after the run: {e}");
            None
        }
    }
}

fn status_word(outcome: &RunOutcome) -> &'static str {
    match (outcome.success, outcome.cancelled, &outcome.exit_status) {
        (true, _, _) => "success",
        (_, true, _) => "cancelled",
        (_, _, Some(crate::workflow::EndStatus::Failure)) => "failure",
        _ => "error",
    }
}

fn report(args: &RunArgs, outcome: &RunOutcome, trace_dir: Option<&Path>, task_check: Option<&Value>) {
    let status = status_word(outcome);
    if let Some(e) = &outcome.error {
        eprintln!("error: {e}");
    }
    let trace = trace_dir.map(|d| d.display().to_string());
    if args.json {
        let outputs: serde_json::Map<String, serde_json::Value> =
            outcome.outputs.iter().map(|(k, v)| (k.clone(), crate::trace::summarize(&Value::Map(v.clone())))).collect();
        println!(
            "{}",
            serde_json::json!({
                "status": status,
                "success": outcome.success,
                "exit_status": outcome.exit_status.as_ref().map(|s| s.as_str()),
                "end_node": outcome.end_node,
                "failed_node": outcome.failed_node,
                "error": outcome.error.as_ref().map(|e| e.to_string()),
                "duration_s": outcome.duration.as_secs_f64(),
                "trace_dir": trace,
                "outputs": outputs,
                "checkpoint_results": outcome.checkpoint_results,
                "task_check": task_check.map(Value::to_json),
            })
        );
    } else {
        if let Some(check) = task_check {
            let done = check.get("task_completed").and_then(Value::as_bool).unwrap_or(false);
            println!("task completed (sim.check_success): {done}");
        }
        let end = outcome.end_node.as_ref().map(|e| format!(" at end node '{e}'")).unwrap_or_default();
        let trace = trace.map(|t| format!("; trace: {t}")).unwrap_or_else(|| "; no trace".into());
        println!("status: {status}{end} in {:.2} s{trace}", outcome.duration.as_secs_f64());
    }
}

/// Sets up logging and a multi-threaded tokio runtime, runs `job` on it and turns its code into
/// the process exit code (the shared `main` of `run_graph` and `gap`).
pub fn main_with<F: std::future::Future<Output = u8>>(job: F) -> std::process::ExitCode {
    init_logging();
    match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
        Ok(runtime) => std::process::ExitCode::from(runtime.block_on(job)),
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            std::process::ExitCode::from(1)
        }
    }
}

/// Initialises logging to stderr (`GAP_LOG` or `RUST_LOG`, default `warn`).
pub fn init_logging() {
    let filter = std::env::var("GAP_LOG").or_else(|_| std::env::var("RUST_LOG")).unwrap_or_else(|_| "warn".into());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_new(filter)
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .try_init();
}
