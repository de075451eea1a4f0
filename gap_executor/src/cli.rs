//! The command line of `run_graph` (and `gap run`, which embeds the same [`RunArgs`]).
//!
//! Exit codes: 0 the run succeeded (or, with `--validate-only`, the workflow is valid); 1 the run
//! failed or the workflow is invalid; 2 a usage error. The last line printed says the status and
//! the trace directory. The first Ctrl-C cancels the run (running nodes stop at their next check,
//! recovery calls run, the trace is finished); a second one exits at once.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use gap_core::stop::StopSignals;
use gap_core::world::WorldSource;
use gap_core::{CancellationToken, ToolRegistry, Value, ValueMap};
use indexmap::IndexMap;

use crate::bundle::{StdioBundle, read_manifest, register_in_process};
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
    /// `policies:` overrides (keyed by policy bundle name: `{url}` or `{command, env,
    /// bundle_dir}`) and `policy_manager:` timeouts, as YAML or JSON (see docs/policies.md).
    #[arg(long = "policies", value_name = "FILE")]
    pub policies: Option<PathBuf>,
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
    /// Records the simulator's agentview camera during the run (`sim.enable_video` before it,
    /// `sim.save_video` after it) to this file: H.264 with `ffmpeg` on `PATH`, else an animated
    /// GIF beside it (the printed path says which). Needs a simulator tool set (`--sim`).
    #[arg(long, value_name = "FILE")]
    pub video: Option<PathBuf>,
    /// Also uses the tools that ROS 2 nodes serve (listed on `/gap/tool_catalog`, called over
    /// `CallTool`) and publishes the run's events on `/gap/events`. The DDS domain comes from
    /// `ROS_DOMAIN_ID`; node name, namespace and remaps from `--ros-args ...` at the end.
    #[arg(long)]
    pub ros: bool,
    /// With `--ros`: how long to wait for the nodes serving the workflow's tools.
    #[arg(long, value_name = "SECS", default_value_t = 15.0)]
    pub discover_timeout: f64,
    /// With `--ros`: the longest one remote tool call may take.
    #[arg(long, value_name = "SECS", default_value_t = 120.0)]
    pub tool_timeout: f64,
    /// Records the run into a new rosbag2 bag directory (MCAP): the simulator's sensor frames,
    /// tf and applied actions in process with `--sim`, or the robot's topics over DDS with
    /// `--ros`; the run's node events and one episode marker pair either way (docs/recording.md).
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// The `--ros-args ...` tail of the command line, split off before parsing
    /// ([`split_ros_args`]).
    #[arg(skip)]
    pub ros_args: Vec<String>,
}

/// Splits a command line (without the program name) at `--ros-args`: the part before is the
/// program's own, the rest (from `--ros-args` on) is for the ROS node.
pub fn split_ros_args(argv: Vec<String>) -> (Vec<String>, Vec<String>) {
    let mut own = argv;
    let ros = match own.iter().position(|a| a == "--ros-args") {
        Some(i) => own.split_off(i),
        None => Vec::new(),
    };
    (own, ros)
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
    new_run_dir(Path::new("outputs"))
}

/// A fresh `run_<YYYYMMDD_HHMMSS>[_i]` directory path under `root` (not created).
pub fn new_run_dir(root: &Path) -> PathBuf {
    let stamp = chrono::Local::now().format("%Y%m%d_%H%M%S");
    let base = root.join(format!("run_{stamp}"));
    if !base.exists() {
        return base;
    }
    (1..).map(|i| root.join(format!("run_{stamp}_{i}"))).find(|p| !p.exists()).unwrap_or(base)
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
    load_workflow(&args.workflow, &args.set, &args.skills)
}

/// [`load`] from its parts: the workflow path, `--set` pairs and `--skills` directories.
pub fn load_workflow(
    path: &Path,
    set: &[String],
    skill_dirs: &[PathBuf],
) -> Result<(Workflow, Option<Arc<SkillRegistry>>), CliError> {
    let placeholders = parse_pairs(set, "--set")?;
    let invalid = |issues: crate::Issues| CliError::Failed(format!("{} is invalid:\n{issues}", path.display()));
    let mut wf = workflow::load_path(path, &placeholders).map_err(invalid)?;
    let skills = skill_registry(skill_dirs, uses_skill_refs(&wf))?;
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
    /// The policy servers this run started (shut down after the run).
    pub policies: Option<gap_policy_bridge::PolicyManager>,
    /// The ROS 2 node of a `--ros` run.
    #[cfg(feature = "ros")]
    pub ros: Option<RunNode>,
}

