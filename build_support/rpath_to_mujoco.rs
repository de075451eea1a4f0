//! With the `sim` feature the binaries link libmujoco (through gap_connector_sim): embed an
//! rpath to it so they run without `LD_LIBRARY_PATH`. `MUJOCO_DYNAMIC_LINK_DIR` comes from
//! `.cargo/config.toml`; `scripts/setup_mujoco.sh` fills that directory.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=CARGO_FEATURE_SIM");
    if std::env::var_os("CARGO_FEATURE_SIM").is_none() {
        return;
    }
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
