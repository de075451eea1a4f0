// Postconditions of the `grasping-top-down` skill (evaluated on the simulator's ground truth).

fn checkpoints() {
    [#{ name: "is_grasped", predicate: "is_grasped",
        rationale: "after closing and lifting, the fingers hold the target" }]
}

fn is_grasped(world, outputs) {
    world.body(outputs.target).is_grasped()
}
