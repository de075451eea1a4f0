// Whether the gripper holds something: an empty gripper closes fully (fraction ~0), while the
// narrowest object of the scene keeps it ~0.55 open; above 0.15 counts as holding.
//
// inputs: gripper ({position}: open fraction), target (str)
// returns: holding ("yes" | "no"), position (float), target (str)

fn signature() {
    #{inputs: #{gripper: "dict", target: "str"}, outputs: #{holding: "str", position: "float", target: "str"}}
}

fn run(ctx, inputs) {
    let position = inputs.gripper.position;
    #{
        holding: if position > 0.15 { "yes" } else { "no" },
        position: position,
        target: inputs.target
    }
}