/// Builds the registry: the simulator (if `--sim`), every `--tools` bundle, the in-process tool
/// bundles of `skills`, then (with `--ros`) the tools of ROS 2 nodes that `wf` needs and the
/// registry does not have yet.
pub async fn setup(
    args: &RunArgs,
    wf: &Workflow,
    skills: Option<&SkillRegistry>,
    attach_sim: Option<AttachSim>,
    registry: ToolRegistry,
) -> Result<Setup, CliError> {
    #[cfg_attr(not(feature = "ros"), allow(unused_mut))]
    let (mut registry, world, bundles) =
        local_tools(args.sim.as_deref(), &args.tools, skills, attach_sim, registry).await?;
    let policy_config = match &args.policies {
        Some(path) => crate::policies::PolicyConfig::load(path).map_err(CliError::Failed)?,
        None => crate::policies::PolicyConfig::default(),
    };
    // With --ros, a `<policy>.run` that a node serves (policy_node) is taken from there; only
    // the policies no node serves are booted here.
    #[cfg(feature = "ros")]
    let ros = match args.ros {
        true => {
            let bootable = crate::policies::sources(wf, skills, &policy_config, &registry)
                .map_err(|e| CliError::Failed(format!("policies: {e}")))?
                .into_iter()
                .map(|(name, _)| format!("{name}.run"))
                .collect();
            Some(ros_tools(args, wf, &bootable, &mut registry).await?)
        }
        false => None,
    };
    let policies = crate::policies::attach(wf, skills, &policy_config, &mut registry, !args.validate_only)
        .await
        .map_err(|e| CliError::Failed(format!("policies: {e}")))?;
    let registry = Arc::new(registry);
    // A simulator in another process offers its snapshots as a (privileged) tool.
    let world = world.or_else(|| {
        registry.contains(WORLD_TOOL).then(|| {
            Arc::new(gap_core::world::ToolWorldSource::new(registry.clone(), WORLD_TOOL)) as Arc<dyn WorldSource>
        })
    });
    Ok(Setup {
        registry,
        world,
        bundles,
        policies,
        #[cfg(feature = "ros")]
        ros,
    })
}

/// The tool through which a remote simulator gives checkpoints their world snapshots.
const WORLD_TOOL: &str = "sim.get_world";

/// `--ros` without the `ros` feature, or `--ros-args` without `--ros`, is a usage error.
fn check_ros_flags(args: &RunArgs) -> Result<(), CliError> {
    if (args.ros || !args.ros_args.is_empty()) && !cfg!(feature = "ros") {
        return Err(CliError::Usage(
            "--ros needs ROS 2 support; this build has none (build gap_executor with the 'ros' feature)".into(),
        ));
    }
    if !args.ros_args.is_empty() && !args.ros {
        return Err(CliError::Usage("--ros-args is only meaningful with --ros".into()));
    }
    for (flag, secs) in [("--discover-timeout", args.discover_timeout), ("--tool-timeout", args.tool_timeout)] {
        if !(secs.is_finite() && secs > 0.0) {
            return Err(CliError::Usage(format!("{flag} must be a positive number of seconds, got {secs}")));
        }
    }
    Ok(())
}

/// Starts the run's ROS 2 node and registers the remote tools `wf` needs; the tools in
/// `bootable` (policies this run can boot) may be missing.
#[cfg(feature = "ros")]
async fn ros_tools(
    args: &RunArgs,
    wf: &Workflow,
    bootable: &std::collections::BTreeSet<String>,
    registry: &mut ToolRegistry,
) -> Result<RunNode, CliError> {
    use std::time::Duration;

    let ros_args = gap_ros::args::parse(&args.ros_args).map_err(|e| CliError::Usage(e.to_string()))?;
    let node = gap_ros::node::GapNode::from_env("run_graph", "/", ros_args.clone())
        .map_err(|e| CliError::Failed(format!("cannot start the ROS 2 node: {e}")))?;
    let rosout = attach_rosout(&node, &ros_args)?;
    let options = gap_ros::remote_tools::RemoteOptions {
        call_timeout: Duration::from_secs_f64(args.tool_timeout),
        mapping: gap_ros::tool_server::service_mapping_from_env(),
        ..Default::default()
    };
    let wanted = crate::ros::tools_named_by(wf);
    let timeout = Duration::from_secs_f64(args.discover_timeout);
    let names = crate::ros::attach_remote_tools(&node, &wanted, bootable, timeout, options, registry)
        .await
        .map_err(|e| CliError::Failed(e.to_string()))?;
    for tool in bootable.iter().filter(|t| !registry.contains(t)) {
        tracing::info!("no node serves {tool} within {timeout:?}: booting its policy server here");
    }
    tracing::info!("{} remote tools: {}", names.len(), names.join(", "));
    Ok(RunNode { node, _rosout: rosout })
}

