//! `sim_node` as a separate process, seen from another ROS 2 participant (ros2-client here, the
//! Python `cyclonedds` package in `python_cyclonedds_peer_reads_joint_states_and_images` and
//! `python_cyclonedds_peer_calls_tools_with_the_rmw_cyclonedds_mapping`).
//!
//! Each test runs its own `sim_node` on its own `ROS_DOMAIN_ID`, so tests do not hear each other.

use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use gap_core::types::Se3Pose;
use gap_core::{CancellationToken, Provider, ToolContext, ToolRegistry, Value};
use gap_msgs::control_msgs::action::{FollowJointTrajectory, GripperCommand as GripperCommandAction};
use gap_msgs::control_msgs::{
    FollowJointTrajectoryFeedback, FollowJointTrajectoryGoal, FollowJointTrajectoryResult, GripperCommand,
    GripperCommandFeedback, GripperCommandGoal, GripperCommandResult,
};
use gap_msgs::sensor_msgs::{CameraInfo, Image, JointState};
use gap_msgs::tf2_msgs::TFMessage;
use gap_msgs::trajectory_msgs::JointTrajectoryPoint;
use gap_ros::args::RosArgs;
use gap_ros::node::{GapNode, Wire, qos};
use gap_ros::remote_tools::{self, RemoteOptions};
use gap_ros::testing::{DomainLease, goal_result, send_goal};
use ros2_client::action::GoalStatusEnum;
use ros2_client::qos::History;
use ros2_client::{ActionClient, QosProfile, ServiceMapping, Subscription};

/// The `sim_node` child; killed (and reaped) on drop.
struct SimNode(Child);

impl SimNode {
    fn start(domain: u16, extra: &[&str]) -> SimNode {
        Self::start_with_env(domain, extra, &[])
    }

    /// [`SimNode::start`] with extra environment variables (e.g. `RMW_IMPLEMENTATION`).
    fn start_with_env(domain: u16, extra: &[&str], env: &[(&str, &str)]) -> SimNode {
        let child = Command::new(env!("CARGO_BIN_EXE_sim_node"))
            .args(extra)
            .envs(env.iter().copied())
            .env("ROS_DOMAIN_ID", domain.to_string())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn sim_node");
        SimNode(child)
    }
}

impl Drop for SimNode {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn client_node(domain: u16, name: &str) -> GapNode {
    GapNode::new(name, "/", RosArgs::default(), domain).expect("node")
}

/// Best effort (matches both kinds of publisher), keep last 10.
fn best_effort() -> QosProfile {
    qos::sensor_data().history(History::KeepLast { depth: 10 })
}

fn subscribe<M: gap_msgs::Message>(node: &GapNode, topic: &str, qos: QosProfile) -> Subscription<M> {
    node.subscription::<M>(topic, qos).expect("subscription")
}

async fn first<M: gap_msgs::Message>(sub: &Subscription<M>, within: Duration) -> M {
    tokio::time::timeout(within, sub.async_take()).await.expect("timed out waiting for a sample").expect("read").0
}

/// The newest sample: drains what is queued, or waits for the next one.
async fn latest<M: gap_msgs::Message>(sub: &Subscription<M>, within: Duration) -> M {
    let mut last = None;
    while let Ok(Some((m, _))) = sub.take() {
        last = Some(m);
    }
    match last {
        Some(m) => m,
        None => first(sub, within).await,
    }
}

type Fjt = ActionClient<
    Wire<FollowJointTrajectoryGoal>,
    Wire<FollowJointTrajectoryResult>,
    Wire<FollowJointTrajectoryFeedback>,
>;
type Grip = ActionClient<Wire<GripperCommandGoal>, Wire<GripperCommandResult>, Wire<GripperCommandFeedback>>;

fn arm_of(js: &JointState) -> Vec<f64> {
    (1..=7)
        .map(|i| {
            let n = format!("panda_joint{i}");
            let k = js.name.iter().position(|x| *x == n).expect("joint in state");
            js.position[k]
        })
        .collect()
}

/// Topics, frames and both action servers of `sim_node`, like a real driver.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sim_node_publishes_sensors_and_serves_controllers() {
    let lease = DomainLease::take();
    let domain = lease.id;
    let _sim = SimNode::start(domain, &[]);
    let node = client_node(domain, "sim_node_test_client");
    let js_sub = subscribe::<JointState>(&node, "/joint_states", best_effort());
    let img_sub = subscribe::<Image>(&node, "/agentview/image_raw", best_effort());
    let depth_sub = subscribe::<Image>(&node, "/robot0_eye_in_hand/depth/image_raw", best_effort());
    let info_sub = subscribe::<CameraInfo>(&node, "/agentview/camera_info", best_effort());
    let tf_static_sub = subscribe::<TFMessage>(&node, "/tf_static", qos::latched());

