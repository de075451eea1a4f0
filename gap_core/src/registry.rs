//! The tool registry: one namespace of tools that every node dispatches through, whether the
//! tool is a local function, an out-of-process bundle or (later) a remote ROS 2 service.
//!
//! Names are `<namespace>.<function>`. The prefixes `robot.` and `sim.` are reserved for
//! connectors; bundle tools must live under their bundle's name. A second tool with a taken name
//! is rejected. Each call passes the guard ([`GuardLimits`]) before it runs.

use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use indexmap::IndexMap;

use crate::context::ToolContext;
use crate::error::ToolError;
use crate::tool::{GUARD_TAGS, Tool, ToolDescriptor, closest};
use crate::value::{Value, ValueMap};

/// Namespaces only connectors may register.
pub const RESERVED_NAMESPACES: [&str; 2] = ["robot", "sim"];

/// Who registers a tool; decides which names it may take.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Provider {
    /// A robot connector (simulated or real): may register `robot.*` and `sim.*`.
    Connector(String),
    /// A tool/skill/policy bundle: registers `<bundle>.<func>` only.
    Bundle(String),
    /// Built into the engine or a test; any non-reserved namespace.
    Builtin,
}

impl std::fmt::Display for Provider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Provider::Connector(n) => write!(f, "connector '{n}'"),
            Provider::Bundle(n) => write!(f, "bundle '{n}'"),
            Provider::Builtin => write!(f, "builtin"),
        }
    }
}

/// Why a tool could not be registered.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[non_exhaustive]
pub enum RegistryError {
    #[error("tool name '{name}' is invalid: {reason}")]
    BadName { name: String, reason: String },
    #[error("tool name '{name}' uses the reserved namespace '{namespace}.' (only connectors may register it)")]
    Reserved { name: String, namespace: String },
    #[error("tool '{name}' from {provider} collides with the one already registered by {existing}")]
    Collision { name: String, provider: String, existing: String },
}

/// Call limits per guard category; `None` is unlimited.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardLimits {
    pub perception: Option<u64>,
    pub planning: Option<u64>,
    pub sim_step: Option<u64>,
}

impl GuardLimits {
    /// Reads `GAP_MAX_PERCEPTION_CALLS`, `GAP_MAX_PLANNING_CALLS` and `GAP_MAX_SIM_STEPS` through
    /// `lookup` (pass `|k| std::env::var(k).ok()`); a non-integer value means unlimited.
    pub fn from_env(lookup: impl Fn(&str) -> Option<String>) -> Self {
        let read = |k: &str| lookup(k).and_then(|v| v.trim().parse::<u64>().ok());
        GuardLimits {
            perception: read("GAP_MAX_PERCEPTION_CALLS"),
            planning: read("GAP_MAX_PLANNING_CALLS"),
            sim_step: read("GAP_MAX_SIM_STEPS"),
        }
    }

    /// `self` where set, else `fallback`.
    pub fn or(self, fallback: GuardLimits) -> GuardLimits {
        GuardLimits {
            perception: self.perception.or(fallback.perception),
            planning: self.planning.or(fallback.planning),
            sim_step: self.sim_step.or(fallback.sim_step),
        }
    }

    fn limit(&self, category: &str) -> Option<u64> {
        match category {
            "perception" => self.perception,
            "planning" => self.planning,
            "sim_step" => self.sim_step,
            _ => None,
        }
    }
}

struct Registered {
    tool: Arc<dyn Tool>,
    provider: Provider,
}

/// All tools available to a run.
#[derive(Default)]
pub struct ToolRegistry {
    tools: IndexMap<String, Registered>,
    limits: Mutex<GuardLimits>,
    counters: [AtomicU64; GUARD_TAGS.len()],
}

impl ToolRegistry {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a tool, enforcing the naming rules and rejecting collisions.
    pub fn register(&mut self, tool: Arc<dyn Tool>, provider: Provider) -> Result<(), RegistryError> {
        let name = tool.descriptor().name.clone();
        check_name(&name, &provider)?;
        if let Some(existing) = self.tools.get(&name) {
            return Err(RegistryError::Collision {
                name,
                provider: provider.to_string(),
                existing: existing.provider.to_string(),
            });
        }
        self.tools.insert(name, Registered { tool, provider });
        Ok(())
    }

