// R2: the map literal is never closed.
fn run(ctx, inputs) {
    #{ text: inputs.text
}