/// The ROS 2 node of a `--ros` run, publishing the run's log lines on `/rosout`.
#[cfg(feature = "ros")]
pub struct RunNode {
    pub node: gap_ros::node::GapNode,
    _rosout: Option<gap_ros::rosout::RosoutGuard>,
}

/// A node whose `/rosout` is its owner's business (`executor_node` attaches its own).
#[cfg(feature = "ros")]
impl From<gap_ros::node::GapNode> for RunNode {
    fn from(node: gap_ros::node::GapNode) -> Self {
        RunNode { node, _rosout: None }
    }
}

/// The simulator (if `--sim`), every `--tools` bundle and the in-process tool bundles of
/// `skills`, registered into `registry` in that order.
async fn local_tools(
    sim: Option<&str>,
    tools: &[PathBuf],
    skills: Option<&SkillRegistry>,
    attach_sim: Option<AttachSim>,
    mut registry: ToolRegistry,
) -> Result<(ToolRegistry, Option<Arc<dyn WorldSource>>, Vec<Arc<StdioBundle>>), CliError> {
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
    if let Some(skills) = skills {
        let names = register_in_process(&mut registry, skills).map_err(|e| CliError::Failed(e.to_string()))?;
        if !names.is_empty() {
            tracing::debug!("in-process tool bundles: {}", names.join(", "));
        }
    }
    Ok((registry, world, bundles))
}

/// The local part of [`setup`]: a `--sim` spec, `--tools` bundle directories and the in-process
/// tool bundles of `skills` (also used by `gap tools list`).
pub async fn build_registry(
    sim: Option<&str>,
    tools: &[PathBuf],
    skills: Option<&SkillRegistry>,
    attach_sim: Option<AttachSim>,
    registry: ToolRegistry,
) -> Result<Setup, CliError> {
    let (registry, world, bundles) = local_tools(sim, tools, skills, attach_sim, registry).await?;
    Ok(Setup {
        registry: Arc::new(registry),
        world,
        bundles,
        policies: None,
        #[cfg(feature = "ros")]
        ros: None,
    })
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
    check_ros_flags(args)?;
    let mode: CheckpointMode = args.checkpoints.parse().map_err(CliError::Usage)?;
    let inputs = parse_inputs(&args.inputs)?;
    let (wf, skills) = load(args)?;
    let mut setup = setup(args, &wf, skills.as_deref(), attach_sim, registry).await?;
    let code = if args.validate_only {
        validate_only(args, &wf, &setup, &inputs, skills.as_deref())
    } else {
        let cancel = CancellationToken::new();
        let name = wf.meta.get("name").and_then(|n| n.as_str()).unwrap_or("run").to_string();
        let trace_dir = trace_dir_of(args);
        let recording = match &args.record {
            Some(dir) => Some(start_recording(dir, &setup, &name, run_id_of(trace_dir.as_deref())).await?),
            None => None,
        };
        let observers = recording.as_ref().map(|r| vec![r.observer.clone()]).unwrap_or_default();
        let run = Run { wf, inputs, mode, skills, trace_dir, quiet: args.quiet };
        let interrupts = Interrupts::watch(cancel.clone())?;
        let video = match &args.video {
            Some(path) => Some(start_video(&setup.registry, path).await?),
            None => None,
        };
        let finished = execute(run, &setup, cancel, observers, Some(&interrupts)).await;
        drop(interrupts);
        let video = match video {
            Some(path) => Some(save_video(&setup.registry, &path).await),
            None => None,
        };
        let recorded = match recording {
            Some(r) => Some(r.finish(finished.as_ref().ok()).await),
            None => None,
        };
        finished.and_then(|f| {
            report(args, &f, video.as_ref());
            match recorded {
                Some(Err(e)) => Err(e),
                _ => Ok(if f.outcome.success { 0 } else { 1 }),
            }
        })
    };
    for b in &setup.bundles {
        b.shutdown().await;
    }
    if let Some(policies) = setup.policies.take() {
        policies.shutdown().await;
    }
    code
}

