//! `policy_node` (feature `ros`): one policy bundle as a managed ROS 2 node.
//!
//! - **configure** boots the bundle's server with the [`PolicyManager`] (or takes the external
//!   `url`, which must answer the openpi handshake), then finds the connector tools the loop
//!   needs (`robot.get_observation`, `sim.apply_policy_action`, and `vlm.query_yes_no` when some
//!   node serves it) on `/gap/tool_catalog` and registers them as remote tools;
//! - **activate** serves `<policy>.run` as a `CallTool` service (`/gap/tool/<policy>/run`) and
//!   lists it in `/gap/tool_catalog`, so `run_graph --ros` finds it like any connector tool;
//! - **deactivate** withdraws it (a running loop is cancelled and answers `Cancelled`);
//! - **cleanup** / **shutdown** also stop the server (SIGTERM, then SIGKILL of its process group).
//!
//! [`settings`] has the parameters, [`run_tool`] the served tool, [`observation`] the
//! observation the loop reads over ROS, [`status`] the `/diagnostics` tasks.

pub mod observation;
pub mod run_tool;
pub mod settings;
pub mod status;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use gap_core::{CancellationToken, Provider, ToolRegistry};
use gap_msgs::gap::{ToolCatalog, ToolInfo};
use gap_ros::lifecycle::{CallbackReturn, Lifecycle};
use gap_ros::node::GapNode;
use gap_ros::remote_tools::{self, RemoteOptions};
use gap_ros::tool_server::{ToolServer, serve_registry};
use ros2_client::service::ServiceMapping;

use crate::client::{ClientOptions, PolicyClient, normalize_url};
use crate::manager::{ManagerOptions, PolicyManager, PolicySource};
use crate::policy_loop::{ACTION_TOOL, PolicyEndpoint, VLM_TOOL};
use observation::OBSERVATION_TOOL;
use run_tool::{LoopStats, NodeRunTool};
use settings::Settings;

/// The longest one call of a connector tool (an observation, an action) may take.
const CONNECTOR_CALL_TIMEOUT: Duration = Duration::from_secs(30);
/// How long `shutdown` waits before firing the stop token, so the transition is answered first.
const SHUTDOWN_GRACE: Duration = Duration::from_millis(500);

/// What a configured node holds.
struct Configured {
    /// The managed server (None for an external `url`).
    manager: Option<PolicyManager>,
    /// The connector's remote tools and the node's `<policy>.run`.
    registry: Arc<ToolRegistry>,
    tool: String,
    server: Option<ToolServer>,
}

/// What `/diagnostics` reports about the server and the connector (plain data, read by the
/// status tasks without waiting for a transition).
#[derive(Clone, Debug, Default)]
pub struct ServerInfo {
    /// The bundle served.
    pub policy: String,
    /// `ws://host:port` of the server (None: unconfigured).
    pub url: Option<String>,
    /// The managed server's pid (its process group); None when external.
    pub pid: Option<i32>,
    /// The connector's node.
    pub connector: Option<String>,
    /// The services of the connector tools the loop calls.
    pub connector_services: Vec<String>,
    /// Whether `<policy>.run` is served now.
    pub serving: bool,
}

/// The node's policy: configure/activate/deactivate/cleanup of its server and its tool.
pub struct PolicyService {
    node: GapNode,
    mapping: ServiceMapping,
    state: tokio::sync::Mutex<Option<Configured>>,
    info: Mutex<ServerInfo>,
    stats: Arc<LoopStats>,
    /// The last withdrawn server: its catalog publisher keeps the empty catalog latched, so a
    /// late reader does not see the tool (a dropped publisher would leave the full one behind).
    withdrawn: Mutex<Option<ToolServer>>,
}

impl PolicyService {
    /// An unconfigured service on `node`.
    pub fn new(node: &GapNode, mapping: ServiceMapping) -> Arc<Self> {
        Arc::new(PolicyService {
            node: node.clone(),
            mapping,
            state: tokio::sync::Mutex::new(None),
            info: Mutex::new(ServerInfo::default()),
            stats: Arc::default(),
            withdrawn: Mutex::new(None),
        })
    }

