//! Remote tools: tools served by other nodes, found on `/gap/tool_catalog` and called over
//! `CallTool`, registered into a [`ToolRegistry`] like local ones.
//!
//! [`discover`] collects catalogs for a while (latched QoS, so catalogs published before we
//! started arrive too) and keeps the newest one per publishing node. [`register_remote`] wraps
//! each [`ToolInfo`] in a [`RemoteTool`] whose `call`:
//! 1. waits (bounded) until the service's DDS endpoints are discovered, else fails with
//!    "no server ... appeared";
//! 2. sends the request with a fresh `call_id` ([`new_call_id`]); a client that has never had an
//!    answer resends it **once**, same id, when no reply came within
//!    [`RemoteOptions::retry_after`] — the first request right after discovery can be lost. A gap
//!    server answers a repeat of a call id it is running or has answered from that call, so the
//!    tool runs once even when the first copy had already run (its reply lost or late): a motion
//!    or an applied action chunk is never applied twice. The reply to either copy is taken (a
//!    service withdrawn between the two answers only the first);
//! 3. waits for the reply until the per-call timeout ([`RemoteOptions::call_timeout`], per
//!    tool in [`RemoteOptions::timeouts`]) and returns [`ToolError::Timeout`] naming the
//!    service and that its node may have died — it never hangs;
//! 4. returns [`ToolError::Cancelled`] as soon as the `ToolContext`'s token fires;
//! 5. maps a failed response back to the typed error it was on the server (see
//!    [`crate::codec::error_from`]).
//!
//! A ros2-client `Client` drops responses that are not for the request it awaits, so one
//! client serves one call at a time: each tool keeps a small pool and concurrent calls use
//! separate clients.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::future::BoxFuture;
use gap_core::{Provider, RegistryError, Tool, ToolContext, ToolDescriptor, ToolError, ToolRegistry, Value, ValueMap};
use gap_msgs::gap::srv::CallTool;
use gap_msgs::gap::{CallToolRequest, CallToolResponse, ToolCatalog, ToolInfo};
use ros2_client::service::ServiceMapping;

use crate::codec;
use crate::node::{GapNode, KeepsParticipant, NodeError, Wire, qos};
use crate::tool_server::CATALOG_TOPIC;

