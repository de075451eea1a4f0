// Passes the target's and the container's names on, so the `is_in` checkpoint knows which
// bodies to check.
//
// inputs: target (str), container (str); returns: target (str), container (str)

fn signature() {
    #{inputs: #{target: "str", container: "str"}, outputs: #{target: "str", container: "str"}}
}

fn run(ctx, inputs) {
    #{target: inputs.target, container: inputs.container}
}
