// A workflow-local copy of corpus-greeting's canonical script (matched by file name, SK2–SK4).
fn signature() {
    #{inputs: #{name: "str", punctuation: "Optional[str]"}, outputs: #{text: "str"}}
}

fn run(ctx, inputs) {
    let end = if "punctuation" in inputs { inputs.punctuation } else { "." };
    #{text: `hello ${inputs.name}${end}`}
}
