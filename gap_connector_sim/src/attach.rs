//! The one-call entry point the `run_graph` and `gap` binaries use for `--sim`.

use std::sync::Arc;

use gap_core::ToolRegistry;
use gap_core::world::WorldSource;

use crate::connector::{SimConnector, SimSpec};

/// Starts the simulator for `spec` (`FAMILY[/TASK][:SEED]`), registers its tools and returns its
/// world source. The tools keep the simulator thread alive as long as the registry lives.
pub fn attach(spec: &str, registry: &mut ToolRegistry) -> Result<Arc<dyn WorldSource>, String> {
    let spec = SimSpec::parse(spec).map_err(|e| e.to_string())?;
    let connector = SimConnector::start(spec).map_err(|e| e.to_string())?;
    connector.register_tools(registry).map_err(|e| e.to_string())?;
    Ok(connector.world_source())
}
