//! Postcondition checkpoints (executor spec §13).
//!
//! After a subgraph exits normally, the executor loads `checkpoints/<subgraph>.rhai` (reloaded
//! every time; a missing file means no checkpoints), takes **one** world snapshot, and evaluates
//! every checkpoint with `validate: true`. The sidecar defines `fn checkpoints()` returning a list
//! of maps `#{name, predicate, rationale, validate, weight, diagnostics}`, where `predicate` and
//! `diagnostics` name functions of the same file taking `(world)` or `(world, outputs)`:
//!
//! ```text
//! fn checkpoints() {
//!     [#{ name: "target_in_basket", predicate: "in_basket", rationale: "the object was placed" }]
//! }
//! fn in_basket(world, outputs) {
//!     world.body(outputs.target).is_in(world.body("basket"))
//! }
//! ```
//!
//! Modes: `off` loads nothing; `warn` logs failures and goes on; `raise` fails the run with
//! `VerificationFailed`. Without a world snapshot (a real robot) all checkpoints are skipped with
//! one warning.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use gap_core::ValueMap;
pub use gap_core::world::WorldSource;
use gap_core::world::{Body, Robot, World};
use rhai::{Dynamic, Engine, EvalAltResult, FnPtr, NativeCallContext};

use crate::script::to_dynamic;
use crate::trace::Trace;

/// What to do when a checkpoint fails.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CheckpointMode {
    #[default]
    Off,
    Warn,
    Raise,
}

impl CheckpointMode {
    /// `off`, `warn` or `raise` (what `--checkpoints` takes).
    pub fn as_str(self) -> &'static str {
        match self {
            CheckpointMode::Off => "off",
            CheckpointMode::Warn => "warn",
            CheckpointMode::Raise => "raise",
        }
    }
}

impl std::str::FromStr for CheckpointMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "off" => Ok(CheckpointMode::Off),
            "warn" => Ok(CheckpointMode::Warn),
            "raise" => Ok(CheckpointMode::Raise),
            other => Err(format!("checkpoint mode must be off, warn or raise, not '{other}'")),
        }
    }
}

/// The verdict of one checkpoint.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CheckpointResult {
    pub name: String,
    pub subgraph: String,
    pub passed: bool,
    pub eval_error: Option<String>,
    pub diagnostics: Option<serde_json::Value>,
    pub eval_time_s: f64,
    pub rationale: String,
    pub weight: f64,
}

impl CheckpointResult {
    pub fn describe(&self) -> String {
        match &self.eval_error {
            Some(e) => format!("{} (error: {e})", self.name),
            None => format!("{} failed", self.name),
        }
    }
}

/// The checkpoint evaluator of one run.
pub struct Checkpoints {
    mode: CheckpointMode,
    world: Option<Arc<dyn WorldSource>>,
    warned_no_world: AtomicBool,
}

impl Checkpoints {
    pub fn new(mode: CheckpointMode, world: Option<Arc<dyn WorldSource>>) -> Self {
        Checkpoints { mode, world, warned_no_world: AtomicBool::new(false) }
    }

    pub fn mode(&self) -> CheckpointMode {
        self.mode
    }

    /// Evaluates the checkpoints of `subgraph` (the sidecar `<dir>/<subgraph>.rhai`) against one
    /// snapshot.
    pub async fn evaluate(
        &self,
        subgraph: &str,
        dir: &Path,
        outputs: &ValueMap,
        trace: &Trace,
    ) -> Vec<CheckpointResult> {
        if self.mode == CheckpointMode::Off {
            return vec![];
        }
        let file = dir.join(format!("{subgraph}.rhai"));
        if !file.is_file() {
            return vec![];
        }
        let world = match &self.world {
            Some(w) => w.snapshot().await,
            None => None,
        };
        let Some(world) = world else {
            if !self.warned_no_world.swap(true, Ordering::SeqCst) {
                tracing::warn!("no world snapshot available (real robot or tools-only connector): checkpoints skipped");
            }
            return vec![];
        };
        let subgraph_name = subgraph.to_string();
        let outputs = outputs.clone();
        let results =
            tokio::task::spawn_blocking(move || evaluate_file(&file, &subgraph_name, Arc::new(world), outputs))
                .await
                .unwrap_or_else(|e| vec![load_failure(subgraph, format!("checkpoint evaluation panicked: {e}"))]);
        for r in &results {
            trace.run_event(
                "checkpoint_evaluated",
                Some(subgraph),
                serde_json::json!({"name": r.name, "passed": r.passed, "eval_error": r.eval_error, "diagnostics": r.diagnostics}),
            );
        }
        results
    }
}

