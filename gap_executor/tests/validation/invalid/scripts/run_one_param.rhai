// R3: run must take (ctx, inputs).
fn run(inputs) {
    #{ text: inputs.text }
}
