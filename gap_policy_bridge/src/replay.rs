//! The reference policy that runs here: it replays the action chunks of a recorded demo.
//!
//! A demo file (JSON, format `gap-policy-demo/1`) holds the OSC_POSE actions of one successful
//! episode, recorded after the `.run` tool's settle steps:
//!
//! ```json
//! {"format": "gap-policy-demo/1", "sim": "tabletop/pick_place/0:7", "instruction": "...",
//!  "settle_steps": 10, "replan_every": 5, "chunk_size": 10, "actions": [[dx,dy,dz,drx,dry,drz,g], ...]}
//! ```
//!
//! The n-th `infer` call of a connection answers rows `n·replan_every ..` (`chunk_size` of
//! them) as a float32 `(chunk_size, 7)` array; past the end it answers hold actions (zero
//! delta, the last gripper command). Since the `.run` loop executes the first `replan_every`
//! rows of each chunk and MuJoCo is deterministic, the same seed replays the same episode.
//! The observation is read but not used (the reply carries `observed_state` so a test can
//! see which observation arrived).

use std::path::Path;

use gap_core::{NdArray, Value, ValueMap};
use serde::{Deserialize, Serialize};

use crate::error::PolicyError;
use crate::server::{Policy, Session};

/// The demo format tag.
pub const DEMO_FORMAT: &str = "gap-policy-demo/1";

/// A recorded episode.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Demo {
    /// Always [`DEMO_FORMAT`].
    pub format: String,
    /// The `--sim` spec the episode was recorded on.
    pub sim: String,
    /// The task's instruction.
    pub instruction: String,
    /// Dummy actions applied before the recorded ones (the `.run` tool's `settle_steps`).
    pub settle_steps: u32,
    /// Rows the `.run` loop executes per window; the server's stride.
    pub replan_every: usize,
    /// Rows per answered chunk (the action horizon).
    pub chunk_size: usize,
    /// OSC_POSE rows `[dx, dy, dz, drx, dry, drz, gripper]`.
    pub actions: Vec<[f32; 7]>,
}

impl Demo {
    /// Reads and checks a demo file.
    pub fn load(path: &Path) -> Result<Demo, PolicyError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| PolicyError::io(format!("cannot read {}", path.display()), e))?;
        let demo: Demo = serde_json::from_str(&text)
            .map_err(|e| PolicyError::io(format!("{} is not a demo file", path.display()), e))?;
        if demo.format != DEMO_FORMAT {
            return Err(PolicyError::io(
                format!("{}", path.display()),
                format!("format '{}' is not {DEMO_FORMAT}", demo.format),
            ));
        }
        if demo.replan_every == 0 || demo.chunk_size < demo.replan_every || demo.actions.is_empty() {
            return Err(PolicyError::io(
                format!("{}", path.display()),
                "needs actions, replan_every ≥ 1 and chunk_size ≥ replan_every",
            ));
        }
        Ok(demo)
    }
}

/// Serves a [`Demo`] chunk by chunk.
pub struct ReplayPolicy {
    demo: Demo,
}

impl ReplayPolicy {
    /// Serves `demo`.
    pub fn new(demo: Demo) -> Self {
        ReplayPolicy { demo }
    }

    /// The chunk answered to the `call`-th request of a connection.
    pub fn chunk(&self, call: u64) -> Vec<[f32; 7]> {
        let start = (call as usize).saturating_mul(self.demo.replan_every);
        let last = self.demo.actions.last().copied().unwrap_or([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0]);
        let hold = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, last[6]];
        (start..start + self.demo.chunk_size).map(|i| self.demo.actions.get(i).copied().unwrap_or(hold)).collect()
    }
}

impl Policy for ReplayPolicy {
    fn metadata(&self) -> Value {
        Value::map([
            ("policy", Value::from("replay")),
            ("sim", Value::from(self.demo.sim.as_str())),
            ("action_horizon", Value::from(self.demo.chunk_size)),
            ("num_actions", Value::from(self.demo.actions.len())),
        ])
    }

    fn infer(&self, observation: &Value, session: &mut Session) -> Result<Value, PolicyError> {
        let state = observation
            .get("observation/state")
            .cloned()
            .ok_or_else(|| PolicyError::Inference("the observation has no 'observation/state'".into()))?;
        let rows = self.chunk(session.calls);
        let flat: Vec<f32> = rows.iter().flatten().copied().collect();
        let actions =
            NdArray::from_f32(vec![rows.len(), 7], &flat).map_err(|e| PolicyError::Inference(e.to_string()))?;
        let mut out = ValueMap::new();
        out.insert("actions".into(), actions.into());
        out.insert("observed_state".into(), state);
        Ok(Value::Map(out))
    }
}

/// Serves the demo at `demo_path` on `addr` until `stop` completes (the body of
/// `gap_policy_replay` and `gap policy replay`). Prints the bound address to stderr.
pub async fn serve_demo_until(
    demo_path: &Path,
    addr: &str,
    api_key: Option<String>,
    stop: impl std::future::Future<Output = ()>,
) -> Result<(), PolicyError> {
    let demo = Demo::load(demo_path)?;
    let n = demo.actions.len();
    let policy = std::sync::Arc::new(ReplayPolicy::new(demo));
    let server = crate::server::PolicyServer::bind(addr, policy, crate::server::ServerOptions { api_key }).await?;
    let cancel = gap_core::CancellationToken::new();
    let (bound, task) = server.spawn(cancel.clone())?;
    eprintln!("replay policy: {n} actions from {} on ws://{bound}", demo_path.display());
    stop.await;
    cancel.cancel();
    let _ = task.await;
    Ok(())
}
