//! Executor semantics (executor spec §2–§11) with real concurrent tasks.

use std::sync::Arc;
use std::time::Duration;

use gap_core::{CancellationToken, ValueMap};
use gap_executor::ExecutorOptions;
use serde_json::json;

use crate::fixtures::counting_loop::counting_loop;
use crate::support::{Log, in_subgraph, registry, run, run_with};

fn opts() -> ExecutorOptions {
    ExecutorOptions::default()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn example_a_linear_chain_resolves_refs() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({
            "frame": {"type": "tool", "tool": "test.echo", "inputs": {"cameras": [{"name": "agentview"}, {"name": "wrist"}]}},
            "cam": {"type": "tool", "tool": "test.echo", "inputs": {"camera_name": {"$ref": "frame.cameras.-1.name"}}},
            "hand": {"type": "tool", "tool": "test.echo", "inputs": {"of": [{"$ref": "cam.camera_name"}, "literal"], "pose": {"position": {"$ref": "cam"}}}}
        }),
        json!([["START", "frame"], ["frame", "cam"], ["cam", "hand"], ["hand", "finished"], ["finished", "END"]]),
        json!({"outputs": {"hand_cam": {"$ref": "hand.of.0"}}}),
    );
    let ran = run(wf, &[], &log, opts()).await;
    assert!(ran.outcome.success, "{}", ran.error());
    assert_eq!(ran.outcome.end_node.as_deref(), Some("done"));
    assert_eq!(ran.outcome.outputs["sg"]["hand_cam"], gap_core::Value::from("wrist"));
    let hand = ran.output("sg.hand");
    assert_eq!(hand["of"], json!(["wrist", "literal"]));
    // Literal objects are not searched for refs.
    assert_eq!(hand["pose"], json!({"position": {"$ref": "cam"}}));
    assert_eq!(log.calls(), ["sg.frame", "sg.cam", "sg.hand"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn ready_nodes_of_one_step_overlap_in_time() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({
            "a": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": 0.3, "tag": "a"}},
            "b": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": 0.3, "tag": "b"}},
            "join": {"type": "noop"}
        }),
        json!([
            ["START", "a"],
            ["START", "b"],
            ["a", "join"],
            ["b", "join"],
            ["join", "finished"],
            ["finished", "END"]
        ]),
        json!({}),
    );
    let ran = run(wf, &[], &log, opts()).await;
    assert!(ran.outcome.success, "{}", ran.error());
    let (a, b) = (ran.output("sg.a"), ran.output("sg.b"));
    let overlap = a["finished"].as_f64().unwrap().min(b["finished"].as_f64().unwrap())
        - a["started"].as_f64().unwrap().max(b["started"].as_f64().unwrap());
    assert!(overlap > 0.0, "a={a} b={b}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn first_error_cancels_a_sleeping_sibling() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({
            "sleeper": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": 30}},
            "breaker": {"type": "script", "script": "scripts/late_fail.rhai"}
        }),
        json!([
            ["START", "sleeper"],
            ["START", "breaker"],
            ["sleeper", "finished"],
            ["breaker", "finished"],
            ["finished", "END"]
        ]),
        json!({}),
    );
    // The breaker fails only after the sleeper is surely asleep, however loaded the machine.
    let late_fail = r#"