fn load_failure(subgraph: &str, why: String) -> CheckpointResult {
    CheckpointResult {
        name: format!("{subgraph}.<sidecar>"),
        subgraph: subgraph.to_string(),
        passed: false,
        eval_error: Some(why),
        diagnostics: None,
        eval_time_s: 0.0,
        rationale: String::new(),
        weight: 1.0,
    }
}

/// Evaluates a sidecar file against a snapshot (blocking).
pub fn evaluate_file(file: &Path, subgraph: &str, world: Arc<World>, outputs: ValueMap) -> Vec<CheckpointResult> {
    let engine = checkpoint_engine();
    let ast = match std::fs::read_to_string(file)
        .map_err(|e| e.to_string())
        .and_then(|t| engine.compile(&t).map_err(|e| e.to_string()))
    {
        Ok(ast) => ast,
        Err(e) => return vec![load_failure(subgraph, format!("{}: {e}", file.display()))],
    };
    let mut scope = rhai::Scope::new();
    let specs = match engine.call_fn::<rhai::Array>(&mut scope, &ast, "checkpoints", ()) {
        Ok(s) => s,
        Err(e) => return vec![load_failure(subgraph, format!("{}: checkpoints(): {e}", file.display()))],
    };
    let arity = |name: &str| ast.iter_functions().find(|f| f.name == name).map(|f| f.params.len());
    let outputs_dyn = to_dynamic(gap_core::Value::Map(outputs));
    let world_ref = WorldRef { world: world.clone(), at: None };
    let call = |func: &str| -> Result<Dynamic, String> {
        let mut scope = rhai::Scope::new();
        let result = match arity(func) {
            Some(1) => engine.call_fn::<Dynamic>(&mut scope, &ast, func, (world_ref.clone(),)),
            Some(2) => engine.call_fn::<Dynamic>(&mut scope, &ast, func, (world_ref.clone(), outputs_dyn.clone())),
            Some(n) => return Err(format!("{func} takes {n} parameters; expected (world) or (world, outputs)")),
            None => return Err(format!("no function '{func}' in the sidecar")),
        };
        result.map_err(|e| e.to_string())
    };
    let mut results = Vec::new();
    for spec in specs {
        let Some(spec) = spec.try_cast::<rhai::Map>() else {
            results.push(load_failure(subgraph, "checkpoints() must return a list of maps".into()));
            continue;
        };
        let get_str = |k: &str| spec.get(k).map(|v| v.to_string()).unwrap_or_default();
        if spec.get("validate").and_then(|v| v.as_bool().ok()) == Some(false) {
            continue;
        }
        let started = Instant::now();
        let (passed, eval_error) = match call(&get_str("predicate")) {
            Ok(v) => match v.as_bool() {
                Ok(b) => (b, None),
                Err(t) => (false, Some(format!("predicate returned {t}, not a bool"))),
            },
            Err(e) => (false, Some(e)),
        };
        let diagnostics = spec
            .get("diagnostics")
            .and_then(|d| call(&d.to_string()).ok())
            .map(|d| crate::script::from_dynamic(d).to_json());
        results.push(CheckpointResult {
            name: get_str("name"),
            subgraph: subgraph.to_string(),
            passed,
            eval_error,
            diagnostics,
            eval_time_s: started.elapsed().as_secs_f64(),
            rationale: get_str("rationale"),
            weight: spec.get("weight").and_then(|w| w.as_float().ok()).unwrap_or(1.0),
        });
    }
    results
}

/// A world snapshot as seen by a predicate; `at` picks an entry of the timeline.
#[derive(Clone)]
struct WorldRef {
    world: Arc<World>,
    at: Option<usize>,
}

impl WorldRef {
    fn get(&self) -> &World {
        match self.at {
            Some(i) if i < self.world.history.len() => &self.world.history[i],
            _ => &self.world,
        }
    }

