//! The node itself (built with the `ros` feature).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use gap_core::CancellationToken;
use gap_executor::checkpoint::CheckpointMode;
use gap_executor::ros::action::{ACTION_NAME, ExecutorNodeConfig, ServerStats, serve};
use gap_ros::args::RosArgs;
use gap_ros::diagnostics::{Diagnostics, DiagnosticsOptions, Status};
use gap_ros::node::{GapNode, domain_id_from_env};
use gap_ros::params::ParamDecl;
use gap_ros::process::{Failure, StopSignals};
use gap_ros::tool_server::service_mapping_from_env;
use ros2_client::parameters::ParameterValue;
use ros2_client::service::ServiceMapping;

const NODE_NAME: &str = "executor_node";
const USAGE: &str =
    "usage: executor_node [--ros-args -r __node:=name -r __ns:=/ns -p name:=value --params-file f.yaml]";

pub fn main() -> ExitCode {
    gap_ros::process::main(NODE_NAME, run, || {})
}

async fn run(rosout: gap_ros::rosout::Rosout) -> Result<(), Failure> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let ros = gap_ros::args::parse(&argv).map_err(|e| Failure::Usage(e.to_string()))?;
    match ros.user_args.first().map(String::as_str) {
        None => {}
        Some("-h" | "--help") => {
            println!("{USAGE}");
            return Ok(());
        }
        Some(other) => return Err(Failure::Usage(format!("unknown argument `{other}`\n{USAGE}"))),
    }
    let (config, params) = config_from(&ros)?;
    let diagnostics_options =
        DiagnosticsOptions::new("none").with_parameters(&params).map_err(|e| Failure::Usage(e.to_string()))?;
    let mut decls = declared(&config);
    decls.extend(diagnostics_options.parameters());
    let domain = domain_id_from_env().map_err(|e| Failure::Usage(e.to_string()))?;
    let node = GapNode::with_parameters(NODE_NAME, "/", ros, domain, decls).map_err(|e| Failure::Run(e.to_string()))?;
    let _rosout = rosout.attach(&node).map_err(|e| Failure::Run(e.to_string()))?;
    let stats = Arc::new(ServerStats::default());
    let diagnostics =
        Diagnostics::start(&node, diagnostics_options).map_err(|e| Failure::Run(format!("/diagnostics: {e}")))?;
    add_executor_status(&diagnostics, &stats);
    let shutdown = CancellationToken::new();
    StopSignals::install()?.cancel_on_stop(shutdown.clone(), None);
    eprintln!(
        "executor_node: serving {} as {} (traces under {})",
        node.resolve(ACTION_NAME).unwrap_or_else(|_| ACTION_NAME.into()),
        node.fully_qualified_name(),
        config.trace_root.display()
    );
    serve(node, config, stats, shutdown).await.map_err(|e| Failure::Run(e.to_string()))
}

/// `executor_node: runs` on `/diagnostics`: whether a run is going and how the runs ended.
fn add_executor_status(diagnostics: &Diagnostics, stats: &Arc<ServerStats>) {
    let stats = stats.clone();
    diagnostics.add("runs", move || {
        let n = |c: &std::sync::atomic::AtomicU64| c.load(Ordering::Relaxed);
        let running = stats.running.load(Ordering::Relaxed);
        Status::ok(if running { "running a graph" } else { "idle" })
            .with("goals accepted", n(&stats.goals_accepted))
            .with("goals rejected (busy)", n(&stats.goals_rejected))
            .with("runs succeeded", n(&stats.runs_succeeded))
            .with("runs not succeeded", n(&stats.runs_not_succeeded))
    });
}

/// The node's configuration: defaults, then the command line's parameters (files and `-p`);
/// also the parameters themselves.
fn config_from(ros: &RosArgs) -> Result<(ExecutorNodeConfig, Vec<(String, ParameterValue)>), Failure> {
    let mut config = ExecutorNodeConfig {
        skills: Vec::new(),
        trace_root: PathBuf::from("outputs"),
        discover_timeout: Duration::from_secs(15),
        tool_timeout: Duration::from_secs(120),
        checkpoints: CheckpointMode::Warn,
        mapping: service_mapping_from_env(),
    };
    let params = ros
        .parameters_for(&ros.namespace_or("/"), ros.node_name_or(NODE_NAME), |p| std::fs::read_to_string(p))
        .map_err(|e| Failure::Usage(e.to_string()))?;
    for (name, value) in &params {
        set_param(&mut config, name, value).map_err(|why| Failure::Usage(format!("parameter {name}: {why}")))?;
    }
    Ok((config, params))
}

