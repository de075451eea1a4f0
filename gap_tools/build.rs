//! The tests render scenes through the dev-dependency `gap_connector_sim`, which links libmujoco
//! dynamically: embed an rpath to it in the test binaries so they run without
//! `LD_LIBRARY_PATH`. `MUJOCO_DYNAMIC_LINK_DIR` comes from `.cargo/config.toml`;
//! `scripts/setup_mujoco.sh` fills that directory. The library itself links no MuJoCo.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg-tests=-Wl,-rpath,{dir}");
    }
}
