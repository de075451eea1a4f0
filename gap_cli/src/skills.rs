//! `gap skills list|show|check|new|install`: the bundles of the skill registries.
//!
//! The registries are discovered as `docs/skills.md` describes (`--skills`, then
//! `GAP_SKILLS_PATH`, then the user `registries.toml`, then the shipped `skills/`).
//! `new` scaffolds a bundle ([`crate::scaffold`]), `install` copies one into a registry
//! ([`crate::install`]); both hold a bundle to the rules `check` applies.

use std::path::{Path, PathBuf};

use gap_core::ToolRegistry;
use gap_executor::script::check_script;
use gap_executor::skills::manifest::{kind_of_dir, read_bundle};
use gap_executor::skills::refs::subgraph_file;
use gap_executor::skills::{BundleKind, SkillBundle, SkillRegistry};
use gap_executor::validate::canonical_script_issues;
use gap_executor::workflow::{self, NodeKind};

use crate::{install, scaffold, table};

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
    /// Validates every bundle (frontmatter, subgraph, scripts, canonical-script contracts,
    /// allowed tools); exit 1 on any FAIL. With DIRs: only those bundle directories.
    Check(CheckArgs),
    /// Creates a new bundle that `gap skills check` accepts, ready to edit.
    New(NewArgs),
    /// Checks a bundle (a directory, .zip, .tar.gz or .tgz) and copies it into a registry.
    Install(InstallArgs),
}

/// `gap skills check`.
#[derive(Debug, Clone, clap::Args)]
pub struct CheckArgs {
    /// Bundle directories to check instead of the registries' bundles.
    #[arg(value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

/// The kind of a new bundle.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum KindArg {
    Skill,
    Tool,
    Policy,
}

impl KindArg {
    fn kind(self) -> BundleKind {
        match self {
            KindArg::Skill => BundleKind::Skill,
            KindArg::Tool => BundleKind::Tool,
            KindArg::Policy => BundleKind::Policy,
        }
    }
}

/// `gap skills new`.
#[derive(Debug, Clone, clap::Args)]
pub struct NewArgs {
    /// The bundle's name: lowercase letters, digits and single hyphens, at most 64 characters.
    pub name: String,
    /// What to create: a skill (subgraph + script), a tool (stdio server) or a policy (serving recipe).
    #[arg(long, value_enum)]
    pub kind: KindArg,
    /// Where to create NAME/ (default: the current directory); in a registry, under its kind folder.
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub dir: PathBuf,
}

/// `gap skills install`.
#[derive(Debug, Clone, clap::Args)]
pub struct InstallArgs {
    /// A bundle directory, or a .zip / .tar.gz / .tgz archive of one.
    #[arg(value_name = "PATH|ARCHIVE")]
    pub source: PathBuf,
    /// The registry to install into (default: the first user registry of `gap registry list`).
    #[arg(long, value_name = "DIR")]
    pub registry: Option<PathBuf>,
    /// The bundle's kind, when neither its folder nor its frontmatter says.
    #[arg(long, value_enum)]
    pub kind: Option<KindArg>,
    /// Replaces a bundle of the same name already in the registry.
    #[arg(long)]
    pub force: bool,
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
        SkillsCommand::Check(args) if !args.dirs.is_empty() => check_dirs(&args.dirs, tools),
        SkillsCommand::Check(args) => load_registry(&args.registry).map_or(1, |reg| check(&reg, tools)),
        SkillsCommand::New(args) => new(&args),
        SkillsCommand::Install(args) => install_command(&args),
    }
}

fn new(args: &NewArgs) -> u8 {
    match scaffold::create(&args.name, args.kind.kind(), &args.dir) {
        Ok(dir) => {
            println!("created {} bundle '{}' in {}", args.kind.kind().as_str(), args.name, dir.display());
            println!(
                "next: edit its SKILL.md, then `gap skills check {}` and `gap skills install {}`",
                dir.display(),
                dir.display()
            );
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            if matches!(e, scaffold::ScaffoldError::BadName(_)) { 2 } else { 1 }
        }
    }
}

fn install_command(args: &InstallArgs) -> u8 {
    let result = install::target_registry(args.registry.as_deref()).and_then(|registry| {
        install::install(&args.source, &registry, args.kind.map(KindArg::kind), args.force, &|b| {
            bundle_problems(b, None)
        })
    });
    match result {
        Ok(done) => {
            for w in &done.warnings {
                println!("WARN {}: {w}", done.name);
            }
            for old in &done.replaced {
                println!("replaced {}", old.display());
            }
            println!("installed {} bundle '{}' into {}", done.kind.as_str(), done.name, done.dir.display());
            0
        }
        Err(e) => {
            eprintln!("error: {}", e.message);
            if e.usage { 2 } else { 1 }
        }
    }
}

