// Reports what the fan-out found: every object with its box (or why it is not visible), the
// container's box (from the ordinary run of `locate`, which the static edge `fan -> locate`
// schedules with its declared inputs), and one summary line per object.
//
// inputs: per_object (the router's output: the copies' results in Send order), container (the
//         ordinary run's result)
// returns: objects (list of {object, visible, obb?}), container_obb, visible (int), unseen
//          (list of names), summary (list of strings)

fn signature() {
    #{
        inputs: #{per_object: "list", container: "dict"},
        outputs: #{objects: "list", container_obb: "OrientedBoundingBox", visible: "int",
                   unseen: "list[str]", summary: "list[str]"}
    }
}

fn fmt(v) {
    let cm = (v * 1000.0).round() / 10.0;
    `${cm}`
}

fn run(ctx, inputs) {
    if !inputs.container.visible {
        throw `the container is not visible: ${inputs.container.error}`;
    }
    let objects = [];
    let unseen = [];
    let summary = [];
    for r in inputs.per_object {
        objects.push(r);
        if r.visible {
            let c = r.obb.center;
            summary.push(`${r.object}: at (${fmt(c.x)}, ${fmt(c.y)}, ${fmt(c.z)}) cm, ${r.num_points} points`);
        } else {
            unseen.push(r.object);
            summary.push(`${r.object}: not visible`);
        }
    }
    #{
        objects: objects,
        container_obb: inputs.container.obb,
        visible: objects.len() - unseen.len(),
        unseen: unseen,
        summary: summary
    }
}