    // Joint states: 9 named joints with positions, velocities, efforts, sim-time stamps.
    let js = first(&js_sub, Duration::from_secs(60)).await;
    assert_eq!(js.name.len(), 9, "{js:?}");
    assert_eq!(js.name[0], "panda_joint1");
    assert_eq!(js.name[8], "panda_finger_joint2");
    assert_eq!((js.position.len(), js.velocity.len(), js.effort.len()), (9, 9, 9));
    assert!(js.header.stamp.as_secs_f64() > 0.0 && js.header.stamp.as_secs_f64() < 1e6, "sim time stamp");

    // Images and camera info.
    let img = first(&img_sub, Duration::from_secs(30)).await;
    assert_eq!((img.width, img.height, img.encoding.as_str(), img.step), (224, 224, "rgb8", 224 * 3));
    assert_eq!(img.data.len(), 150_528);
    assert_eq!(img.header.frame_id, "agentview_optical_frame");
    assert!(img.data.iter().any(|&b| b > 30), "image is black");
    let depth = first(&depth_sub, Duration::from_secs(30)).await;
    assert_eq!((depth.encoding.as_str(), depth.step, depth.data.len()), ("32FC1", 224 * 4, 224 * 224 * 4));
    let d0 = f32::from_le_bytes([depth.data[0], depth.data[1], depth.data[2], depth.data[3]]);
    assert!(d0.is_finite() && d0 > 0.0 && d0 < 50.0, "depth {d0} m");
    let info = first(&info_sub, Duration::from_secs(30)).await;
    assert_eq!((info.width, info.height, info.distortion_model.as_str()), (224, 224, "plumb_bob"));
    assert!(info.k[0] > 100.0 && (info.k[2] - 111.5).abs() < 1e-9 && info.k[8] == 1.0, "{:?}", info.k);
    assert_eq!((info.p[0], info.p[2], info.p[10]), (info.k[0], info.k[2], 1.0));
    assert_eq!(info.header.frame_id, "agentview_optical_frame");

    // Latched static frames.
    let stat = first(&tf_static_sub, Duration::from_secs(10)).await;
    let has = |p: &str, c: &str| stat.transforms.iter().any(|t| t.header.frame_id == p && t.child_frame_id == c);
    assert!(has("world", "base_link") && has("panda_link8", "tool0") && has("world", "agentview_optical_frame"));
    assert!(has("panda_hand", "robot0_eye_in_hand_optical_frame"), "{stat:?}");

    // FollowJointTrajectory: joints in shuffled order, matched by name.
    let fjt: Fjt = node
        .action_client::<FollowJointTrajectory>(
            "/panda_arm_controller/follow_joint_trajectory",
            ServiceMapping::Enhanced,
        )
        .expect("action client");
    let target = [0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5];
    let order = [6usize, 2, 0, 5, 1, 4, 3];
    let mut goal = FollowJointTrajectoryGoal::default();
    goal.trajectory.joint_names = order.iter().map(|k| format!("panda_joint{}", k + 1)).collect();
    goal.trajectory.points.push(JointTrajectoryPoint {
        positions: order.iter().map(|&k| target[k]).collect(),
        time_from_start: gap_msgs::builtin_interfaces::Duration::from_secs_f64(1.5),
        ..Default::default()
    });
    let (id, accepted) = send_goal(&fjt, goal.clone(), 5).await;
    assert!(accepted);
    let (status, result) = goal_result(&fjt, id, Duration::from_secs(30)).await;
    assert_eq!(status, GoalStatusEnum::Succeeded, "{result:?}");
    assert_eq!(result.error_code, FollowJointTrajectoryResult::SUCCESSFUL);
    let js = latest(&js_sub, Duration::from_secs(5)).await;
    let q = arm_of(&js);
    for k in 0..7 {
        assert!((q[k] - target[k]).abs() < 0.03, "joint {k}: {} vs {}", q[k], target[k]);
    }

