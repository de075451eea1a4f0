// A pose straight above the hand, to back away from the table (or the container) before
// looking again: at least RISE_M higher and never below MIN_Z_M.
//
// inputs: hand (Se3Pose of panda_hand now); returns: pose (the hand pose to go to)

const RISE_M = 0.08;
const MIN_Z_M = 0.30;

fn signature() {
    #{inputs: #{hand: "Se3Pose"}, outputs: #{pose: "Se3Pose"}}
}

fn run(ctx, inputs) {
    let p = inputs.hand.position;
    let z = max(p.z + global::RISE_M, global::MIN_Z_M);
    #{pose: #{position: #{x: p.x, y: p.y, z: z}, rotation: inputs.hand.rotation}}
}
