//! `call_id` over real DDS, server and clients in this process: a resent request whose first copy
//! already ran gets the kept response and the tool body runs once; distinct ids with identical
//! arguments both run; an empty id behaves as before (only a running identical request is
//! shared). The tool counts its runs and returns the run number, so a kept response is told
//! apart from a second run.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use futures::FutureExt;
use gap_core::{CancellationToken, FnTool, Provider, ToolContext, ToolDescriptor, ToolRegistry, Value, ValueMap};
use gap_msgs::gap::srv::CallTool;
use gap_msgs::gap::{CallToolRequest, CallToolResponse};
use gap_ros::args::RosArgs;
use gap_ros::node::{GapNode, Wire};
use gap_ros::remote_tools::{self, RemoteOptions};
use gap_ros::tool_server::{ToolServer, serve_registry};
use ros2_client::RmwRequestId;
use ros2_client::service::ServiceMapping;

const SERVICE: &str = "/gap/tool/test/count";
const PATIENCE: Duration = Duration::from_secs(20);

type Client = ros2_client::Client<Wire<CallToolRequest>, Wire<CallToolResponse>>;

/// `test.count`: sleeps `secs` (default 0), then returns `{"run": <how many runs so far>}`.
fn counting_registry(runs: Arc<AtomicU64>) -> Arc<ToolRegistry> {
    let d = ToolDescriptor::new("test.count", "Counts its runs")
        .with_schema(serde_json::json!({"type": "object", "additionalProperties": true}));
    let tool = FnTool::new(d, move |_ctx, args| {
        let runs = runs.clone();
        async move {
            let secs = args.get("secs").and_then(Value::as_f64).unwrap_or(0.0);
            let run = runs.fetch_add(1, Ordering::SeqCst) + 1;
            tokio::time::sleep(Duration::from_secs_f64(secs)).await;
            let mut out = ValueMap::new();
            out.insert("run".into(), Value::Int(run as i64));
            Ok(Value::Map(out))
        }
        .boxed()
    });
    let mut r = ToolRegistry::new();
    r.register(Arc::new(tool), Provider::Builtin).unwrap();
    Arc::new(r)
}

fn serve(domain: u16, runs: Arc<AtomicU64>) -> (GapNode, ToolServer) {
    let node = GapNode::new("call_id_server", "/", RosArgs::default(), domain).unwrap();
    let server = serve_registry(&node, counting_registry(runs), &[], ServiceMapping::Enhanced).unwrap();
    (node, server)
}

fn req(call_id: &str, args: serde_json::Value) -> CallToolRequest {
    CallToolRequest {
        tool: "test.count".into(),
        args_json: args.to_string(),
        call_id: call_id.into(),
        ..Default::default()
    }
}

fn run_of(resp: &CallToolResponse) -> u64 {
    assert!(resp.ok, "{resp:?}");
    let v: serde_json::Value = serde_json::from_str(&resp.result_json).unwrap();
    v["run"].as_u64().unwrap()
}

/// Sends each request once, then collects one response per request (a ros2-client `Client`
/// hands out any response it reads, so several may be outstanding).
async fn exchange(client: &Client, reqs: &[CallToolRequest], wait: Duration) -> Vec<Option<CallToolResponse>> {
    let mut ids: Vec<RmwRequestId> = Vec::new();
    for r in reqs {
        ids.push(client.async_send_request(Wire(r.clone())).await.unwrap());
    }
    let deadline = tokio::time::Instant::now() + wait;
    let mut got: Vec<(RmwRequestId, CallToolResponse)> = Vec::new();
    while got.len() < ids.len() && tokio::time::Instant::now() < deadline {
        match client.receive_response().unwrap() {
            Some((id, Wire(resp))) if ids.contains(&id) => got.push((id, resp)),
            // Every client of the service reads every reply: another client's is not ours.
            Some(_) => {}
            None => tokio::time::sleep(Duration::from_millis(5)).await,
        }
    }
    ids.iter().map(|id| got.iter().find(|(i, _)| i == id).map(|(_, r)| r.clone())).collect()
}

async fn call_once(client: &Client, r: CallToolRequest) -> CallToolResponse {
    exchange(client, &[r], PATIENCE).await.remove(0).expect("a reply in time")
}