    // Unknown joints are rejected; a new goal preempts a running one.
    let mut bad = goal.clone();
    bad.trajectory.joint_names[3] = "elbow_joint".into();
    assert!(!send_goal(&fjt, bad, 5).await.1, "a goal with an unknown joint must be rejected");
    let mut slow = goal.clone();
    slow.trajectory.points[0].positions = order.iter().map(|&k| gap_connector_sim::kinematics::PANDA_HOME[k]).collect();
    slow.trajectory.points[0].time_from_start = gap_msgs::builtin_interfaces::Duration::from_secs_f64(4.0);
    let (slow_id, ok) = send_goal(&fjt, slow.clone(), 5).await;
    assert!(ok);
    let slow_result = fjt.async_request_result(slow_id);
    tokio::time::sleep(Duration::from_millis(500)).await;
    slow.trajectory.points[0].time_from_start = gap_msgs::builtin_interfaces::Duration::from_secs_f64(1.0);
    let (fast_id, ok) = send_goal(&fjt, slow, 5).await;
    assert!(ok);
    let (st, Wire(r)) =
        tokio::time::timeout(Duration::from_secs(10), slow_result).await.expect("in time").expect("result");
    assert_eq!(st, GoalStatusEnum::Canceled, "preempted: {r:?}");
    assert_eq!(r.error_code, FollowJointTrajectoryResult::INVALID_GOAL);
    let (st, _) = goal_result(&fjt, fast_id, Duration::from_secs(20)).await;
    assert_eq!(st, GoalStatusEnum::Succeeded);

    // GripperCommand: position is the finger joint position (half width) by default.
    let grip: Grip = node
        .action_client::<GripperCommandAction>("/panda_hand_controller/gripper_cmd", ServiceMapping::Enhanced)
        .expect("action client");
    for want in [0.0, 0.04] {
        let (id, ok) =
            send_goal(&grip, GripperCommandGoal { command: GripperCommand { position: want, max_effort: 10.0 } }, 5)
                .await;
        assert!(ok);
        let (st, r) = goal_result(&grip, id, Duration::from_secs(20)).await;
        assert_eq!(st, GoalStatusEnum::Succeeded, "{r:?}");
        assert!(r.reached_goal && !r.stalled, "{r:?}");
        assert!((r.position - want).abs() < 0.003, "{r:?}");
        let js = latest(&js_sub, Duration::from_secs(5)).await;
        assert!((js.position[7] - want).abs() < 0.004, "finger at {} for {want}", js.position[7]);
    }
}

/// Namespace, node name, remapping and the joint state rate parameter.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sim_node_honours_ros_args_and_rates() {
    let lease = DomainLease::take();
    let domain = lease.id;
    let _sim = SimNode::start(
        domain,
        &[
            "--sim",
            "tabletop/posvar/2:5",
            "--ros-args",
            "-r",
            "__ns:=/robot1",
            "-r",
            "__node:=driver",
            "-r",
            "joint_states:=arm/joint_states",
            "-p",
            "joint_state_rate:=50.0",
            "-p",
            "cameras:=[agentview]",
        ],
    );
    let node = client_node(domain, "sim_node_rate_client");
    let js_sub = subscribe::<JointState>(&node, "/robot1/arm/joint_states", best_effort());
    let img_sub = subscribe::<Image>(&node, "/robot1/agentview/image_raw", best_effort());
    first(&js_sub, Duration::from_secs(60)).await;
    first(&img_sub, Duration::from_secs(30)).await;
    // Count for 3 s.
    let start = Instant::now();
    let (mut n_js, mut n_img) = (0u32, 0u32);
    let mut stamps = Vec::new();
    while start.elapsed() < Duration::from_secs(3) {
        tokio::select! {
            r = js_sub.async_take() => { n_js += 1; stamps.push(r.expect("js").0.header.stamp.as_secs_f64()); }
            r = img_sub.async_take() => { r.expect("img"); n_img += 1; }
            () = tokio::time::sleep(Duration::from_millis(50)) => {}
        }
    }
    let js_hz = f64::from(n_js) / 3.0;
    let img_hz = f64::from(n_img) / 3.0;
    println!("measured over 3 s wall: joint_states {js_hz:.1} Hz, agentview/image_raw {img_hz:.1} Hz");
    // Rates in wall time depend on the machine's load (figures belong in the benches); the
    // stamps are sim time, so the configured 50 Hz shows as their spacing.
    assert!(n_js >= 10 && n_img >= 2, "samples arrived: {n_js} joint states, {n_img} images");
    let mut dt: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(dt.iter().all(|d| *d > 0.0), "stamps increase");
    dt.sort_by(f64::total_cmp);
    let median = dt[dt.len() / 2];
    assert!((median - 0.02).abs() < 0.005, "joint_state stamps {median} s apart, expected 1/50 s");
}

