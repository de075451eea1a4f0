// A router that always takes the 'ok' branch.
fn run(ctx, inputs) {
    #{ route: "ok" }
}