/// A client that has seen the service, with a first call answered: `call_id` "first", resent
/// (same id) until a reply comes, so a request lost right after discovery does no harm.
async fn ready_client(node: &GapNode, runs: &AtomicU64) -> Client {
    let client = node.client::<CallTool>(SERVICE, ServiceMapping::Enhanced).unwrap();
    let deadline = tokio::time::Instant::now() + PATIENCE;
    while !node.service_discovered(SERVICE) {
        assert!(tokio::time::Instant::now() < deadline, "{SERVICE} not discovered");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    loop {
        if let Some(resp) =
            exchange(&client, &[req("first", serde_json::json!({}))], Duration::from_secs(1)).await[0].take()
        {
            assert_eq!(run_of(&resp), 1);
            assert_eq!(runs.load(Ordering::SeqCst), 1, "resends of one call id ran the tool once");
            return client;
        }
        assert!(tokio::time::Instant::now() < deadline, "no reply from {SERVICE}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn call_ids_make_resent_requests_safe() {
    let lease = gap_ros::testing::DomainLease::take();
    let runs = Arc::new(AtomicU64::new(0));
    let (_server_node, server) = serve(lease.id, runs.clone());
    let node = GapNode::new("call_id_client", "/", RosArgs::default(), lease.id).unwrap();
    let client = ready_client(&node, &runs).await;
    let args = serde_json::json!({});

    // A resend after the first copy was answered: the kept response, no second run.
    let again = call_once(&client, req("first", args.clone())).await;
    assert_eq!(run_of(&again), 1, "the kept response of run 1");
    assert_eq!(runs.load(Ordering::SeqCst), 1, "the tool body ran once");

    // Distinct call ids with identical arguments are distinct calls.
    assert_eq!(run_of(&call_once(&client, req("second", args.clone())).await), 2);
    assert_eq!(run_of(&call_once(&client, req("third", args.clone())).await), 3);

    // An empty id: identical requests one after the other both run (nothing is kept).
    assert_eq!(run_of(&call_once(&client, req("", args.clone())).await), 4);
    assert_eq!(run_of(&call_once(&client, req("", args.clone())).await), 5);
    assert_eq!(runs.load(Ordering::SeqCst), 5);

    // A repeat of a running call joins it, with an id and (identical request) without.
    let slow = serde_json::json!({"secs": 0.4});
    let pair = exchange(&client, &[req("slow", slow.clone()), req("slow", slow.clone())], PATIENCE).await;
    let pair: Vec<u64> = pair.iter().map(|r| run_of(r.as_ref().expect("both answered"))).collect();
    assert_eq!(pair, [6, 6]);
    let pair = exchange(&client, &[req("", slow.clone()), req("", slow.clone())], PATIENCE).await;
    let pair: Vec<u64> = pair.iter().map(|r| run_of(r.as_ref().expect("both answered"))).collect();
    assert_eq!(pair, [7, 7]);
    assert_eq!(runs.load(Ordering::SeqCst), 7);

    // Another client's call ids are its own: "first" from it is a new call.
    let other = node.client::<CallTool>(SERVICE, ServiceMapping::Enhanced).unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut answered = None;
    for _ in 0..10 {
        if let Some(r) = exchange(&other, &[req("first", args.clone())], Duration::from_secs(1)).await[0].take() {
            answered = Some(r);
            break;
        }
    }
    assert_eq!(run_of(&answered.expect("the other client is answered")), 8);

    // The same id for other arguments is refused, not answered with the other call's result.
    let reused = call_once(&client, req("first", serde_json::json!({"x": 1}))).await;
    assert!(!reused.ok);
    assert_eq!(reused.error_type, CallToolResponse::ERROR_BAD_REQUEST);
    assert!(reused.error_message.contains("call_id 'first' was already used"), "{}", reused.error_message);

    assert_eq!(runs.load(Ordering::SeqCst), 8);
    assert_eq!(server.calls_served(), 8, "answers from kept or running calls are not counted as served");
}

/// A remote tool whose fresh client resends at once (`retry_after` 0): the original and the
/// resend carry one call id, so the tool runs once per call however the two copies race.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_remote_tools_resend_runs_the_tool_once() {
    let lease = gap_ros::testing::DomainLease::take();
    let runs = Arc::new(AtomicU64::new(0));
    let (_server_node, server) = serve(lease.id, runs.clone());
    let node = GapNode::new("call_id_remote", "/", RosArgs::default(), lease.id).unwrap();
    let options = RemoteOptions { retry_after: Duration::ZERO, ..Default::default() };
    let mut registry = ToolRegistry::new();
    remote_tools::register_remote(&mut registry, &node, &server.catalog().tools, Provider::Builtin, options).unwrap();
    let registry = Arc::new(registry);
    let call = || {
        let r = registry.clone();
        async move {
            r.call(ToolContext::new("t", r.clone(), CancellationToken::new()), "test.count", ValueMap::new()).await
        }
    };
    let first = call().await.unwrap();
    assert_eq!(first.get("run"), Some(&Value::Int(1)));
    assert_eq!(runs.load(Ordering::SeqCst), 1, "the original and its resend ran the tool once");
    let second = call().await.unwrap();
    assert_eq!(second.get("run"), Some(&Value::Int(2)), "a new call with the same arguments runs");
    assert_eq!(server.calls_served(), 2);
}

/// A resend that reaches a service withdrawn meanwhile is never answered: the client takes the
/// reply to the first copy (ros2-client's own receive would wait for the resend's reply only).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_a_resend_the_reply_to_the_first_copy_is_taken() {
    let lease = gap_ros::testing::DomainLease::take();
    let runs = Arc::new(AtomicU64::new(0));
    let (_server_node, mut server) = serve(lease.id, runs.clone());
    let node = GapNode::new("call_id_withdrawn", "/", RosArgs::default(), lease.id).unwrap();
    let options = RemoteOptions {
        retry_after: Duration::from_millis(400),
        call_timeout: Duration::from_secs(8),
        ..Default::default()
    };
    let mut registry = ToolRegistry::new();
    remote_tools::register_remote(&mut registry, &node, &server.catalog().tools, Provider::Builtin, options).unwrap();
    let registry = Arc::new(registry);
    let pending = tokio::spawn({
        let r = registry.clone();
        let Value::Map(args) = Value::from(serde_json::json!({"secs": 1.0})) else { unreachable!() };
        async move { r.call(ToolContext::new("t", r.clone(), CancellationToken::new()), "test.count", args).await }
    });
    let deadline = tokio::time::Instant::now() + PATIENCE;
    while runs.load(Ordering::SeqCst) == 0 {
        assert!(tokio::time::Instant::now() < deadline, "the first copy never ran");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    // The tool ignores cancellation and answers after 1 s; the resend (at 400 ms) finds no reader.
    server.withdraw().unwrap();
    let out = pending.await.unwrap().expect("the first copy's reply");
    assert_eq!(out.get("run"), Some(&Value::Int(1)));
    assert_eq!(runs.load(Ordering::SeqCst), 1);
}
