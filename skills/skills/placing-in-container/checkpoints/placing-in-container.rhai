// Postconditions of the `placing-in-container` skill (evaluated on the simulator's ground truth).

fn checkpoints() {
    [#{ name: "is_in", predicate: "is_in",
        rationale: "after release and retreat, the target rests inside the container's cavity" }]
}

fn is_in(world, outputs) {
    world.body(outputs.target).is_in(world.body(outputs.container))
}
