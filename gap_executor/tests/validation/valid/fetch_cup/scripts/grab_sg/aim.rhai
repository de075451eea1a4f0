// aim (script, spec §12): a top-down grasp pose 2 cm below the top face of the cup's box.
fn signature() {
    #{ inputs: #{ obb: "OrientedBoundingBox" }, outputs: #{ grasp_pose: "Se3Pose" } }
}

fn run(ctx, inputs) {
    let c = inputs.obb.center;
    let half_height = inputs.obb.extents.z / 2.0;
    #{
        grasp_pose: #{
            position: #{ x: c.x, y: c.y, z: c.z + half_height - 0.02 },
            // scalar-first quaternion: a half turn about x points the gripper down
            rotation: #{ w: 0.0, x: 1.0, y: 0.0, z: 0.0 }
        }
    }
}
