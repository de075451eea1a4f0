//! `skill:` references: a top-level `{"type": "subgraph", "ref": "skill:<name>"}` node runs the
//! subgraph definition shipped in that skill bundle.
//!
//! [`inline_skill_refs`] loads `<bundle>/subgraph.json` (or the file `gap.subgraph` names) and
//! adds it to the workflow as a subgraph named after the skill, with its scripts and
//! `checkpoints/<name>.rhai` resolving against the bundle directory. The node's `ref` becomes the
//! plain subgraph name, so the validator checks the inlined subgraph like any other (W8, W10,
//! SK1). References it cannot resolve are left as they are; the validator reports them as `K1`.

use std::path::PathBuf;

use crate::issue::{Issue, Issues};
use crate::workflow::{self, NodeKind, Workflow};

use super::{BundleKind, SkillBundle, SkillRegistry};

/// The prefix of a skill reference.
pub const SKILL_PREFIX: &str = "skill:";

/// The skill name of a `skill:<name>` reference.
pub fn skill_ref(reference: &str) -> Option<&str> {
    reference.strip_prefix(SKILL_PREFIX)
}

/// The subgraph definition file of a skill bundle.
pub fn subgraph_file(bundle: &SkillBundle) -> PathBuf {
    match &bundle.gap.subgraph {
        Some(p) => bundle.dir.join(p),
        None => ["subgraph.json", "subgraph.yaml", "subgraph.yml"]
            .iter()
            .map(|f| bundle.dir.join(f))
            .find(|p| p.is_file())
            .unwrap_or_else(|| bundle.dir.join("subgraph.json")),
    }
}

/// Inlines every resolvable `skill:` reference of `wf`'s top level; returns `K2` issues for
/// bundles whose subgraph cannot be used.
pub fn inline_skill_refs(wf: &mut Workflow, skills: &SkillRegistry) -> Issues {
    let mut issues = Vec::new();
    let refs: Vec<(String, String)> = wf
        .top
        .nodes
        .iter()
        .filter_map(|(n, node)| match &node.kind {
            NodeKind::Subgraph { subgraph } => skill_ref(subgraph).map(|s| (n.clone(), s.to_string())),
            _ => None,
        })
        .collect();
    for (node, skill) in refs {
        let Some(bundle) = skills.get(&skill).filter(|b| b.kind == BundleKind::Skill) else { continue };
        let path = format!("nodes.{node}.ref");
        if let Err(issue) = inline_one(wf, bundle, &path) {
            issues.extend(issue.0);
            continue;
        }
        if let Some(NodeKind::Subgraph { subgraph }) = wf.top.nodes.get_mut(&node).map(|n| &mut n.kind) {
            *subgraph = skill;
        }
    }
    Issues(issues)
}

fn inline_one(wf: &mut Workflow, bundle: &SkillBundle, path: &str) -> Result<(), Issues> {
    let name = &bundle.name;
    if let Some(existing) = wf.subgraphs.get(name) {
        if existing.dir.as_deref() == Some(bundle.dir.as_path()) {
            return Ok(());
        }
        return Err(Issues::one(Issue::error(
            "K2",
            path,
            format!(
                "skill '{name}' would be inlined as subgraph '{name}', but the workflow already declares a subgraph of that name; rename it"
            ),
        )));
    }
    let file = subgraph_file(bundle);
    let mut sg = workflow::load_subgraph_file(&file, &format!("subgraphs.{name}")).map_err(|inner| {
        Issues(
            inner
                .0
                .into_iter()
                .map(|i| Issue::error("K2", path, format!("skill '{name}': {}: {i}", file.display())))
                .collect(),
        )
    })?;
    if sg.skill.is_empty() || sg.skill == "generic" {
        sg.skill = name.clone();
    }
    sg.dir = Some(bundle.dir.clone());
    wf.subgraphs.insert(name.clone(), sg);
    Ok(())
}

/// Loads a workflow file or directory and inlines its `skill:` references from `skills`.
/// The one loader for callers that run workflows which may use shipped skills.
pub fn load_with_skills(
    path: &std::path::Path,
    placeholders: &indexmap::IndexMap<String, String>,
    skills: &SkillRegistry,
) -> Result<Workflow, Issues> {
    let mut wf = crate::workflow::load_path(path, placeholders)?;
    let issues = inline_skill_refs(&mut wf, skills);
    if issues.has_errors() { Err(issues) } else { Ok(wf) }
}
