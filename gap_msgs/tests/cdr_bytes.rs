//! CDR bytes against an independent encoder: PyPI `rosbags` (Jazzy type store), both ways.
//! Needs `<repo>/.deps/venv` (`scripts/setup_python.sh`, which installs rosbags==0.11.9).

use std::path::Path;
use std::process::Command;

use gap_msgs::builtin_interfaces::{Duration, Time};
use gap_msgs::control_msgs::*;
use gap_msgs::gap::*;
use gap_msgs::geometry_msgs::*;
use gap_msgs::rcl_interfaces::*;
use gap_msgs::sensor_msgs::*;
use gap_msgs::std_msgs::Header;
use gap_msgs::tf2_msgs::TFMessage;
use gap_msgs::trajectory_msgs::*;
use gap_msgs::{Bytes, Message, cdr};

type Check = Box<dyn Fn(&[u8]) -> Result<(), String>>;

pub struct Case {
    type_name: &'static str,
    json: serde_json::Value,
    cdr: Vec<u8>,
    /// Decodes bytes with gap's decoder and compares with the original value.
    check: Check,
}

pub fn case<T: Message>(value: T) -> Case {
    let cdr = cdr::to_vec(&value).unwrap();
    let back: T = cdr::from_slice(&cdr).unwrap_or_else(|e| panic!("{}: own round trip: {e}", T::TYPE_NAME));
    assert_eq!(back, value, "{}: own round trip", T::TYPE_NAME);
    Case {
        type_name: T::TYPE_NAME,
        json: serde_json::to_value(&value).unwrap(),
        cdr,
        check: Box::new(move |bytes| {
            let decoded: T = cdr::from_slice(bytes).map_err(|e| e.to_string())?;
            if decoded == value { Ok(()) } else { Err(format!("decoded {decoded:?}")) }
        }),
    }
}

fn header(frame: &str) -> Header {
    Header { stamp: Time { sec: 1_700_000_123, nanosec: 456_789 }, frame_id: frame.into() }
}

fn q() -> Quaternion {
    Quaternion { x: 0.1, y: -0.2, z: 0.3, w: 0.927_361_849_549_570_3 }
}

fn transform(x: f64) -> Transform {
    Transform { translation: Vector3 { x, y: -2.5, z: 1e-9 }, rotation: q() }
}

fn twist(s: f64) -> Twist {
    Twist { linear: Vector3 { x: s, y: 0.0, z: -s }, angular: Vector3 { x: 0.5, y: s * 2.0, z: 0.0 } }
}

fn point(t: f64) -> JointTrajectoryPoint {
    JointTrajectoryPoint {
        positions: vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        velocities: vec![0.1; 7],
        accelerations: vec![],
        effort: vec![1.5],
        time_from_start: Duration::from_secs_f64(t),
    }
}

fn multi_point(t: f64) -> MultiDOFJointTrajectoryPoint {
    MultiDOFJointTrajectoryPoint {
        transforms: vec![transform(t), transform(-t)],
        velocities: vec![twist(t)],
        accelerations: vec![],
        time_from_start: Duration::from_secs_f64(t),
    }
}

fn node_event(seq: u64) -> NodeEvent {
    NodeEvent {
        stamp: Time { sec: 12, nanosec: 3 },
        run_id: "run-20250101-abc".into(),
        seq,
        event_type: NodeEvent::EVENT_NODE_STARTED.into(),
        node_id: "n1".into(),
        node_name: "pick".into(),
        status: "running".into(),
        detail_json: r#"{"tool":"robot.move_to","ü":"é"}"#.into(),
    }
}

