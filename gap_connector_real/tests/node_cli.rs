//! `real_connector_node`'s command line: the config from `--config` or `-p config:=`, usage
//! errors exit 2 with a message naming what is wrong (no DDS needed: the config is read first).

use std::process::Command;

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_real_connector_node"))
        .args(args)
        .env("ROS_DOMAIN_ID", "231")
        .output()
        .expect("run real_connector_node");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn usage_and_config_errors_exit_2() {
    let (code, err) = run(&[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("no config given") && err.contains("usage:"), "{err}");
    let (code, err) = run(&["--config", "/nonexistent/robot.yaml"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("/nonexistent/robot.yaml: cannot read the config"), "{err}");
    let (code, err) = run(&["--ros-args", "-p", "config:=/nonexistent/other.yaml"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("/nonexistent/other.yaml"), "the parameter is used: {err}");
    let (code, err) = run(&["--frobnicate"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("unknown argument `--frobnicate`"), "{err}");
    let (code, err) = run(&["--ros-args", "-p", "speed:=3"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("unknown parameter `speed`"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("robot.yaml");
    std::fs::write(
        &bad,
        "urdf: x.urdf\nbase_frame: a\nee_frame: b\narm:\n  joints: [j]\n  trajectory_action: /c\n  speed: 2\n",
    )
    .unwrap();
    let (code, err) = run(&["--config", bad.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(err.contains("robot.yaml: arm: unknown field `speed`"), "{err}");
    // A config whose URDF is missing names the key.
    std::fs::write(&bad, "urdf: x.urdf\nbase_frame: a\nee_frame: b\narm:\n  joints: [j]\n  trajectory_action: /c\n")
        .unwrap();
    let (code, err) = run(&["--config", bad.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("robot.yaml: urdf: cannot read"), "{err}");
    let (code, out) = (run(&["--help"]).0, "");
    assert_eq!(code, Some(0), "{out}");
}
