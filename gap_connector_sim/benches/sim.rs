//! Throughput figures of the simulator: raw `mj_step`, control steps through the `Sim` API,
//! render fps per camera (224×224 RGB+depth), and the wall time of a scripted pick-and-place.
//!
//! Run: `cargo bench -p gap_connector_sim --bench sim`.

#[path = "../tests/common.rs"]
mod common;

use std::time::Instant;

use gap_connector_sim::{RenderRequest, Sim, SimConfig};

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
    Ok(())
}