/// `sim_node`'s tools, called from another process: found on `/gap/tool_catalog`, registered as
/// remote tools, called over `CallTool`. The catalog itself (23 tools, ~9 kB of CDR) is a
/// fragmented reliable, transient-local sample; gap_ros's `large_payloads_over_dds` covers big
/// requests and replies.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sim_node_serves_its_tools_over_call_tool() {
    let lease = DomainLease::take();
    let domain = lease.id;
    let _sim = SimNode::start(domain, &[]);
    let node = client_node(domain, "sim_node_tool_client");
    let catalogs = remote_tools::discover_until(&node, Duration::from_secs(60), |c| {
        c.iter().any(|c| c.node == "/sim_node" && !c.tools.is_empty())
    })
    .await
    .expect("discover");
    let catalog = catalogs.into_iter().find(|c| c.node == "/sim_node").expect("sim_node's catalog within 60 s");
    let names: Vec<&str> = catalog.tools.iter().map(|t| t.name.as_str()).collect();
    for t in ["robot.get_ee_pose", "sim.check_success", "perception.locate_object"] {
        assert!(names.contains(&t), "{t} missing from {names:?}");
    }
    let info = catalog.tools.iter().find(|t| t.name == "robot.get_ee_pose").expect("entry");
    assert_eq!(info.service, "/gap/tool/robot/get_ee_pose");

    let mut registry = ToolRegistry::new();
    let options = RemoteOptions { call_timeout: Duration::from_secs(20), ..Default::default() };
    // `robot.*` / `sim.*` are reserved to connectors; the rest (perception.*) are builtin.
    remote_tools::register_remote(&mut registry, &node, &catalog.tools, Provider::Builtin, options).expect("register");
    assert!(matches!(registry.provider("robot.get_ee_pose"), Some(Provider::Connector(_))));
    let registry = Arc::new(registry);
    let call = |tool: &'static str| {
        let r = registry.clone();
        async move { r.call(ToolContext::new("test", r.clone(), CancellationToken::new()), tool, Default::default()).await }
    };

    let out = call("robot.get_ee_pose").await.expect("robot.get_ee_pose");
    let pose = out.get("pose").and_then(Se3Pose::from_value).unwrap_or_else(|| panic!("not a pose: {out:?}"));
    let p = pose.position;
    assert!(p.x > 0.1 && p.x < 1.0 && p.z > 0.0 && p.z < 1.5, "hand at {p:?}");
    let q = pose.rotation;
    assert!(((q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z) - 1.0).abs() < 1e-6, "unit quaternion {q:?}");

    let success = call("sim.check_success").await.expect("sim.check_success");
    assert_eq!(success.get("task_completed"), Some(&Value::Bool(false)), "{success:?}");
    assert!(success.get("reward").and_then(Value::as_f64).is_some(), "{success:?}");
}