    /// A copy of what diagnostics report.
    pub fn info(&self) -> ServerInfo {
        self.info.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// The counters of the served loops.
    pub fn stats(&self) -> &Arc<LoopStats> {
        &self.stats
    }

    /// The node it serves on.
    pub fn node(&self) -> &GapNode {
        &self.node
    }

    fn set_info(&self, info: ServerInfo) {
        *self.info.lock().unwrap_or_else(|p| p.into_inner()) = info;
    }

    /// Boots (or reaches) the server and finds the connector; on any error nothing is left
    /// running and the error is one line.
    pub async fn configure(&self) -> Result<(), String> {
        let mut state = self.state.lock().await;
        if state.is_some() {
            return Ok(());
        }
        let settings = Settings::from_node(&self.node)?;
        let (manager, url) = start_server(&settings).await?;
        let connector = match self.connector_tools(&settings).await {
            Ok(c) => c,
            Err(e) => {
                if let Some(m) = manager {
                    m.shutdown().await;
                }
                return Err(e);
            }
        };
        let endpoint = PolicyEndpoint { url: url.clone(), client: ClientOptions::default() };
        let (registry, tool) = match self.registry(&settings.policy, &connector, endpoint) {
            Ok(r) => r,
            Err(e) => {
                if let Some(m) = manager {
                    m.shutdown().await;
                }
                return Err(e);
            }
        };
        let pid = manager.as_ref().and_then(|m| m.servers().first().map(|s| s.pid));
        tracing::info!(
            "configured: policy '{}' at {url}{}; connector tools from {}",
            settings.policy,
            pid.map(|p| format!(" (pid {p})")).unwrap_or_else(|| " (external)".into()),
            connector.node
        );
        self.set_info(ServerInfo {
            policy: settings.policy.clone(),
            url: Some(url),
            pid,
            connector: Some(connector.node.clone()),
            connector_services: connector.tools.iter().map(|t| t.service.clone()).collect(),
            serving: false,
        });
        *state = Some(Configured { manager, registry, tool, server: None });
        Ok(())
    }

    /// The catalog entries of the connector tools the loop calls, from one node.
    async fn connector_tools(&self, settings: &Settings) -> Result<ToolCatalog, String> {
        let own = self.node.fully_qualified_name().to_string();
        let needed = [OBSERVATION_TOOL, ACTION_TOOL];
        let serves_all = |c: &ToolCatalog| needed.iter().all(|n| c.tools.iter().any(|t| t.name == *n));
        let found = |cs: &[ToolCatalog]| cs.iter().any(|c| c.node != own && serves_all(c));
        let catalogs = remote_tools::discover_until(&self.node, settings.connector_timeout, found)
            .await
            .map_err(|e| format!("reading /gap/tool_catalog: {e}"))?;
        let mut connectors = catalogs.iter().filter(|c| c.node != own && serves_all(c));
        let Some(connector) = connectors.next() else {
            return Err(format!(
                "no connector node serves {} within {:.0} s on ROS_DOMAIN_ID={} (is sim_node running?)",
                needed.join(" and "),
                settings.connector_timeout.as_secs_f64(),
                self.node.domain_id()
            ));
        };
        if let Some(other) = connectors.next() {
            return Err(format!("both {} and {} serve {ACTION_TOOL}; run one connector", connector.node, other.node));
        }
        let vlm: Option<ToolInfo> = catalogs.iter().flat_map(|c| c.tools.iter()).find(|t| t.name == VLM_TOOL).cloned();
        let tools = connector.tools.iter().filter(|t| needed.contains(&t.name.as_str())).cloned().chain(vlm).collect();
        Ok(ToolCatalog { stamp: connector.stamp, node: connector.node.clone(), tools })
    }

    /// The registry of a configured node: the remote connector tools and `<policy>.run`.
    fn registry(
        &self,
        policy: &str,
        connector: &ToolCatalog,
        endpoint: PolicyEndpoint,
    ) -> Result<(Arc<ToolRegistry>, String), String> {
        let mut registry = ToolRegistry::new();
        // The default resend of an unanswered first request is safe: the resend carries the
        // call's `call_id`, so a `sim.apply_policy_action` whose first copy already ran is
        // answered from that run, not applied twice.
        let options =
            RemoteOptions { call_timeout: CONNECTOR_CALL_TIMEOUT, mapping: self.mapping, ..Default::default() };
        remote_tools::register_remote(&mut registry, &self.node, &connector.tools, Provider::Builtin, options)
            .map_err(|e| format!("registering the connector's tools: {e}"))?;
        let tool = NodeRunTool::new(policy, endpoint, self.stats.clone());
        let name = gap_core::Tool::descriptor(&tool).name.clone();
        registry
            .register(Arc::new(tool), Provider::Bundle(policy.to_string()))
            .map_err(|e| format!("registering {name}: {e}"))?;
        Ok((Arc::new(registry), name))
    }

    /// Serves `<policy>.run` (and only it).
    pub async fn activate(&self) -> Result<(), String> {
        let mut state = self.state.lock().await;
        let configured = state.as_mut().ok_or("not configured")?;
        if configured.server.is_none() {
            drop(self.withdrawn.lock().unwrap_or_else(|p| p.into_inner()).take());
            let server = serve_registry(&self.node, configured.registry.clone(), &[&configured.tool], self.mapping)
                .map_err(|e| format!("serving {}: {e}", configured.tool))?;
            configured.server = Some(server);
            tracing::info!("active: serving {}", configured.tool);
        }
        self.info.lock().unwrap_or_else(|p| p.into_inner()).serving = true;
        Ok(())
    }

    /// Stops serving the tool; a running call is cancelled (and answers `Cancelled`).
    pub async fn deactivate(&self) {
        let mut state = self.state.lock().await;
        if let Some(mut server) = state.as_mut().and_then(|c| c.server.take()) {
            if let Err(e) = server.withdraw() {
                tracing::warn!("withdrawing the tool: {e}");
            }
            *self.withdrawn.lock().unwrap_or_else(|p| p.into_inner()) = Some(server);
        }
        self.info.lock().unwrap_or_else(|p| p.into_inner()).serving = false;
    }

    /// Withdraws the tool and stops the server (SIGTERM, then SIGKILL of its process group).
    pub async fn cleanup(&self) {
        self.deactivate().await;
        let configured = self.state.lock().await.take();
        if let Some(manager) = configured.and_then(|c| c.manager) {
            let pids: Vec<i32> = manager.servers().iter().map(|s| s.pid).collect();
            manager.shutdown().await;
            tracing::info!("policy server stopped (process group {pids:?})");
        }
        self.set_info(ServerInfo::default());
    }

    /// The lifecycle callbacks; `shutdown` fires `stop` (the node's signal to exit) once the
    /// transition is answered.
    pub fn lifecycle(self: &Arc<Self>, stop: CancellationToken) -> Lifecycle {
        let (c, a, d, u, s, e) = (self.clone(), self.clone(), self.clone(), self.clone(), self.clone(), self.clone());
        Lifecycle::new()
            .on_configure(move |_| {
                let c = c.clone();
                async move { outcome("configure", c.configure().await) }
            })
            .on_activate(move |_| {
                let a = a.clone();
                async move { outcome("activate", a.activate().await) }
            })
            .on_deactivate(move |_| {
                let d = d.clone();
                async move {
                    d.deactivate().await;
                    CallbackReturn::Success
                }
            })
            .on_cleanup(move |_| {
                let u = u.clone();
                async move {
                    u.cleanup().await;
                    CallbackReturn::Success
                }
            })
            .on_shutdown(move |_| {
                let (s, stop) = (s.clone(), stop.clone());
                async move {
                    s.cleanup().await;
                    tokio::spawn(async move {
                        tokio::time::sleep(SHUTDOWN_GRACE).await;
                        stop.cancel();
                    });
                    CallbackReturn::Success
                }
            })
            .on_error(move |_| {
                let e = e.clone();
                async move {
                    e.cleanup().await;
                    CallbackReturn::Success
                }
            })
    }
}

fn outcome(transition: &str, result: Result<(), String>) -> CallbackReturn {
    match result {
        Ok(()) => CallbackReturn::Success,
        Err(e) => {
            tracing::error!("{transition} failed: {e}");
            CallbackReturn::Failure
        }
    }
}

/// Boots the bundle's server (or checks the external `url`); its manager and url.
async fn start_server(settings: &Settings) -> Result<(Option<PolicyManager>, String), String> {
    if !settings.url.is_empty() {
        let url = normalize_url(&settings.url).map_err(|e| format!("parameter 'url': {e}"))?;
        let options = ClientOptions { connect_deadline: settings.startup_timeout, ..ClientOptions::default() };
        PolicyClient::connect(&url, &options).await.map_err(|e| e.to_string())?;
        return Ok((None, url));
    }
    let recipe = crate::bundle::load_recipe(&settings.skills, &settings.policy).map_err(|e| e.to_string())?;
    let options = ManagerOptions { startup_timeout: settings.startup_timeout, evict_grace: settings.evict_grace };
    let manager = PolicyManager::start(vec![(settings.policy.clone(), PolicySource::Managed(recipe))], options)
        .await
        .map_err(|e| e.to_string())?;
    let url = manager.url(&settings.policy).map(str::to_string).ok_or("the manager started no server")?;
    Ok((Some(manager), url))
}