fn run(ctx, inputs) {
    ctx.sleep(1.0);
    ctx.tool("test.fail", #{ message: "gripper jammed" });
    #{}
}
"#;
    let ran = run(wf, &[("late_fail.rhai", late_fail)], &log, opts()).await;
    assert!(!ran.outcome.success);
    assert_eq!(log.cancelled(), ["sg.sleeper"]);
    let err = ran.error();
    assert!(err.contains("Node 'sg.breaker' failed") && err.contains("test.fail: gripper jammed"), "{err}");
    assert_eq!(ran.node("sg.sleeper")["status"], "error");
    assert!(ran.node("sg.sleeper")["error_message"].as_str().unwrap().contains("TaskCancelled"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn on_error_exit_routes_to_failure_end_and_runs_recovery() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"broken": {"type": "tool", "tool": "test.fail"}}),
        json!([["START", "broken"], ["broken", "finished"], ["finished", "END"]]),
        json!({"on_error": "error"}),
    );
    let ran = run(wf, &[], &log, opts()).await;
    assert!(!ran.outcome.success);
    assert_eq!(ran.outcome.end_node.as_deref(), Some("failed"));
    assert_eq!(log.calls(), ["robot.open_gripper", "robot.go_home"]);
    assert!(ran.error().contains("first node error: Node 'sg.broken' failed"), "{}", ran.error());
    let calls = std::fs::read_dir(ran.trace_dir.join("node_data/failed.recovery/calls")).unwrap().count();
    assert_eq!(calls, 2);
    assert_eq!(ran.dag()["status"], "failure");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn without_on_error_a_failure_aborts_and_recovery_still_runs() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"broken": {"type": "tool", "tool": "test.fail"}}),
        json!([["START", "broken"], ["broken", "finished"], ["finished", "END"]]),
        json!({}),
    );
    let ran = run(wf, &[], &log, opts()).await;
    assert!(!ran.outcome.success && ran.outcome.end_node.is_none());
    assert_eq!(log.calls(), ["robot.open_gripper", "robot.go_home"]);
    assert_eq!(ran.dag()["status"], "error");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn visit_cap_stops_a_runaway_loop() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({
            "spin": {"type": "tool", "tool": "test.noop"},
            "again": {"type": "router", "script": "scripts/forever.rhai"}
        }),
        json!([["START", "spin"], ["spin", "again"], ["finished", "END"]]),
        json!({"conditional_edges": {"again": {"router_field": null, "mapping": {"loop": "spin", "stop": "finished"}}}}),
    );
    let forever = "fn run(ctx, inputs) { #{ route: \"loop\" } }";
    let ran = run(wf, &[("forever.rhai", forever)], &log, ExecutorOptions { visit_cap: 50, ..opts() }).await;
    assert!(!ran.outcome.success);
    assert!(ran.error().contains("exceeded super-step cap (50) in subgraph 'sg'"), "{}", ran.error());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn conditional_edge_back_reopens_the_loop_body() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({
            "tick": {"type": "tool", "tool": "test.echo"},
            "check": {"type": "script", "script": "scripts/count.rhai", "inputs": {"tick": {"$ref": "tick"}}}
        }),
        json!([["START", "tick"], ["tick", "check"], ["finished", "END"]]),
        json!({"conditional_edges": {"check": {"router_field": "verdict", "mapping": {"more": "tick", "enough": "finished"}}}}),
    );
    // A router-free loop: `check` counts its own visits with a persistent counter tool.
    let mut reg = registry(&log);
    let visits = Arc::new(std::sync::atomic::AtomicI64::new(0));
    let v = visits.clone();
    reg.register(
        Arc::new(gap_core::FnTool::blocking(gap_core::ToolDescriptor::new("test.count", "counts"), move |_, _| {
            Ok(gap_core::Value::Int(v.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1))
        })),
        gap_core::Provider::Builtin,
    )
    .unwrap();
    let script = r#"
fn run(ctx, inputs) {
    let n = ctx.tool("test.count");
    #{ verdict: if n < 3 { "more" } else { "enough" }, n: n }
}
"#;
    let ran = run_with(wf, &[("count.rhai", script)], reg, opts(), ValueMap::new(), CancellationToken::new()).await;
    assert!(ran.outcome.success, "{}", ran.error());
    assert_eq!(visits.load(std::sync::atomic::Ordering::SeqCst), 3);
    assert_eq!(log.calls().iter().filter(|c| *c == "sg.tick").count(), 3);
    assert_eq!(ran.node("sg.tick")["visits"], 3);
    assert!(ran.trace_dir.join("node_data/sg.check/iters/002/output.json").is_file());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn loops_across_subgraph_visits_carry_outputs() {
    let log = Arc::new(Log::default());
    let (wf, scripts) = counting_loop();
    let mut inputs = ValueMap::new();
    inputs.insert("count".into(), 0.into());
    inputs.insert("limit".into(), 5.into());
    let ran = run_with(wf, &scripts, registry(&log), opts(), inputs, CancellationToken::new()).await;
    assert!(ran.outcome.success, "{}", ran.error());
    assert_eq!(ran.outcome.outputs["step_sg"]["count"], gap_core::Value::Int(5));
    assert_eq!(ran.node("step_sg.inc")["visits"], 5);
}