/// A `--record` recording in progress: the bag, and the observer that puts the run's events in.
struct ActiveRecording {
    recorder: Arc<gap_recorder::Recorder>,
    observer: Arc<dyn RunObserver>,
    #[cfg(feature = "ros")]
    dds: Option<gap_recorder::dds::DdsRecorder>,
}

/// Creates the bag and connects its sources: the in-process simulator when the world source can
/// be observed, else (with `--ros`) the standard robot topics over DDS.
async fn start_recording(dir: &Path, setup: &Setup, name: &str, run_id: String) -> Result<ActiveRecording, CliError> {
    let recorder = crate::recording::create(dir).map_err(|e| CliError::Failed(format!("--record: {e}")))?;
    let in_process = match &setup.world {
        Some(world) => world.attach_sink(recorder.clone()).await,
        None => false,
    };
    // The run's own events come from its observer, not back from DDS (where they would be twice).
    #[cfg(feature = "ros")]
    let dds_topics: Vec<String> =
        gap_recorder::dds::default_topics().into_iter().filter(|t| t != gap_recorder::EVENTS_TOPIC).collect();
    #[cfg(feature = "ros")]
    let dds = match (&setup.ros, in_process) {
        (Some(RunNode { node, .. }), false) => Some(
            gap_recorder::dds::DdsRecorder::start(node, recorder.clone(), &dds_topics, false)
                .await
                .map_err(|e| CliError::Failed(format!("--record over DDS: {e}")))?,
        ),
        _ => None,
    };
    #[cfg(feature = "ros")]
    let connected = in_process || dds.is_some();
    #[cfg(not(feature = "ros"))]
    let connected = in_process;
    if !connected {
        let _ = recorder.close();
        let _ = std::fs::remove_dir_all(dir);
        return Err(CliError::Usage(
            "--record needs a source: --sim (the simulator, in process) or --ros (the robot's topics over DDS)".into(),
        ));
    }
    let task = crate::recording::episode_task(&setup.registry, name).await;
    recorder.begin_episode(task).map_err(|e| CliError::Failed(format!("--record: {e}")))?;
    let observer = Arc::new(crate::recording::EventRecorder::new(recorder.clone(), &run_id)) as Arc<dyn RunObserver>;
    Ok(ActiveRecording {
        recorder,
        observer,
        #[cfg(feature = "ros")]
        dds,
    })
}

impl ActiveRecording {
    /// Ends the episode (success from the simulator's task check, else the run's), closes the
    /// bag and says where it is.
    async fn finish(self, finished: Option<&Finished>) -> Result<(), CliError> {
        #[cfg(feature = "ros")]
        if let Some(dds) = self.dds {
            dds.stop().await;
        }
        let (success, reason) = match finished {
            Some(f) => crate::recording::episode_success(f.outcome.success, f.task_check.as_ref()),
            None => (false, "the run could not start".to_string()),
        };
        let ended = self.recorder.end_episode(success, &reason);
        let summary = self.recorder.close();
        match (ended, summary) {
            (Ok(_), Ok(s)) => {
                eprintln!(
                    "recorded {} messages on {} topics ({:.1} MB) to {}",
                    s.message_count,
                    s.topics.len(),
                    s.file_bytes as f64 / 1e6,
                    s.dir.display()
                );
                Ok(())
            }
            (Err(e), _) | (_, Err(e)) => Err(CliError::Failed(format!("--record: {e}"))),
        }
    }
}

