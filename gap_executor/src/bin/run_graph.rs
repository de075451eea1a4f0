//! `run_graph`: runs a workflow (the ROS 2 executable `ros2 run gap_executor run_graph`).

use std::process::ExitCode;

use clap::Parser;
use gap_core::ToolRegistry;
use gap_executor::cli::{self, RunArgs};

/// Runs a gap workflow and writes its trace.
#[derive(Parser)]
#[command(name = "run_graph", version, about)]
struct Cli {
    #[command(flatten)]
    run: RunArgs,
}

#[cfg(feature = "sim")]
mod sim {
    use std::sync::Arc;

    use gap_core::ToolRegistry;
    use gap_core::world::WorldSource;

    /// Attaches the embedded MuJoCo simulator.
    pub struct EmbeddedSim;

    impl gap_executor::cli::ConnectorFactory for EmbeddedSim {
        fn attach_sim(&self, spec: &str, registry: &mut ToolRegistry) -> Result<Option<Arc<dyn WorldSource>>, String> {
            gap_connector_sim::attach(spec, registry).map(Some).map_err(|e| e.to_string())
        }
    }
}

fn main() -> ExitCode {
    let args = Cli::parse();
    cli::init_logging();
    let runtime = match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return ExitCode::from(1);
        }
    };
    #[cfg(feature = "sim")]
    let connectors = sim::EmbeddedSim;
    #[cfg(not(feature = "sim"))]
    let connectors = cli::NoConnector;
    ExitCode::from(runtime.block_on(cli::run(args.run, &connectors, ToolRegistry::new())))
}
