//! CallTool round trip of a no-op tool over loopback DDS (a `gap_tool_server` process) vs the
//! same tool called in-process through a `ToolRegistry`. Prints p50/p99 of both and the ratio.
//!
//! `CARGO_TARGET_DIR=target-ros cargo bench -p gap_ros --bench call_tool` (env `N` = calls).

#![allow(clippy::unwrap_used)]

use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use gap_core::{CancellationToken, FnTool, Provider, ToolContext, ToolDescriptor, ToolRegistry, Value, ValueMap};
use gap_ros::args::RosArgs;
use gap_ros::node::GapNode;
use gap_ros::remote_tools::{self, RemoteOptions};

fn percentiles(mut v: Vec<Duration>) -> (Duration, Duration) {
    v.sort();
    (v[v.len() / 2], v[(v.len() * 99 / 100).min(v.len() - 1)])
}

async fn time_calls(r: &Arc<ToolRegistry>, n: usize) -> Vec<Duration> {
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        r.call(ToolContext::new("bench", r.clone(), CancellationToken::new()), "test.noop", ValueMap::new())
            .await
            .unwrap();
        out.push(t.elapsed());
    }
    out
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let n: usize = std::env::var("N").ok().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let domain = (150 + std::process::id() % 60) as u16;
    let exe = std::env::var("GAP_TOOL_SERVER").unwrap_or_else(|_| {
        let me = std::env::current_exe().unwrap();
        me.parent().unwrap().parent().unwrap().join("gap_tool_server").display().to_string()
    });
    let mut child = Command::new(&exe).env("ROS_DOMAIN_ID", domain.to_string()).stdout(Stdio::null()).spawn().unwrap();

    let node = GapNode::new("bench", "/", RosArgs::default(), domain).unwrap();
    let catalogs = remote_tools::discover_until(&node, Duration::from_secs(15), |c| !c.is_empty()).await.unwrap();
    let mut remote = ToolRegistry::new();
    let infos: Vec<_> = catalogs.into_iter().flat_map(|c| c.tools).filter(|t| t.name == "test.noop").collect();
    remote_tools::register_remote(&mut remote, &node, &infos, Provider::Builtin, RemoteOptions::default()).unwrap();
    let remote = Arc::new(remote);
    time_calls(&remote, 50).await; // warm up (discovery, first-request resend)
    let (rp50, rp99) = percentiles(time_calls(&remote, n).await);

    let mut local = ToolRegistry::new();
    local
        .register(
            Arc::new(FnTool::new(ToolDescriptor::new("test.noop", ""), |_, _| Box::pin(async { Ok(Value::Null) }))),
            Provider::Builtin,
        )
        .unwrap();
    let local = Arc::new(local);
    time_calls(&local, 50).await;
    let (lp50, lp99) = percentiles(time_calls(&local, n).await);
    let _ = child.kill();
    let _ = child.wait();

    println!("CallTool no-op, {n} calls each");
    println!("  over DDS loopback: p50 {rp50:?}  p99 {rp99:?}");
    println!("  in-process:        p50 {lp50:?}  p99 {lp99:?}");
    println!(
        "  ratio p50 {:.0}x  p99 {:.0}x",
        rp50.as_secs_f64() / lp50.as_secs_f64().max(1e-9),
        rp99.as_secs_f64() / lp99.as_secs_f64().max(1e-9)
    );
}