fn int_param(name: &str, value: i64) -> Parameter {
    Parameter {
        name: name.into(),
        value: ParameterValue { r#type: ParameterType::PARAMETER_INTEGER, integer_value: value, ..Default::default() },
    }
}

/// A 640×480 RGB image with varied bytes.
pub fn big_image() -> Image {
    let (w, h) = (640u32, 480u32);
    let data: Vec<u8> = (0..(w * h * 3) as usize).map(|i| (i * 7 % 251) as u8).collect();
    Image {
        header: header("camera_color_optical_frame"),
        height: h,
        width: w,
        encoding: image_encodings::RGB8.into(),
        is_bigendian: 0,
        step: w * 3,
        data: Bytes(data),
    }
}

fn cases() -> Vec<Case> {
    vec![
        case(Time { sec: -2, nanosec: 300_000_000 }),
        case(Duration { sec: 5, nanosec: 1 }),
        case(header("")),
        case(header("base_link")),
        case(Point { x: 1.0, y: -2.0, z: 3.5 }),
        case(Vector3 { x: 0.0, y: 1e300, z: -0.0 }),
        case(q()),
        case(Pose { position: Point { x: 0.4, y: 0.0, z: 0.3 }, orientation: q() }),
        case(PoseStamped { header: header("world"), pose: Pose::default() }),
        case(transform(1.0)),
        case(TransformStamped {
            header: header("world"),
            child_frame_id: "base_link".into(),
            transform: transform(0.25),
        }),
        case(twist(1.5)),
        case(big_image()),
        // Odd sizes: the f64 arrays after `encoding`/`data` must realign.
        case(Image {
            header: header("d"),
            height: 1,
            width: 1,
            encoding: "32FC1".into(),
            is_bigendian: 1,
            step: 4,
            data: Bytes(vec![1, 2, 3]),
        }),
        case(RegionOfInterest { x_offset: 1, y_offset: 2, height: 3, width: 4, do_rectify: true }),
        case(CameraInfo {
            header: header("wrist_camera_optical"),
            height: 480,
            width: 640,
            distortion_model: distortion_models::PLUMB_BOB.into(),
            d: vec![0.1, -0.05, 0.0, 0.0, 0.001],
            k: [600.0, 0.0, 320.0, 0.0, 600.0, 240.0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [600.0, 0.0, 320.0, 0.0, 0.0, 600.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 2,
            roi: RegionOfInterest { x_offset: 5, y_offset: 6, height: 7, width: 8, do_rectify: false },
        }),
        case(JointState {
            header: header("x"),
            name: (1..=7).map(|i| format!("fr3_joint{i}")).chain(["fr3_finger_joint1".into()]).collect(),
            position: vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.04],
            velocity: vec![0.0; 8],
            effort: vec![],
        }),
        case(point(1.5)),
        case(JointTrajectory {
            header: header("base"),
            joint_names: vec!["a".into(), "bb".into(), "ccc".into()],
            points: vec![point(0.5), point(1.0)],
        }),
        case(multi_point(0.75)),
        case(MultiDOFJointTrajectory {
            header: header("odom"),
            joint_names: vec!["base".into()],
            points: vec![multi_point(0.1), multi_point(0.2)],
        }),
        case(JointTolerance { name: "j1".into(), position: 0.01, velocity: -1.0, acceleration: 0.0 }),
        case(JointComponentTolerance {
            joint_name: "base".into(),
            component: JointComponentTolerance::ROTATION,
            position: 0.1,
            velocity: 0.0,
            acceleration: 0.3,
        }),
        case(GripperCommand { position: 0.04, max_effort: 70.0 }),
        case(FollowJointTrajectoryGoal {
            trajectory: JointTrajectory {
                header: header(""),
                joint_names: vec!["fr3_joint1".into(), "fr3_joint2".into()],
                points: vec![point(1.0), point(2.0)],
            },
            multi_dof_trajectory: MultiDOFJointTrajectory::default(),
            path_tolerance: vec![JointTolerance { name: "fr3_joint1".into(), position: 0.1, ..Default::default() }],
            component_path_tolerance: vec![],
            goal_tolerance: vec![JointTolerance { name: "fr3_joint2".into(), position: 0.01, ..Default::default() }],
            component_goal_tolerance: vec![JointComponentTolerance { component: 1, ..Default::default() }],
            goal_time_tolerance: Duration { sec: 0, nanosec: 500_000_000 },
        }),
        case(FollowJointTrajectoryResult {
            error_code: FollowJointTrajectoryResult::GOAL_TOLERANCE_VIOLATED,
            error_string: "fr3_joint4 off by 0.2 rad".into(),
        }),
        case(FollowJointTrajectoryFeedback {
            header: header("f"),
            joint_names: vec!["j".into()],
            desired: point(0.1),
            actual: point(0.2),
            error: JointTrajectoryPoint::default(),
            multi_dof_joint_names: vec![],
            multi_dof_desired: multi_point(0.3),
            multi_dof_actual: MultiDOFJointTrajectoryPoint::default(),
            multi_dof_error: MultiDOFJointTrajectoryPoint::default(),
        }),
        case(GripperCommandGoal { command: GripperCommand { position: 0.0, max_effort: 20.0 } }),
        case(GripperCommandResult { position: 0.011, effort: 19.5, stalled: true, reached_goal: false }),
        case(GripperCommandFeedback { position: 0.02, effort: 3.0, stalled: false, reached_goal: true }),
        case(TFMessage {
            transforms: vec![
                TransformStamped {
                    header: header("world"),
                    child_frame_id: "base_link".into(),
                    transform: transform(0.0),
                },
                TransformStamped {
                    header: header("base_link"),
                    child_frame_id: "tool0".into(),
                    transform: transform(1.0),
                },
            ],
        }),
        case(Log {
            stamp: Time { sec: 1, nanosec: 2 },
            level: Log::WARN,
            name: "gap_sim".into(),
            msg: "joint limit near".into(),
            file: "sim.rs".into(),
            function: "step".into(),
            line: 42,
        }),
        case(int_param("rate", 30)),
        case(ParameterValue {
            r#type: ParameterType::PARAMETER_BYTE_ARRAY,
            // rosbags reads `byte` back as int8: bytes ≥ 128 would compare as negative numbers.
            byte_array_value: Bytes(vec![0, 1, 127]),
            ..Default::default()
        }),
        case(ParameterValue {
            r#type: ParameterType::PARAMETER_STRING_ARRAY,
            string_array_value: vec!["wrist".into(), "agentview".into()],
            double_array_value: vec![0.5],
            bool_array_value: vec![true, false],
            integer_array_value: vec![-1, 1 << 40],
            ..Default::default()
        }),
        case(FloatingPointRange { from_value: 0.0, to_value: 1.0, step: 0.25 }),
        case(IntegerRange { from_value: -5, to_value: 5, step: 1 }),
        case(ParameterDescriptor {
            name: "camera_rate".into(),
            r#type: ParameterType::PARAMETER_DOUBLE,
            description: "Camera frames per second".into(),
            additional_constraints: "> 0".into(),
            read_only: true,
            dynamic_typing: false,
            floating_point_range: vec![FloatingPointRange { from_value: 0.1, to_value: 60.0, step: 0.0 }],
            integer_range: vec![],
        }),
        case(SetParametersResult { successful: false, reason: "parameter 'x' is read-only".into() }),
        case(ListParametersResult { names: vec!["a.b".into(), "c".into()], prefixes: vec!["a".into()] }),
        case(ParameterEvent {
            stamp: Time { sec: 5, nanosec: 6 },
            node: "/gap_tool_server".into(),
            new_parameters: vec![],
            changed_parameters: vec![int_param("rate", 5)],
            deleted_parameters: vec![int_param("old", 1)],
        }),
        case(ListParametersRequest { prefixes: vec!["camera".into()], depth: ListParametersRequest::DEPTH_RECURSIVE }),
        case(ListParametersResponse { result: ListParametersResult { names: vec!["x".into()], prefixes: vec![] } }),
        case(GetParametersRequest { names: vec!["a".into(), "b".into()] }),
        case(GetParametersResponse { values: vec![int_param("a", 1).value, ParameterValue::default()] }),
        case(GetParameterTypesRequest { names: vec!["a".into()] }),
        case(GetParameterTypesResponse { types: Bytes(vec![ParameterType::PARAMETER_INTEGER, 0]) }),
        case(DescribeParametersRequest { names: vec!["a".into()] }),
        case(DescribeParametersResponse { descriptors: vec![ParameterDescriptor::default()] }),
        case(SetParametersRequest { parameters: vec![int_param("a", 2), int_param("b", 3)] }),
        case(SetParametersResponse {
            results: vec![
                SetParametersResult { successful: true, reason: String::new() },
                SetParametersResult { successful: false, reason: "no".into() },
            ],
        }),
        case(SetParametersAtomicallyRequest { parameters: vec![int_param("a", 2)] }),
        case(SetParametersAtomicallyResponse {
            result: SetParametersResult { successful: true, reason: String::new() },
        }),
        // gap's own.
        case(ToolInfo {
            name: "robot.get_ee_pose".into(),
            description: "End-effector pose in the world frame".into(),
            input_schema_json: r#"{"type":"object","properties":{}}"#.into(),
            tags: vec!["perception".into(), "privileged".into()],
            service: "/gap/tool/robot/get_ee_pose".into(),
        }),
        case(ToolCatalog {
            stamp: Time { sec: 3, nanosec: 4 },
            node: "/gap_sim".into(),
            tools: vec![ToolInfo { name: "sim.reset".into(), ..Default::default() }, ToolInfo::default()],
        }),
        case(node_event(7)),
        case(NodeEventArray {
            header: header(""),
            run_id: "r".into(),
            step: 3,
            events: vec![node_event(1), node_event(2)],
        }),
        case(PolicyAction {
            header: header("world"),
            semantics: PolicyAction::SEMANTICS_JOINT_POSITION.into(),
            names: vec!["panda_joint1".into(), "gripper".into()],
            data: vec![0.25, -1.5],
        }),
        case(EpisodeEvent {
            header: header(""),
            event: EpisodeEvent::EVENT_END.into(),
            episode_index: 4,
            task: "put the red cube in the basket".into(),
            family: "tabletop/pick_place".into(),
            seed: 1 << 40,
            success: true,
            reason: String::new(),
        }),
        case(CallToolRequest {
            tool: "robot.move_to".into(),
            args_json: r#"{"pose":{"position":[0.4,0,0.3]}}"#.into(),
            args_msgpack: Bytes(vec![0x81, 0xa1, 0x61, 0x01, 0xff]),
            call_id: "5f0c2b1e-8d4a-4f7e-9b3a-2c6d1e0f9a87".into(),
        }),
        case(CallToolRequest { tool: "robot.get_ee_pose".into(), ..Default::default() }),
        case(CallToolResponse {
            ok: false,
            result_json: String::new(),
            result_msgpack: Bytes::new(),
            error_type: "PlanningFailed".into(),
            error_message: "unreachable".into(),
        }),
        case(CallToolResponse { result_msgpack: Bytes(vec![1, 2, 3, 4, 5]), ..CallToolResponse::success("{}") }),
        case(RunGraphGoal {
            workflow_path: "examples/pick_place/workflow.yaml".into(),
            inputs_json: r#"{"object":"red_cube"}"#.into(),
            set: vec!["speed=0.5".into(), "basket=left".into()],
            checkpoints: "warn".into(),
        }),
        case(RunGraphResult {
            status: RunGraphResult::STATUS_FAILURE,
            success: false,
            end_node: "failed".into(),
            failed_node: "grasp".into(),
            outputs_json: "{}".into(),
            error: String::new(),
            trace_dir: "/tmp/trace".into(),
            run_id: "r1".into(),
            duration_s: 12.5,
        }),
        case(RunGraphFeedback { event: node_event(9) }),
    ]
    .into_iter()
    .chain(crate::lifecycle_diagnostic_msgs::cases())
    .collect()
}

fn interface_texts() -> (serde_json::Map<String, serde_json::Value>, serde_json::Map<String, serde_json::Value>) {
    // Standard types (checked against the store) and the ones rosbags must learn from our text.
    let mut standard = serde_json::Map::new();
    let mut extra = serde_json::Map::new();
    for e in crate::msg_fields::entries() {
        let text = serde_json::Value::String(e.msg_text.to_string());
        // rosbags' store has no service types: register those from our text too.
        let is_srv = e.type_name.contains("/srv/");
        if e.type_name.starts_with("gap_msgs/") || e.type_name.starts_with("control_msgs/") || is_srv {
            extra.insert(e.type_name.into(), text);
        } else {
            standard.insert(e.type_name.into(), text);
        }
    }
    (standard, extra)
}

#[test]
fn cdr_bytes_match_rosbags_both_ways() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let python = repo.join(".deps/venv/bin/python");
    assert!(python.is_file(), "{} is missing: run scripts/setup_python.sh", python.display());
    let cases = cases();
    let (standard, interfaces) = interface_texts();
    let doc = serde_json::json!({
        "standard": standard,
        "interfaces": interfaces,
        "cases": cases.iter().map(|c| serde_json::json!({
            "type": c.type_name,
            "value": c.json,
            "cdr": c.cdr.iter().map(|b| format!("{b:02x}")).collect::<String>(),
        })).collect::<Vec<_>>(),
    });
    let dir = std::env::temp_dir().join(format!("gap_msgs_cdr_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (input, output) = (dir.join("cases.json"), dir.join("rosbags.json"));
    std::fs::write(&input, serde_json::to_vec(&doc).unwrap()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/rosbags_check.py");
    let out = Command::new(&python).arg(&script).arg(&input).arg(&output).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "rosbags check failed:\n{stderr}");
    // And the other way: gap decodes rosbags' bytes to the same values.
    let theirs: Vec<Option<String>> = serde_json::from_slice(&std::fs::read(&output).unwrap()).unwrap();
    assert_eq!(theirs.len(), cases.len());
    for (c, hex) in cases.iter().zip(theirs) {
        let hex = hex.unwrap_or_else(|| panic!("{}: no rosbags bytes", c.type_name));
        let bytes: Vec<u8> =
            (0..hex.len()).step_by(2).map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap()).collect();
        (c.check)(&bytes).unwrap_or_else(|e| panic!("{}: gap cannot decode rosbags' bytes: {e}", c.type_name));
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{}", stderr.trim());
}

/// An `io::Write` that counts `write` calls.
struct CountingWriter {
    bytes: Vec<u8>,
    writes: usize,
}

impl std::io::Write for CountingWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writes += 1;
        self.bytes.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn image_data_is_written_in_one_piece_not_per_element() {
    let image = big_image();
    let mut w = CountingWriter { bytes: Vec::new(), writes: 0 };
    cdr::to_writer(&mut w, &image).unwrap();
    // Per-element encoding would make ≥ 921 600 calls; a byte string is one copy plus a few for
    // the header fields.
    assert!(w.writes < 40, "{} write calls for one image", w.writes);
    assert_eq!(w.bytes, cdr::to_vec(&image).unwrap());
    // encapsulation 4 | stamp 8 | frame_id 4+27, pad 1 | height 4 | width 4 | encoding 4+5 |
    // is_bigendian 1, pad 2 | step 4 | data 4+921600
    assert_eq!(w.bytes.len(), 4 + 8 + 4 + 27 + 1 + 4 + 4 + 4 + 5 + 1 + 2 + 4 + 4 + 921_600);
    let back: Image = cdr::from_slice(&w.bytes).unwrap();
    assert_eq!(back.data.len(), 640 * 480 * 3);
}

#[test]
fn cdr_layout_details() {
    // Header: CDR_LE; alignment counts from after it (the f64 is at payload offset 0).
    let b = cdr::to_vec(&Point { x: 1.0, y: 0.0, z: 0.0 }).unwrap();
    assert_eq!(&b[..4], &cdr::CDR_LE_HEADER);
    assert_eq!(&b[4..12], &1.0f64.to_le_bytes());
    assert_eq!(b.len(), 4 + 24);
    // Strings count their NUL terminator.
    let b = cdr::to_vec(&Header { stamp: Time::default(), frame_id: "ab".into() }).unwrap();
    assert_eq!(&b[4..], &[0, 0, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]);
    // Big-endian input decodes too.
    let be = [0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 6];
    assert_eq!(cdr::from_slice::<Time>(&be).unwrap(), Time { sec: 5, nanosec: 6 });
    assert!(matches!(cdr::from_slice::<Time>(&[0, 1]), Err(cdr::Error::MissingHeader)));
    assert!(matches!(
        cdr::from_slice::<Time>(&[0, 7, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]),
        Err(cdr::Error::UnsupportedEncapsulation(_))
    ));
    assert!(cdr::from_slice::<Time>(&[0, 1, 0, 0, 1, 0, 0]).is_err());
    // Up to 3 bytes of end padding are accepted (some RMWs pad to a multiple of 4), more are not.
    assert!(
        cdr::from_slice::<GripperCommandResult>(
            &[&cdr::to_vec(&GripperCommandResult::default()).unwrap()[..], &[0, 0]].concat()
        )
        .is_ok()
    );
    assert!(cdr::from_slice::<Time>(&[0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 9, 9, 9, 9]).is_err());
}
