//! A connector plus a tool registry on a real multi-threaded tokio runtime, for tool tests.

use std::sync::Arc;

use gap_connector_sim::{SimConnector, SimSpec};
use gap_core::{CancellationToken, ToolContext, ToolError, ToolRegistry, Value, ValueMap};

/// Everything a tool test needs.
pub struct Rig {
    pub rt: tokio::runtime::Runtime,
    pub registry: Arc<ToolRegistry>,
    pub connector: SimConnector,
}

/// JSON object → tool arguments.
pub fn args(json: serde_json::Value) -> ValueMap {
    Value::from(json).as_map().cloned().unwrap_or_default()
}

impl Rig {
    /// Starts the connector on `spec` (`FAMILY[/TASK][:SEED]`) and registers its tools.
    pub fn new(spec: &str) -> Rig {
        let connector = SimConnector::start(SimSpec::parse(spec).expect("spec")).expect("connector starts");
        let mut registry = ToolRegistry::new();
        connector.register_tools(&mut registry).expect("tools register");
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
        Rig { rt, registry: Arc::new(registry), connector }
    }

    /// Calls a tool through the registry with a fresh cancel token.
    pub fn call(&self, name: &str, json: serde_json::Value) -> Result<Value, ToolError> {
        let ctx = ToolContext::new("test", self.registry.clone(), CancellationToken::new());
        self.rt.block_on(self.registry.call(ctx, name, args(json)))
    }

    /// Calls a tool that must succeed.
    pub fn ok(&self, name: &str, json: serde_json::Value) -> Value {
        self.call(name, json).unwrap_or_else(|e| panic!("{name}: {e}"))
    }
}

/// A number at `path` (dot-separated keys and list indices) of a value.
pub fn num(v: &Value, path: &str) -> f64 {
    at(v, path).as_f64().unwrap_or_else(|| panic!("{path} is not a number in {v:?}"))
}

/// The value at `path`.
pub fn at<'a>(v: &'a Value, path: &str) -> &'a Value {
    path.split('.').fold(v, |v, key| match (key.parse::<usize>(), v) {
        (Ok(i), Value::List(items)) => &items[i],
        _ => v.get(key).unwrap_or_else(|| panic!("no '{key}' in {v:?}")),
    })
}