fn trace_dir_of(args: &RunArgs) -> Option<PathBuf> {
    (!args.no_trace).then(|| args.trace_dir.clone().unwrap_or_else(default_trace_dir))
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

/// One run to execute: the loaded workflow and how to run it.
pub struct Run {
    pub wf: Workflow,
    pub inputs: ValueMap,
    pub mode: CheckpointMode,
    pub skills: Option<Arc<SkillRegistry>>,
    /// `None`: no trace on disk.
    pub trace_dir: Option<PathBuf>,
    /// No per-node lines on stderr.
    pub quiet: bool,
}

/// How a run ended.
pub struct Finished {
    pub outcome: RunOutcome,
    pub run_id: String,
    pub trace_dir: Option<PathBuf>,
    /// `sim.check_success` after the run, when the registry has it.
    pub task_check: Option<Value>,
}

/// Runs `run` against `setup` until it ends or `cancel` fires (recovery then runs); events go
/// to the console (unless quiet), to `observers`, and with a ROS node to `/gap/events`. With
/// `interrupts`, a second Ctrl-C finishes this run's trace before it exits.
pub async fn execute(
    run: Run,
    setup: &Setup,
    cancel: CancellationToken,
    mut observers: Vec<Arc<dyn RunObserver>>,
    interrupts: Option<&Interrupts>,
) -> Result<Finished, CliError> {
    if !run.quiet {
        observers.push(Arc::new(ConsoleObserver));
    }
    let run_id = run_id_of(run.trace_dir.as_deref());
    #[cfg(feature = "ros")]
    let events = match &setup.ros {
        Some(RunNode { node, .. }) => Some(Arc::new(
            crate::ros::EventPublisher::start(node, &run_id)
                .map_err(|e| CliError::Failed(format!("cannot publish /gap/events: {e}")))?,
        )),
        None => None,
    };
    #[cfg(feature = "ros")]
    observers.extend(events.iter().map(|e| e.clone() as Arc<dyn RunObserver>));
    let trace = match &run.trace_dir {
        Some(dir) => Trace::create(dir, &run.wf, observers)
            .map_err(|e| CliError::Failed(format!("cannot write the trace to {}: {e}", dir.display())))?,
        None => Trace::in_memory(observers),
    };
    let trace = Arc::new(trace);
    let options = ExecutorOptions {
        checkpoints: run.mode,
        skills: run.skills,
        ..ExecutorOptions::from_env(|k| std::env::var(k).ok())
    };
    let executor = Executor::with_world(setup.registry.clone(), options, setup.world.clone());
    if let Some(interrupts) = interrupts {
        interrupts.finish_on_exit(&trace);
    }
    let outcome = executor.execute(Arc::new(run.wf), run.inputs, trace, cancel).await;
    let task_check = check_task_success(&setup.registry).await;
    #[cfg(feature = "ros")]
    if let Some(events) = events {
        let _ = tokio::time::timeout(std::time::Duration::from_secs(2), events.flush()).await;
    }
    Ok(Finished { outcome, run_id, trace_dir: run.trace_dir, task_check })
}

/// The id of a run: its trace directory's name, or a fresh `run_<stamp>` without one.
pub fn run_id_of(trace_dir: Option<&Path>) -> String {
    trace_dir
        .and_then(|d| d.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| format!("run_{}", chrono::Local::now().format("%Y%m%d_%H%M%S%.3f")))
}

/// Ctrl-C or SIGTERM during a run (the handlers are installed when this is made): the first
/// cancels the run, so its recovery runs and its trace ends `cancelled`; the second finishes
/// the trace and exits at once (130), even if a tool ignores cancellation. Dropping it stops
/// watching.
pub struct Interrupts {
    trace: Arc<OnceLock<Arc<Trace>>>,
    watcher: tokio::task::JoinHandle<()>,
}

impl Interrupts {
    pub fn watch(cancel: CancellationToken) -> Result<Interrupts, CliError> {
        let mut signals = StopSignals::install().map_err(|e| CliError::Failed(e.to_string()))?;
        let trace = Arc::new(OnceLock::<Arc<Trace>>::new());
        let watcher = tokio::spawn({
            let trace = trace.clone();
            async move {
                signals.recv().await;
                eprintln!("interrupted: cancelling the run (recovery runs; press Ctrl-C again to exit now)");
                cancel.cancel();
                signals.recv().await;
                if let Some(trace) = trace.get() {
                    trace.finish("cancelled", Some("interrupted twice"));
                }
                // Destructors do not run on exit: kill the policy servers' process groups here.
                gap_policy_bridge::manager::kill_all_managed();
                #[allow(
                    clippy::disallowed_methods,
                    reason = "a second Ctrl-C must stop the process even if a tool ignores cancellation"
                )]
                std::process::exit(130);
            }
        });
        Ok(Interrupts { trace, watcher })
    }

    /// The trace a second interrupt finishes.
    fn finish_on_exit(&self, trace: &Arc<Trace>) {
        let _ = self.trace.set(trace.clone());
    }
}

impl Drop for Interrupts {
    fn drop(&mut self) {
        self.watcher.abort();
    }
}

