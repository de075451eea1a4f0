//! Executor-overhead benchmark: per-node cost of the super-step scheduler on three graph shapes,
//! with and without an on-disk trace, next to the same shapes in LangGraph.
//!
//! Run with `cargo bench -p gap_executor --bench executor`. Shapes (built as workflow JSON):
//!
//! * **chain** — 1,000 `bench.noop` tool nodes in a line, inside one subgraph
//!   (top level: `START → chain → done`);
//! * **fanout** — a router returning a 200-entry Send list to `work` (`bench.noop`), then a
//!   `collect` node reading the router's list of results;
//! * **loop** — 1,000 visits of a subgraph (`inc` script, `route` router, `again`/`stop` noops)
//!   with a top-level conditional edge from the subgraph node back to itself.
//!
//! Each shape runs `GAP_BENCH_WARMUP` (default 2) untimed and `GAP_BENCH_REPS` (default 7) timed
//! runs; the median of `Executor::execute` (which includes validation and topology registration)
//! is divided by the shape's unit count (chain nodes, Send copies, loop iterations). The trace is
//! built outside the timing. Tools do nothing, so everything measured is executor overhead.
//!
//! The LangGraph baseline (`benches/langgraph_baseline.py`) runs with the venv of
//! `scripts/setup_python.sh`; without it the comparison is skipped.

#[path = "../tests/fixtures/counting_loop.rs"]
mod counting_loop;
use counting_loop::counting_loop;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::time::{Duration, Instant};

use gap_core::{CancellationToken, FnTool, Provider, ToolDescriptor, ToolRegistry, Value, ValueMap};
use gap_executor::trace::Trace;
use gap_executor::validate::{ValidationContext, validate};
use gap_executor::{Executor, ExecutorOptions, RunOutcome, Workflow, workflow};
use serde_json::json;

const CHAIN_NODES: usize = 1000;
const FANOUT_COPIES: usize = 200;
const LOOP_ITERATIONS: i64 = 1000;

fn registry() -> ToolRegistry {
    let mut r = ToolRegistry::new();
    let noop_schema =
        json!({"type": "object", "properties": {"i": {"type": "integer"}}, "additionalProperties": false});
    r.register(
        Arc::new(FnTool::new(ToolDescriptor::new("bench.noop", "Does nothing").with_schema(noop_schema), |_, _| {
            Box::pin(async { Ok(Value::Null) })
        })),
        Provider::Builtin,
    )
    .expect("register bench.noop");
    let collect_schema = json!({"type": "object", "properties": {"results": {"type": "array"}}, "required": ["results"], "additionalProperties": false});
    r.register(
        Arc::new(FnTool::new(
            ToolDescriptor::new("bench.collect", "Counts the results it is given").with_schema(collect_schema),
            |_, args| {
                Box::pin(async move {
                    let n = match args.get("results") {
                        Some(Value::List(items)) => items.len() as i64,
                        _ => -1,
                    };
                    Ok(Value::Int(n))
                })
            },
        )),
        Provider::Builtin,
    )
    .expect("register bench.collect");
    r
}

/// One benchmarked graph: its workflow (loaded from a directory that holds its scripts),
/// initial inputs, the number of units the time is divided by, and a result check.
struct Shape {
    name: &'static str,
    unit: &'static str,
    units: usize,
    wf: Arc<Workflow>,
    inputs: ValueMap,
    check: fn(&RunOutcome) -> Result<(), String>,
    _dir: tempfile::TempDir,
}

fn load(wf: serde_json::Value, scripts: &[(&str, &str)]) -> (Arc<Workflow>, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("workflow.json"), serde_json::to_vec_pretty(&wf).expect("workflow json"))
        .expect("write workflow.json");
    for (name, text) in scripts {
        let path = dir.path().join("scripts").join(name);
        std::fs::create_dir_all(path.parent().expect("script dir")).expect("create scripts/");
        std::fs::write(path, text).expect("write script");
    }
    let wf = workflow::load_path(dir.path(), &Default::default())
        .unwrap_or_else(|e| panic!("benchmark workflow does not load:\n{e}"));
    (Arc::new(wf), dir)
}

fn chain() -> Shape {
    let names: Vec<String> = (0..CHAIN_NODES).map(|i| format!("n{i:04}")).collect();
    let mut nodes = serde_json::Map::new();
    for n in &names {
        nodes.insert(n.clone(), json!({"type": "tool", "tool": "bench.noop"}));
    }
    nodes.insert("finished".into(), json!({"type": "noop"}));
    let mut edges = vec![json!(["START", names[0]])];
    edges.extend(names.windows(2).map(|w| json!([w[0], w[1]])));
    edges.push(json!([names[CHAIN_NODES - 1], "finished"]));
    edges.push(json!(["finished", "END"]));
    let wf = json!({
        "version": 3,
        "nodes": {"chain": {"type": "subgraph", "ref": "chain_sg"}, "done": {"type": "end", "status": "success"}},
        "edges": [["START", "chain"], ["chain", "done"]],
        "subgraphs": {"chain_sg": {
            "skill": "generic",
            "nodes": nodes,
            "edges": edges,
            "exit": {"router_field": null, "success_values": ["finished"]}
        }}
    });
    let (wf, dir) = load(wf, &[]);
    Shape { name: "chain", unit: "node", units: CHAIN_NODES, wf, inputs: ValueMap::new(), check: |_| Ok(()), _dir: dir }
}

