//! `executor_node`: the graph executor as a ROS 2 node (`ros2 run gap_executor executor_node`).
//!
//! ```text
//! executor_node [--ros-args -r __node:=name -r __ns:=/ns -p trace_root:=outputs -p skills:="[dir]" ...]
//! ```
//!
//! Serves the `gap_msgs/action/RunGraph` action at `/gap/run_graph`: each goal's workflow runs
//! against the tools that other nodes serve (found on `/gap/tool_catalog`), its events go out as
//! feedback and on `/gap/events`, its trace under `trace_root`. Parameters:
//!
//! | name | type | default | meaning |
//! |---|---|---|---|
//! | `trace_root` | string | `outputs` | where each run's `run_<stamp>` trace directory goes |
//! | `skills` | string[] | `[]` | skill registry directories (empty: `GAP_SKILLS_PATH`, user registry, shipped skills) |
//! | `discover_timeout` | double | `15.0` | seconds a goal waits for the nodes serving its tools |
//! | `tool_timeout` | double | `120.0` | seconds one remote tool call may take |
//! | `checkpoints` | string | `warn` | checkpoint mode of goals that leave it empty: `off`, `warn`, `raise` |
//! | `service_mapping` | string | from `RMW_IMPLEMENTATION` | `enhanced` (Fast DDS) or `cyclone` |
//!
//! Stops on Ctrl-C / SIGTERM (a running goal is cancelled and answered first). Exit codes: 0
//! stopped, 1 failed, 2 bad command line or parameter.

#[cfg(feature = "ros")]
mod node;

#[cfg(feature = "ros")]
fn main() -> std::process::ExitCode {
    node::main()
}

// Without ROS the binary still exists (colcon's installer skips binaries with
// `required-features`), and says why it cannot run.
#[cfg(not(feature = "ros"))]
fn main() -> std::process::ExitCode {
    eprintln!("executor_node: this build has no ROS 2 support (build gap_executor with the 'ros' feature)");
    std::process::ExitCode::from(2)
}