    fn timeline(&self) -> Vec<WorldRef> {
        (0..=self.world.history.len()).map(|i| WorldRef { world: self.world.clone(), at: Some(i) }).collect()
    }
}

#[derive(Clone)]
struct BodyRef {
    world: WorldRef,
    body: Body,
}

type RhaiResult<T> = Result<T, Box<EvalAltResult>>;

fn body_of(w: &WorldRef, name: &str) -> RhaiResult<BodyRef> {
    let body = w.get().body(name).map_err(|e| e.to_string())?.clone();
    Ok(BodyRef { world: w.clone(), body })
}

fn checkpoint_engine() -> Engine {
    let mut engine = Engine::new();
    engine.set_module_resolver(rhai::module_resolvers::DummyModuleResolver::new());
    engine.set_max_operations(10_000_000);
    engine
        .register_type_with_name::<WorldRef>("World")
        .register_fn("body", |w: &mut WorldRef, name: &str| body_of(w, name))
        .register_fn("has_body", |w: &mut WorldRef, name: &str| w.get().has_body(name))
        .register_fn("body_names", |w: &mut WorldRef| {
            w.get().body_names().into_iter().map(Dynamic::from).collect::<rhai::Array>()
        })
        .register_fn("held_body", |w: &mut WorldRef| match w.get().held_body() {
            Some(b) => Dynamic::from(BodyRef { world: w.clone(), body: b.clone() }),
            None => Dynamic::UNIT,
        })
        .register_fn("bodies_displaced", |w: &mut WorldRef| {
            w.get().bodies_displaced(0.05).into_iter().map(Dynamic::from).collect::<rhai::Array>()
        })
        .register_fn("bodies_displaced", |w: &mut WorldRef, min: f64| {
            w.get().bodies_displaced(min).into_iter().map(Dynamic::from).collect::<rhai::Array>()
        })
        .register_fn("region_names", |w: &mut WorldRef| {
            w.get().regions.iter().map(|(n, _)| Dynamic::from(n.clone())).collect::<rhai::Array>()
        })
        .register_fn("body_over", |w: &mut WorldRef, b: BodyRef, region: &str| -> RhaiResult<bool> {
            let r = w.get().region(region).ok_or_else(|| format!("unknown region '{region}'"))?;
            Ok(w.get().body_over(&b.body, r))
        })
        .register_fn("body_inside", |w: &mut WorldRef, b: BodyRef, region: &str| -> RhaiResult<bool> {
            let r = w.get().region(region).ok_or_else(|| format!("unknown region '{region}'"))?;
            Ok(w.get().body_inside(&b.body, r))
        })
        .register_fn("robot", |w: &mut WorldRef| w.get().robot.clone())
        .register_fn("history", |w: &mut WorldRef| w.timeline().into_iter().map(Dynamic::from).collect::<rhai::Array>())
        .register_fn("eventually", |ctx: NativeCallContext, w: &mut WorldRef, f: FnPtr| -> RhaiResult<bool> {
            for snap in w.timeline() {
                if f.call_within_context::<bool>(&ctx, (snap,))? {
                    return Ok(true);
                }
            }
            Ok(false)
        })
        .register_fn("always", |ctx: NativeCallContext, w: &mut WorldRef, f: FnPtr| -> RhaiResult<bool> {
            for snap in w.timeline() {
                if !f.call_within_context::<bool>(&ctx, (snap,))? {
                    return Ok(false);
                }
            }
            Ok(true)
        })
        .register_fn("at_end", |ctx: NativeCallContext, w: &mut WorldRef, f: FnPtr| -> RhaiResult<bool> {
            let last = WorldRef { world: w.world.clone(), at: None };
            f.call_within_context::<bool>(&ctx, (last,))
        });
    engine
        .register_type_with_name::<BodyRef>("Body")
        .register_get("name", |b: &mut BodyRef| b.body.name.clone())
        .register_get("x", |b: &mut BodyRef| b.body.position[0])
        .register_get("y", |b: &mut BodyRef| b.body.position[1])
        .register_get("z", |b: &mut BodyRef| b.body.position[2])
        .register_get("top_z", |b: &mut BodyRef| b.body.aabb.max[2])
        .register_get("bottom_z", |b: &mut BodyRef| b.body.aabb.min[2])
        .register_get("left_x", |b: &mut BodyRef| b.body.aabb.min[0])
        .register_get("right_x", |b: &mut BodyRef| b.body.aabb.max[0])
        .register_get("near_y", |b: &mut BodyRef| b.body.aabb.min[1])
        .register_get("far_y", |b: &mut BodyRef| b.body.aabb.max[1])
        .register_fn("is_grasped", |b: &mut BodyRef| b.world.get().is_grasped(&b.body))
        .register_fn("is_grasped_by", |b: &mut BodyRef, prefix: &str| b.world.get().is_grasped_by(&b.body, prefix))
        .register_fn("is_in", |b: &mut BodyRef, c: BodyRef| b.world.get().is_in(&b.body, &c.body, true, 0.02, 0.02))
        .register_fn("is_in", |b: &mut BodyRef, c: BodyRef, require_contact: bool| {
            b.world.get().is_in(&b.body, &c.body, require_contact, 0.02, 0.02)
        })
        .register_fn("contains", |b: &mut BodyRef, o: BodyRef| b.world.get().is_in(&o.body, &b.body, false, 0.02, 0.02))
        .register_fn("is_on", |b: &mut BodyRef, o: BodyRef| b.world.get().is_on(&b.body, &o.body, 0.05))
        .register_fn("is_on", |b: &mut BodyRef, o: BodyRef, tol: f64| b.world.get().is_on(&b.body, &o.body, tol))
        .register_fn("is_above", |b: &mut BodyRef, o: BodyRef| b.world.get().is_above(&b.body, &o.body, 0.0, true))
        .register_fn("is_settled", |b: &mut BodyRef| b.body.is_settled(0.08))
        .register_fn("is_settled", |b: &mut BodyRef, t: f64| b.body.is_settled(t))
        .register_fn("is_axis_aligned", |b: &mut BodyRef| b.body.is_axis_aligned(2, 2, 0.20))
        .register_fn("distance_to", |b: &mut BodyRef, o: BodyRef| b.body.distance_to(&o.body))
        .register_fn("xy_distance_to", |b: &mut BodyRef, o: BodyRef| b.body.xy_distance_to(&o.body));
    engine
        .register_type_with_name::<Robot>("Robot")
        .register_get("joint_pos", |r: &mut Robot| {
            r.joint_pos.iter().map(|x| Dynamic::from(*x)).collect::<rhai::Array>()
        })
        .register_get("ee_position", |r: &mut Robot| {
            r.ee_position.iter().map(|x| Dynamic::from(*x)).collect::<rhai::Array>()
        })
        .register_get("gripper_open_fraction", |r: &mut Robot| r.gripper_open_fraction)
        .register_fn("gripper_is_closed", |r: &mut Robot| r.gripper_is_closed(0.1))
        .register_fn("gripper_is_open", |r: &mut Robot| r.gripper_is_open(0.9));
    engine
}

