//! Link-time setup: embed an rpath to the libmujoco directory so binaries and tests run without
//! `LD_LIBRARY_PATH`, and fail early with a pointer to the setup script when the library is missing.

use std::path::PathBuf;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-changed=build.rs");
    let dir = match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(d) => PathBuf::from(d),
        Err(_) => {
            let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
            manifest.join("../.deps/mujoco/lib")
        }
    };
    let lib = dir.join("libmujoco.so");
    if !lib.exists() {
        println!(
            "cargo::error=libmujoco 3.17.0 not found at {}; run scripts/setup_mujoco.sh from the \
             repository root (it fetches the PyPI mujoco==3.17.0 wheel into .deps/mujoco)",
            lib.display()
        );
        return;
    }
    let abs = dir.canonicalize().unwrap_or(dir);
    println!("cargo::rerun-if-changed={}", lib.display());
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", abs.display());
}
