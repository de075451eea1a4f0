//! Tools served as `gap_msgs/srv/CallTool` services, and the node's `ToolCatalog`.
//!
//! [`serve_registry`] creates one service per tool at `/gap/tool/<namespace>/<function>`
//! ([`service_name_for`]) and publishes a [`ToolCatalog`] on `/gap/tool_catalog` with latched
//! QoS (reliable, transient local, keep last 1), so a client that starts later still finds the
//! tools. Every tool is listed, privileged ones too: their `privileged` tag says so, and it is
//! the client's business to keep them out of LLM catalogs.
//!
//! **Names.** gap tool names allow characters ROS names do not. The service name maps each
//! `-` to `_`, collapses runs of `_` to one (ROS forbids `__`) and prefixes a token that starts
//! with a digit with `_`: `pi05-libero.run` → `/gap/tool/pi05_libero/run`. Clients never have
//! to recompute this: the catalog carries each tool's exact service name. Two tools that map to
//! the same service name are a [`ServeError::NameClash`].
//!
//! **A request** ([`gap_msgs::gap::CallToolRequest`]): `args_json` (`""` = `{}`) with the
//! optional `args_msgpack` map merged over it (see [`crate::codec`]); `tool`, when not empty,
//! must name the tool of the service. The call goes through `ToolRegistry::call` (guards and
//! argument checks apply). **A response**: `ok` and the result split as in [`crate::codec`]
//! (n-d arrays, bytes and lists of ≥ 100 elements in `result_msgpack`), or `error_type` (the
//! `ToolError::type_name()`, or `BadRequest`) and `error_message`.
//!
//! **Duplicates.** Clients resend a first request that got no reply (a request sent right after
//! discovery can be lost), so a request can arrive twice, also after its first copy has run. A
//! request with a `call_id` whose `(client, call_id)` is running or was answered gets that call's
//! response and does not run the tool again; answered calls are kept for a bounded time and
//! size (see [`crate::call_book`], which says why those bounds). Without a call id, a request
//! identical to one still running (same client, same tool and arguments) shares its run; once
//! answered, an identical request runs again.
//!
//! **Withdrawing.** A managed node serves its tools only while active: [`ToolServer::withdraw`]
//! removes the services and publishes an empty catalog for the node (newer than the full one,
//! so catalog readers drop the tools); serving again is a new [`serve_registry`]. Calls running
//! then are cancelled and still answered: their service goes away 2 s after the last answer.
//!
//! **Service mapping.** [`service_mapping_for`] picks `ServiceMapping::Enhanced` (Fast DDS, the
//! Jazzy default RMW) unless `RMW_IMPLEMENTATION=rmw_cyclonedds_cpp`, which needs
//! `ServiceMapping::Cyclone`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use futures::StreamExt;
use gap_core::{CancellationToken, ToolContext, ToolDescriptor, ToolRegistry};
use gap_msgs::builtin_interfaces::Time;
use gap_msgs::gap::srv::CallTool;
use gap_msgs::gap::{CallToolRequest, CallToolResponse, ToolCatalog, ToolInfo};
use ros2_client::service::ServiceMapping;
use ros2_client::{Publisher, Server};

use crate::call_book::{Admission, CallBook, Limits};
use crate::codec;
use crate::node::{GapNode, NodeError, Wire, qos};

/// The catalog topic.
pub const CATALOG_TOPIC: &str = "/gap/tool_catalog";
/// The prefix of every tool service.
pub const SERVICE_PREFIX: &str = "/gap/tool";

/// Why tools could not be served.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServeError {
    #[error(transparent)]
    Node(#[from] NodeError),
    #[error("tool name '{0}' is not '<namespace>.<function>'")]
    BadToolName(String),
    #[error("tools '{first}' and '{second}' would both be served as {service}")]
    NameClash { first: String, second: String, service: String },
    #[error("publishing the tool catalog failed: {0}")]
    Publish(String),
}