    pub fn get(&self, name: &str) -> Option<&Arc<dyn Tool>> {
        self.tools.get(name).map(|r| &r.tool)
    }

    pub fn contains(&self, name: &str) -> bool {
        self.tools.contains_key(name)
    }

    pub fn provider(&self, name: &str) -> Option<&Provider> {
        self.tools.get(name).map(|r| &r.provider)
    }

    /// Descriptors in registration order.
    pub fn descriptors(&self) -> impl Iterator<Item = &ToolDescriptor> {
        self.tools.values().map(|r| r.tool.descriptor())
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tools.keys().map(String::as_str)
    }

    pub fn len(&self) -> usize {
        self.tools.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tools.is_empty()
    }

    /// Sets this run's limits (a workflow's `safety_limits` over the environment).
    pub fn set_limits(&self, limits: GuardLimits) {
        *self.limits.lock().unwrap_or_else(|p| p.into_inner()) = limits;
    }

    pub fn limits(&self) -> GuardLimits {
        *self.limits.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Zeroes the guard counters; the executor does this at the start of every run.
    pub fn reset_guard_counters(&self) {
        for c in &self.counters {
            c.store(0, Ordering::SeqCst);
        }
    }

    /// How many calls each guard category has made in this run.
    pub fn guard_counts(&self) -> IndexMap<&'static str, u64> {
        GUARD_TAGS.iter().zip(&self.counters).map(|(t, c)| (*t, c.load(Ordering::SeqCst))).collect()
    }

    /// Looks the tool up, checks the guard and the arguments, then calls it.
    pub async fn call(&self, ctx: ToolContext, name: &str, args: ValueMap) -> Result<Value, ToolError> {
        let tool = self.tools.get(name).map(|r| r.tool.clone()).ok_or_else(|| ToolError::UnknownTool {
            name: name.to_string(),
            suggestion: closest(name, self.names()).map(str::to_string),
        })?;
        self.check_guard(tool.descriptor())?;
        let args = tool.descriptor().check_args(args)?;
        ctx.raise_if_cancelled()?;
        tool.call(ctx, args).await
    }

    fn check_guard(&self, descriptor: &ToolDescriptor) -> Result<(), ToolError> {
        let Some(category) = descriptor.guard_category() else {
            return Ok(());
        };
        let Some(limit) = self.limits().limit(category) else {
            return Ok(());
        };
        let index = GUARD_TAGS.iter().position(|t| *t == category).unwrap_or(0);
        let count = self.counters[index].fetch_add(1, Ordering::SeqCst) + 1;
        if count > limit {
            return Err(ToolError::GuardLimitExceeded {
                category: category.to_string(),
                tool: descriptor.name.clone(),
                count,
                limit,
            });
        }
        Ok(())
    }
}

/// Whether `s` is a bundle (namespace) name: lowercase letters and digits in hyphen-separated parts.
pub fn is_bundle_name(s: &str) -> bool {
    !s.is_empty()
        && s.split('-')
            .all(|part| !part.is_empty() && part.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit()))
}

fn is_function_name(s: &str) -> bool {
    let mut bytes = s.bytes();
    matches!(bytes.next(), Some(b) if b.is_ascii_lowercase() || b == b'_')
        && bytes.all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_')
}

