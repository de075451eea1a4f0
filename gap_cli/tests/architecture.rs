//! Layering: ARCHITECTURE.md lists every crate of the workspace, and the core, the in-process
//! tools and the executor library depend on no connector, ROS or MuJoCo crate.

use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

fn manifest(krate: &str) -> toml::Table {
    let text = std::fs::read_to_string(root().join(krate).join("Cargo.toml")).unwrap();
    text.parse().unwrap()
}

fn members() -> Vec<String> {
    let ws = manifest(".");
    ws["workspace"]["members"].as_array().unwrap().iter().map(|m| m.as_str().unwrap().to_string()).collect()
}

/// Non-optional dependencies of a crate.
fn required_deps(krate: &str) -> Vec<String> {
    let m = manifest(krate);
    let deps = m.get("dependencies").and_then(|d| d.as_table()).cloned().unwrap_or_default();
    deps.into_iter()
        .filter(|(_, v)| !v.get("optional").and_then(|o| o.as_bool()).unwrap_or(false))
        .map(|(k, _)| k)
        .collect()
}

#[test]
fn architecture_table_lists_every_crate() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    for member in members() {
        assert!(doc.contains(&format!("| `{member}` |")), "ARCHITECTURE.md has no row for {member}");
        assert!(root().join(&member).join("package.xml").is_file(), "{member} has no package.xml");
        let lib = root().join(&member).join("src/lib.rs");
        if lib.is_file() {
            assert!(
                std::fs::read_to_string(&lib).unwrap().starts_with("//!"),
                "{member}/src/lib.rs must start with a doc comment"
            );
        }
    }
}

#[test]
fn core_and_executor_do_not_depend_on_connectors_ros_or_mujoco() {
    let forbidden = ["gap_connector_sim", "gap_connector_real", "ros2-client", "rustdds", "mujoco-rs"];
    for krate in ["gap_core", "gap_tools", "gap_executor"] {
        for dep in required_deps(krate) {
            assert!(!forbidden.contains(&dep.as_str()), "{krate} must not depend on {dep}");
        }
    }
    let lib_sources = std::fs::read_dir(root().join("gap_executor/src")).unwrap();
    for entry in lib_sources {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path).unwrap();
            let code = text.lines().filter(|l| !l.trim_start().starts_with("//"));
            for line in code {
                assert!(
                    !line.contains("gap_connector_sim::"),
                    "{} (library code) names the simulator: {line}",
                    path.display()
                );
            }
        }
    }
}
