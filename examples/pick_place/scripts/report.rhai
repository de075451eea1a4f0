// Passes the target's name on, so the place checkpoint knows which body to check.
//
// inputs: target (str); returns: target (str)

fn run(ctx, inputs) {
    #{target: inputs.target}
}
