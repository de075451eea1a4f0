// Postconditions of the `grasp` subgraph (evaluated on the simulator's ground truth).

fn checkpoints() {
    [#{ name: "target_grasped", predicate: "target_grasped",
        rationale: "after closing, the fingers touch the target" }]
}

fn target_grasped(world, outputs) {
    world.body(outputs.target).is_grasped()
}
