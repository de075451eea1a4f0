//! `gap tools list|show`: the tools a run would have — the simulator's (as `--sim` registers
//! them), `--tools` stdio bundles', the in-process tool bundles' (geometry), and the catalog
//! entries (`gap.tools`) of bundles that are not running (a stdio bundle such as vlm until it is
//! started with `--tools DIR`). A bundle that cannot run here (a missing key, no GPU) says why.

use std::path::PathBuf;
use std::sync::Arc;

use gap_core::{Provider, ToolRegistry};
use gap_executor::cli::{AttachSim, build_registry};
use gap_executor::skills::{Probe, SkillBundle, SkillRegistry, readiness};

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
    /// Why the tool's bundle cannot run here, if it cannot.
    note: String,
    schema: Option<serde_json::Value>,
}

/// The tool registry a `--sim` run would build (without the stdio bundles' processes left
/// running), with the in-process tool bundles of `skills`; `None` after printing why it could
/// not be built.
pub async fn tool_registry(
    source: &ToolSourceArgs,
    skills: Option<&SkillRegistry>,
    attach: Option<AttachSim>,
) -> Option<Arc<ToolRegistry>> {
    let sim = (!source.no_sim && attach.is_some()).then_some(source.sim.as_str());
    match build_registry(sim, &source.tools, skills, attach, ToolRegistry::new()).await {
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

/// How a bundle's tools run: `in-process`, or its serving protocol.
fn transport(b: &SkillBundle) -> &str {
    b.gap.serving.as_ref().map_or("in-process", |s| s.protocol.as_str())
}

/// `not ready: <reasons>` for a bundle that cannot run here, else empty.
fn note_for(b: &SkillBundle, probe: &Probe<'_>) -> String {
    let r = readiness(b, probe);
    if r.ready { String::new() } else { format!("not ready: {}", r.reasons.join("; ")) }
}

fn entries(tools: &ToolRegistry, skills: Option<&SkillRegistry>, probe: &Probe<'_>) -> Vec<Entry> {
    let bundle = |name: &str| skills.and_then(|s| s.get(name));
    let mut out: Vec<Entry> = tools
        .descriptors()
        .map(|d| {
            let provider = tools.provider(&d.name);
            let owner = match provider {
                Some(Provider::Bundle(n)) => bundle(n),
                _ => None,
            };
            Entry {
                name: d.name.clone(),
                description: d.description.clone(),
                tags: d.tags.clone(),
                provider: match owner {
                    Some(b) => format!("{} bundle '{}' ({})", b.kind.as_str(), b.name, transport(b)),
                    None => provider.map(ToString::to_string).unwrap_or_default(),
                },
                note: owner.map(|b| note_for(b, probe)).unwrap_or_default(),
                schema: Some(d.input_schema.clone()),
            }
        })
        .collect();
    for b in skills.into_iter().flat_map(SkillRegistry::bundles) {
        let how = match transport(b) {
            "stdio-msgpack" => format!("catalog; start it with --tools {}", b.dir.display()),
            "websocket" => "catalog; served by its policy server".to_string(),
            _ => "catalog".to_string(),
        };
        for (name, summary) in b.gap.tools.iter().filter(|(n, _)| !tools.contains(n)) {
            out.push(Entry {
                name: name.clone(),
                description: summary.clone(),
                tags: b.tags.clone(),
                provider: format!("{} bundle '{}' ({how})", b.kind.as_str(), b.name),
                note: note_for(b, probe),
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
    let skills = load_registry(&source.registry);
    let Some(tools) = tool_registry(source, skills.as_ref(), attach).await else { return 1 };
    let env = |k: &str| std::env::var(k).ok();
    let probe = Probe { gpu: crate::check::gpu_present(), env: &env };
    let all = entries(&tools, skills.as_ref(), &probe);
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
    let mut rows = vec![vec!["NAME".to_string(), "TAGS".into(), "PROVIDER".into(), "NOTE".into()]];
    rows.extend(all.iter().map(|e| vec![e.name.clone(), e.tags.join(","), e.provider.clone(), e.note.clone()]));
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
        "note": e.note,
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