#[cfg(test)]
mod tests {
    use super::*;
    use gap_core::Value;
    use gap_core::world::stub_world;

    #[test]
    fn sidecar_predicates_pass_fail_and_error() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("place_sg.rhai");
        std::fs::write(
            &file,
            r#"
fn checkpoints() {
    [
        #{ name: "in_basket", predicate: "in_basket", rationale: "placed" },
        #{ name: "held", predicate: "held" },
        #{ name: "broken", predicate: "broken" },
        #{ name: "probe", predicate: "broken", validate: false },
    ]
}
fn in_basket(world, outputs) { world.body(outputs.target).is_in(world.body("basket"), false) }
fn held(world) { world.body("ketchup").is_grasped() }
fn broken(world) { world.body("mustard").is_settled() }
"#,
        )
        .unwrap();
        let world = Arc::new(stub_world(&["ketchup"], &["basket"]));
        let mut outputs = ValueMap::new();
        outputs.insert("target".into(), Value::from("ketchup"));
        let results = evaluate_file(&file, "place_sg", world, outputs);
        let verdicts: Vec<(&str, bool)> = results.iter().map(|r| (r.name.as_str(), r.passed)).collect();
        assert_eq!(verdicts, [("in_basket", true), ("held", false), ("broken", false)]);
        assert!(results[2].eval_error.as_deref().unwrap_or_default().contains("mustard"));
    }
}