/// The command line is gap_ros's: an unknown ROS argument or a bad parameter is a usage error
/// (exit 2) before the simulator starts.
#[test]
fn sim_node_rejects_bad_command_lines() {
    let run = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_sim_node")).args(args).output().expect("run sim_node");
    let out = run(&["--ros-args", "--frobnicate"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown ROS argument '--frobnicate'"), "{out:?}");
    let out = run(&["--ros-args", "-p", "joint_state_rate:=fast"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("parameter `joint_state_rate`"), "{out:?}");
    let out = run(&["--bogus"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown argument `--bogus`"), "{out:?}");
}

/// An independent DDS implementation (Eclipse Cyclone DDS through PyPI `cyclonedds`) receives
/// `sim_node`'s joint states and images by their ROS 2 DDS names. Needs `<repo>/.deps/venv`
/// (`scripts/setup_python.sh`).
#[test]
fn python_cyclonedds_peer_reads_joint_states_and_images() {
    let lease = DomainLease::take();
    let domain = lease.id;
    let _sim = SimNode::start(domain, &[]);
    let lines = run_python_peer("cyclonedds_peer.py", domain, 60);
    let js = lines.iter().find(|v| v["topic"] == "joint_states").expect("joint_states line");
    assert_eq!(js["names"].as_array().map(Vec::len), Some(9), "{js}");
    assert_eq!(js["names"][0], "panda_joint1");
    assert_eq!(js["positions"], 9);
    let img = lines.iter().find(|v| v["topic"] == "agentview/image_raw").expect("image line");
    assert_eq!((img["width"].as_u64(), img["height"].as_u64()), (Some(224), Some(224)), "{img}");
    assert_eq!(img["encoding"], "rgb8");
    assert_eq!(img["len"], 150_528);
    assert_eq!(img["frame_id"], "agentview_optical_frame");
}

type LifecycleClient = ros2_client::Client<
    Wire<gap_msgs::lifecycle_msgs::ChangeStateRequest>,
    Wire<gap_msgs::lifecycle_msgs::ChangeStateResponse>,
>;

/// Asks for `label`; the first request after discovery can be lost, so a missing reply is
/// retried while the node is still in the state the transition starts from.
async fn transition(client: &LifecycleClient, label: &str) -> bool {
    use gap_msgs::lifecycle_msgs::{ChangeStateRequest, Transition};
    for _ in 0..10 {
        let req = ChangeStateRequest { transition: Transition::new(0, label) };
        let id = client.async_send_request(Wire(req)).await.expect("send");
        if let Ok(Ok(Wire(resp))) =
            tokio::time::timeout(Duration::from_secs(3), client.async_receive_response(id)).await
        {
            return resp.success;
        }
    }
    panic!("no answer to {label}");
}

/// Whether a joint state arrives within `within`.
async fn publishes(sub: &Subscription<JointState>, within: Duration) -> bool {
    while sub.take().ok().flatten().is_some() {}
    tokio::time::timeout(within, sub.async_take()).await.is_ok()
}

/// `sim_node -p managed:=true` is a lifecycle node: silent while unconfigured and inactive,
/// publishing and serving its tools while active, silent again after deactivate; `/diagnostics`
/// reports the driver either way.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn managed_sim_node_publishes_only_while_active() {
    use gap_msgs::diagnostic_msgs::DiagnosticArray;
    use gap_msgs::lifecycle_msgs::srv::ChangeState;
    let lease = DomainLease::take();
    let domain = lease.id;
    let _sim = SimNode::start(domain, &["--ros-args", "-p", "managed:=true", "-p", "diagnostic_updater.period:=0.2"]);
    let node = client_node(domain, "lifecycle_operator");
    let js = subscribe::<JointState>(&node, "/joint_states", best_effort());
    let diag = subscribe::<DiagnosticArray>(&node, "/diagnostics", qos::reliable());
    let client: LifecycleClient =
        node.client::<ChangeState>("/sim_node/change_state", ServiceMapping::Enhanced).unwrap();

    let report = tokio::time::timeout(Duration::from_secs(60), async {
        loop {
            let (d, _) = diag.async_take().await.expect("diagnostics");
            // The updater's first report may be diagnostic_updater's "Node starting up".
            let reported = |s: &gap_msgs::diagnostic_msgs::DiagnosticStatus| {
                s.name == "sim_node: driver" && s.values.iter().any(|kv| kv.key == "state")
            };
            if let Some(s) = d.status.into_iter().find(reported) {
                return s;
            }
        }
    })
    .await
    .expect("sim_node: driver on /diagnostics");
    assert!(report.values.iter().any(|kv| kv.key == "state" && kv.value == "unconfigured"), "{report:?}");
    assert!(!publishes(&js, Duration::from_secs(1)).await, "no joint states while unconfigured");

    assert!(transition(&client, "configure").await);
    assert!(!publishes(&js, Duration::from_secs(1)).await, "no joint states while inactive");
    assert!(transition(&client, "activate").await);
    assert!(publishes(&js, Duration::from_secs(10)).await, "joint states once active");
    let catalog = remote_tools::discover_until(&node, Duration::from_secs(20), |c| {
        c.iter().any(|c| c.node == "/sim_node" && !c.tools.is_empty())
    })
    .await
    .unwrap();
    assert!(catalog.iter().any(|c| c.node == "/sim_node" && !c.tools.is_empty()), "tools served while active");

    assert!(transition(&client, "deactivate").await);
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(!publishes(&js, Duration::from_secs(1)).await, "silent again after deactivate");
    assert!(!transition(&client, "deactivate").await, "deactivate from inactive is refused");
}

/// Runs a Python script of `tests/` with `<repo>/.deps/venv` against `domain`; its stdout as
/// JSON lines.
fn run_python_peer(script: &str, domain: u16, seconds: u32) -> Vec<serde_json::Value> {
    run_python_peer_args(script, domain, &[&seconds.to_string()])
}

/// [`run_python_peer`] with the script's arguments after the domain.
fn run_python_peer_args(script: &str, domain: u16, args: &[&str]) -> Vec<serde_json::Value> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let python = root.join(".deps/venv/bin/python");
    assert!(python.exists(), "{} missing: run scripts/setup_python.sh", python.display());
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join(script);
    let out = Command::new(&python).arg(&script).arg(domain.to_string()).args(args).output().expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "peer failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    stdout.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"))).collect()
}

