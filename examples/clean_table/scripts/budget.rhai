// Bounds the grasp attempts per object: every round that is about to grasp `target` records it
// in `attempts`; once an object has had MAX_ATTEMPTS tries (the first and its retries), the
// budget is spent and the loop stops instead of trying it forever.
//
// inputs: target (scene name of the object about to be grasped), attempts (names, one per try so far)
// returns: verdict ("go" | "spent"), attempts (with this try added), tries (of this target, this one included)

const MAX_ATTEMPTS = 3;

fn signature() {
    #{inputs: #{target: "str", attempts: "list[str]"}, outputs: #{verdict: "str", attempts: "list[str]", tries: "int"}}
}

fn run(ctx, inputs) {
    let tries = 1;
    for name in inputs.attempts {
        if name == inputs.target {
            tries += 1;
        }
    }
    let attempts = inputs.attempts;
    attempts.push(inputs.target);
    #{verdict: if tries <= global::MAX_ATTEMPTS { "go" } else { "spent" }, attempts: attempts, tries: tries}
}