/// The service mapping for the value of `RMW_IMPLEMENTATION`: `Cyclone` for
/// `rmw_cyclonedds_cpp`, else `Enhanced` (Fast DDS, the Jazzy default).
pub fn service_mapping_for(rmw_implementation: Option<&str>) -> ServiceMapping {
    match rmw_implementation.map(str::trim) {
        Some("rmw_cyclonedds_cpp") => ServiceMapping::Cyclone,
        _ => ServiceMapping::Enhanced,
    }
}

/// [`service_mapping_for`] the `RMW_IMPLEMENTATION` environment variable.
pub fn service_mapping_from_env() -> ServiceMapping {
    service_mapping_for(std::env::var("RMW_IMPLEMENTATION").ok().as_deref())
}

fn ros_token(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 1);
    for c in s.chars() {
        let c = if c.is_ascii_alphanumeric() { c } else { '_' };
        if !(c == '_' && out.ends_with('_')) {
            out.push(c);
        }
    }
    if out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    if out.is_empty() { "_".into() } else { out }
}

/// `/gap/tool/<namespace>/<function>` for a tool name (see the module docs for the mapping).
pub fn service_name_for(tool: &str) -> Result<String, ServeError> {
    let (ns, func) = tool.split_once('.').ok_or_else(|| ServeError::BadToolName(tool.to_string()))?;
    if ns.is_empty() || func.is_empty() {
        return Err(ServeError::BadToolName(tool.to_string()));
    }
    Ok(format!("{SERVICE_PREFIX}/{}/{}", ros_token(ns), ros_token(func)))
}

/// Whether `name` passes `filter`: empty = everything; else an entry equal to the name, or
/// `ns.*` for a whole namespace, or `*`.
pub fn name_selected(name: &str, filter: &[&str]) -> bool {
    filter.is_empty()
        || filter.iter().any(|f| {
            *f == "*"
                || *f == name
                || f.strip_suffix(".*").is_some_and(|ns| name.split_once('.').is_some_and(|(n, _)| n == ns))
        })
}

/// The catalog entry of a tool.
pub fn tool_info(d: &ToolDescriptor) -> Result<ToolInfo, ServeError> {
    Ok(ToolInfo {
        name: d.name.clone(),
        description: d.description.clone(),
        input_schema_json: d.input_schema.to_string(),
        tags: d.tags.clone(),
        service: service_name_for(&d.name)?,
    })
}

fn now() -> Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    Time { sec: i32::try_from(d.as_secs()).unwrap_or(i32::MAX), nanosec: d.subsec_nanos() }
}

/// How long the task of a call answered after its service was withdrawn keeps the service's DDS
/// entities. Dropping a writer right after a write loses the sample, and a withdrawn service
/// lives on only in its running calls' tasks (a cancelled policy loop answers `Cancelled` after
/// `deactivate`); 2 s covers the reliable protocol's repairs on a loaded machine.
const ANSWER_GRACE: std::time::Duration = std::time::Duration::from_secs(2);

type CallServer = crate::node::KeepsParticipant<Server<Wire<CallToolRequest>, Wire<CallToolResponse>>>;

/// Served tools. Dropping it stops serving (the services' tasks end and the catalog publisher
/// goes away).
pub struct ToolServer {
    catalog: ToolCatalog,
    /// The server may be dropped after its node (a task owns it): see [`crate::node::KeepsParticipant`].
    publisher: crate::node::KeepsParticipant<Publisher<ToolCatalog>>,
    cancel: CancellationToken,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    calls_served: Arc<AtomicU64>,
}

impl ToolServer {
    /// The catalog this server published.
    pub fn catalog(&self) -> &ToolCatalog {
        &self.catalog
    }

    /// How many calls its tools have run to the end (answered with a result or an error;
    /// a duplicate request answered from a running or answered call does not count again).
    pub fn calls_served(&self) -> u64 {
        self.calls_served.load(Ordering::Relaxed)
    }

