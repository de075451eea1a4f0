// Plans a top-down grasp from an object's box.
//
// inputs: obb (OrientedBoundingBox, world), hand (Se3Pose of panda_hand now);
//         optional target + camera: first re-locate the target with that camera (the wrist
//         camera from above the object) and keep the sharper footprint when it agrees.
// returns: pregrasp_pose (fingertip-centre pose 12 cm above the grasp, for go_to_pose with
//          tcp_offset [0, 0, -0.1034]), grasp_pose and lift_pose (panda_hand poses for
//          go_to_pose_cartesian), yaw (rad), grasp_z (m), source (which camera's box was used).

// Tunables, metres (a function: the runtime does not run top-level statements).
fn settings() {
    #{
        tcp_depth: 0.1034,      // panda_hand origin to the fingertip centre
        pregrasp_up: 0.12,      // approach height above the grasp point
        lift_up: 0.20,          // lift height
        grip_below_top: 0.025,  // how far below the top the fingertips close
        min_grasp_z: 0.028,     // fingertips stay this high above the table
        max_refine_shift: 0.03, // a closer view further off than this is ignored
        square_slack: 0.008     // footprints this close to square may be gripped either way
    }
}

fn signature() {
    #{
        inputs: #{obb: "OrientedBoundingBox", hand: "Se3Pose", target: "Optional[str]", camera: "Optional[str]"},
        outputs: #{pregrasp_pose: "Se3Pose", grasp_pose: "Se3Pose", lift_pose: "Se3Pose",
                   yaw: "float", grasp_z: "float", source: "str"}
    }
}

// Rotation about world z of a quaternion's x axis.
fn yaw_of(q) {
    atan(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

// Wraps an angle into (-period/2, period/2].
fn wrap(a, period) {
    let w = a % period;
    if w > period / 2.0 { w -= period; }
    if w <= -period / 2.0 { w += period; }
    w
}

// The gripper points down with its x axis at `yaw`: Rz(yaw) * Rx(pi).
fn down(yaw) {
    #{w: 0.0, x: cos(yaw / 2.0), y: sin(yaw / 2.0), z: 0.0}
}

fn pose(x, y, z, rotation) {
    #{position: #{x: x, y: y, z: z}, rotation: rotation}
}

// Keeps the coarse box's bottom, takes the footprint and top from the closer view.
fn merged(coarse, fine) {
    let top = fine.center.z + fine.extent.z;
    let bottom = coarse.center.z - coarse.extent.z;
    #{
        center: #{x: fine.center.x, y: fine.center.y, z: (top + bottom) / 2.0},
        extent: #{x: fine.extent.x, y: fine.extent.y, z: (top - bottom) / 2.0},
        orientation: fine.orientation
    }
}

fn plan(obb, hand, source) {
    let c = settings();
    let home_yaw = yaw_of(hand.rotation);
    // Fingers close along the hand's y axis, so the hand's x follows the box's long side.
    // A nearly square footprint may be gripped across either side: pick the closest turn.
    let period = if obb.extent.x - obb.extent.y < c.square_slack { PI() / 2.0 } else { PI() };
    let yaw = home_yaw + wrap(yaw_of(obb.orientation) - home_yaw, period);
    let top = obb.center.z + obb.extent.z;
    let grasp_z = max(top - c.grip_below_top, c.min_grasp_z);
    let r = down(yaw);
    let x = obb.center.x;
    let y = obb.center.y;
    #{
        pregrasp_pose: pose(x, y, grasp_z + c.pregrasp_up, r),
        grasp_pose: pose(x, y, grasp_z + c.tcp_depth, r),
        lift_pose: pose(x, y, grasp_z + c.tcp_depth + c.lift_up, r),
        yaw: yaw,
        grasp_z: grasp_z,
        source: source
    }
}

// The target's box seen by `inputs.camera`, or () when it cannot see it.
fn closer_view(ctx, inputs) {
    try {
        return ctx.tool("perception.locate_object", #{object: inputs.target, camera: inputs.camera}).obb;
    } catch (err) {
        print(`keeping the agentview box: ${err}`);
    }
    ()
}

fn xy_shift(a, b) {
    let dx = a.center.x - b.center.x;
    let dy = a.center.y - b.center.y;
    sqrt(dx * dx + dy * dy)
}

fn run(ctx, inputs) {
    let obb = inputs.obb;
    let refine = "camera" in inputs && "target" in inputs;
    let fine = if refine { closer_view(ctx, inputs) } else { () };
    if type_of(fine) == "map" && xy_shift(obb, fine) < settings().max_refine_shift {
        return plan(merged(obb, fine), inputs.hand, inputs.camera);
    }
    plan(obb, inputs.hand, "agentview")
}
