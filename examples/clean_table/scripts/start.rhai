// Reads the task into the names the loop needs, and starts the attempt book empty.
//
// inputs: task (the answer of sim.get_task: {instruction, targets, container, target?})
// returns: targets (list of scene names), container (scene name), attempts ([]: no grasp tried yet)

fn signature() {
    #{inputs: #{task: "dict"}, outputs: #{targets: "list[str]", container: "str", attempts: "list[str]"}}
}

fn run(ctx, inputs) {
    let targets = if "targets" in inputs.task { inputs.task.targets } else { [inputs.task.target] };
    #{targets: targets, container: inputs.task.container, attempts: []}
}