/// `--video`: asks the simulator to buffer one frame per control step.
async fn start_video(registry: &Arc<ToolRegistry>, path: &Path) -> Result<PathBuf, CliError> {
    if !registry.contains("sim.enable_video") || !registry.contains("sim.save_video") {
        return Err(CliError::Usage(
            "--video needs the simulator's sim.enable_video and sim.save_video (--sim)".into(),
        ));
    }
    let ctx = gap_core::ToolContext::new("run_graph.video", registry.clone(), CancellationToken::new());
    let args =
        ValueMap::from_iter([("enabled".to_string(), Value::Bool(true)), ("clear".to_string(), Value::Bool(true))]);
    registry
        .call(ctx, "sim.enable_video", args)
        .await
        .map_err(|e| CliError::Failed(format!("--video: sim.enable_video failed: {e}")))?;
    Ok(path.to_path_buf())
}

/// `--video`: writes the buffered frames; the result (`{success, file_path, num_frames}` or
/// `{success: false, error}`) goes into the report.
async fn save_video(registry: &Arc<ToolRegistry>, path: &Path) -> Value {
    let ctx = gap_core::ToolContext::new("run_graph.video", registry.clone(), CancellationToken::new());
    let args = ValueMap::from_iter([
        ("output_path".to_string(), Value::from(path.display().to_string())),
        ("clear".to_string(), Value::Bool(true)),
    ]);
    match registry.call(ctx, "sim.save_video", args).await {
        Ok(v) => v,
        Err(e) => {
            eprintln!("warning: sim.save_video failed after the run: {e}");
            Value::map([("success", Value::Bool(false)), ("error", Value::from(e.to_string()))])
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

/// `success`, `failure`, `cancelled` or `error`.
pub fn status_word(outcome: &RunOutcome) -> &'static str {
    match (outcome.success, outcome.cancelled, &outcome.exit_status) {
        (true, _, _) => "success",
        (_, true, _) => "cancelled",
        (_, _, Some(crate::workflow::EndStatus::Failure)) => "failure",
        _ => "error",
    }
}

fn report(args: &RunArgs, finished: &Finished, video: Option<&Value>) {
    let (outcome, trace_dir, task_check) =
        (&finished.outcome, finished.trace_dir.as_deref(), finished.task_check.as_ref());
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
                "video": video.map(Value::to_json),
            })
        );
    } else {
        if let Some(check) = task_check {
            let done = check.get("task_completed").and_then(Value::as_bool).unwrap_or(false);
            println!("task completed (sim.check_success): {done}");
        }
        if let Some(path) = video.and_then(|v| v.get("file_path")).and_then(Value::as_str) {
            println!("video: {path}");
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

/// Initialises logging to stderr (`GAP_LOG` or `RUST_LOG`, default `warn`); with feature `ros`
/// also to `/rosout` (info and above) once a `--ros` run's node is attached
/// ([`attach_rosout`]).
pub fn init_logging() {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::{EnvFilter, Layer};

    let filter = std::env::var("GAP_LOG").or_else(|_| std::env::var("RUST_LOG")).unwrap_or_else(|_| "warn".into());
    let filter = EnvFilter::try_new(filter).unwrap_or_else(|_| EnvFilter::new("warn"));
    let stderr = tracing_subscriber::fmt::layer().with_writer(std::io::stderr).with_filter(filter);
    let registry = tracing_subscriber::registry().with(stderr);
    #[cfg(feature = "ros")]
    {
        let (layer, rosout) = gap_ros::rosout::RosoutLayer::new();
        let rosout_filter = tracing_subscriber::filter::LevelFilter::INFO;
        if registry.with(layer.with_filter(rosout_filter)).try_init().is_ok() {
            let _ = ROSOUT.set(rosout);
        }
    }
    #[cfg(not(feature = "ros"))]
    let _ = registry.try_init();
}

/// The `/rosout` side of [`init_logging`], attached to a run's node by [`attach_rosout`].
#[cfg(feature = "ros")]
static ROSOUT: OnceLock<gap_ros::rosout::Rosout> = OnceLock::new();

/// Publishes this process's log lines on `/rosout` through `node` while the guard lives (none
/// when logging was set up elsewhere, or `--disable-rosout-logs` was given).
#[cfg(feature = "ros")]
pub fn attach_rosout(
    node: &gap_ros::node::GapNode,
    args: &gap_ros::args::RosArgs,
) -> Result<Option<gap_ros::rosout::RosoutGuard>, CliError> {
    match (ROSOUT.get(), args.rosout_logs) {
        (Some(rosout), None | Some(true)) => {
            rosout.attach(node).map(Some).map_err(|e| CliError::Failed(format!("cannot publish /rosout: {e}")))
        }
        _ => Ok(None),
    }
}
