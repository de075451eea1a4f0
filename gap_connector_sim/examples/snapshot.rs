//! Renders both cameras of a task to PNG files: `cargo run -p gap_connector_sim --example
//! snapshot -- <family> <task_id> <seed> <out_dir>`.

use std::path::PathBuf;

use gap_connector_sim::camera::write_png;
use gap_connector_sim::{RenderRequest, Sim, SimConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let family = args.get(1).map_or("tabletop/pick_place", String::as_str);
    let task_id: usize = args.get(2).map_or(Ok(0), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(0), |s| s.parse())?;
    let out = PathBuf::from(args.get(4).map_or("outputs/snapshot", String::as_str));
    std::fs::create_dir_all(&out)?;
    let mut sim = Sim::new(SimConfig { width: 448, height: 448, ..SimConfig::default() })?;
    let task = sim.reset(family, task_id, seed)?.clone();
    println!("{}", task.instruction);
    for cam in sim.camera_names() {
        let f = sim.render(cam, RenderRequest::default())?;
        let path = out.join(format!("{cam}.png"));
        write_png(&path, f.width, f.height, &f.rgb)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
