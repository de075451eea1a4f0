//! ROS 2 plumbing shared by every gap node binary: the ros2cli command line, node creation, QoS
//! profiles, tools served as CallTool services and remote tools discovered from
//! /gap/tool_catalog.
//!
//! - [`args`]: `--ros-args` parsing (remaps, `__ns`, `__node`, `-p`, `--params-file`,
//!   `--log-level`) and ROS 2 name resolution — pure functions;
//! - [`node`]: [`node::GapNode`] (ros2-client `Context` + `Node`, spinner on its own thread,
//!   `ROS_DOMAIN_ID`, the standard parameter services), the QoS profiles in [`node::qos`]
//!   (sensor data and its deeper publisher variant, reliable, latched, tf, clock, services,
//!   actions), entity helpers with remapped names (publishers, subscriptions, service
//!   servers/clients, action servers/clients), [`node::Wire`];
//! - [`params`]: parameter declarations ([`params::ParamDecl`]: type, default, description,
//!   read-only) and the rules a set must pass — pure functions;
//! - [`codec`]: how values and errors travel in `CallTool` (JSON for small parts, msgpack for
//!   n-d arrays, bytes and lists of ≥ 100 elements);
//! - [`tool_server`]: [`tool_server::serve_registry`] — one `CallTool` service per tool at
//!   `/gap/tool/<namespace>/<function>` and a latched `ToolCatalog` on `/gap/tool_catalog`;
//! - [`call_book`]: the running and answered calls of one service, by `(client, call_id)`, so
//!   that a resent request is answered from its first run;
//! - [`remote_tools`]: [`remote_tools::discover`] and [`remote_tools::register_remote`] — other
//!   nodes' tools as `gap_core::Tool`s with timeouts, one resend of a lost first request,
//!   cancellation and typed errors.
//! - [`lifecycle`]: managed nodes — the ROS 2 lifecycle state machine served on
//!   `~/change_state`, `~/get_state`, ... and `~/transition_event` ([`lifecycle::Lifecycle`]),
//!   and [`lifecycle::LifecycleGate`] for "am I active?" in node code;
//! - [`rosout`]: log lines on `/rosout` (`rcl_interfaces/Log`) as well as stderr
//!   ([`rosout::init_logging`], then [`rosout::Rosout::attach`] once the node is up);
//! - [`diagnostics`]: node health on `/diagnostics` from named status tasks, as
//!   `diagnostic_updater` publishes it ([`diagnostics::Diagnostics`]);
//! - [`process`]: a node binary's frame: runtime, Ctrl-C/SIGTERM ([`process::StopSignals`]) and
//!   exit codes (0 stopped, 2 usage, 1 failure; [`process::main`]).
//!
//! Stack: `ros2-client` 0.12.1 on `rustdds` 0.15.1 (pure Rust DDS, no ROS install). Service
//! mapping defaults to `Enhanced` (Fast DDS, the Jazzy default); `RMW_IMPLEMENTATION=
//! rmw_cyclonedds_cpp` selects `Cyclone` ([`tool_server::service_mapping_for`]). `docs/ros.md` has
//! the DDS names, the mappings and interoperability with other DDS implementations.

pub mod args;
pub mod call_book;
pub mod codec;
pub mod diagnostics;
pub mod lifecycle;
pub mod managed_tools;
pub mod node;
pub mod params;
pub mod process;
pub mod qos_check;
pub mod remote_tools;
pub mod rosout;
pub mod testing;
pub mod tool_server;
