// Plans the transfer into the basket from the two perceived boxes.
//
// inputs: basket (OrientedBoundingBox of the basket), obb (the target's box at pick time),
//         grasp (panda_hand pose of the grasp; its rotation is kept while carrying)
// returns: carry_pose (fingertip-centre pose over the basket, for go_to_pose with
//          tcp_offset [0, 0, -0.1034]), place_pose and retreat_pose (panda_hand poses for
//          go_to_pose_cartesian)

// Tunables, metres (a function: the runtime does not run top-level statements).
fn settings() {
    #{
        tcp_depth: 0.1034, // panda_hand origin to the fingertip centre
        clear_rim: 0.05,   // object bottom above the basket rim while carrying
        above_floor: 0.02, // object bottom above the basket floor at release
        retreat_up: 0.15   // how far the hand backs up after releasing
    }
}

fn signature() {
    #{
        inputs: #{basket: "OrientedBoundingBox", obb: "OrientedBoundingBox", grasp: "Se3Pose"},
        outputs: #{carry_pose: "Se3Pose", place_pose: "Se3Pose", retreat_pose: "Se3Pose"}
    }
}

fn pose(x, y, z, rotation) {
    #{position: #{x: x, y: y, z: z}, rotation: rotation}
}

fn run(ctx, inputs) {
    let c = settings();
    let b = inputs.basket;
    let rim = b.center.z + b.extent.z;
    let floor = b.center.z - b.extent.z;
    // How far the object hangs below the fingertips.
    let grasp_z = inputs.grasp.position.z - c.tcp_depth;
    let hang = grasp_z - (inputs.obb.center.z - inputs.obb.extent.z);
    let r = inputs.grasp.rotation;
    let x = b.center.x;
    let y = b.center.y;
    let place_tcp_z = floor + hang + c.above_floor;
    #{
        carry_pose: pose(x, y, rim + hang + c.clear_rim, r),
        place_pose: pose(x, y, place_tcp_z + c.tcp_depth, r),
        retreat_pose: pose(x, y, place_tcp_z + c.tcp_depth + c.retreat_up, r)
    }
}
