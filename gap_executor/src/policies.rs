//! Policy bundles in a run: which `<policy>.run` tools a workflow names, where their servers
//! come from (the bundle's `gap.serving` recipe, or a `policies:` override), booting them with
//! `gap_policy_bridge`'s [`PolicyManager`], and registering one [`PolicyRunTool`] per policy.
//!
//! A policy is needed when a tool node (or an end node's recovery call) names `<name>.run` and
//! `<name>` is a policy bundle of the skill registry or has a `policies:` entry. Tools named
//! only inside Rhai scripts (`ctx.tool(...)`) are not seen.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use gap_core::{Provider, ToolRegistry};
use gap_policy_bridge::manager::parse_override;
use gap_policy_bridge::{
    ClientOptions, ManagerOptions, PolicyEndpoint, PolicyManager, PolicyRunTool, PolicySource, Recipe,
};

use crate::skills::{BundleKind, SkillRegistry};
use crate::workflow::{NodeKind, Scope, Workflow};

/// `policies:` overrides and `policy_manager:` timeouts (a `--policies` YAML/JSON file).
#[derive(Debug, Clone, Default)]
pub struct PolicyConfig {
    /// Keyed by bundle name.
    pub overrides: BTreeMap<String, PolicySource>,
    pub options: ManagerOptions,
}

