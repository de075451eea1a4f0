//! Test doubles for bundle authors: a registry of fake tools that answer with canned values (or
//! a closure) and record every call, so a skill's scripts can be unit-tested without a robot or
//! the simulator. Pair it with `gap_executor::script::run_script_file` to run one script.
//!
//! ```
//! use gap_core::testing::FakeTools;
//! use gap_core::{Value, ValueMap};
//!
//! let fakes = FakeTools::new()
//!     .answer("robot.get_ee_pose", Value::map([("pose", Value::from("..."))]))
//!     .fail("robot.solve_ik", "Target pose is unreachable");
//! let registry = fakes.registry();
//! assert!(registry.contains("robot.get_ee_pose"));
//! assert!(fakes.calls().is_empty());
//! ```

use std::sync::{Arc, Mutex};

use crate::error::{FailureKind, ToolError};
use crate::registry::{Provider, RESERVED_NAMESPACES, ToolRegistry};
use crate::tool::{FnTool, ToolDescriptor};
use crate::value::{Value, ValueMap};

/// One recorded call.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedCall {
    pub tool: String,
    pub args: ValueMap,
}

type Responder = Arc<dyn Fn(&ValueMap) -> Result<Value, ToolError> + Send + Sync>;

/// A set of fake tools; clones share the call log.
#[derive(Clone, Default)]
pub struct FakeTools {
    tools: Vec<(String, Responder)>,
    calls: Arc<Mutex<Vec<RecordedCall>>>,
}

impl FakeTools {
    pub fn new() -> Self {
        Self::default()
    }

    /// `tool` always returns `value`.
    pub fn answer(self, tool: &str, value: Value) -> Self {
        self.respond(tool, move |_| Ok(value.clone()))
    }

    /// `tool` always fails with a `ToolError` carrying `detail`.
    pub fn fail(self, tool: &str, detail: &str) -> Self {
        let (tool_name, detail) = (tool.to_string(), detail.to_string());
        self.respond(tool, move |_| Err(ToolError::of_kind(FailureKind::Tool, tool_name.clone(), detail.clone())))
    }

    /// `tool` answers with `f(args)`.
    pub fn respond(
        mut self,
        tool: &str,
        f: impl Fn(&ValueMap) -> Result<Value, ToolError> + Send + Sync + 'static,
    ) -> Self {
        self.tools.push((tool.to_string(), Arc::new(f)));
        self
    }

    /// Every call so far, in order.
    pub fn calls(&self) -> Vec<RecordedCall> {
        self.calls.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// The calls made to `tool`.
    pub fn calls_to(&self, tool: &str) -> Vec<ValueMap> {
        self.calls().into_iter().filter(|c| c.tool == tool).map(|c| c.args).collect()
    }

    /// A registry holding the fakes (any arguments accepted). `robot.*`/`sim.*` fakes register
    /// as a connector, others as builtins. A name that breaks the naming rules is skipped with a
    /// warning.
    pub fn registry(&self) -> Arc<ToolRegistry> {
        let mut registry = ToolRegistry::new();
        for (name, responder) in &self.tools {
            let (calls, responder, tool) = (self.calls.clone(), responder.clone(), name.clone());
            let descriptor = ToolDescriptor::new(name, "fake tool (testing)")
                .with_schema(serde_json::json!({"type": "object", "additionalProperties": true}));
            let fake = FnTool::blocking(descriptor, move |_, args| {
                calls
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .push(RecordedCall { tool: tool.clone(), args: args.clone() });
                responder(&args)
            });
            let reserved = name.split_once('.').is_some_and(|(ns, _)| RESERVED_NAMESPACES.contains(&ns));
            let provider = if reserved { Provider::Connector("fake".into()) } else { Provider::Builtin };
            if let Err(e) = registry.register(Arc::new(fake), provider) {
                tracing::warn!("fake tool {name} not registered: {e}");
            }
        }
        Arc::new(registry)
    }
}
