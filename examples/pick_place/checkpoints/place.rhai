// Postconditions of the `place` subgraph (evaluated on the simulator's ground truth).

fn checkpoints() {
    [#{ name: "target_in_basket", predicate: "target_in_basket",
        rationale: "after release and retreat, the target rests inside the basket cavity" }]
}

fn target_in_basket(world, outputs) {
    world.body(outputs.target).is_in(world.body("basket"))
}
