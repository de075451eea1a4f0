//! `gap`: the command line of gap. `gap run` is `run_graph` under one roof with the
//! subcommands later issues add (skills, tools, check, benchmark, record, viz ...).

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};
use gap_core::ToolRegistry;
use gap_executor::cli::{self, AttachSim, RunArgs};

#[cfg(feature = "sim")]
mod sweep;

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
}

fn attach_sim() -> Option<AttachSim> {
    #[cfg(feature = "sim")]
    return Some(gap_connector_sim::attach);
    #[cfg(not(feature = "sim"))]
    return None;
}

fn main() -> ExitCode {
    let args = Cli::parse();
    let Some(command) = args.command else {
        let _ = Cli::command().print_help();
        return ExitCode::from(1);
    };
    cli::main_with(async move {
        match command {
            Command::Run(run) => cli::run(run, attach_sim(), ToolRegistry::new()).await,
            #[cfg(feature = "sim")]
            Command::Sweep(args) => sweep::run(args).await,
        }
    })
}