fn set_param(config: &mut ExecutorNodeConfig, name: &str, value: &ParameterValue) -> Result<(), String> {
    match (name, value) {
        ("trace_root", ParameterValue::String(s)) => config.trace_root = PathBuf::from(s),
        ("skills", ParameterValue::StringArray(v)) => config.skills = v.iter().map(PathBuf::from).collect(),
        ("skills", ParameterValue::String(s)) => config.skills = vec![PathBuf::from(s)],
        ("discover_timeout", v) => config.discover_timeout = seconds(v)?,
        ("tool_timeout", v) => config.tool_timeout = seconds(v)?,
        ("checkpoints", ParameterValue::String(s)) => config.checkpoints = s.parse()?,
        ("service_mapping", ParameterValue::String(s)) => config.mapping = mapping(s)?,
        ("trace_root" | "skills" | "checkpoints" | "service_mapping", other) => {
            return Err(format!("wrong type {other:?}"));
        }
        // Other parameters (use_sim_time, ...) are declared but do not change the executor.
        _ => {}
    }
    Ok(())
}

fn seconds(value: &ParameterValue) -> Result<Duration, String> {
    let secs = match value {
        ParameterValue::Double(d) => *d,
        ParameterValue::Integer(i) => *i as f64,
        other => return Err(format!("expected seconds, got {other:?}")),
    };
    Duration::try_from_secs_f64(secs)
        .ok()
        .filter(|d| !d.is_zero())
        .ok_or_else(|| format!("{secs} is not a positive time"))
}

fn mapping(text: &str) -> Result<ServiceMapping, String> {
    match text {
        "enhanced" => Ok(ServiceMapping::Enhanced),
        "cyclone" => Ok(ServiceMapping::Cyclone),
        "basic" => Ok(ServiceMapping::Basic),
        other => Err(format!("`{other}`: expected enhanced, cyclone or basic")),
    }
}

/// The parameters `ros2 param list` shows, with their effective values. All are read once, when
/// the node starts, so they are read-only.
fn declared(config: &ExecutorNodeConfig) -> Vec<ParamDecl> {
    let text = |s: &str| ParameterValue::String(s.to_string());
    let decl = |name: &str, value: ParameterValue, description: &str| {
        ParamDecl::new(name, value).description(description).read_only()
    };
    vec![
        decl(
            "trace_root",
            text(&config.trace_root.display().to_string()),
            "Where each run's run_<stamp> trace directory goes",
        ),
        decl(
            "skills",
            ParameterValue::StringArray(config.skills.iter().map(|p| p.display().to_string()).collect()),
            "Skill registry directories (empty: GAP_SKILLS_PATH, the user registry, the shipped skills)",
        ),
        decl(
            "discover_timeout",
            ParameterValue::Double(config.discover_timeout.as_secs_f64()),
            "Seconds a goal waits for the nodes serving its tools",
        ),
        decl(
            "tool_timeout",
            ParameterValue::Double(config.tool_timeout.as_secs_f64()),
            "Seconds one remote tool call may take",
        ),
        decl(
            "checkpoints",
            text(config.checkpoints.as_str()),
            "Checkpoint mode of goals that leave it empty: off, warn or raise",
        ),
        decl(
            "service_mapping",
            text(mapping_name(config.mapping)),
            "DDS service mapping: enhanced (Fast DDS), cyclone (rmw_cyclonedds) or basic",
        ),
    ]
}

fn mapping_name(mapping: ServiceMapping) -> &'static str {
    match mapping {
        ServiceMapping::Enhanced => "enhanced",
        ServiceMapping::Cyclone => "cyclone",
        ServiceMapping::Basic => "basic",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/nodes.md lists every parameter the node declares.
    #[test]
    fn the_node_reference_lists_every_parameter() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/nodes.md")).unwrap_or_default();
        let Ok((config, _)) = config_from(&RosArgs::default()) else { panic!("the defaults are a configuration") };
        let mut decls = declared(&config);
        decls.extend(DiagnosticsOptions::new("").parameters());
        decls.push(ParamDecl::use_sim_time());
        assert!(decls.iter().all(|d| !d.description.is_empty()), "every parameter has a description");
        let unlisted = gap_ros::testing::unlisted_parameters(&doc, NODE_NAME, &decls);
        assert!(unlisted.is_empty(), "docs/nodes.md does not list {NODE_NAME}'s {unlisted:?}");
    }
}
