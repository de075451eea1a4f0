// detect (script, spec §12): finds the points of `label` in the observation and routes on
// `verdict`: "hit" with `points`, or "miss" (then `points` is absent).
fn signature() {
    #{
        inputs: #{ observation: "Observation", label: "str" },
        outputs: #{ verdict: "str", points: #{ type: "PointCloud", required: false } }
    }
}

fn run(ctx, inputs) {
    let obs = inputs.observation;
    let labels = if type_of(obs) == "map" && type_of(obs.labels) == "map" { obs.labels } else { #{} };
    let points = labels[inputs.label];
    if type_of(points) != "array" || points.is_empty() {
        return #{ verdict: "miss" };
    }
    #{ verdict: "hit", points: points }
}
