// Locates one object with one camera; an object the camera cannot see is reported, not raised,
// so one hidden object does not fail the whole fan-out.
//
// inputs: object (scene name), camera (camera name)
// returns: object, visible (bool), obb (OrientedBoundingBox, when visible), num_points (int),
//          error (why not, when not visible)

fn signature() {
    #{
        inputs: #{object: "str", camera: "str"},
        outputs: #{object: "str", visible: "bool", num_points: "int",
                   obb: #{type: "OrientedBoundingBox", required: false}, error: #{type: "str", required: false}}
    }
}

fn run(ctx, inputs) {
    try {
        let seen = ctx.tool("perception.locate_object", #{object: inputs.object, camera: inputs.camera});
        return #{object: inputs.object, visible: true, obb: seen.obb, num_points: seen.num_points};
    } catch (err) {
        return #{object: inputs.object, visible: false, num_points: 0, error: `${err}`};
    }
}