const FAN: &str = r#"
fn run(ctx, inputs) {
    let route = [];
    for i in 0..200 { route.push(#{ to: "work", inputs: #{ i: i } }); }
    #{ route: route }
}
"#;

fn fanout() -> Shape {
    let wf = json!({
        "version": 3,
        "nodes": {"fan": {"type": "subgraph", "ref": "fan_sg"}, "done": {"type": "end", "status": "success"}},
        "edges": [["START", "fan"], ["fan", "done"]],
        "subgraphs": {"fan_sg": {
            "skill": "generic",
            "outputs": {"collected": {"$ref": "collect"}},
            "nodes": {
                "fan": {"type": "router", "script": "scripts/fan.rhai"},
                "work": {"type": "tool", "tool": "bench.noop"},
                "collect": {"type": "tool", "tool": "bench.collect", "inputs": {"results": {"$ref": "fan"}}},
                "finished": {"type": "noop"}
            },
            "edges": [["START", "fan"], ["fan", "work"], ["work", "collect"], ["collect", "finished"], ["finished", "END"]],
            "exit": {"router_field": null, "success_values": ["finished"]}
        }}
    });
    let (wf, dir) = load(wf, &[("fan.rhai", FAN)]);
    let check = |o: &RunOutcome| match o.outputs.get("fan_sg").and_then(|m| m.get("collected")) {
        Some(Value::Int(n)) if *n == FANOUT_COPIES as i64 => Ok(()),
        other => Err(format!("collect saw {other:?}, expected {FANOUT_COPIES} results")),
    };
    Shape { name: "fanout", unit: "copy", units: FANOUT_COPIES, wf, inputs: ValueMap::new(), check, _dir: dir }
}

fn looped() -> Shape {
    let (wf, scripts) = counting_loop();
    let (wf, dir) = load(wf, &scripts);
    let mut inputs = ValueMap::new();
    inputs.insert("count".into(), 0.into());
    inputs.insert("limit".into(), LOOP_ITERATIONS.into());
    let check = |o: &RunOutcome| match o.outputs.get("step_sg").and_then(|m| m.get("count")) {
        Some(Value::Int(n)) if *n == LOOP_ITERATIONS => Ok(()),
        other => Err(format!("loop ended with count {other:?}, expected {LOOP_ITERATIONS}")),
    };
    Shape { name: "loop", unit: "iteration", units: LOOP_ITERATIONS as usize, wf, inputs, check, _dir: dir }
}

#[derive(Clone, Copy, PartialEq)]
enum TraceKind {
    InMemory,
    OnDisk,
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.trim().parse().ok()).unwrap_or(default)
}

fn median(mut xs: Vec<Duration>) -> Duration {
    xs.sort();
    xs[xs.len() / 2]
}

/// Runs `shape` once with a fresh trace; returns the time of `execute` alone.
fn run_once(rt: &tokio::runtime::Runtime, exec: &Executor, shape: &Shape, kind: TraceKind) -> Duration {
    let trace_root = tempfile::tempdir().expect("trace tempdir");
    let trace = match kind {
        TraceKind::InMemory => Trace::in_memory(vec![]),
        TraceKind::OnDisk => Trace::create(&trace_root.path().join("trace"), &shape.wf, vec![]).expect("create trace"),
    };
    let trace = Arc::new(trace);
    let started = Instant::now();
    let outcome = rt.block_on(exec.execute(shape.wf.clone(), shape.inputs.clone(), trace, CancellationToken::new()));
    let elapsed = started.elapsed();
    if !outcome.success {
        panic!("{} run failed: {}", shape.name, outcome.error.map(|e| e.to_string()).unwrap_or_default());
    }
    if let Err(why) = (shape.check)(&outcome) {
        panic!("{} run produced a wrong result: {why}", shape.name);
    }
    elapsed
}

fn measure(
    rt: &tokio::runtime::Runtime,
    exec: &Executor,
    shape: &Shape,
    kind: TraceKind,
    warmup: usize,
    reps: usize,
) -> Duration {
    for _ in 0..warmup {
        run_once(rt, exec, shape, kind);
    }
    median((0..reps).map(|_| run_once(rt, exec, shape, kind)).collect())
}

struct Baseline {
    shape: String,
    per_node_us: f64,
    total_ms: f64,
}

/// `<repo>/.deps/venv/bin/python`, as `scripts/setup_python.sh` creates it.
fn python() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest.parent().unwrap_or(manifest).join(".deps/venv/bin/python")
}

