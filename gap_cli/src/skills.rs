//! `gap skills list|show|check`: the bundles of the skill registries.
//!
//! The registries are discovered as `docs/skills.md` describes (`--skills`, then
//! `GAP_SKILLS_PATH`, then the user `registries.toml`, then the shipped `skills/`).

use std::path::PathBuf;

use gap_core::ToolRegistry;
use gap_executor::script::check_script;
use gap_executor::skills::refs::subgraph_file;
use gap_executor::skills::{BundleKind, SkillBundle, SkillRegistry};
use gap_executor::workflow::{self, NodeKind};

use crate::table;

/// Where to look for bundles.
#[derive(Debug, Clone, clap::Args)]
pub struct RegistryArgs {
    /// A skill registry directory (with skills/, tools/, policies/); repeatable. Replaces
    /// GAP_SKILLS_PATH, the user registries and the shipped skills/.
    #[arg(long = "skills", visible_alias = "registry", value_name = "PATH")]
    pub skills: Vec<PathBuf>,
}

#[derive(Debug, clap::Subcommand)]
pub enum SkillsCommand {
    /// Lists every bundle: name, kind, what it does, registry.
    List(RegistryArgs),
    /// Shows one bundle: its contract, requirements and body.
    Show {
        name: String,
        #[command(flatten)]
        registry: RegistryArgs,
    },
    /// Validates every bundle (frontmatter, subgraph, scripts, allowed tools); exit 1 on any FAIL.
    Check(RegistryArgs),
}

/// Loads the registries, printing discovery warnings; `None` after printing the error.
pub fn load_registry(args: &RegistryArgs) -> Option<SkillRegistry> {
    match SkillRegistry::from_env(&args.skills) {
        Ok(reg) => {
            for w in &reg.warnings {
                eprintln!("warning: {w}");
            }
            Some(reg)
        }
        Err(e) => {
            eprintln!("error: {e}");
            None
        }
    }
}

/// Runs a `gap skills` subcommand; `tools` is the registry allowed tools are resolved against.
pub fn run(command: SkillsCommand, tools: Option<&ToolRegistry>) -> u8 {
    match command {
        SkillsCommand::List(args) => load_registry(&args).map_or(1, |reg| list(&reg)),
        SkillsCommand::Show { name, registry } => load_registry(&registry).map_or(1, |reg| show(&reg, &name)),
        SkillsCommand::Check(args) => load_registry(&args).map_or(1, |reg| check(&reg, tools)),
    }
}

fn list(reg: &SkillRegistry) -> u8 {
    let mut rows = vec![vec!["NAME".into(), "KIND".into(), "DESCRIPTION".into(), "REGISTRY".into()]];
    for b in reg.bundles() {
        rows.push(vec![
            b.name.clone(),
            b.kind.as_str().into(),
            table::first_sentence(&b.description),
            b.registry.clone(),
        ]);
    }
    for f in &reg.failures {
        rows.push(vec![f.name.clone(), f.kind.as_str().into(), "BROKEN (gap skills check)".into(), f.registry.clone()]);
    }
    for s in &reg.shadowed {
        rows.push(vec![s.name.clone(), s.kind.as_str().into(), format!("SHADOWED by '{}'", s.by), s.registry.clone()]);
    }
    if reg.bundles().next().is_none() {
        eprintln!("error: no bundles found in {}", reg.describe_roots());
        return 1;
    }
    print!("{}", table::format(&rows));
    0
}

fn show(reg: &SkillRegistry, name: &str) -> u8 {
    let Some(b) = reg.get(name) else {
        match reg.failure(name) {
            Some(f) => eprintln!("error: bundle '{name}' could not be loaded: {}", f.error),
            None => {
                let hint = gap_core::tool::closest(name, reg.names())
                    .map(|s| format!(" (did you mean '{s}'?)"))
                    .unwrap_or_default();
                eprintln!("error: no bundle '{name}'{hint} in {}", reg.describe_roots());
            }
        }
        return 1;
    };
    print!("{}", describe(b));
    0
}

fn map_lines(title: &str, entries: impl Iterator<Item = (String, String)>) -> String {
    let lines: Vec<String> = entries.map(|(k, v)| format!("  {k}: {v}\n")).collect();
    if lines.is_empty() { String::new() } else { format!("{title}:\n{}", lines.concat()) }
}