/// Eclipse Cyclone DDS (PyPI `cyclonedds`) as a ROS 2 client on rmw_cyclonedds_cpp would be:
/// it reads the latched `/gap/tool_catalog` and calls `CallTool` services on
/// `rq/gap/tool/…Request` / `rr/gap/tool/…Reply` with rmw_cyclonedds's 16-byte request header
/// in the payload (`sim_node` runs with `RMW_IMPLEMENTATION=rmw_cyclonedds_cpp`, so it serves
/// with `ServiceMapping::Cyclone`). The observation reply (~1.1 MB of msgpack) is a fragmented
/// reliable sample with inline QoS, which the rustdds patch made readable to other DDS
/// implementations. One `call_id` sent three times: the repeat is answered from the first call
/// and the id reused with other arguments is refused.
#[test]
fn python_cyclonedds_peer_calls_tools_with_the_rmw_cyclonedds_mapping() {
    let lease = DomainLease::take();
    let domain = lease.id;
    let _sim = SimNode::start_with_env(domain, &[], &[("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")]);
    let lines = run_python_peer("cyclonedds_tools.py", domain, 90);
    let line = |key: &str, value: &str| {
        lines.iter().find(|v| v[key] == value).unwrap_or_else(|| panic!("no {key}={value} line in {lines:?}"))
    };

    let catalog = line("topic", "gap/tool_catalog");
    assert_eq!(catalog["node"], "/sim_node", "{catalog}");
    assert_eq!(catalog["services"]["robot.get_ee_pose"], "/gap/tool/robot/get_ee_pose");
    assert_eq!(catalog["services"]["robot.get_observation"], "/gap/tool/robot/get_observation");

    let ee = line("tool", "robot.get_ee_pose");
    assert_eq!((&ee["replied"], &ee["ok"]), (&serde_json::json!(true), &serde_json::json!(true)), "{ee}");
    let pose = Se3Pose::from_value(&Value::from(&ee["pose"])).unwrap_or_else(|| panic!("not a pose: {ee}"));
    let p = pose.position;
    assert!(p.x > 0.1 && p.x < 1.0 && p.z > 0.0 && p.z < 1.5, "hand at {p:?}");
    let q = pose.rotation;
    assert!(((q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z) - 1.0).abs() < 1e-6, "unit quaternion {q:?}");

    let obs = line("tool", "robot.get_observation");
    assert_eq!((&obs["replied"], &obs["ok"]), (&serde_json::json!(true), &serde_json::json!(true)), "{obs}");
    // Far more than one UDP datagram (64 KiB), so it arrived in fragments.
    assert!(obs["result_msgpack_len"].as_u64().is_some_and(|n| n > 1_000_000), "{obs}");
    assert_eq!(obs["arms"], 1, "{obs}");
    let cameras = obs["cameras"].as_array().expect("cameras");
    let names: Vec<&str> = cameras.iter().filter_map(|c| c["name"].as_str()).collect();
    assert_eq!(names, ["agentview", "robot0_eye_in_hand"], "{obs}");
    for c in cameras {
        assert_eq!(c["rgb"]["shape"], serde_json::json!([224, 224, 3]), "{c}");
        assert_eq!((c["rgb"]["dtype"].as_str(), c["rgb"]["bytes"].as_u64()), (Some("|u1"), Some(150_528)), "{c}");
        assert_eq!(c["depth"]["shape"], serde_json::json!([224, 224]), "{c}");
        assert_eq!((c["depth"]["dtype"].as_str(), c["depth"]["bytes"].as_u64()), (Some("<f4"), Some(200_704)), "{c}");
        assert_eq!(c["segmentation"]["bytes"], 200_704, "{c}");
        assert_eq!(c["rgb"]["ndarray"], true, "{c}");
    }

    // call_id through the Cyclone header: the server keys calls by this client and reads the id.
    let ids = line("check", "call_id");
    assert_eq!((&ids["replied"], &ids["first_ok"]), (&serde_json::json!(true), &serde_json::json!(true)), "{ids}");
    assert_eq!(ids["repeat_identical"], true, "{ids}");
    assert_eq!(
        (&ids["reused_ok"], ids["reused_error_type"].as_str()),
        (&serde_json::json!(false), Some("BadRequest")),
        "{ids}"
    );
    assert!(ids["reused_error_message"].as_str().is_some_and(|m| m.contains("was already used")), "{ids}");
}

