// Send fan-out: one copy of `locate` per object of the task. The copies run concurrently
// (traced as `survey.locate#0`, `survey.locate#1`, ...), and their results, in this order,
// become this router's output.
//
// inputs: targets (list of scene names); returns: route (a list of {to, inputs})

fn signature() {
    #{inputs: #{targets: "list[str]"}, outputs: #{route: "list"}}
}

fn run(ctx, inputs) {
    let route = [];
    for name in inputs.targets {
        route.push(#{to: "locate", inputs: #{object: name}});
    }
    #{route: route}
}
