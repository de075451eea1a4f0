//! `gap`: the command line of gap. `gap run` is `run_graph` under one roof; `gap skills`,
//! `gap tools` and `gap check` inspect the bundle registries and the tools (docs/skills.md);
//! `gap launch` runs ROS 2 YAML launch files (docs/launch.md); `gap benchmark` runs grids of
//! trials on the simulator (docs/benchmark.md); `gap trace-diff`, `gap render` and `gap viz`
//! look at runs (docs/viz.md); `gap collect`, `gap record` and `gap dataset` record bags and
//! export datasets (docs/recording.md); `gap policy` serves policy bundles (docs/policies.md);
//! `gap generate` writes workflows from instructions (docs/generation.md).

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};
use gap_core::ToolRegistry;
use gap_executor::cli::{self, AttachSim, RunArgs};

#[cfg(feature = "sim")]
mod benchmark;
mod check;
#[cfg(feature = "sim")]
mod collect;
mod dataset;
mod generate;
mod install;
mod launch;
mod policy;
#[cfg(feature = "ros")]
mod record;
mod registry;
mod render;
mod run_trace;
mod scaffold;
mod skills;
#[cfg(feature = "sim")]
mod sweep;
mod table;
mod tools;
mod trace_diff;
#[cfg(feature = "sim")]
mod trial;
mod viz;

/// Graph as Policy: LLM-written, inspectable task graphs for robots.
#[derive(Parser)]
#[command(name = "gap", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Runs a workflow (same flags as `run_graph`).
    Run(RunArgs),
    /// Runs a workflow over many seeds of a simulator task family, in worker processes.
    #[cfg(feature = "sim")]
    Sweep(sweep::SweepArgs),
    /// Runs a benchmark grid (modes × families × tasks × seeds) from a YAML config, with a report
    /// and an optional gate.
    #[cfg(feature = "sim")]
    Benchmark(benchmark::BenchmarkArgs),
    /// Lists, shows, checks, creates and installs skill, tool and policy bundles.
    #[command(subcommand)]
    Skills(skills::SkillsCommand),
    /// Lists and shows the tools a run registers (simulator, bundles).
    #[command(subcommand)]
    Tools(tools::ToolsCommand),
    /// Shows which bundles can run on this machine (GPU, env vars, weights) and why not.
    Check(skills::RegistryArgs),
    /// Creates, adds, removes and lists user skill registries.
    #[command(subcommand)]
    Registry(registry::RegistryCommand),
    /// Runs a ROS 2 YAML launch file (no ROS install needed).
    Launch(launch::LaunchArgs),
    /// Compares two traces node by node and reports where they diverge (exit 0 same, 1 different).
    TraceDiff(trace_diff::TraceDiffArgs),
    /// Draws a workflow as an SVG picture (subgraphs as lanes, edges labelled with exit values).
    Render(render::RenderArgs),
    /// Serves a local web app over trace, sweep and benchmark directories.
    Viz(viz::VizArgs),
    /// Runs a workflow as a scripted expert for N simulator episodes, recorded into one bag.
    #[cfg(feature = "sim")]
    Collect(collect::CollectArgs),
    /// Records ROS 2 topics over DDS into a bag (like `ros2 bag record`).
    #[cfg(feature = "ros")]
    Record(record::RecordArgs),
    /// Inspects, repairs and exports recorded bags (LeRobot datasets).
    #[command(subcommand)]
    Dataset(dataset::DatasetCommand),
    /// Writes a workflow directory for an instruction with an LLM or the offline template
    /// (docs/generation.md).
    Generate(generate::GenerateArgs),
    /// Lists policy bundles and serves them (openpi websocket servers).
    #[command(subcommand)]
    Policy(policy::PolicyCommand),
    /// Internal: how `gap launch` starts each process.
    #[command(name = "__launch-exec", hide = true)]
    LaunchExec(launch::ExecArgs),
}

fn attach_sim() -> Option<AttachSim> {
    #[cfg(feature = "sim")]
    return Some(gap_connector_sim::attach);
    #[cfg(not(feature = "sim"))]
    return None;
}

/// Ctrl-C and SIGTERM for a command that stops gracefully on them, installed now; `None` (with
/// the reason on stderr) when they cannot be.
fn stop_signals() -> Option<gap_core::stop::StopSignals> {
    gap_core::stop::StopSignals::install().map_err(|e| eprintln!("error: {e}")).ok()
}

/// `gap skills`; `check` resolves allowed tools against the default simulator's registry.
async fn skills_command(command: skills::SkillsCommand) -> u8 {
    let tools = match &command {
        skills::SkillsCommand::Check(args) => {
            let source = tools::ToolSourceArgs {
                sim: tools::DEFAULT_SIM.into(),
                no_sim: false,
                tools: vec![],
                registry: args.registry.clone(),
            };
            // Quietly: `skills::run` loads the registries again and prints their warnings.
            let skills = gap_executor::skills::SkillRegistry::from_env(&args.registry.skills).ok();
            tools::tool_registry(&source, skills.as_ref(), attach_sim()).await
        }
        _ => None,
    };
    skills::run(command, tools.as_deref())
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().collect();
    // Only `gap run` takes a ROS node's `--ros-args` tail; other commands (the launcher's
    // process wrapper among them) pass such arguments on untouched.
    let (own, ros_args) = match argv.get(1).map(String::as_str) {
        Some("run" | "record") => cli::split_ros_args(argv),
        _ => (argv, Vec::new()),
    };
    let args = Cli::parse_from(own);
    let Some(command) = args.command else {
        let _ = Cli::command().print_help();
        return ExitCode::from(1);
    };
    if let Command::LaunchExec(exec) = command {
        return launch::exec_child(exec);
    }
    let code = cli::main_with(async move {
        match command {
            Command::Run(mut run) => {
                run.ros_args = ros_args;
                cli::run(run, attach_sim(), ToolRegistry::new()).await
            }
            #[cfg(feature = "sim")]
            Command::Sweep(args) => sweep::run(args).await,
            #[cfg(feature = "sim")]
            Command::Benchmark(args) => benchmark::run(args).await,
            Command::Skills(command) => skills_command(command).await,
            Command::Tools(command) => tools::run(command, attach_sim()).await,
            Command::Check(args) => check::run(&args),
            Command::Registry(command) => registry::run(command),
            Command::Launch(args) => launch::run(args).await,
            Command::TraceDiff(args) => trace_diff::run(&args),
            Command::Render(args) => render::run(&args),
            Command::Viz(args) => viz::run(args).await,
            #[cfg(feature = "sim")]
            Command::Collect(args) => collect::run(args).await,
            #[cfg(feature = "ros")]
            Command::Record(mut args) => {
                args.ros_args = ros_args;
                record::run(args).await
            }
            Command::Dataset(command) => dataset::run(command),
            Command::Generate(args) => generate::run(args, attach_sim()).await,
            Command::Policy(command) => policy::run(command).await,
            Command::LaunchExec(_) => 2,
        }
    });
    // The runtime is gone, and with it the tools: let any simulator thread finish first.
    #[cfg(feature = "sim")]
    if !gap_connector_sim::wait_for_simulators(std::time::Duration::from_secs(5)) {
        eprintln!("gap: the simulator thread did not stop within 5 s");
    }
    code
}