/// The node name and namespace given by `__node` / `__ns` are what other DDS implementations
/// see in `ros_discovery_info` (what `ros2 node list` reads): Cyclone DDS from Python decodes
/// sim_node's entry.
#[test]
fn python_cyclonedds_peer_sees_node_names_in_ros_discovery_info() {
    let lease = DomainLease::take();
    let domain = lease.id;
    let _sim = SimNode::start(domain, &["--ros-args", "-r", "__node:=left_arm_driver", "-r", "__ns:=/cell1"]);
    let lines = run_python_peer_args("cyclonedds_discovery.py", domain, &["60", "left_arm_driver"]);
    let node = lines.iter().find(|l| l["name"] == "left_arm_driver").unwrap_or_else(|| panic!("not seen: {lines:?}"));
    assert_eq!(node["namespace"], "/cell1", "{node}");
    assert!(node["writers"].as_u64().unwrap_or(0) >= 5, "its publishers are listed: {node}");
    assert!(node["readers"].as_u64().unwrap_or(0) >= 1, "its service readers are listed: {node}");
}

/// `sim_node`'s parameters are read-only (read once at start): a `ros2 param set`-equivalent
/// call over DDS is refused with the reason, and the value stays.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sim_node_refuses_to_set_its_read_only_parameters() {
    use gap_msgs::rcl_interfaces::srv::SetParameters;
    use gap_msgs::rcl_interfaces::{Parameter, ParameterType, ParameterValue as Value_, SetParametersRequest};
    let lease = DomainLease::take();
    let _sim = SimNode::start(lease.id, &[]);
    let node = client_node(lease.id, "param_operator");
    let client = node.client::<SetParameters>("/sim_node/set_parameters", ServiceMapping::Enhanced).unwrap();
    let value = Value_ { r#type: ParameterType::PARAMETER_DOUBLE, double_value: 200.0, ..Default::default() };
    let req = SetParametersRequest { parameters: vec![Parameter { name: "joint_state_rate".into(), value }] };
    let reply = tokio::time::timeout(Duration::from_secs(60), async {
        loop {
            let id = client.async_send_request(Wire(req.clone())).await.expect("send");
            if let Ok(Ok(Wire(r))) =
                tokio::time::timeout(Duration::from_secs(2), client.async_receive_response(id)).await
            {
                return r;
            }
        }
    })
    .await
    .expect("set_parameters answered");
    assert_eq!(reply.results.len(), 1);
    assert!(!reply.results[0].successful, "{reply:?}");
    assert!(reply.results[0].reason.contains("read-only"), "{reply:?}");
}
