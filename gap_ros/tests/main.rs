//! gap_ros over real DDS: a `gap_tool_server` process serves test tools; this process finds
//! them on `/gap/tool_catalog`, registers them as remote tools and calls them. Each test uses
//! its own `ROS_DOMAIN_ID` (derived from the process id) so parallel runs do not cross-talk.

#![allow(clippy::unwrap_used)]

mod params;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use gap_core::{
    CancellationToken, FailureKind, NdArray, Provider, ToolContext, ToolError, ToolRegistry, Value, ValueMap,
};
use gap_ros::args::{self, RosArgs};
use gap_ros::node::GapNode;
use gap_ros::remote_tools::{self, RemoteOptions};

mod call_ids;
mod managed_node;
mod qos_mismatch;
mod rosout_clock;

/// The server process; killed when dropped.
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn_server(domain: u16, ros_args: &[&str]) -> Server {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gap_tool_server"))
        .args(ros_args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("RMW_IMPLEMENTATION")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    assert!(line.starts_with("READY"), "server said {line:?}");
    Server(child)
}

async fn remote_registry(domain: u16, server_node: &str, options: RemoteOptions) -> (Arc<ToolRegistry>, GapNode) {
    let node = GapNode::new("gap_ros_test", "/", RosArgs::default(), domain).unwrap();
    let catalogs =
        remote_tools::discover_until(&node, Duration::from_secs(15), |c| c.iter().any(|c| c.node == server_node))
            .await
            .unwrap();
    let catalog = catalogs.into_iter().find(|c| c.node == server_node).expect("the server's catalog");
    let mut registry = ToolRegistry::new();
    remote_tools::register_remote(&mut registry, &node, &catalog.tools, Provider::Builtin, options).unwrap();
    (Arc::new(registry), node)
}

async fn call(r: &Arc<ToolRegistry>, tool: &str, args: serde_json::Value) -> Result<Value, ToolError> {
    call_with(r, tool, args, CancellationToken::new()).await
}

async fn call_with(
    r: &Arc<ToolRegistry>,
    tool: &str,
    args: serde_json::Value,
    cancel: CancellationToken,
) -> Result<Value, ToolError> {
    let Value::Map(args) = Value::from(args) else { panic!("args must be an object") };
    r.call(ToolContext::new("test", r.clone(), cancel), tool, args).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn remote_tools_over_dds() {
    let lease = gap_ros::testing::DomainLease::take();
    let d = lease.id;
    let _server = spawn_server(d, &[]);
    let mut options = RemoteOptions { call_timeout: Duration::from_secs(5), ..Default::default() };
    options.timeouts.insert("test.sleep".into(), Duration::from_millis(1500));
    let (r, _node) = remote_registry(d, "/gap_tool_server", options).await;

    // The catalog: every tool, with its service and tags (privileged ones included).
    let names: Vec<&str> = r.names().collect();
    for t in ["test.echo", "test.add", "test.noop", "test.sleep", "test.fail", "test.image", "test.big"] {
        assert!(names.contains(&t), "{t} missing from {names:?}");
    }
    assert!(r.get("test.fail").unwrap().descriptor().is_privileged());

    // JSON arguments and results.
    let echo = serde_json::json!({"a": 1, "s": "text", "nested": {"l": [1.5, 2], "t": true, "n": null}});
    let out = call(&r, "test.echo", echo.clone()).await.unwrap();
    assert_eq!(out.to_json(), echo);
    let out = call(&r, "test.add", serde_json::json!({"a": 2, "b": 3.5})).await.unwrap();
    assert_eq!(out.get("sum"), Some(&Value::Float(5.5)));
    assert_eq!(call(&r, "test.noop", serde_json::json!({})).await.unwrap(), Value::Null);

    // A typed error keeps its class.
    let err = call(&r, "test.fail", serde_json::json!({})).await.unwrap_err();
    assert_eq!(err, ToolError::of_kind(FailureKind::Perception, "test.fail", "no cube in view"));
    assert_eq!(err.type_name(), "PerceptionFailed");

    // Arguments are checked against the catalog's schema before anything is sent.
    let err = call(&r, "test.add", serde_json::json!({"a": 1})).await.unwrap_err();
    assert!(matches!(err, ToolError::Argument { .. }), "{err}");

    // A per-call timeout, not a hang.
    let t = Instant::now();
    let err = call(&r, "test.sleep", serde_json::json!({"secs": 5})).await.unwrap_err();
    assert!(matches!(err, ToolError::Timeout { .. }), "{err}");
    assert!(err.to_string().contains("the service /gap/tool/test/sleep did not answer"), "{err}");
    assert!(t.elapsed() < Duration::from_millis(2500), "{:?}", t.elapsed());

    // Cancellation is respected mid-call.
    let cancel = CancellationToken::new();
    let c2 = cancel.clone();
    tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(200)).await;
        c2.cancel();
    });
    let t = Instant::now();
    let err = call_with(&r, "test.sleep", serde_json::json!({"secs": 1.0}), cancel).await.unwrap_err();
    assert_eq!(err, ToolError::Cancelled);
    assert!(t.elapsed() < Duration::from_millis(900), "{:?}", t.elapsed());

    // Concurrent calls to the same tool each get their own answer.
    let calls = (0..4).map(|i| {
        let r = r.clone();
        async move { call(&r, "test.add", serde_json::json!({"a": i, "b": 100})).await }
    });
    let sums: Vec<f64> = futures::future::join_all(calls)
        .await
        .into_iter()
        .map(|v| v.unwrap().get("sum").and_then(Value::as_f64).unwrap())
        .collect();
    assert_eq!(sums, [100.0, 101.0, 102.0, 103.0]);
}

