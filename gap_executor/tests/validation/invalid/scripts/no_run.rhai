// R3: the entry point is called main, not run.
fn main(ctx, inputs) {
    #{ text: inputs.text }
}
