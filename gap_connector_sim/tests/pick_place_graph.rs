//! The hand-written graph of `examples/pick_place`, run by the executor against the connector.

use std::time::Duration;

use gap_core::CancellationToken;

use crate::graph_run::{pick_place_dir, run_trial, run_trial_with};

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime")
}

/// The example loads without placeholders, validates and succeeds on a few episodes of both
/// families, judged by `sim.check_success`; its checkpoints pass on the way.
#[test]
fn pick_place_graph_succeeds_and_checkpoints_pass() {
    let rt = runtime();
    let traces = tempfile::tempdir().expect("tmp");
    let mut log = Vec::new();
    let mut ok = 0;
    let specs = ["tabletop/pick_place/1:1", "tabletop/pick_place/7:7", "tabletop/posvar/3:3", "tabletop/posvar/5:5"];
    for (i, spec) in specs.iter().enumerate() {
        let trial = run_trial(&rt, spec, &pick_place_dir(), &traces.path().join(i.to_string())).expect("trial runs");
        if trial.success {
            ok += 1;
            assert!(trial.graph_success, "{trial:?}");
            let names: Vec<&str> = trial.checkpoints.iter().map(|(n, _)| n.as_str()).collect();
            assert_eq!(names, ["is_grasped", "is_in"], "{trial:?}");
            assert!(trial.checkpoints.iter().all(|(_, passed)| *passed), "{trial:?}");
        }
        log.push(format!("{trial:?}"));
    }
    println!("{}", log.join("\n"));
    assert!(ok >= 3, "{ok}/4 succeeded:\n{}", log.join("\n"));
    assert!(traces.path().join("0/dag_trace.json").is_file());
}

/// Cancelling the run mid-way (Ctrl-C) stops the arm at its next control step; the failure end
/// node's recovery still runs with a fresh token, so the gripper ends open and the hand at home.
#[test]
fn cancelled_run_stops_and_recovers() {
    let rt = runtime();
    let traces = tempfile::tempdir().expect("tmp");
    let cancel = CancellationToken::new();
    let fire = cancel.clone();
    rt.spawn(async move {
        tokio::time::sleep(Duration::from_millis(500)).await;
        fire.cancel();
    });
    let trial =
        run_trial_with(&rt, "tabletop/pick_place/2:4", &pick_place_dir(), traces.path(), cancel).expect("trial");
    assert!(trial.cancelled && !trial.success, "{trial:?}");
    assert!(trial.gripper_after > 0.9, "{trial:?}");
    assert!(trial.hand_from_start_m < 0.01, "{trial:?}");
}