/// Requests and replies far larger than one datagram travel whole: a 150 kB image each way and
/// a long list. (Fragmented service samples carry inline QoS; rustdds 0.15.1 garbled those until
/// patches/rustdds-0.15.1-datafrag-inline-qos.patch.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn large_payloads_over_dds() {
    let lease = gap_ros::testing::DomainLease::take();
    let d = lease.id;
    let _server = spawn_server(d, &[]);
    let options = RemoteOptions { call_timeout: Duration::from_secs(5), ..Default::default() };
    let (r, _node) = remote_registry(d, "/gap_tool_server", options).await;
    // A 224×224×3 uint8 image each way (msgpack, not JSON).
    let side: usize = std::env::var("IMG_SIDE").ok().and_then(|s| s.parse().ok()).unwrap_or(224);
    let data: Vec<u8> = (0..side * side * 3).map(|i| (i % 251) as u8).collect();
    let img = NdArray::from_u8(vec![side, side, 3], data.clone()).unwrap();
    let mut args = ValueMap::new();
    args.insert("image".into(), Value::Array(img));
    let t = Instant::now();
    let out = r.call(ToolContext::new("t", r.clone(), CancellationToken::new()), "test.image", args).await.unwrap();
    let back = out.get("image").and_then(Value::as_array).unwrap();
    assert_eq!(back.shape(), [side, side, 3]);
    assert_eq!(back.dtype(), gap_core::DType::U8);
    assert!(back.bytes().iter().zip(&data).all(|(b, d)| *b == 255 - d));
    eprintln!("224x224x3 image round trip: {:?}", t.elapsed());

    // A large list result travels as msgpack and comes back whole.
    let out = call(&r, "test.big", serde_json::json!({"n": 1000})).await.unwrap();
    assert_eq!(out.get("values").and_then(Value::as_list).map(<[Value]>::len), Some(1000));
    assert_eq!(out.get("n"), Some(&Value::Int(1000)));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_killed_mid_call_is_a_clear_error() {
    let lease = gap_ros::testing::DomainLease::take();
    let d = lease.id;
    // Also checks that __node / __ns from the command line reach the graph.
    let mut server = spawn_server(d, &["--ros-args", "-r", "__node:=tools", "-r", "__ns:=/robot1"]);
    let options = RemoteOptions { call_timeout: Duration::from_secs(3), ..Default::default() };
    let (r, _node) = remote_registry(d, "/robot1/tools", options).await;
    assert_eq!(
        call(&r, "test.add", serde_json::json!({"a": 1, "b": 1})).await.unwrap().get("sum"),
        Some(&Value::Float(2.0))
    );

    let r2 = r.clone();
    let pending = tokio::spawn(async move { call(&r2, "test.sleep", serde_json::json!({"secs": 30})).await });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let t = Instant::now();
    server.0.kill().unwrap();
    let err = tokio::time::timeout(Duration::from_secs(5), pending).await.expect("no hang").unwrap().unwrap_err();
    assert!(matches!(err, ToolError::Timeout { .. }), "{err}");
    assert!(err.to_string().contains("its node may have died"), "{err}");
    assert!(t.elapsed() < Duration::from_secs(4), "{:?}", t.elapsed());
    eprintln!("after the kill: {err}");
}

#[test]
fn unknown_ros_args_are_rejected_by_the_binary() {
    let out =
        Command::new(env!("CARGO_BIN_EXE_gap_tool_server")).args(["--ros-args", "--frobnicate"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown ROS argument '--frobnicate'"), "{err}");
    assert!(args::parse(&["--ros-args".into(), "-r".into()]).is_err());
}