/// Checks `<namespace>.<function>` and who may use the namespace.
pub fn check_name(name: &str, provider: &Provider) -> Result<(), RegistryError> {
    let bad = |reason: &str| RegistryError::BadName { name: name.to_string(), reason: reason.to_string() };
    let Some((namespace, function)) = name.split_once('.') else {
        return Err(bad("expected '<namespace>.<function>'"));
    };
    if !is_bundle_name(namespace) {
        return Err(bad("the namespace must be lowercase letters, digits and single hyphens"));
    }
    if !is_function_name(function) {
        return Err(bad("the function must be lowercase snake_case"));
    }
    let reserved = RESERVED_NAMESPACES.contains(&namespace);
    match provider {
        Provider::Connector(_) if !reserved => Err(bad("connector tools must be under 'robot.' or 'sim.'")),
        Provider::Connector(_) => Ok(()),
        _ if reserved => Err(RegistryError::Reserved { name: name.to_string(), namespace: namespace.to_string() }),
        Provider::Bundle(bundle) if bundle != namespace => {
            Err(bad(&format!("tools of bundle '{bundle}' must be named '{bundle}.<function>'")))
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tool::FnTool;
    use tokio_util::sync::CancellationToken;

    fn noop(name: &str, tags: &[&str]) -> Arc<dyn Tool> {
        Arc::new(FnTool::new(ToolDescriptor::new(name, "").with_tags(tags.iter().copied()), |_, _| {
            Box::pin(async { Ok(Value::Null) })
        }))
    }

    #[test]
    fn reserved_namespaces_belong_to_connectors() {
        let mut r = ToolRegistry::new();
        let err = r.register(noop("robot.go_home", &[]), Provider::Builtin).unwrap_err();
        assert!(matches!(err, RegistryError::Reserved { .. }));
        r.register(noop("robot.go_home", &[]), Provider::Connector("sim".into())).unwrap();
        let err = r.register(noop("geometry.fit", &[]), Provider::Connector("sim".into())).unwrap_err();
        assert!(matches!(err, RegistryError::BadName { .. }));
    }

    #[test]
    fn bundle_tools_live_under_their_bundle() {
        let mut r = ToolRegistry::new();
        r.register(noop("geometry.fit_obb", &[]), Provider::Bundle("geometry".into())).unwrap();
        let err = r.register(noop("other.fit", &[]), Provider::Bundle("geometry".into())).unwrap_err();
        assert!(matches!(err, RegistryError::BadName { .. }));
    }

    #[test]
    fn collisions_are_rejected() {
        let mut r = ToolRegistry::new();
        r.register(noop("geometry.fit", &[]), Provider::Builtin).unwrap();
        let err = r.register(noop("geometry.fit", &[]), Provider::Bundle("geometry".into())).unwrap_err();
        assert!(err.to_string().contains("collides"), "{err}");
    }

    #[test]
    fn bad_names_are_rejected() {
        for name in ["nodot", "Upper.case", "a.B", "a..b", "-a.b", "a.1b"] {
            assert!(check_name(name, &Provider::Builtin).is_err(), "{name}");
        }
    }

    #[tokio::test]
    async fn guard_stops_call_n_plus_one() {
        let mut r = ToolRegistry::new();
        r.register(noop("sim.step", &["sim_step"]), Provider::Connector("sim".into())).unwrap();
        let r = Arc::new(r);
        r.set_limits(GuardLimits { sim_step: Some(2), ..Default::default() });
        let ctx = ToolContext::new("n", r.clone(), CancellationToken::new());
        for _ in 0..2 {
            r.call(ctx.clone(), "sim.step", ValueMap::new()).await.unwrap();
        }
        let err = r.call(ctx, "sim.step", ValueMap::new()).await.unwrap_err();
        assert!(matches!(err, ToolError::GuardLimitExceeded { count: 3, limit: 2, .. }), "{err}");
        assert_eq!(r.guard_counts()["sim_step"], 3);
    }

    #[test]
    fn env_limits_ignore_non_integers() {
        let limits = GuardLimits::from_env(|k| match k {
            "GAP_MAX_SIM_STEPS" => Some("100".into()),
            "GAP_MAX_PLANNING_CALLS" => Some("lots".into()),
            _ => None,
        });
        assert_eq!(limits, GuardLimits { sim_step: Some(100), ..Default::default() });
    }

    #[tokio::test]
    async fn unknown_tool_gets_suggestion() {
        let mut r = ToolRegistry::new();
        r.register(noop("robot.go_home", &[]), Provider::Connector("sim".into())).unwrap();
        let r = Arc::new(r);
        let ctx = ToolContext::new("n", r.clone(), CancellationToken::new());
        let err = r.call(ctx, "robot.go_hme", ValueMap::new()).await.unwrap_err();
        assert_eq!(err.to_string(), "unknown tool 'robot.go_hme' (did you mean 'robot.go_home'?)");
    }
}