/// `gap skills check DIR...`: each directory as one bundle.
fn check_dirs(dirs: &[PathBuf], tools: Option<&ToolRegistry>) -> u8 {
    let mut failed = false;
    for dir in dirs {
        let label =
            dir.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_else(|| dir.display().to_string());
        match read_dir_bundle(dir) {
            Ok(b) => failed |= report_bundle(&b, &dir.display().to_string(), tools),
            Err(e) => {
                println!("FAIL {label} ({}): {e}", dir.display());
                failed = true;
            }
        }
    }
    u8::from(failed)
}

/// A bundle directory outside (or inside) a registry.
fn read_dir_bundle(dir: &Path) -> Result<SkillBundle, String> {
    if !dir.join("SKILL.md").is_file() {
        return Err(format!("{} has no SKILL.md: not a bundle directory", dir.display()));
    }
    // `gap skills check .` inside the bundle: the directory's own name is what `name` must be.
    let dir = dir.canonicalize().map_err(|e| format!("{}: {e}", dir.display()))?;
    let kind = kind_of_dir(&dir).map_err(|e| e.to_string())?;
    read_bundle(&dir, kind).map_err(|e| e.to_string())
}

/// Prints `ok`/`FAIL`/`WARN` lines for one bundle; returns whether it failed.
fn report_bundle(b: &SkillBundle, origin: &str, tools: Option<&ToolRegistry>) -> bool {
    let (errors, warnings) = bundle_problems(b, tools);
    if errors.is_empty() {
        println!("ok   {} ({origin} {})", b.name, b.kind.as_str());
    }
    for e in &errors {
        println!("FAIL {} ({origin}): {e}", b.name);
    }
    for w in &warnings {
        println!("WARN {} ({origin}): {w}", b.name);
    }
    !errors.is_empty()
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
pub fn bundle_problems(b: &SkillBundle, tools: Option<&ToolRegistry>) -> (Vec<String>, Vec<String>) {
    let mut errors = Vec::new();
    let mut warnings = b.warnings.clone();
    for (logical, path) in &b.gap.canonical_scripts {
        if !b.dir.join(path).is_file() {
            errors.push(format!("canonical script '{logical}': {path} does not exist"));
        }
    }
    if b.kind == BundleKind::Skill {
        subgraph_problems(b, &mut errors, &mut warnings);
    }
    if b.kind == BundleKind::Tool && b.gap.serving.is_none() && gap_tools::in_process(&b.name).is_none() {
        warnings.push(format!(
            "no gap.serving and no in-process implementation named '{}' is linked into this gap, so its tools cannot run; declare gap.serving (e.g. protocol stdio-msgpack) to serve them out of process",
            b.name
        ));
    }
    if let Some(s) = b.gap.serving.as_ref().filter(|s| s.protocol == "stdio-msgpack") {
        let program = &s.command[0];
        if (program.contains('/') || program.ends_with(".py"))
            && !b.dir.join(program).exists()
            && !Path::new(program).is_absolute()
        {
            errors.push(format!("gap.serving.command: '{program}' does not exist in the bundle"));
        }
        for arg in s.command.iter().skip(1).filter(|a| a.ends_with(".py")) {
            if !b.dir.join(arg).is_file() {
                errors.push(format!("gap.serving.command: '{arg}' does not exist in the bundle"));
            }
        }
    }
    if let Some(tools) = tools {
        for t in b.gap.allowed_tools.iter().filter(|t| !tools.contains(t)) {
            warnings.push(format!("allowed tool '{t}' is not registered here"));
        }
    }
    (errors, warnings)
}

/// The skill's subgraph loads, its scripts compile, its exits match `exit_conditions` and it
/// keeps the contract of its canonical scripts (SK2–SK4).
fn subgraph_problems(b: &SkillBundle, problems: &mut Vec<String>, warnings: &mut Vec<String>) {
    let file = subgraph_file(b);
    let sg = match workflow::load_subgraph_file(&file, &format!("subgraphs.{}", b.name)) {
        Ok(sg) => sg,
        Err(issues) => {
            problems.extend(issues.0.iter().map(|i| format!("{}: {i}", file.display())));
            return;
        }
    };
    for issue in canonical_script_issues("", &sg, b) {
        let line = format!("{}: {issue}", file.display());
        if issue.is_error() { problems.push(line) } else { warnings.push(line) }
    }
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
}

fn check(reg: &SkillRegistry, tools: Option<&ToolRegistry>) -> u8 {
    let mut failed = !reg.failures.is_empty();
    for f in &reg.failures {
        println!("FAIL {} ({}): {}", f.name, f.registry, f.error);
    }
    for b in reg.bundles() {
        failed |= report_bundle(b, &b.registry, tools);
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