impl PolicyConfig {
    /// Reads `{policies: {<bundle>: {url} | {command, env?, bundle_dir?}}, policy_manager:
    /// {startup_timeout_s, evict_grace_s}}`; relative `bundle_dir`s resolve against the file.
    pub fn load(path: &Path) -> Result<PolicyConfig, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let doc: serde_json::Value =
            serde_yaml_ng::from_str(&text).map_err(|e| format!("{} is not YAML/JSON: {e}", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_value(&doc, base).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// [`PolicyConfig::load`] on a parsed document.
    pub fn from_value(doc: &serde_json::Value, base: &Path) -> Result<PolicyConfig, String> {
        let mut config = PolicyConfig::default();
        let map = doc.as_object().ok_or("expected a map with 'policies' and/or 'policy_manager'")?;
        for key in map.keys() {
            if key != "policies" && key != "policy_manager" {
                return Err(format!("unknown key '{key}' (allowed: policies, policy_manager)"));
            }
        }
        if let Some(policies) = map.get("policies").filter(|p| !p.is_null()) {
            let policies = policies.as_object().ok_or("'policies' must be a map keyed by bundle name")?;
            for (name, entry) in policies {
                let source = match parse_override(name, entry).map_err(|e| e.to_string())? {
                    PolicySource::Managed(mut r) => {
                        r.bundle_dir = r.bundle_dir.map(|d| if d.is_relative() { base.join(d) } else { d });
                        PolicySource::Managed(r)
                    }
                    external => external,
                };
                config.overrides.insert(name.clone(), source);
            }
        }
        if let Some(pm) = map.get("policy_manager").filter(|p| !p.is_null()) {
            let pm = pm.as_object().ok_or("'policy_manager' must be a map")?;
            for (key, v) in pm {
                let secs = v
                    .as_f64()
                    .filter(|s| s.is_finite() && *s > 0.0)
                    .ok_or_else(|| format!("policy_manager.{key} must be a positive number of seconds"))?;
                match key.as_str() {
                    "startup_timeout_s" => config.options.startup_timeout = Duration::from_secs_f64(secs),
                    "evict_grace_s" => config.options.evict_grace = Duration::from_secs_f64(secs),
                    other => {
                        return Err(format!("unknown key 'policy_manager.{other}' (startup_timeout_s, evict_grace_s)"));
                    }
                }
            }
        }
        Ok(config)
    }
}

fn collect(scope: &Scope, names: &mut BTreeSet<String>) {
    let mut add = |tool: &str| {
        if let Some(bundle) = tool.strip_suffix(".run") {
            names.insert(bundle.to_string());
        }
    };
    for node in scope.nodes.values() {
        match &node.kind {
            NodeKind::Tool { tool } => add(tool),
            NodeKind::End { recovery, .. } => recovery.iter().for_each(|c| add(&c.tool)),
            _ => {}
        }
    }
}

/// `<name>` of every `<name>.run` tool the workflow's nodes call.
pub fn run_tools_named_by(wf: &Workflow) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for scope in std::iter::once(&wf.top).chain(wf.subgraphs.values().map(|s| &s.scope)) {
        collect(scope, &mut names);
    }
    names
}

/// The recipe of a policy bundle's `gap.serving` block.
pub fn bundle_recipe(bundle: &crate::skills::SkillBundle) -> Result<Recipe, String> {
    let serving =
        bundle.gap.serving.as_ref().ok_or_else(|| {
            format!("policy bundle '{}' has no gap.serving block (how to start its server)", bundle.name)
        })?;
    if serving.protocol != "websocket" {
        return Err(format!(
            "policy bundle '{}': gap.serving.protocol is '{}', policies need 'websocket'",
            bundle.name, serving.protocol
        ));
    }
    Ok(Recipe {
        command: serving.command.clone(),
        env: serving.env.iter().cloned().collect(),
        bundle_dir: Some(bundle.dir.clone()),
        port: None,
    })
}

/// Where each needed policy's server comes from: overrides first, then the registry's policy
/// bundles. Names that are neither are left alone (validation reports unknown tools).
pub fn sources(
    wf: &Workflow,
    skills: Option<&SkillRegistry>,
    config: &PolicyConfig,
    registry: &ToolRegistry,
) -> Result<Vec<(String, PolicySource)>, String> {
    let mut out = Vec::new();
    for name in run_tools_named_by(wf) {
        if registry.contains(&format!("{name}.run")) {
            continue;
        }
        if let Some(source) = config.overrides.get(&name) {
            out.push((name, source.clone()));
            continue;
        }
        if let Some(bundle) = skills.and_then(|s| s.get(&name)).filter(|b| b.kind == BundleKind::Policy) {
            out.push((name, PolicySource::Managed(bundle_recipe(bundle)?)));
        }
    }
    Ok(out)
}

/// Registers `<name>.run` for every `(name, url)`.
pub fn register_run_tools<'a>(
    registry: &mut ToolRegistry,
    urls: impl IntoIterator<Item = (&'a String, &'a String)>,
    client: &ClientOptions,
) -> Result<(), String> {
    for (name, url) in urls {
        let tool = PolicyRunTool::new(name, PolicyEndpoint { url: url.clone(), client: client.clone() });
        registry.register(Arc::new(tool), Provider::Bundle(name.clone())).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Boots the workflow's policies (all or nothing) and registers their `.run` tools. With
/// `boot = false` (validation only) the tools are registered without starting anything.
pub async fn attach(
    wf: &Workflow,
    skills: Option<&SkillRegistry>,
    config: &PolicyConfig,
    registry: &mut ToolRegistry,
    boot: bool,
) -> Result<Option<PolicyManager>, String> {
    let sources = sources(wf, skills, config, registry)?;
    if sources.is_empty() {
        return Ok(None);
    }
    let client = ClientOptions { connect_deadline: Duration::from_secs(30), ..ClientOptions::default() };
    if !boot {
        let urls: BTreeMap<String, String> = sources
            .into_iter()
            .map(|(n, s)| match s {
                PolicySource::External { url } => (n, url),
                PolicySource::Managed(_) => (n, "ws://127.0.0.1:1".to_string()),
            })
            .collect();
        register_run_tools(registry, &urls, &client)?;
        return Ok(None);
    }
    // Ctrl-C or SIGTERM while servers load: the dropped start SIGKILLs their process groups
    // (they sit in their own groups, so the terminal's SIGINT does not reach them).
    let stop = gap_core::stop::StopSignals::install().map_err(|e| e.to_string())?;
    let manager = tokio::select! {
        started = PolicyManager::start(sources, config.options) => started.map_err(|e| e.to_string())?,
        _ = stop.stopped() => {
            return Err("interrupted while the policy servers were starting (they were stopped)".into());
        }
    };
    for s in manager.servers() {
        eprintln!("policy '{}': serving on {} (pid {})", s.name, s.url, s.pid);
    }
    register_run_tools(registry, manager.urls(), &client)?;
    Ok(Some(manager))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_files_are_checked() {
        let base = Path::new("/cfg");
        let ok = serde_json::json!({
            "policies": {"pi05-libero": {"url": "gpu-box:8000"}, "mine": {"command": ["srv", "{port}"], "bundle_dir": "b"}},
            "policy_manager": {"startup_timeout_s": 900, "evict_grace_s": 2}
        });
        let c = PolicyConfig::from_value(&ok, base).expect("valid");
        assert_eq!(c.options.startup_timeout, Duration::from_secs(900));
        assert!(
            matches!(&c.overrides["mine"], PolicySource::Managed(r) if r.bundle_dir.as_deref() == Some(Path::new("/cfg/b")))
        );
        for (bad, want) in [
            (serde_json::json!({"policies": {"x": {"url": "h:1", "command": ["a"]}}}), "not both"),
            (serde_json::json!({"policy_manager": {"startup_timeout_s": -1}}), "positive"),
            (serde_json::json!({"policy_manager": {"grace": 1}}), "unknown key"),
            (serde_json::json!({"polices": {}}), "unknown key 'polices'"),
        ] {
            let e = PolicyConfig::from_value(&bad, base).expect_err("invalid");
            assert!(e.contains(want), "{bad}: {e}");
        }
    }
}