    /// Stops serving: cancels running calls, removes the services and publishes an empty catalog
    /// for the node (newer than the full one, so readers that keep the newest catalog per node
    /// drop its tools). The catalog publisher stays until the server is dropped, so late joiners
    /// get the empty catalog too. Calling it twice publishes one more empty catalog.
    pub fn withdraw(&mut self) -> Result<(), ServeError> {
        self.cancel.cancel();
        for t in self.tasks.drain(..) {
            t.abort();
        }
        self.catalog = ToolCatalog { stamp: now(), node: self.catalog.node.clone(), tools: Vec::new() };
        self.publisher.publish(self.catalog.clone()).map_err(|e| ServeError::Publish(format!("{e:?}")))?;
        tracing::info!("{} withdrew its tools", self.catalog.node);
        Ok(())
    }
}

impl Drop for ToolServer {
    fn drop(&mut self) {
        self.cancel.cancel();
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// Serves the tools of `registry` selected by `filter` (see [`name_selected`]) as CallTool
/// services on `node` and publishes their catalog. Must be called inside a tokio runtime.
pub fn serve_registry(
    node: &GapNode,
    registry: Arc<ToolRegistry>,
    filter: &[&str],
    mapping: ServiceMapping,
) -> Result<ToolServer, ServeError> {
    let mut infos: Vec<ToolInfo> = Vec::new();
    for d in registry.descriptors().filter(|d| name_selected(&d.name, filter)) {
        let info = tool_info(d)?;
        if let Some(other) = infos.iter().find(|i| i.service == info.service) {
            return Err(ServeError::NameClash { first: other.name.clone(), second: info.name, service: info.service });
        }
        infos.push(info);
    }
    let cancel = CancellationToken::new();
    let calls_served = Arc::new(AtomicU64::new(0));
    let mut tasks = Vec::new();
    for info in &infos {
        let server = Arc::new(node.keeping_participant(node.server::<CallTool>(&info.service, mapping)?));
        let served = calls_served.clone();
        tasks.push(tokio::spawn(serve_one(server, registry.clone(), info.name.clone(), cancel.clone(), served)));
    }
    let publisher = node.keeping_participant(node.publisher::<ToolCatalog>(CATALOG_TOPIC, qos::latched())?);
    let catalog = ToolCatalog { stamp: now(), node: node.fully_qualified_name().to_string(), tools: infos };
    publisher.publish(catalog.clone()).map_err(|e| ServeError::Publish(format!("{e:?}")))?;
    tracing::info!("{} serves {} tools", catalog.node, catalog.tools.len());
    Ok(ToolServer { catalog, publisher, cancel, tasks, calls_served })
}

async fn serve_one(
    server: Arc<CallServer>,
    registry: Arc<ToolRegistry>,
    tool: String,
    cancel: CancellationToken,
    calls_served: Arc<AtomicU64>,
) {
    let book = Arc::new(Mutex::new(CallBook::new(Limits::default())));
    let requests = server.receive_request_stream();
    futures::pin_mut!(requests);
    while let Some(next) = requests.next().await {
        let (id, Wire(req)) = match next {
            Ok(r) => r,
            Err(e) => {
                tracing::warn!("{tool}: unreadable CallTool request: {e:?}");
                continue;
            }
        };
        let admission = book.lock().unwrap_or_else(|p| p.into_inner()).admit(id, &req, Instant::now());
        let key = match admission {
            Admission::Run(key) => key,
            Admission::Joined => {
                tracing::debug!("{tool}: duplicate of a running call, answering both with one run");
                continue;
            }
            Admission::Answer(response) => {
                tracing::debug!("{tool}: call '{}' already answered, answering again without running", req.call_id);
                if let Err(e) = server.async_send_response(id, Wire(response)).await {
                    tracing::warn!("{tool}: sending the response failed: {e:?}");
                }
                continue;
            }
        };
        let (server, registry, tool, cancel, book, served) =
            (server.clone(), registry.clone(), tool.clone(), cancel.clone(), book.clone(), calls_served.clone());
        tokio::spawn(async move {
            let withdrawn = cancel.clone();
            let response = handle(&registry, &tool, req, cancel).await;
            served.fetch_add(1, Ordering::Relaxed);
            let ids = book.lock().unwrap_or_else(|p| p.into_inner()).finish(&key, &response, Instant::now());
            for id in ids {
                if let Err(e) = server.async_send_response(id, Wire(response.clone())).await {
                    tracing::warn!("{tool}: sending the response failed: {e:?}");
                }
            }
            // A withdrawn service lives on in its running calls' tasks; the last one must not
            // drop the DDS writer right after writing (the sample would never go out).
            if withdrawn.is_cancelled() {
                tokio::time::sleep(ANSWER_GRACE).await;
            }
            drop(server);
        });
    }
}

/// Runs one request.
pub async fn handle(
    registry: &Arc<ToolRegistry>,
    tool: &str,
    req: CallToolRequest,
    cancel: CancellationToken,
) -> CallToolResponse {
    if !req.tool.is_empty() && req.tool != tool {
        return CallToolResponse::failure(
            CallToolResponse::ERROR_BAD_REQUEST,
            format!("this service runs '{tool}', but the request names '{}'", req.tool),
        );
    }
    let args = match codec::join_args(&req.args_json, &req.args_msgpack) {
        Ok(a) => a,
        Err(e) => return CallToolResponse::failure(CallToolResponse::ERROR_BAD_REQUEST, format!("{tool}: {e}")),
    };
    let ctx = ToolContext::new(format!("ros:{tool}"), registry.clone(), cancel.child_token());
    codec::response_for(registry.call(ctx, tool, args).await)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gap_core::{FnTool, Provider, Value};

    #[test]
    fn service_names_are_valid_ros_names() {
        assert_eq!(service_name_for("robot.get_ee_pose").unwrap(), "/gap/tool/robot/get_ee_pose");
        assert_eq!(service_name_for("pi05-libero.run").unwrap(), "/gap/tool/pi05_libero/run");
        assert_eq!(service_name_for("3d-vision.fit__obb").unwrap(), "/gap/tool/_3d_vision/fit_obb");
        assert!(service_name_for("nodot").is_err());
        for t in ["robot.get_ee_pose", "pi05-libero.run", "3d-vision.fit__obb"] {
            crate::args::expand_name("/", "n", &service_name_for(t).unwrap()).unwrap();
        }
    }

    #[test]
    fn mapping_from_rmw() {
        assert_eq!(service_mapping_for(None), ServiceMapping::Enhanced);
        assert_eq!(service_mapping_for(Some("rmw_fastrtps_cpp")), ServiceMapping::Enhanced);
        assert_eq!(service_mapping_for(Some("rmw_cyclonedds_cpp")), ServiceMapping::Cyclone);
    }

    #[test]
    fn filters() {
        assert!(name_selected("robot.x", &[]));
        assert!(name_selected("robot.x", &["robot.*"]));
        assert!(!name_selected("sim.x", &["robot.*", "perception.detect"]));
        assert!(name_selected("perception.detect", &["robot.*", "perception.detect"]));
    }

    #[tokio::test]
    async fn handle_checks_the_request() {
        let mut r = ToolRegistry::new();
        let echo = FnTool::blocking(
            ToolDescriptor::new("test.echo", "").with_schema(serde_json::json!({"additionalProperties": true})),
            |_, a| Ok(Value::Map(a)),
        );
        r.register(Arc::new(echo), Provider::Builtin).unwrap();
        let r = Arc::new(r);
        let req = |tool: &str, json: &str| CallToolRequest {
            tool: tool.into(),
            args_json: json.into(),
            ..Default::default()
        };
        let ok = handle(&r, "test.echo", req("", r#"{"a":1}"#), CancellationToken::new()).await;
        assert!(ok.ok && ok.result_json == r#"{"a":1}"#, "{ok:?}");
        let bad = handle(&r, "test.echo", req("other.x", "{}"), CancellationToken::new()).await;
        assert_eq!(bad.error_type, "BadRequest");
        let bad = handle(&r, "test.echo", req("", "{nope"), CancellationToken::new()).await;
        assert_eq!(bad.error_type, "BadRequest");
        assert!(bad.error_message.starts_with("test.echo: bad JSON"), "{}", bad.error_message);
    }
}
