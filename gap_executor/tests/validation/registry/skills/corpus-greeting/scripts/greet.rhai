// The canonical script of corpus-greeting: `name` is required, `punctuation` optional.
fn signature() {
    #{inputs: #{name: "str", punctuation: "Optional[str]"}, outputs: #{text: "str"}}
}

fn run(ctx, inputs) {
    let end = if "punctuation" in inputs { inputs.punctuation } else { "." };
    #{text: `hello ${inputs.name}${end}`}
}