/// Why remote tools could not be found or registered.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RemoteError {
    #[error(transparent)]
    Node(#[from] NodeError),
    #[error("catalog entry '{name}' has an input schema that is not JSON: {reason}")]
    BadSchema { name: String, reason: String },
    #[error(transparent)]
    Registry(#[from] RegistryError),
}

/// How remote calls behave.
#[derive(Clone, Debug)]
pub struct RemoteOptions {
    /// Per-call limit, from the start of the call to the reply (default 10 s).
    pub call_timeout: Duration,
    /// Per-tool overrides of `call_timeout` (long motions, policies).
    pub timeouts: BTreeMap<String, Duration>,
    /// How long a call waits for the service to be discovered, within `call_timeout`
    /// (default 5 s).
    pub service_wait: Duration,
    /// A client that has never had a reply resends once after this long (default 500 ms), with
    /// the same `call_id`, so the server does not run the call twice.
    pub retry_after: Duration,
    /// A newly created client waits until it is this old before its first request, so the
    /// server has discovered it (default 250 ms).
    pub settle: Duration,
    pub mapping: ServiceMapping,
}

impl Default for RemoteOptions {
    fn default() -> Self {
        RemoteOptions {
            call_timeout: Duration::from_secs(10),
            timeouts: BTreeMap::new(),
            service_wait: Duration::from_secs(5),
            retry_after: Duration::from_millis(500),
            settle: Duration::from_millis(250),
            mapping: ServiceMapping::Enhanced,
        }
    }
}

/// Collects the catalogs published on `/gap/tool_catalog` for `timeout` (the newest per node).
pub async fn discover_catalogs(node: &GapNode, timeout: Duration) -> Result<Vec<ToolCatalog>, RemoteError> {
    discover_until(node, timeout, |_| false).await
}

/// Like [`discover_catalogs`], but returns as soon as `done` holds for the catalogs so far.
pub async fn discover_until(
    node: &GapNode,
    timeout: Duration,
    done: impl Fn(&[ToolCatalog]) -> bool,
) -> Result<Vec<ToolCatalog>, RemoteError> {
    let sub = node.subscription::<ToolCatalog>(CATALOG_TOPIC, qos::latched())?;
    let deadline = tokio::time::Instant::now() + timeout;
    let mut by_node: BTreeMap<String, ToolCatalog> = BTreeMap::new();
    loop {
        let catalogs: Vec<ToolCatalog> = by_node.values().cloned().collect();
        if done(&catalogs) {
            return Ok(catalogs);
        }
        match tokio::time::timeout_at(deadline, sub.async_take()).await {
            Err(_) => return Ok(catalogs),
            Ok(Err(e)) => tracing::warn!("unreadable tool catalog: {e:?}"),
            Ok(Ok((catalog, _info))) => keep_newest(&mut by_node, catalog),
        }
    }
}

/// Keeps `catalog` unless `by_node` has a newer one from the same node.
fn keep_newest(by_node: &mut BTreeMap<String, ToolCatalog>, catalog: ToolCatalog) {
    if by_node.get(&catalog.node).is_none_or(|old| old.stamp <= catalog.stamp) {
        by_node.insert(catalog.node.clone(), catalog);
    }
}

/// The newest catalog of each node among `catalogs`, ordered by node.
pub fn newest_per_node(catalogs: impl IntoIterator<Item = ToolCatalog>) -> Vec<ToolCatalog> {
    let mut by_node = BTreeMap::new();
    for c in catalogs {
        keep_newest(&mut by_node, c);
    }
    by_node.into_values().collect()
}

/// Every tool of every catalog seen within `timeout`, ordered by node.
pub async fn discover(node: &GapNode, timeout: Duration) -> Result<Vec<ToolInfo>, RemoteError> {
    Ok(discover_catalogs(node, timeout).await?.into_iter().flat_map(|c| c.tools).collect())
}

type CallClient = ros2_client::Client<Wire<CallToolRequest>, Wire<CallToolResponse>>;

struct PooledClient {
    /// A call's task may hold it past the node (aborted tasks drop late): see [`KeepsParticipant`].
    client: KeepsParticipant<CallClient>,
    created: Instant,
    answered: AtomicBool,
}

/// A tool that runs on another node.
pub struct RemoteTool {
    descriptor: ToolDescriptor,
    service: String,
    node: GapNode,
    options: Arc<RemoteOptions>,
    idle: Arc<Mutex<Vec<Arc<PooledClient>>>>,
}

impl RemoteTool {
    /// A remote tool for a catalog entry; creates its first client now so discovery has begun
    /// by the first call.
    pub fn new(node: &GapNode, info: &ToolInfo, options: Arc<RemoteOptions>) -> Result<Self, RemoteError> {
        let schema = serde_json::from_str(&info.input_schema_json)
            .map_err(|e| RemoteError::BadSchema { name: info.name.clone(), reason: e.to_string() })?;
        let descriptor =
            ToolDescriptor::new(&info.name, &info.description).with_schema(schema).with_tags(info.tags.iter().cloned());
        let tool =
            RemoteTool { descriptor, service: info.service.clone(), node: node.clone(), options, idle: Arc::default() };
        let first = tool.new_client()?;
        tool.idle.lock().unwrap_or_else(|p| p.into_inner()).push(first);
        Ok(tool)
    }

    /// The CallTool service this tool calls.
    pub fn service(&self) -> &str {
        &self.service
    }

    fn new_client(&self) -> Result<Arc<PooledClient>, NodeError> {
        let client = self.node.keeping_participant(self.node.client::<CallTool>(&self.service, self.options.mapping)?);
        Ok(Arc::new(PooledClient { client, created: Instant::now(), answered: AtomicBool::new(false) }))
    }

    fn timeout(&self) -> Duration {
        self.options.timeouts.get(&self.descriptor.name).copied().unwrap_or(self.options.call_timeout)
    }
}

/// How often a client that has resent looks for the reply to either copy.
const RESENT_POLL: Duration = Duration::from_millis(10);

/// Sends `request` to `service` and waits for its reply. With `resend_after`, an unanswered
/// request is sent once more (same `call_id`) after that long, and the reply to either copy is
/// taken: the server may answer only the first (the second reached a service withdrawn
/// meanwhile) or only the second (the first was lost). The error is a sentence naming the step.
async fn exchange(
    client: &CallClient,
    service: &str,
    request: CallToolRequest,
    resend_after: Option<Duration>,
) -> Result<CallToolResponse, String> {
    let send_failed = |e| format!("sending the request to {service} failed: {e:?}");
    let read_failed = |e| format!("reading the reply from {service} failed: {e:?}");
    let first = client.async_send_request(Wire(request.clone())).await.map_err(send_failed)?;
    let Some(after) = resend_after else {
        return client.async_receive_response(first).await.map(|Wire(r)| r).map_err(read_failed);
    };
    // Dropping the receive on timeout loses nothing: a reply is taken and returned in one step.
    if let Ok(reply) = tokio::time::timeout(after, client.async_receive_response(first)).await {
        return reply.map(|Wire(r)| r).map_err(read_failed);
    }
    tracing::debug!("{}: no reply from {service} yet, resending once (call_id {})", request.tool, request.call_id);
    let second = client.async_send_request(Wire(request)).await.map_err(send_failed)?;
    // ros2-client's receive waits for one request id and drops the others, so poll for either.
    loop {
        match client.receive_response().map_err(read_failed)? {
            Some((id, Wire(resp))) if id == first || id == second => return Ok(resp),
            Some(_) => {}
            None => tokio::time::sleep(RESENT_POLL).await,
        }
    }
}

/// A `call_id` for one call: a random (v4) UUID, unique across clients and restarts.
pub fn new_call_id() -> String {
    uuid::Uuid::new_v4().to_string()
}

fn secs(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s.fract() == 0.0 { format!("{s:.0} s") } else { format!("{s:.2} s") }
}

impl Tool for RemoteTool {
    fn descriptor(&self) -> &ToolDescriptor {
        &self.descriptor
    }

    fn call(&self, ctx: ToolContext, args: ValueMap) -> BoxFuture<'static, Result<Value, ToolError>> {
        let name = self.descriptor.name.clone();
        let service = self.service.clone();
        let node = self.node.clone();
        let options = self.options.clone();
        let idle = self.idle.clone();
        let timeout = self.timeout();
        let pooled = idle.lock().unwrap_or_else(|p| p.into_inner()).pop();
        let pooled = match pooled {
            Some(c) => Ok(c),
            None => self.new_client(),
        };
        Box::pin(async move {
            let pooled = pooled.map_err(|e| ToolError::failed(&name, format!("cannot create a client: {e}")))?;
            let cancel = ctx.cancel_token().clone();
            let started = tokio::time::Instant::now();
            let deadline = started + timeout;
            let call = async {
                // 1. The server must exist.
                let wait_until = started + options.service_wait.min(timeout);
                while !node.service_discovered(&service) {
                    if tokio::time::Instant::now() >= wait_until {
                        return Err(ToolError::failed(
                            &name,
                            format!(
                                "no server for {service} appeared within {} (is its node running on ROS_DOMAIN_ID={} with the same service mapping?)",
                                secs(options.service_wait.min(timeout)),
                                node.domain_id()
                            ),
                        ));
                    }
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
                let fresh = !pooled.answered.load(Ordering::Acquire);
                if fresh {
                    let ready = pooled.created + options.settle;
                    tokio::time::sleep_until(tokio::time::Instant::from_std(ready)).await;
                }
                // 2. Send (and resend once if a fresh client got no reply).
                let (args_json, args_msgpack) = codec::split(&Value::Map(args));
                let request = CallToolRequest {
                    tool: name.clone(),
                    args_json,
                    args_msgpack: args_msgpack.into(),
                    call_id: new_call_id(),
                };
                let resp = exchange(&pooled.client, &service, request, fresh.then_some(options.retry_after))
                    .await
                    .map_err(|e| ToolError::failed(&name, e))?;
                pooled.answered.store(true, Ordering::Release);
                Ok(resp)
            };
            let result = tokio::select! {
                r = call => r,
                _ = cancel.cancelled() => Err(ToolError::Cancelled),
                _ = tokio::time::sleep_until(deadline) => Err(ToolError::Timeout {
                    what: format!("{name}: the service {service} did not answer (its node may have died); the call"),
                    secs: timeout.as_secs_f64(),
                }),
            };
            idle.lock().unwrap_or_else(|p| p.into_inner()).push(pooled);
            let resp = result?;
            if !resp.ok {
                return Err(codec::error_from(&name, &resp.error_type, &resp.error_message));
            }
            codec::join(&resp.result_json, &resp.result_msgpack, Value::Null)
                .map_err(|e| ToolError::failed(&name, format!("the reply from {service} is malformed: {e}")))
        })
    }
}

/// Registers each catalog entry as a [`RemoteTool`] under `provider` (`robot.*`/`sim.*` under a
/// remote connector provider); returns the names registered. Stops at the first entry the
/// registry refuses (name rules, collisions).
pub fn register_remote(
    registry: &mut ToolRegistry,
    node: &GapNode,
    infos: &[ToolInfo],
    provider: Provider,
    options: RemoteOptions,
) -> Result<Vec<String>, RemoteError> {
    let options = Arc::new(options);
    let mut names = Vec::new();
    for info in infos {
        let tool = RemoteTool::new(node, info, options.clone())?;
        registry.register(Arc::new(tool), provider_for(&info.name, &provider))?;
        names.push(info.name.clone());
    }
    Ok(names)
}

/// Tools in the reserved `robot.`/`sim.` namespaces are a remote connector's, whatever
/// `provider` says, so a catalog from a driver node registers in one call.
fn provider_for(tool: &str, provider: &Provider) -> Provider {
    let reserved = tool.split_once('.').is_some_and(|(ns, _)| gap_core::registry::RESERVED_NAMESPACES.contains(&ns));
    match provider {
        Provider::Connector(_) => provider.clone(),
        _ if reserved => Provider::Connector("ros".into()),
        _ => provider.clone(),
    }
}
