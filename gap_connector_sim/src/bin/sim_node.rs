//! `sim_node`: the embedded simulator as a ROS 2 robot driver stack, with its tools served as
//! CallTool services.
//!
//! ```text
//! sim_node [--sim FAMILY/TASK[:SEED]] [--ros-args -r __ns:=/x -r __node:=name -r from:=to -p name:=value --params-file f.yaml]
//! ```
//!
//! Default task `tabletop/pick_place/0:1`, node name `sim_node`, DDS domain from
//! `ROS_DOMAIN_ID` (0 if unset), service mapping from `RMW_IMPLEMENTATION` (parameter
//! `service_mapping` overrides it). See `gap_connector_sim::ros` for topics, actions and
//! parameters; every `robot.*`, `sim.*` and `perception.*` tool is served at
//! `/gap/tool/<namespace>/<function>` and listed on `/gap/tool_catalog` — or only the
//! namespaces of the `serve_tools` parameter (`-p serve_tools:=[sim,perception]` when
//! `gap_connector_real`'s node serves `robot.*` on top of this driver). Stops on Ctrl-C /
//! SIGTERM. Exit codes: 0 stopped, 1 failed, 2 bad command line.

use std::process::ExitCode;
use std::sync::Arc;

use std::sync::Mutex;
use std::sync::atomic::Ordering;

use gap_connector_sim::ros::{DriverConfig, DriverError, DriverStats, run_driver};
use gap_connector_sim::{SimConnector, SimSpec};
use gap_core::{CancellationToken, ToolRegistry};
use gap_ros::diagnostics::{Diagnostics, DiagnosticsOptions, Status};
use gap_ros::lifecycle::{Lifecycle, LifecycleGate};
use gap_ros::managed_tools::ManagedTools;
use gap_ros::node::{GapNode, domain_id_from_env};
use gap_ros::process::{Failure, StopSignals};
use gap_ros::tool_server::service_mapping_from_env;

const NODE_NAME: &str = "sim_node";
const USAGE: &str = "usage: sim_node [--sim FAMILY/TASK[:SEED]] [--ros-args -r __ns:=/x -r __node:=name -r from:=to -p name:=value --params-file f.yaml]";

/// The simulator spec from the node's own (non-ROS) arguments; `None` for `--help`.
fn spec_text(own: &[String]) -> Result<Option<String>, DriverError> {
    let mut spec = "tabletop/pick_place/0:1".to_string();
    let mut it = own.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--sim" => {
                spec = it.next().cloned().ok_or_else(|| DriverError::Args(format!("--sim needs a value\n{USAGE}")))?
            }
            "-h" | "--help" => return Ok(None),
            other => match other.strip_prefix("--sim=") {
                Some(v) => spec = v.to_string(),
                None => return Err(DriverError::Args(format!("unknown argument `{other}`\n{USAGE}"))),
            },
        }
    }
    Ok(Some(spec))
}