fn describe(b: &SkillBundle) -> String {
    let g = &b.gap;
    let mut out = format!(
        "name: {}\nkind: {}\nregistry: {}\ndir: {}\ndescription: {}\n",
        b.name,
        b.kind.as_str(),
        b.registry,
        b.dir.display(),
        b.description
    );
    if !b.tags.is_empty() {
        out += &format!("tags: {}\n", b.tags.join(", "));
    }
    out += &map_lines("exit_conditions", g.exit_conditions.clone().into_iter());
    out += &map_lines("required_inputs", g.required_inputs.clone().into_iter());
    out += &map_lines("produces_outputs", g.produces_outputs.clone().into_iter());
    out += &map_lines("canonical_scripts", g.canonical_scripts.clone().into_iter());
    out += &map_lines("tools", g.tools.clone().into_iter());
    if !g.allowed_tools.is_empty() {
        out += &format!("allowed_tools: {}\n", g.allowed_tools.join(", "));
    }
    out += &format!("requires: {}\n", requires_text(b));
    if b.kind == BundleKind::Skill {
        out += &format!(
            "subgraph: {} (use as {{\"type\": \"subgraph\", \"ref\": \"skill:{}\"}})\n",
            subgraph_file(b).display(),
            b.name
        );
    }
    if let Some(s) = &g.serving {
        out += &format!("serving: {} {:?}\n", s.protocol, s.command);
    }
    format!("{out}\n{}", b.body)
}

/// `gpu, env A, one of B|C, weights w` — or `nothing` / `undeclared`.
pub fn requires_text(b: &SkillBundle) -> String {
    let Some(r) = &b.gap.requires else { return "undeclared".into() };
    let mut parts = Vec::new();
    if r.gpu || b.gap.serving.as_ref().is_some_and(|s| s.requires_gpu) {
        parts.push("gpu".to_string());
    }
    parts.extend(r.env.iter().map(|v| format!("env {v}")));
    if !r.env_any.is_empty() {
        parts.push(format!("one of {}", r.env_any.join("|")));
    }
    parts.extend(r.weights.iter().map(|w| format!("weights {w}")));
    if parts.is_empty() { "nothing".into() } else { parts.join(", ") }
}

/// Problems of one loaded bundle beyond its frontmatter (errors, then warnings).
fn bundle_problems(b: &SkillBundle, tools: Option<&ToolRegistry>) -> (Vec<String>, Vec<String>) {
    let mut errors = Vec::new();
    let mut warnings = b.warnings.clone();
    for (logical, path) in &b.gap.canonical_scripts {
        if !b.dir.join(path).is_file() {
            errors.push(format!("canonical script '{logical}': {path} does not exist"));
        }
    }
    if b.kind == BundleKind::Skill {
        errors.extend(subgraph_problems(b));
    }
    if let Some(tools) = tools {
        for t in b.gap.allowed_tools.iter().filter(|t| !tools.contains(t)) {
            warnings.push(format!("allowed tool '{t}' is not registered here"));
        }
    }
    (errors, warnings)
}

/// The skill's subgraph loads and its scripts compile.
fn subgraph_problems(b: &SkillBundle) -> Vec<String> {
    let file = subgraph_file(b);
    let sg = match workflow::load_subgraph_file(&file, &format!("subgraphs.{}", b.name)) {
        Ok(sg) => sg,
        Err(issues) => return issues.0.iter().map(|i| format!("{}: {i}", file.display())).collect(),
    };
    let mut problems = Vec::new();
    for (n, node) in &sg.scope.nodes {
        if let NodeKind::Script { script } | NodeKind::Router { script } = &node.kind
            && let Err(issue) = check_script(&b.dir, script, &format!("nodes.{n}.script"))
        {
            problems.push(format!("{}: {issue}", file.display()));
        }
    }
    for (value, _) in b
        .gap
        .exit_conditions
        .iter()
        .filter(|(v, _)| !sg.exit.success_values.contains(v) && sg.on_error.as_deref() != Some(v.as_str()))
    {
        problems.push(format!("exit_conditions '{value}' is neither a success value nor on_error of the subgraph"));
    }
    if !b.gap.exit_conditions.is_empty() {
        for value in sg.exit.success_values.iter().chain(sg.on_error.iter()) {
            if !b.gap.exit_conditions.contains_key(value) {
                problems.push(format!("the subgraph can exit '{value}', which gap.exit_conditions does not declare"));
            }
        }
    }
    problems
}

fn check(reg: &SkillRegistry, tools: Option<&ToolRegistry>) -> u8 {
    let mut failed = !reg.failures.is_empty();
    for f in &reg.failures {
        println!("FAIL {} ({}): {}", f.name, f.registry, f.error);
    }
    for b in reg.bundles() {
        let (errors, warnings) = bundle_problems(b, tools);
        if errors.is_empty() {
            println!("ok   {} ({} {})", b.name, b.registry, b.kind.as_str());
        }
        for e in &errors {
            println!("FAIL {} ({}): {e}", b.name, b.registry);
        }
        for w in &warnings {
            println!("WARN {} ({}): {w}", b.name, b.registry);
        }
        failed |= !errors.is_empty();
    }
    for s in &reg.shadowed {
        println!("SHADOWED {} ({}) by registry '{}'", s.name, s.registry, s.by);
    }
    if reg.is_empty() {
        println!("FAIL no bundles found in {}", reg.describe_roots());
        return 1;
    }
    u8::from(failed)
}
