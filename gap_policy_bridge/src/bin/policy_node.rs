//! `policy_node`: a policy bundle as a managed ROS 2 node serving `<policy>.run` over CallTool.
//!
//! ```text
//! policy_node [--ros-args -p policy:=replay-demo -p url:=ws://host:port -p autostart:=false -r __ns:=/x -r __node:=name --params-file f.yaml]
//! ```
//!
//! Node name `policy_node`, DDS domain from `ROS_DOMAIN_ID`, service mapping from
//! `RMW_IMPLEMENTATION`. Lifecycle services `~/change_state`, `~/get_state`, ... always; with
//! `autostart` (the default) it configures and activates itself. See
//! `gap_policy_bridge::node` for what each transition does and docs/nodes.md for the
//! parameters. Prints `READY <node>` once its services are up. Stops on Ctrl-C / SIGTERM (or a
//! lifecycle `shutdown`), stopping the policy server first. Exit codes: 0 stopped, 1 failed,
//! 2 bad command line.

use std::process::ExitCode;

use gap_core::CancellationToken;
use gap_policy_bridge::node::{PolicyService, settings, status};
use gap_ros::diagnostics::{Diagnostics, DiagnosticsOptions};
use gap_ros::node::{GapNode, domain_id_from_env};
use gap_ros::process::{Failure, StopSignals};
use gap_ros::tool_server::service_mapping_from_env;

const NODE_NAME: &str = "policy_node";
const USAGE: &str = "usage: policy_node [--ros-args -p policy:=NAME -p url:=ws://HOST:PORT -p autostart:=false -r __ns:=/x -r __node:=name --params-file f.yaml]";

async fn run(rosout: gap_ros::rosout::Rosout) -> Result<(), Failure> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let ros = gap_ros::args::parse(&argv).map_err(|e| Failure::Usage(e.to_string()))?;
    if let Some(first) = ros.user_args.first() {
        if first == "-h" || first == "--help" {
            println!("{USAGE}");
            return Ok(());
        }
        return Err(Failure::Usage(format!("unknown argument `{first}`\n{USAGE}")));
    }
    let params = ros
        .parameters_for(&ros.namespace_or("/"), ros.node_name_or(NODE_NAME), |p| std::fs::read_to_string(p))
        .map_err(|e| Failure::Usage(e.to_string()))?;
    let domain = domain_id_from_env().map_err(|e| Failure::Usage(e.to_string()))?;
    let diagnostics_options =
        DiagnosticsOptions::new("policy server").with_parameters(&params).map_err(|e| Failure::Usage(e.to_string()))?;
    let mut declared = settings::declarations();
    declared.extend(diagnostics_options.parameters());
    let node = GapNode::with_parameters(NODE_NAME, "/", ros, domain, declared)
        .map_err(|e| Failure::Usage(format!("cannot start the node: {e}")))?;
    let _rosout = rosout.attach(&node).map_err(|e| Failure::Run(e.to_string()))?;
    let mapping = service_mapping_from_env();
    let service = PolicyService::new(&node, mapping);
    let stop = CancellationToken::new();
    let lifecycle = service
        .lifecycle(stop.clone())
        .serve(&node, mapping)
        .map_err(|e| Failure::Run(format!("lifecycle services: {e}")))?;
    let diagnostics =
        Diagnostics::start(&node, diagnostics_options).map_err(|e| Failure::Run(format!("/diagnostics: {e}")))?;
    status::add_tasks(&diagnostics, &service, &lifecycle.gate());
    let mut signals = StopSignals::install()?;
    println!("READY {}", node.fully_qualified_name());

    let autostart = async {
        if settings::autostart(&node) && lifecycle.configure().await.is_ok() {
            let _ = lifecycle.activate().await;
        }
        std::future::pending::<()>().await
    };
    tokio::select! {
        () = signals.recv() => {}
        () = stop.cancelled() => {}
        () = autostart => {}
    }
    service.cleanup().await;
    Ok(())
}

fn main() -> ExitCode {
    // Whatever a failed path left (a server mid-start) goes with its process group.
    gap_ros::process::main(NODE_NAME, run, gap_policy_bridge::manager::kill_all_managed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gap_ros::params::ParamDecl;

    /// docs/nodes.md lists every parameter the node declares.
    #[test]
    fn the_node_reference_lists_every_parameter() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/nodes.md")).unwrap_or_default();
        let mut decls = settings::declarations();
        decls.extend(DiagnosticsOptions::new("").parameters());
        decls.push(ParamDecl::use_sim_time());
        assert!(decls.iter().all(|d| !d.description.is_empty()), "every parameter has a description");
        let unlisted = gap_ros::testing::unlisted_parameters(&doc, NODE_NAME, &decls);
        assert!(unlisted.is_empty(), "docs/nodes.md does not list {NODE_NAME}'s {unlisted:?}");
    }
}