async fn run(rosout: gap_ros::rosout::Rosout) -> Result<(), Failure> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let ros = gap_ros::args::parse(&argv).map_err(DriverError::from)?;
    let Some(spec_text) = spec_text(&ros.user_args)? else {
        println!("{USAGE}");
        return Ok(());
    };
    // The driver's parameters: defaults, then the command line (files and -p, in order).
    let mut config = DriverConfig { service_mapping: service_mapping_from_env(), ..DriverConfig::default() };
    let params = ros
        .parameters_for(&ros.namespace_or("/"), ros.node_name_or(NODE_NAME), |p| std::fs::read_to_string(p))
        .map_err(DriverError::from)?;
    for (name, value) in &params {
        config.set_param(name, value)?;
    }
    let spec = SimSpec::parse(&spec_text).map_err(DriverError::from)?;
    let connector = SimConnector::start(spec).map_err(DriverError::from)?;

    let domain = domain_id_from_env().map_err(|e| Failure::Usage(e.to_string()))?;
    let diagnostics_options = DiagnosticsOptions::new(connector.spec().to_string())
        .with_parameters(&params)
        .map_err(|e| Failure::Usage(e.to_string()))?;
    let mut declared = config.declarations();
    declared.extend(diagnostics_options.parameters());
    let node = GapNode::with_parameters(NODE_NAME, "/", ros, domain, declared).map_err(DriverError::from)?;
    let _rosout = rosout.attach(&node).map_err(DriverError::from)?;

    // The simulator's tools of the `serve_tools` namespaces as CallTool services, plus the
    // catalog (none when `serve_tools` is empty); while active only, when managed.
    let mut registry = ToolRegistry::new();
    connector.register_tools(&mut registry).map_err(|e| Failure::Run(format!("registering the tools: {e}")))?;
    let tools =
        config.tool_filter().map(|filter| ManagedTools::new(&node, Arc::new(registry), filter, config.service_mapping));
    let stats = Arc::new(DriverStats::default());
    let shutdown = CancellationToken::new();
    let (gate, _lifecycle) = if config.managed {
        let lifecycle = match &tools {
            Some(tools) => tools.lifecycle(shutdown.clone()),
            None => Lifecycle::new(),
        };
        let handle = lifecycle
            .serve(&node, config.service_mapping)
            .map_err(|e| Failure::Run(format!("lifecycle services: {e}")))?;
        (handle.gate(), Some(handle))
    } else {
        if let Some(tools) = &tools {
            tools.serve().map_err(|e| Failure::Run(format!("serving the tools: {e}")))?;
        }
        (LifecycleGate::always_active(), None)
    };
    let diagnostics =
        Diagnostics::start(&node, diagnostics_options).map_err(|e| Failure::Run(format!("/diagnostics: {e}")))?;
    add_driver_status(&diagnostics, &stats, &gate, &tools);

    let mut signals = StopSignals::install()?;
    let result = tokio::select! {
        r = run_driver(&connector, &node, config, gate, stats) => r.map_err(Failure::from),
        () = signals.recv() => Ok(()),
        () = shutdown.cancelled() => Ok(()),
    };
    if let Some(tools) = &tools {
        tools.withdraw();
    }
    result
}

/// `sim_node: driver` on `/diagnostics`: rates achieved since the last report, sim time, state.
fn add_driver_status(
    diagnostics: &Diagnostics,
    stats: &Arc<DriverStats>,
    gate: &LifecycleGate,
    tools: &Option<ManagedTools>,
) {
    let (stats, gate, tools) = (stats.clone(), gate.clone(), tools.clone());
    let last = Mutex::new((std::time::Instant::now(), 0u64, 0u64));
    diagnostics.add("driver", move || {
        let (js, imgs) = (stats.joint_states.load(Ordering::Relaxed), stats.image_sets.load(Ordering::Relaxed));
        let mut last = last.lock().unwrap_or_else(|p| p.into_inner());
        let dt = last.0.elapsed().as_secs_f64().max(1e-3);
        let (js_hz, img_hz) = ((js - last.1) as f64 / dt, (imgs - last.2) as f64 / dt);
        *last = (std::time::Instant::now(), js, imgs);
        let state = gate.state();
        let status = if gate.is_active() && js_hz == 0.0 {
            Status::warn("active but no joint states published")
        } else {
            Status::ok(format!("{state}"))
        };
        status
            .with("state", state)
            .with("joint_states rate (Hz)", format!("{js_hz:.1}"))
            .with("camera frame sets rate (Hz)", format!("{img_hz:.1}"))
            .with("sim time (s)", format!("{:.3}", stats.sim_time_us.load(Ordering::Relaxed) as f64 / 1e6))
            .with("tools served", tools.as_ref().is_some_and(ManagedTools::is_serving))
    });
}

fn main() -> ExitCode {
    // The tasks still holding the simulator's job channel go with the runtime; then the
    // simulator thread tears MuJoCo down before the process exits.
    gap_ros::process::main(NODE_NAME, run, || {
        if !gap_connector_sim::wait_for_simulators(std::time::Duration::from_secs(5)) {
            eprintln!("sim_node: the simulator thread did not stop within 5 s");
        }
    })
}
