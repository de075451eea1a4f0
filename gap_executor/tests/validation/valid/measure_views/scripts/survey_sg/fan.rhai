// fan (router, spec §13): one Send per camera; the copies measure#0, measure#1, ... run
// concurrently and their results, in order, become this node's output.
fn run(ctx, inputs) {
    let sends = [];
    for i in 0..inputs.cameras.len() {
        sends.push(#{ to: "measure", inputs: #{ view: i } });
    }
    #{ route: sends }
}
