//! `gap tools list|show`: the tools a run would have — the simulator's (as `--sim` registers
//! them), `--tools` stdio bundles', and the catalog entries (`gap.tools`) of tool bundles.

use std::path::PathBuf;
use std::sync::Arc;

use gap_core::ToolRegistry;
use gap_executor::cli::{AttachSim, build_registry};
use gap_executor::skills::SkillRegistry;

use crate::skills::{RegistryArgs, load_registry};
use crate::table;

/// The simulator spec `gap tools` attaches when `--sim` is not given.
pub const DEFAULT_SIM: &str = "tabletop/pick_place";

#[derive(Debug, Clone, clap::Args)]
pub struct ToolSourceArgs {
    /// Simulator whose tools to list (FAMILY[/TASK][:SEED]).
    #[arg(long, value_name = "FAMILY/TASK[:SEED]", default_value = DEFAULT_SIM)]
    pub sim: String,
    /// Lists no simulator tools.
    #[arg(long)]
    pub no_sim: bool,
    /// Also starts these stdio-msgpack tool bundles and lists their tools (repeatable).
    #[arg(long = "tools", value_name = "DIR")]
    pub tools: Vec<PathBuf>,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

#[derive(Debug, clap::Subcommand)]
pub enum ToolsCommand {
    /// Lists every tool: name, tags, provider.
    List(ToolSourceArgs),
    /// Prints one tool's description, tags, provider and JSON input schema as JSON.
    Show {
        name: String,
        #[command(flatten)]
        source: ToolSourceArgs,
    },
}

/// One row of the listing.
struct Entry {
    name: String,
    description: String,
    tags: Vec<String>,
    provider: String,
    schema: Option<serde_json::Value>,
}

/// The tool registry a `--sim` run would build (without the stdio bundles' processes left
/// running); `None` after printing why it could not be built.
pub async fn tool_registry(source: &ToolSourceArgs, attach: Option<AttachSim>) -> Option<Arc<ToolRegistry>> {
    let sim = (!source.no_sim && attach.is_some()).then_some(source.sim.as_str());
    match build_registry(sim, &source.tools, attach, ToolRegistry::new()).await {
        Ok(setup) => {
            for b in &setup.bundles {
                b.shutdown().await;
            }
            Some(setup.registry)
        }
        Err(e) => {
            eprintln!(
                "error: {}",
                match e {
                    gap_executor::cli::CliError::Usage(m) | gap_executor::cli::CliError::Failed(m) => m,
                }
            );
            None
        }
    }
}

fn entries(tools: &ToolRegistry, skills: Option<&SkillRegistry>) -> Vec<Entry> {
    let mut out: Vec<Entry> = tools
        .descriptors()
        .map(|d| Entry {
            name: d.name.clone(),
            description: d.description.clone(),
            tags: d.tags.clone(),
            provider: tools.provider(&d.name).map(ToString::to_string).unwrap_or_default(),
            schema: Some(d.input_schema.clone()),
        })
        .collect();
    for b in skills.into_iter().flat_map(SkillRegistry::bundles) {
        for (name, summary) in b.gap.tools.iter().filter(|(n, _)| !tools.contains(n)) {
            out.push(Entry {
                name: name.clone(),
                description: summary.clone(),
                tags: b.tags.clone(),
                provider: format!("{} bundle '{}' (catalog)", b.kind.as_str(), b.name),
                schema: None,
            });
        }
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// Runs a `gap tools` subcommand.
pub async fn run(command: ToolsCommand, attach: Option<AttachSim>) -> u8 {
    let (source, name) = match &command {
        ToolsCommand::List(s) => (s, None),
        ToolsCommand::Show { name, source } => (source, Some(name.as_str())),
    };
    let Some(tools) = tool_registry(source, attach).await else { return 1 };
    let skills = load_registry(&source.registry);
    let all = entries(&tools, skills.as_ref());
    match name {
        None => list(&all),
        Some(name) => show(&all, name),
    }
}

fn list(all: &[Entry]) -> u8 {
    if all.is_empty() {
        eprintln!("error: no tools (no simulator attached and no tool bundles)");
        return 1;
    }
    let mut rows = vec![vec!["NAME".to_string(), "TAGS".into(), "PROVIDER".into()]];
    rows.extend(all.iter().map(|e| vec![e.name.clone(), e.tags.join(","), e.provider.clone()]));
    print!("{}", table::format(&rows));
    0
}

fn show(all: &[Entry], name: &str) -> u8 {
    let Some(e) = all.iter().find(|e| e.name == name) else {
        let hint = gap_core::tool::closest(name, all.iter().map(|e| e.name.as_str()))
            .map(|s| format!(" (did you mean '{s}'?)"))
            .unwrap_or_default();
        eprintln!("error: no tool '{name}'{hint}");
        return 1;
    };
    let json = serde_json::json!({
        "name": e.name,
        "description": e.description,
        "tags": e.tags,
        "provider": e.provider,
        "input_schema": e.schema,
    });
    match serde_json::to_string_pretty(&json) {
        Ok(text) => {
            println!("{text}");
            0
        }
        Err(err) => {
            eprintln!("error: {err}");
            1
        }
    }
}
