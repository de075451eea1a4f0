//! Test rig: `sim_node` (gap_connector_sim's driver binary) and `real_connector_node` as child
//! processes, each test on its own ROS_DOMAIN_ID, and a client node in the test process.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

use gap_core::{CancellationToken, ToolContext, ToolError, ToolRegistry, Value, ValueMap};
use gap_msgs::gap::ToolCatalog;
use gap_ros::args::RosArgs;
use gap_ros::node::GapNode;
use gap_ros::remote_tools;

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `config/sim_panda.yaml`.
pub fn sim_config_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim_panda.yaml")
}

/// The `sim_node` binary of this build, built on first use (it belongs to another package, so
/// cargo does not build it for these tests). A no-op when it is up to date.
pub fn sim_node_bin() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        // target/<profile>/deps/<test binary>
        let exe = std::env::current_exe().expect("test binary path");
        let profile_dir = exe.parent().and_then(Path::parent).expect("target/<profile>").to_path_buf();
        let target = profile_dir.parent().expect("target dir").to_path_buf();
        let profile = profile_dir.file_name().and_then(|p| p.to_str()).unwrap_or("debug").to_string();
        let mut cmd = Command::new(env!("CARGO"));
        cmd.args(["build", "--quiet", "-p", "gap_connector_sim", "--bin", "sim_node", "--target-dir"])
            .arg(&target)
            .current_dir(root());
        if profile != "debug" {
            cmd.args(["--profile", &profile]);
        }
        let status = cmd.status().expect("run cargo build for sim_node");
        assert!(status.success(), "building sim_node failed");
        let bin = profile_dir.join("sim_node");
        assert!(bin.is_file(), "{} missing after the build", bin.display());
        bin
    })
    .clone()
}

/// A ROS_DOMAIN_ID of this test's own (shared with every gap test suite's leases).
pub type Domain = gap_ros::testing::DomainLease;

pub fn domain() -> Domain {
    Domain::take()
}

/// A child process, killed and reaped on drop.
pub struct ChildNode(pub Child);

impl Drop for ChildNode {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `sim_node` on `domain` with extra arguments.
pub fn start_sim_node(domain: u16, args: &[&str]) -> ChildNode {
    let child = Command::new(sim_node_bin())
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("RUST_LOG", "warn,rustdds=error,ros2_client=error")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn sim_node");
    ChildNode(child)
}

/// `real_connector_node` on `domain` with `config`.
pub fn start_real_node(domain: u16, config: &Path) -> ChildNode {
    let child = Command::new(env!("CARGO_BIN_EXE_real_connector_node"))
        .arg("--config")
        .arg(config)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("RUST_LOG", "warn,rustdds=error,ros2_client=error")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn real_connector_node");
    ChildNode(child)
}

pub fn client_node(domain: u16, name: &str) -> GapNode {
    GapNode::new(name, "/", RosArgs::default(), domain).expect("client node")
}

pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime")
}

/// The catalog of `node_name` once it lists `tool`.
pub async fn catalog_of(node: &GapNode, node_name: &str, tool: &str, within: Duration) -> ToolCatalog {
    let catalogs = remote_tools::discover_until(node, within, |cs| {
        cs.iter().any(|c| c.node == node_name && c.tools.iter().any(|t| t.name == tool))
    })
    .await
    .expect("discover catalogs");
    catalogs
        .into_iter()
        .find(|c| c.node == node_name)
        .unwrap_or_else(|| panic!("no catalog from {node_name} listing {tool} within {within:?}"))
}

/// Calls `tool` with JSON arguments.
pub async fn call(registry: &Arc<ToolRegistry>, tool: &str, args: serde_json::Value) -> Result<Value, ToolError> {
    call_with(registry, tool, args, CancellationToken::new()).await
}

pub async fn call_with(
    registry: &Arc<ToolRegistry>,
    tool: &str,
    args: serde_json::Value,
    cancel: CancellationToken,
) -> Result<Value, ToolError> {
    let args: ValueMap = match Value::from(args) {
        Value::Map(m) => m,
        _ => ValueMap::new(),
    };
    let ctx = ToolContext::new("test", registry.clone(), cancel);
    registry.call(ctx, tool, args).await
}

/// `[x, y, z]` of a `{pose}` result.
pub fn position(v: &Value) -> [f64; 3] {
    let p = v.get("pose").unwrap_or(v).get("position").unwrap_or_else(|| panic!("no position in {v:?}"));
    ["x", "y", "z"].map(|k| p.get(k).and_then(Value::as_f64).expect("coordinate"))
}

/// `[w, x, y, z]` of a `{pose}` result.
pub fn rotation(v: &Value) -> [f64; 4] {
    let r = v.get("pose").unwrap_or(v).get("rotation").unwrap_or_else(|| panic!("no rotation in {v:?}"));
    ["w", "x", "y", "z"].map(|k| r.get(k).and_then(Value::as_f64).expect("component"))
}

/// Angle between two wxyz quaternions, rad.
pub fn angle_between(a: [f64; 4], b: [f64; 4]) -> f64 {
    let dot = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]).abs().min(1.0);
    2.0 * dot.acos()
}

pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// The arm joint positions of an observation.
pub fn arm_positions(obs: &Value) -> Vec<f64> {
    let arm = &obs.get("arms").and_then(Value::as_list).expect("arms")[0];
    arm.get("joint_state").and_then(|j| j.get("positions")).and_then(Value::to_f64_vec).expect("positions")
}
