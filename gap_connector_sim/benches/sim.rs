//! Throughput figures of the simulator: raw `mj_step`, control steps through the `Sim` API and
//! through the connector's `sim.step` tool (the ratio to raw stepping, in the same run), render
//! fps per camera (224×224 RGB+depth), and the wall time of a pick-and-place trial, scripted and
//! as the `examples/pick_place` graph run by the executor.
//!
//! Run: `cargo bench -p gap_connector_sim --bench sim`.

#[path = "../tests/common.rs"]
mod common;

use std::sync::Arc;
use std::time::Instant;

use gap_connector_sim::{RenderRequest, Sim, SimConfig, SimConnector, SimSpec};
use gap_core::{CancellationToken, ToolContext, ToolRegistry, ValueMap};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut sim = Sim::new(SimConfig::default())?;
    sim.reset("tabletop/pick_place", 0, 0)?;

    let n = 20_000;
    let t = Instant::now();
    for _ in 0..n {
        sim.raw_physics_step();
    }
    let raw = n as f64 / t.elapsed().as_secs_f64();
    println!("raw mj_step: {raw:.0} steps/s");

    sim.reset("tabletop/pick_place", 0, 0)?;
    let n_ctrl = 400;
    let t = Instant::now();
    for _ in 0..n_ctrl {
        sim.step(None)?;
    }
    let el = t.elapsed().as_secs_f64();
    let sub = sim.config().control_substeps;
    println!(
        "Sim::step: {:.0} control steps/s ({:.0} physics steps/s, {sub} substeps each)",
        n_ctrl as f64 / el,
        (n_ctrl * sub) as f64 / el
    );

    for cam in ["agentview", "robot0_eye_in_hand"] {
        sim.render(cam, RenderRequest::default())?; // warm-up (creates the EGL context)
        let frames = 100;
        let t = Instant::now();
        for _ in 0..frames {
            sim.render(cam, RenderRequest::default())?;
        }
        println!("render {cam} 224x224 RGB+depth: {:.1} fps", frames as f64 / t.elapsed().as_secs_f64());
        let t = Instant::now();
        let seg_frames = 10;
        for _ in 0..seg_frames {
            sim.render(cam, RenderRequest { rgb: false, depth: false, segmentation: true })?;
        }
        println!("segmentation {cam} 224x224 (ray cast): {:.1} fps", seg_frames as f64 / t.elapsed().as_secs_f64());
    }

    let mut ok = 0;
    let trials = 10;
    let t = Instant::now();
    for id in 0..trials {
        sim.reset("tabletop/pick_place", id, id as u64)?;
        if common::pick_and_place(&mut sim)?.success {
            ok += 1;
        }
    }
    let per = t.elapsed().as_secs_f64() / trials as f64;
    println!(
        "scripted pick-and-place: {per:.3} s wall per trial (incl. reset), {ok}/{trials} succeeded, sim time {:.1} s last trial",
        sim.time_s()
    );
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    runtime.block_on(connector_figures(raw, sub))?;
    Ok(())
}

/// `sim.step` through the registry and the simulator thread, and the example graph end to end.
async fn connector_figures(raw_steps_per_s: f64, substeps: usize) -> Result<(), Box<dyn std::error::Error>> {
    let connector = SimConnector::start(SimSpec::parse("tabletop/pick_place/0:1")?)?;
    let mut registry = ToolRegistry::new();
    connector.register_tools(&mut registry)?;
    let registry = Arc::new(registry);
    let ctx = ToolContext::new("bench", registry.clone(), CancellationToken::new());
    // A zero OSC_POSE action is one 20 Hz control step with no rendering: the environment step
    // a policy loop takes.
    let mut action = ValueMap::new();
    action.insert("action".into(), gap_core::Value::from(vec![0.0_f64; 7]));
    let n = 400;
    let t = Instant::now();
    for _ in 0..n {
        registry.call(ctx.clone(), "sim.apply_policy_action", action.clone()).await?;
    }
    let el = t.elapsed().as_secs_f64();
    let physics = (n * substeps) as f64 / el;
    println!(
        "sim.apply_policy_action via the connector: {:.0} control steps/s ({physics:.0} physics steps/s) = {:.2}x raw mj_step",
        n as f64 / el,
        physics / raw_steps_per_s
    );
    // sim.step also returns an observation (both cameras: RGB, depth, segmentation).
    let n = 20;
    let t = Instant::now();
    for _ in 0..n {
        registry.call(ctx.clone(), "sim.step", ValueMap::new()).await?;
    }
    println!("sim.step (with observation) via the connector: {:.1} steps/s", n as f64 / t.elapsed().as_secs_f64());

    let example = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pick_place");
    let trials = 5;
    let mut ok = 0;
    let t = Instant::now();
    for seed in 1..=trials {
        let mut registry = ToolRegistry::new();
        let world = gap_connector_sim::attach(&format!("tabletop/pick_place/{}:{seed}", seed % 10), &mut registry)?;
        let registry = Arc::new(registry);
        let wf = Arc::new(gap_executor::workflow::load_path(&example, &Default::default())?);
        let exec =
            gap_executor::Executor::with_world(registry.clone(), gap_executor::ExecutorOptions::default(), Some(world));
        let trace = Arc::new(gap_executor::trace::Trace::in_memory(vec![]));
        exec.execute(wf, ValueMap::new(), trace, CancellationToken::new()).await;
        let ctx = ToolContext::new("bench", registry.clone(), CancellationToken::new());
        let check = registry.call(ctx, "sim.check_success", ValueMap::new()).await?;
        if check.get("task_completed").and_then(gap_core::Value::as_bool) == Some(true) {
            ok += 1;
        }
    }
    println!(
        "examples/pick_place graph: {:.3} s wall per trial (incl. connector start and reset), {ok}/{trials} succeeded",
        t.elapsed().as_secs_f64() / trials as f64
    );
    Ok(())
}