/// Runs the LangGraph baseline; `None` (with the reason printed) when it cannot run.
fn langgraph_baseline(warmup: usize, reps: usize) -> Option<Vec<Baseline>> {
    let python = python();
    if !python.exists() {
        println!(
            "LangGraph baseline skipped: {} not found; run scripts/setup_python.sh to create the venv",
            python.display()
        );
        return None;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/langgraph_baseline.py");
    let out = match Command::new(&python)
        .arg(&script)
        .args(["--reps", &reps.to_string(), "--warmup", &warmup.to_string()])
        .output()
    {
        Ok(out) => out,
        Err(e) => {
            println!("LangGraph baseline skipped: cannot run {}: {e}", python.display());
            return None;
        }
    };
    if !out.status.success() {
        println!(
            "LangGraph baseline skipped: {} failed ({}):\n{}",
            script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    let mut rows = Vec::new();
    for line in String::from_utf8_lossy(&out.stdout).lines().filter(|l| l.trim_start().starts_with('{')) {
        let v: serde_json::Value = match serde_json::from_str(line) {
            Ok(v) => v,
            Err(e) => {
                println!("LangGraph baseline: ignoring unparsable line ({e}): {line}");
                continue;
            }
        };
        if let (Some(shape), Some(per), Some(total)) =
            (v["shape"].as_str(), v["per_node_us"].as_f64(), v["total_ms"].as_f64())
        {
            rows.push(Baseline { shape: shape.to_string(), per_node_us: per, total_ms: total });
        }
    }
    Some(rows)
}

fn us(d: Duration, units: usize) -> f64 {
    d.as_secs_f64() * 1e6 / units as f64
}

fn main() {
    let warmup = env_usize("GAP_BENCH_WARMUP", 2);
    let reps = env_usize("GAP_BENCH_REPS", 7).max(1);
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("tokio runtime");
    let registry = Arc::new(registry());
    let exec = Executor::new(registry.clone(), ExecutorOptions::default());
    let shapes = [chain(), fanout(), looped()];
    println!(
        "gap executor overhead: {warmup} warm-up + {reps} timed runs per case, median; {} tokio worker threads",
        rt.metrics().num_workers()
    );

    let mut gap = Vec::new();
    for shape in &shapes {
        let names: Vec<String> = shape.inputs.keys().cloned().collect();
        // `execute` validates every run; time that part on its own too.
        let cx =
            ValidationContext { registry: Some(&registry), initial_inputs: &names, check_scripts: true, skills: None };
        assert!(!validate(&shape.wf, cx).has_errors(), "{} does not validate", shape.name);
        let validation = median(
            (0..reps)
                .map(|_| {
                    let started = Instant::now();
                    validate(&shape.wf, cx);
                    started.elapsed()
                })
                .collect(),
        );
        let memory = measure(&rt, &exec, shape, TraceKind::InMemory, warmup, reps);
        let disk = measure(&rt, &exec, shape, TraceKind::OnDisk, warmup, reps);
        println!(
            "  {:<7} {:>5} {:<10} no trace {:>9.2} ms ({:>7.2} µs/{}) | trace on disk {:>9.2} ms ({:>7.2} µs/{}) | validate() alone {:.2} ms",
            shape.name,
            shape.units,
            match shape.unit {
                "copy" => "copies".to_string(),
                u => format!("{u}s"),
            },
            memory.as_secs_f64() * 1e3,
            us(memory, shape.units),
            shape.unit,
            disk.as_secs_f64() * 1e3,
            us(disk, shape.units),
            shape.unit,
            validation.as_secs_f64() * 1e3,
        );
        gap.push((shape, memory, disk));
    }

    println!();
    println!("running LangGraph baseline ({}) ...", python().display());
    let baseline = langgraph_baseline(warmup, reps);
    if let Some(rows) = &baseline {
        for b in rows {
            println!("  {:<7} LangGraph {:>9.2} ms ({:>7.2} µs/unit)", b.shape, b.total_ms, b.per_node_us);
        }
    }

    println!();
    println!(
        "per-unit executor overhead in µs (unit = chain node / Send copy / loop iteration; gap includes validation)"
    );
    println!(
        "| {:<7} | {:>5} | {:>13} | {:>15} | {:>13} | {:>18} | {:>17} |",
        "shape", "units", "gap no trace", "gap trace disk", "LangGraph", "LG/gap (no trace)", "LG/gap (trace)"
    );
    println!("|{:-<9}|{:->7}|{:->15}|{:->17}|{:->15}|{:->20}|{:->19}|", "", "", "", "", "", "", "");
    for (shape, memory, disk) in &gap {
        let (m, d) = (us(*memory, shape.units), us(*disk, shape.units));
        let lg = baseline.as_ref().and_then(|rows| rows.iter().find(|b| b.shape == shape.name)).map(|b| b.per_node_us);
        let cell = |x: Option<f64>, prec: usize| x.map(|x| format!("{x:.prec$}")).unwrap_or_else(|| "n/a".into());
        println!(
            "| {:<7} | {:>5} | {:>13.2} | {:>15.2} | {:>13} | {:>18} | {:>17} |",
            shape.name,
            shape.units,
            m,
            d,
            cell(lg, 2),
            cell(lg.map(|l| l / m), 1),
            cell(lg.map(|l| l / d), 1),
        );
    }
}
