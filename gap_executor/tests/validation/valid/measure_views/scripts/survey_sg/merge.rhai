// merge (script, spec §13): collects the per-view widths that `fan`'s Send copies produced.
fn run(ctx, inputs) {
    let widths = [];
    for r in inputs.per_view {
        widths.push(r.width);
    }
    #{ widths: widths }
}
