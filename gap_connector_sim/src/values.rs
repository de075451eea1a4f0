//! Conversions between the simulator's types and gap [`Value`]s: poses, camera frames, arm
//! states, and the error mapping of tool calls.

use gap_core::types::{Quaternion, Se3Pose, Vec3};
use gap_core::{FailureKind, NdArray, ToolError, Value, ValueMap};

use crate::camera::CameraFrame;
use crate::error::SimError;
use crate::kinematics::ARM_DOF;
use crate::pose::Pose;
use crate::sim::Sim;

/// `{position:{x,y,z}, rotation:{w,x,y,z}}`.
pub fn pose_value(p: &Pose) -> Value {
    let [x, y, z] = p.position;
    let [qw, qx, qy, qz] = p.rotation_wxyz;
    Se3Pose { position: Vec3 { x, y, z }, rotation: Quaternion { w: qw, x: qx, y: qy, z: qz } }.to_value()
}

/// A pose from `{position, rotation}` (or `{pose: {...}}`).
pub fn pose_from(v: &Value) -> Option<Pose> {
    let p = Se3Pose::from_value(v)?;
    Some(Pose::new([p.position.x, p.position.y, p.position.z], p.rotation.to_wxyz()))
}

/// `{x, y, z}` from a point.
pub fn vec3_value(p: [f64; 3]) -> Value {
    Vec3 { x: p[0], y: p[1], z: p[2] }.to_value()
}

/// Maps a simulator error to the tool error graphs route on: unreachable poses are
/// `PlanningFailed`, bad values are argument errors, an interrupted motion is a cancellation.
pub fn tool_error(tool: &str, e: SimError) -> ToolError {
    match e {
        SimError::Unreachable { detail } => {
            ToolError::of_kind(FailureKind::Planning, tool, format!("Target pose is unreachable: {detail}"))
        }
        SimError::InvalidArgument { .. } => ToolError::argument(tool, e.to_string()),
        SimError::Interrupted { .. } => ToolError::Cancelled,
        other => ToolError::failed(tool, other.to_string()),
    }
}

fn array_error(tool: &str) -> impl Fn(gap_core::value::ArrayError) -> ToolError + '_ {
    move |e| ToolError::failed(tool, format!("image buffer has the wrong size: {e}"))
}

/// `CameraFrame{name, rgb uint8 H×W×3, depth float32 H×W, segmentation int32 H×W,
/// intrinsics float64 3×3, pose}`; images that were not rendered are left out.
pub fn camera_value(f: &CameraFrame, tool: &str) -> Result<Value, ToolError> {
    let (h, w) = (f.height, f.width);
    let mut m = ValueMap::new();
    m.insert("name".into(), Value::from(f.name.as_str()));
    if !f.rgb.is_empty() {
        let rgb = NdArray::from_u8(vec![h, w, 3], f.rgb.clone()).map_err(array_error(tool))?;
        m.insert("rgb".into(), rgb.into());
    }
    if !f.depth.is_empty() {
        let depth = NdArray::from_f32(vec![h, w], &f.depth).map_err(array_error(tool))?;
        m.insert("depth".into(), depth.into());
    }
    if !f.segmentation.is_empty() {
        let seg = NdArray::from_i32(vec![h, w], &f.segmentation).map_err(array_error(tool))?;
        m.insert("segmentation".into(), seg.into());
    }
    let k: Vec<f64> = f.intrinsics.iter().flatten().copied().collect();
    let k = NdArray::from_f64(vec![3, 3], &k).map_err(array_error(tool))?;
    m.insert("intrinsics".into(), k.into());
    m.insert("pose".into(), pose_value(&f.pose));
    Ok(Value::Map(m))
}

/// `ArmState{joint_state:{positions, names}, gripper_fraction, ee_pose, gripper_qpos}` (the 7
/// arm joints; the fingers are in `gripper_qpos`, metres each).
pub fn arm_value(sim: &Sim) -> Value {
    let js = sim.joint_state();
    let names: Vec<Value> = js.names[..ARM_DOF].iter().map(|n| Value::from(n.as_str())).collect();
    let joint_state =
        Value::map([("positions", Value::from(js.positions[..ARM_DOF].to_vec())), ("names", Value::List(names))]);
    Value::map([
        ("joint_state", joint_state),
        ("gripper_fraction", Value::from(sim.gripper_fraction())),
        ("ee_pose", pose_value(&sim.ee_pose())),
        ("gripper_qpos", Value::from(sim.gripper_qpos().to_vec())),
    ])
}