const FAN: &str = r#"
fn run(ctx, inputs) {
    #{ route: [
        #{ to: "measure", inputs: #{ secs: 0.3, tag: "slowest" } },
        #{ to: "measure", inputs: #{ secs: 0.1, tag: "middle" } },
        #{ to: "measure", inputs: #{ secs: 0.01, tag: "fastest" } },
    ] }
}
"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn send_fan_out_runs_copies_concurrently_and_collects_in_entry_order() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({
            "fan": {"type": "router", "script": "scripts/fan.rhai"},
            "measure": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": 0.0, "tag": "ordinary"}},
            "merge": {"type": "tool", "tool": "test.echo", "inputs": {"per_view": {"$ref": "fan"}}}
        }),
        json!([["START", "fan"], ["fan", "measure"], ["measure", "merge"], ["merge", "finished"], ["finished", "END"]]),
        json!({"outputs": {"views": {"$ref": "merge.per_view"}}}),
    );
    let ran = run(wf, &[("fan.rhai", FAN)], &log, opts()).await;
    assert!(ran.outcome.success, "{}", ran.error());
    let views = ran.output("sg.merge")["per_view"].clone();
    let tags: Vec<&str> = views.as_array().unwrap().iter().map(|v| v["tag"].as_str().unwrap()).collect();
    assert_eq!(tags, ["slowest", "middle", "fastest"]);
    let slowest = &views[0];
    let fastest = &views[2];
    assert!(fastest["finished"].as_f64() < slowest["finished"].as_f64(), "copies ran one after another: {views}");
    assert!(fastest["started"].as_f64() < slowest["finished"].as_f64());
    for i in 0..3 {
        assert_eq!(ran.node(&format!("sg.measure#{i}"))["status"], "ok");
    }
    // The static edge fan → measure also ran measure once with its declared inputs.
    assert_eq!(ran.output("sg.measure")["tag"], "ordinary");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn send_list_on_a_router_with_conditional_entry_fails() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"fan": {"type": "router", "script": "scripts/fan.rhai"}, "measure": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": 0.0}}}),
        json!([["START", "fan"], ["measure", "finished"], ["finished", "END"]]),
        json!({"conditional_edges": {"fan": {"router_field": null, "mapping": {"x": "measure"}}}}),
    );
    let ran = run(wf, &[("fan.rhai", FAN)], &log, opts()).await;
    assert!(ran.error().contains("Send routers use static edges only"), "{}", ran.error());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn streaming_node_is_read_with_latest_and_stopped_at_teardown() {
    let log = Arc::new(Log::default());
    let ticker = r#"
fn run(ctx, inputs) {
    let n = 0;
    while !ctx.cancelled() {
        n += 1;
        ctx.publish(#{ tick: n });
        ctx.sleep(0.01);
    }
    #{ ticks: n }
}
"#;
    let wf = in_subgraph(
        json!({
            "ticker": {"type": "script", "script": "scripts/ticker.rhai", "streaming": true},
            "wait": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": 0.1}},
            "read": {"type": "tool", "tool": "test.echo", "inputs": {"tick": {"$ref": "ticker.tick"}}}
        }),
        json!([["START", "ticker"], ["START", "wait"], ["wait", "read"], ["read", "finished"], ["finished", "END"]]),
        json!({"outputs": {"tick": {"$ref": "read.tick"}}}),
    );
    let ran = run(wf, &[("ticker.rhai", ticker)], &log, opts()).await;
    assert!(ran.outcome.success, "{}", ran.error());
    let tick = ran.outcome.outputs["sg"]["tick"].as_i64().unwrap();
    assert!(tick >= 2, "the streaming node kept publishing: tick {tick}");
    assert_eq!(ran.node("sg.ticker")["status"], "ok");
    assert!(ran.dag()["events"].as_array().unwrap().iter().any(|e| e["event_type"] == "stream_read"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn node_timeout_cancels_the_tool() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"slow": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": 30}, "timeout_s": 0.2}}),
        json!([["START", "slow"], ["slow", "finished"], ["finished", "END"]]),
        json!({"on_error": "error"}),
    );
    let ran = run(wf, &[], &log, opts()).await;
    assert_eq!(ran.outcome.end_node.as_deref(), Some("failed"));
    assert!(ran.node("sg.slow")["error_message"].as_str().unwrap().contains("Timeout: node timed out after 0.200 s"));
    tokio::time::sleep(Duration::from_millis(50)).await;
    assert_eq!(log.cancelled(), ["sg.slow"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn cancelling_the_run_runs_recovery_and_finishes_the_trace() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"slow": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": 30}}}),
        json!([["START", "slow"], ["slow", "finished"], ["finished", "END"]]),
        json!({"on_error": "error"}),
    );
    let cancel = CancellationToken::new();
    let trigger = cancel.clone();
    tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(200)).await;
        trigger.cancel();
    });
    let ran = run_with(wf, &[], registry(&log), opts(), ValueMap::new(), cancel).await;
    assert!(ran.outcome.cancelled && !ran.outcome.success);
    assert_eq!(log.cancelled(), ["sg.slow"]);
    // Cancellation is terminal: on_error does not catch it, but recovery runs.
    assert_eq!(log.calls(), ["robot.open_gripper", "robot.go_home"]);
    let dag = ran.dag();
    assert_eq!(dag["status"], "cancelled");
    assert_eq!(ran.node("sg.slow")["status"], "error");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn guard_limit_cannot_be_caught_by_scripts_or_on_error() {
    let log = Arc::new(Log::default());
    let script = r#"
fn run(ctx, inputs) {
    let n = 0;
    loop {
        try { ctx.tool("test.step"); n += 1; } catch (e) { n += 1000; }
        if n > 10000 { break; }
    }
    #{ n: n }
}
"#;
    let mut wf = in_subgraph(
        json!({"stepper": {"type": "script", "script": "scripts/stepper.rhai"}}),
        json!([["START", "stepper"], ["stepper", "finished"], ["finished", "END"]]),
        json!({"on_error": "error"}),
    );
    wf["meta"] = json!({"safety_limits": {"max_sim_steps": 5}});
    let ran = run(wf, &[("stepper.rhai", script)], &log, opts()).await;
    assert!(!ran.outcome.success);
    assert_eq!(ran.outcome.end_node, None, "on_error must not catch a guard limit");
    assert!(
        ran.error().contains("GuardLimitExceeded: guard limit exceeded for sim_step calls (6/5)"),
        "{}",
        ran.error()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn script_errors_name_file_and_line() {
    let log = Arc::new(Log::default());
    let script = "fn run(ctx, inputs) {\n    let x = 1;\n    throw \"no object in view\";\n}\n";
    let wf = in_subgraph(
        json!({"s": {"type": "script", "script": "scripts/detect.rhai"}}),
        json!([["START", "s"], ["s", "finished"], ["finished", "END"]]),
        json!({}),
    );
    let ran = run(wf, &[("detect.rhai", script)], &log, opts()).await;
    assert!(ran.error().contains("scripts/detect.rhai:3: no object in view"), "{}", ran.error());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn scripts_have_an_operation_budget() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"s": {"type": "script", "script": "scripts/spin.rhai"}}),
        json!([["START", "s"], ["s", "finished"], ["finished", "END"]]),
        json!({}),
    );
    let options = ExecutorOptions {
        script_limits: gap_executor::script::ScriptLimits {
            max_operations: 10_000,
            wall_time: Duration::from_secs(10),
        },
        ..opts()
    };
    let ran = run(wf, &[("spin.rhai", "fn run(ctx, inputs) { loop { } }")], &log, options).await;
    assert!(ran.error().contains("operation budget exceeded"), "{}", ran.error());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn scripts_cannot_import_files() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"s": {"type": "script", "script": "scripts/imp.rhai"}}),
        json!([["START", "s"], ["s", "finished"], ["finished", "END"]]),
        json!({}),
    );
    let ran = run(wf, &[("imp.rhai", "fn run(ctx, inputs) { import \"/etc/passwd\" as p; #{} }")], &log, opts()).await;
    assert!(!ran.outcome.success);
    assert!(ran.error().contains("scripts/imp.rhai"), "{}", ran.error());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn exit_value_outside_success_values_is_an_error() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"pick": {"type": "tool", "tool": "test.echo", "inputs": {"verdict": "weird"}}}),
        json!([["START", "pick"], ["pick", "END"]]),
        json!({"exit": {"router_field": "verdict", "success_values": ["finished_ok"]}}),
    );
    let mut wf = wf;
    wf["subgraphs"]["sg"]["nodes"].as_object_mut().unwrap().remove("finished");
    wf["conditional_edges"]["body"]["mapping"] = json!({"finished_ok": "done"});
    let ran = run(wf, &[], &log, opts()).await;
    assert!(ran.error().contains("exited with 'weird', which is not in success_values"), "{}", ran.error());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn most_recently_exited_producer_wins() {
    let log = Arc::new(Log::default());
    let producer = |value: &str| {
        json!({
            "skill": "generic",
            "outputs": {"item": {"$ref": "make.item"}},
            "nodes": {"make": {"type": "tool", "tool": "test.echo", "inputs": {"item": value}}, "made": {"type": "noop"}},
            "edges": [["START", "make"], ["make", "made"], ["made", "END"]],
            "exit": {"router_field": null, "success_values": ["made"]}
        })
    };
    let wf = json!({
        "version": 3,
        "nodes": {
            "first": {"type": "subgraph", "ref": "a_sg"},
            "second": {"type": "subgraph", "ref": "b_sg"},
            "use": {"type": "subgraph", "ref": "use_sg"},
            "done": {"type": "end", "status": "success"}
        },
        "edges": [["START", "second"]],
        "conditional_edges": {
            "second": {"router_field": "exit", "mapping": {"made": "first"}},
            "first": {"router_field": "exit", "mapping": {"made": "use"}},
            "use": {"router_field": "exit", "mapping": {"used": "done"}}
        },
        "subgraphs": {
            "a_sg": producer("from_a"),
            "b_sg": producer("from_b"),
            "use_sg": {
                "skill": "generic",
                "inputs": {"item": "str"},
                "outputs": {"got": {"$ref": "take.item"}},
                "nodes": {"take": {"type": "tool", "tool": "test.echo", "inputs": {"item": {"$ref": "in.item"}}}, "used": {"type": "noop"}},
                "edges": [["START", "take"], ["take", "used"], ["used", "END"]],
                "exit": {"router_field": null, "success_values": ["used"]}
            }
        }
    });
    let ran = run(wf, &[], &log, opts()).await;
    assert!(ran.outcome.success, "{}", ran.error());
    assert_eq!(ran.outcome.outputs["use_sg"]["got"], gap_core::Value::from("from_a"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn top_level_without_an_end_node_reached_fails() {
    let log = Arc::new(Log::default());
    let wf = json!({
        "version": 3,
        "nodes": {"n": {"type": "tool", "tool": "test.noop"}, "done": {"type": "end", "status": "success"}},
        "edges": [["START", "n"], ["n", "END"]]
    });
    let ran = run(wf, &[], &log, opts()).await;
    assert!(ran.error().contains("terminal node 'n' is not type=end"), "{}", ran.error());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn invalid_workflow_does_not_run() {
    let log = Arc::new(Log::default());
    let wf = in_subgraph(
        json!({"n": {"type": "tool", "tool": "test.sleep", "inputs": {"secs": "soon", "speed": 3}}}),
        json!([["START", "n"], ["n", "finished"], ["finished", "END"]]),
        json!({}),
    );
    let ran = run(wf, &[], &log, opts()).await;
    let err = ran.error();
    assert!(err.contains("T1 subgraphs.sg.nodes.n.inputs: test.sleep: unknown parameter 'speed'"), "{err}");
    assert!(
        err.contains("T1 subgraphs.sg.nodes.n.inputs: test.sleep: parameter 'secs': expected number, got string"),
        "{err}"
    );
    assert!(log.calls().is_empty());
    assert_eq!(ran.dag()["status"], "invalid");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn script_constants_are_visible_to_functions() {
    let log = Arc::new(Log::default());
    let script = "const APPROACH_M = 0.12;\nfn run(ctx, inputs) { #{ height: global::APPROACH_M * 2.0 } }\n";
    let wf = in_subgraph(
        json!({"s": {"type": "script", "script": "scripts/consts.rhai"}}),
        json!([["START", "s"], ["s", "finished"], ["finished", "END"]]),
        json!({"outputs": {"height": {"$ref": "s.height"}}}),
    );
    let ran = run(wf, &[("consts.rhai", script)], &log, opts()).await;
    assert!(ran.outcome.success, "{}", ran.error());
    assert_eq!(ran.outcome.outputs["sg"]["height"], gap_core::Value::Float(0.24));
}
