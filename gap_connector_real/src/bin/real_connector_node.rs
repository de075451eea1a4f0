//! `real_connector_node`: the real connector as a ROS 2 node — subscribes to a robot driver's
//! topics, drives its actions, and serves the `robot.*` tools as CallTool services with a
//! ToolCatalog on `/gap/tool_catalog`.
//!
//! ```text
//! real_connector_node --config PATH [--ros-args -p config:=PATH -r __ns:=/x -r __node:=name -r from:=to --params-file f.yaml]
//! ```
//!
//! The config (YAML, see `gap_connector_real::config`) comes from `--config` or the `config`
//! parameter (`--config` wins). Topic and action names of the config are resolved in the
//! node's namespace and can be remapped with `-r`. Node name `real_connector_node`, DDS domain
//! from `ROS_DOMAIN_ID`, service mapping from the config or `RMW_IMPLEMENTATION`. Prints
//! `READY <node>` once serving. Stops on Ctrl-C / SIGTERM. Exit codes: 0 stopped, 1 failed,
//! 2 bad command line or config.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use gap_connector_real::{Config, ConnectorError, attach};
use gap_core::{CancellationToken, ToolRegistry};
use gap_ros::diagnostics::{Diagnostics, DiagnosticsOptions, Status};
use gap_ros::lifecycle::LifecycleGate;
use gap_ros::managed_tools::ManagedTools;
use gap_ros::node::{GapNode, domain_id_from_env};
use gap_ros::params::ParamDecl;
use gap_ros::process::{Failure, StopSignals};
use ros2_client::ParameterValue;

const NODE_NAME: &str = "real_connector_node";
const USAGE: &str = "usage: real_connector_node --config PATH [--ros-args -p config:=PATH -r __ns:=/x -r __node:=name -r from:=to --params-file f.yaml]";

/// `--config PATH` from the node's own arguments: `Ok(None)` when absent, `Err` for `--help`
/// (with the usage text) or an unknown argument.
fn config_flag(own: &[String]) -> Result<Option<PathBuf>, Failure> {
    let mut path = None;
    let mut it = own.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--config" => {
                path = Some(PathBuf::from(
                    it.next().ok_or_else(|| Failure::Usage(format!("--config needs a value\n{USAGE}")))?,
                ))
            }
            "-h" | "--help" => return Err(Failure::Usage(USAGE.into())),
            other => match other.strip_prefix("--config=") {
                Some(v) => path = Some(PathBuf::from(v)),
                None => return Err(Failure::Usage(format!("unknown argument `{other}`\n{USAGE}"))),
            },
        }
    }
    Ok(path)
}

async fn run(rosout: gap_ros::rosout::Rosout) -> Result<(), Failure> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if argv.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return Ok(());
    }
    let ros = gap_ros::args::parse(&argv).map_err(|e| Failure::Usage(e.to_string()))?;
    let flag = config_flag(&ros.user_args)?;
    let params = ros
        .parameters_for(&ros.namespace_or("/"), ros.node_name_or(NODE_NAME), |p| std::fs::read_to_string(p))
        .map_err(|e| Failure::Usage(e.to_string()))?;
    let mut param = None;
    let mut managed = false;
    for (name, value) in &params {
        match (name.as_str(), value) {
            ("config", ParameterValue::String(s)) => param = Some(PathBuf::from(s)),
            ("config", other) => return Err(Failure::Usage(format!("parameter `config`: {other:?} is not a path"))),
            ("managed", ParameterValue::Boolean(b)) => managed = *b,
            ("managed", other) => return Err(Failure::Usage(format!("parameter `managed`: {other:?} is not a bool"))),
            ("use_sim_time", _) => {}
            (other, _) if other.starts_with("diagnostic_updater.") => {}
            (other, _) => {
                return Err(Failure::Usage(format!(
                    "unknown parameter `{other}` (this node has `config`, `managed`, `diagnostic_updater.*`)"
                )));
            }
        }
    }
    let path = flag.or(param).ok_or_else(|| Failure::Usage(format!("no config given\n{USAGE}")))?;
    let config = Config::load(&path).map_err(|e| Failure::Usage(e.to_string()))?;
    let mapping = config.service_mapping();

    let domain = domain_id_from_env().map_err(|e| Failure::Usage(e.to_string()))?;
    let diagnostics_options = DiagnosticsOptions::new(config.base_frame.clone())
        .with_parameters(&params)
        .map_err(|e| Failure::Usage(e.to_string()))?;
    let mut declared = declarations(&path, managed);
    declared.extend(diagnostics_options.parameters());
    let node =
        GapNode::with_parameters(NODE_NAME, "/", ros, domain, declared).map_err(|e| Failure::Run(e.to_string()))?;
    let _rosout = rosout.attach(&node).map_err(|e| Failure::Run(e.to_string()))?;
    let mut registry = ToolRegistry::new();
    let connector = attach(config, &node, &mut registry).map_err(|e| match e {
        ConnectorError::Config(c) => Failure::Usage(c.to_string()),
        other => Failure::Run(other.to_string()),
    })?;
    let tools = ManagedTools::new(&node, Arc::new(registry), Vec::new(), mapping);
    let stop = CancellationToken::new();
    let lifecycle = if managed {
        Some(tools.lifecycle(stop.clone()).serve(&node, mapping).map_err(|e| Failure::Run(e.to_string()))?)
    } else {
        tools.serve().map_err(|e| Failure::Run(format!("serving the tools: {e}")))?;
        None
    };
    let diagnostics =
        Diagnostics::start(&node, diagnostics_options).map_err(|e| Failure::Run(format!("/diagnostics: {e}")))?;
    diagnostics.add("driver", move || connector.driver_status());
    let gate = lifecycle.as_ref().map(|l| l.gate()).unwrap_or_else(LifecycleGate::always_active);
    let served = tools.clone();
    diagnostics.add("tools", move || {
        Status::ok(format!("{}", gate.state())).with("state", gate.state()).with("tools served", served.is_serving())
    });
    let mut signals = StopSignals::install()?;
    println!("READY {}", node.fully_qualified_name());
    tokio::select! {
        () = signals.recv() => {}
        () = stop.cancelled() => {}
    }
    tools.withdraw();
    Ok(())
}

/// The node's own parameters with their effective values (all read once, at start).
fn declarations(config: &std::path::Path, managed: bool) -> Vec<ParamDecl> {
    vec![
        ParamDecl::new("config", ParameterValue::String(config.display().to_string()))
            .description("The connector's YAML config (driver topics, actions, joints, frames)")
            .read_only(),
        ParamDecl::new("managed", ParameterValue::Boolean(managed))
            .description("Start unconfigured as a lifecycle node; serve the tools only while active")
            .read_only(),
    ]
}

fn main() -> ExitCode {
    gap_ros::process::main(NODE_NAME, run, || {})
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/nodes.md lists every parameter the node declares.
    #[test]
    fn the_node_reference_lists_every_parameter() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/nodes.md")).unwrap_or_default();
        let mut decls = declarations(std::path::Path::new("robot.yaml"), false);
        decls.extend(DiagnosticsOptions::new("").parameters());
        decls.push(ParamDecl::use_sim_time());
        assert!(decls.iter().all(|d| !d.description.is_empty()), "every parameter has a description");
        let unlisted = gap_ros::testing::unlisted_parameters(&doc, NODE_NAME, &decls);
        assert!(unlisted.is_empty(), "docs/nodes.md does not list {NODE_NAME}'s {unlisted:?}");
    }
}
