//! `sim_node`: the embedded simulator as a ROS 2 robot driver stack.
//!
//! ```text
//! sim_node [--sim FAMILY/TASK[:SEED]] [--ros-args -r __ns:=/x -r __node:=name -r from:=to -p name:=value]
//! ```
//!
//! Default task `tabletop/pick_place/0:1`, node name `sim_node`, DDS domain from
//! `ROS_DOMAIN_ID` (0 if unset). See `gap_connector_sim::ros` for topics, actions and
//! parameters. Stops on Ctrl-C / SIGTERM.

use std::process::ExitCode;

use gap_connector_sim::ros::args::RosArgs;
use gap_connector_sim::ros::{DriverConfig, DriverError, run_driver};
use gap_connector_sim::{SimConnector, SimSpec};
use ros2_client::{Context, ContextOptions, NodeName, NodeOptions};

const USAGE: &str =
    "usage: sim_node [--sim FAMILY/TASK[:SEED]] [--ros-args -r __ns:=/x -r __node:=name -r from:=to -p name:=value]";

fn domain_id() -> Result<u16, DriverError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| DriverError::Args(format!("ROS_DOMAIN_ID `{v}` is not a domain id (0..=232)"))),
        _ => Ok(0),
    }
}

async fn run() -> Result<(), DriverError> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let (own, ros) = RosArgs::split(&argv)?;
    let mut spec_text = "tabletop/pick_place/0:1".to_string();
    let mut it = own.into_iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--sim" => {
                spec_text = it.next().ok_or_else(|| DriverError::Args(format!("--sim needs a value\n{USAGE}")))?
            }
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(());
            }
            other => {
                if let Some(v) = other.strip_prefix("--sim=") {
                    spec_text = v.to_string();
                } else {
                    return Err(DriverError::Args(format!("unknown argument `{other}`\n{USAGE}")));
                }
            }
        }
    }
    let mut config = DriverConfig { remaps: ros.remaps.clone(), ..DriverConfig::default() };
    let ns = ros.namespace.clone().unwrap_or_else(|| "/".into());
    let name = ros.node_name.clone().unwrap_or_else(|| "sim_node".into());
    let fq = format!("{}/{name}", ns.trim_end_matches('/'));
    for (k, v) in ros.file_params(&fq)?.iter().chain(&ros.params) {
        config.set_param(k, v)?;
    }
    let spec = SimSpec::parse(&spec_text)?;
    let connector = SimConnector::start(spec)?;

    let context = Context::with_options(ContextOptions::new().domain_id(domain_id()?))
        .map_err(|e| DriverError::Dds(format!("creating the DDS participant: {e:?}")))?;
    let node_name =
        NodeName::new(&ns, &name).map_err(|e| DriverError::Args(format!("node name {ns} {name}: {e:?}")))?;
    let mut options = NodeOptions::new().enable_rosout(true).start_parameter_services(true);
    for (k, v) in config.parameters() {
        options = options.declare_parameter(k, v);
    }
    let mut node =
        context.new_node(node_name, options).map_err(|e| DriverError::Dds(format!("creating the node: {e:?}")))?;
    let spinner = node.spinner().map_err(|e| DriverError::Dds(format!("node spinner: {e:?}")))?;
    tokio::spawn(async move {
        if let Err(e) = spinner.spin().await {
            tracing::error!("the ROS 2 spinner stopped: {e:?}");
        }
    });
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .map_err(|e| DriverError::Args(format!("installing the SIGTERM handler: {e}")))?;
    tokio::select! {
        r = run_driver(&connector, &mut node, config) => r,
        _ = tokio::signal::ctrl_c() => Ok(()),
        _ = term.recv() => Ok(()),
    }
}

fn main() -> ExitCode {
    tracing_subscriber_init();
    let rt = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("sim_node: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match rt.block_on(run()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim_node: {e}");
            ExitCode::FAILURE
        }
    }
}

fn tracing_subscriber_init() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new("info,rustdds=warn,ros2_client=warn,ros2_client::service::wrappers=error")
    });
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}
