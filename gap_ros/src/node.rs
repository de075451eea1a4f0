//! A ros2-client node made from the parsed command line, its spinner on tokio, the QoS
//! profiles gap uses, and helpers that create publishers, subscriptions, services and clients
//! under remapped names.
//!
//! [`GapNode`] is cheap to clone (an `Arc`). Entities are created under a short lock on the
//! underlying `ros2_client::Node`; nothing here holds that lock across an `.await`. The
//! spinner (discovery) runs as a tokio task from [`GapNode::new`] until the last clone is
//! dropped — nothing is discovered without it.
//!
//! **Parameters.** Every node declares its parameters ([`ParamDecl`]: type, default,
//! description, read-only), takes their start values from the command line (`-p`,
//! `--params-file`), and serves them over the six standard `rcl_interfaces` services
//! (`~/list_parameters`, `~/get_parameters`, `~/get_parameter_types`, `~/describe_parameters`,
//! `~/set_parameters`, `~/set_parameters_atomically`) with the node's service mapping, so
//! `ros2 param list/get/set/describe/dump` work. The rules are in [`crate::params`]. The node's
//! own code reads them with [`GapNode::parameter`], changes them with
//! [`GapNode::set_parameter`], and hears of every accepted change through
//! [`GapNode::parameter_changes`]. Accepted changes are also published on `/parameter_events`.
//!
//! The DDS domain is `ROS_DOMAIN_ID` (0 when unset), as in every ROS 2 node.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard, Weak};
use std::time::Duration;

use futures::StreamExt;
use gap_msgs::rcl_interfaces as rcl;
use gap_msgs::rcl_interfaces::srv as rcl_srv;
use ros2_client::action::{ActionClientQosPolicies, ActionServerQosPolicies};
use ros2_client::names::{ActionTypeName, MessageTypeName, Name, NodeName, ServiceTypeName};
use ros2_client::parameters::{Parameter, ParameterValue};
use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};
use ros2_client::service::ServiceMapping;
use ros2_client::{ActionClient, ActionServer, Context, ContextOptions, Node, NodeOptions, Publisher, Subscription};
use serde::{Deserialize, Serialize};

use crate::args::{ArgsError, RosArgs};
use crate::params::{self, ParamDecl, SetRefusal};
use crate::qos_check::{QosWatch, Side};

/// Why a node or one of its entities could not be created.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NodeError {
    #[error(transparent)]
    Args(#[from] ArgsError),
    #[error("ROS_DOMAIN_ID={0:?} is not a domain id (0..=232)")]
    BadDomainId(String),
    #[error("creating the DDS participant failed: {0}")]
    Context(String),
    #[error("creating node {node} failed: {reason}")]
    Node { node: String, reason: String },
    #[error("creating {what} '{name}' failed: {reason}")]
    Entity { what: &'static str, name: String, reason: String },
    #[error("type name '{0}' is not of the form pkg/msg/Type or pkg/srv/Type")]
    BadTypeName(String),
    #[error("a gap node needs a running tokio runtime (its parameter services are tokio tasks)")]
    NoRuntime,
    #[error("parameter '{name}': {reason}")]
    Param { name: String, reason: String },
}

/// QoS profiles (the ROS 2 presets gap uses).
pub mod qos {
    use super::*;

    const RELIABLE: Reliability = Reliability::Reliable { when_full: WhenFull::Wait(Duration::from_millis(100)) };

    /// `rmw_qos_profile_sensor_data`: best effort, keep last 5, volatile. Subscribers of sensor
    /// streams use it so they match both reliable and best-effort publishers.
    pub fn sensor_data() -> QosProfile {
        QosProfile::subscription_default()
            .reliability(Reliability::BestEffort)
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 5 })
    }

    /// [`sensor_data`] for a publisher of `rate_hz` samples per second that may fall
    /// `backlog_secs` behind: keep last `max(5, rate_hz × backlog_secs)` (rounded).
    ///
    /// rustdds sends from its own event-loop thread. A sample written while that thread is not
    /// running (a busy machine) waits in the writer's history, and keep last 5 evicts unsent
    /// samples after a stall of 5 periods: 5 ms at 1 kHz. On a loaded 2-core machine the
    /// `topics` bench of gap_connector_sim lost up to 20 % of a 1 kHz stream that way, and none with
    /// 100 ms of history. A publisher that writes in bursts (several samples at once) needs the
    /// burst to fit too. History depth is not part of QoS matching, so subscribers see no
    /// difference; the cost is memory for `depth` samples.
    pub fn sensor_data_publisher(rate_hz: f64, backlog_secs: f64) -> QosProfile {
        let wanted = (rate_hz * backlog_secs).round();
        let depth = if wanted.is_finite() { wanted.clamp(5.0, 100_000.0) as usize } else { 5 };
        sensor_data().history(History::KeepLast { depth })
    }

    /// The ROS 2 default: reliable, keep last 10, volatile.
    pub fn reliable() -> QosProfile {
        QosProfile::subscription_default()
            .reliability(RELIABLE)
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 10 })
    }

    /// Latched (`/tf_static`, `/gap/tool_catalog`): reliable, transient local, keep last 1, so
    /// a late-joining subscriber still gets the last sample.
    pub fn latched() -> QosProfile {
        QosProfile::subscription_default()
            .reliability(RELIABLE)
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 1 })
    }

    /// `rmw_qos_profile_services_default`: reliable, keep last 10, volatile.
    pub fn services() -> QosProfile {
        reliable()
    }

    /// `/tf` (tf2_ros `DynamicBroadcasterQoS`): reliable, keep last 100, volatile.
    pub fn tf() -> QosProfile {
        reliable().history(History::KeepLast { depth: 100 })
    }

    /// `/gap/events`: reliable, keep last 100, volatile (bursts of a super-step fit).
    pub fn events() -> QosProfile {
        reliable().history(History::KeepLast { depth: 100 })
    }

    /// `/rosout` (`rcl_qos_profile_rosout_default`): reliable, transient local, keep last 1000,
    /// lifespan 10 s — a late `ros2 topic echo /rosout` still sees the recent lines.
    pub fn rosout() -> QosProfile {
        reliable()
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 1000 })
            .lifespan(Some(Duration::from_secs(10)))
    }

    /// `/clock` (rclcpp `ClockQoS`): best effort, keep last 1, volatile.
    pub fn clock() -> QosProfile {
        sensor_data().history(History::KeepLast { depth: 1 })
    }

    /// An action server's entities as rcl_action's defaults: services and feedback
    /// [`services`], status [`latched`].
    pub fn action_server() -> ActionServerQosPolicies {
        ActionServerQosPolicies {
            goal_service: services(),
            result_service: services(),
            cancel_service: services(),
            feedback_publisher: reliable(),
            status_publisher: latched(),
        }
    }

    /// The client side of [`action_server`].
    pub fn action_client() -> ActionClientQosPolicies {
        ActionClientQosPolicies {
            goal_service: services(),
            result_service: services(),
            cancel_service: services(),
            feedback_subscription: reliable(),
            status_subscription: latched(),
        }
    }
}

/// A ROS message on the wire: a gap_msgs type wrapped so that ros2-client's `Message` trait
/// (which gap_msgs does not depend on) is implemented. Serialises exactly as the inner type.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(transparent)]
pub struct Wire<T>(pub T);

impl<T: gap_msgs::Message> ros2_client::Message for Wire<T> {}

/// The DDS domain from the value of `ROS_DOMAIN_ID` (`None` or empty → 0).
pub fn domain_id_from(value: Option<&str>) -> Result<u16, NodeError> {
    match value.map(str::trim) {
        None | Some("") => Ok(0),
        Some(v) => v.parse::<u16>().ok().filter(|d| *d <= 232).ok_or_else(|| NodeError::BadDomainId(v.to_string())),
    }
}

/// The DDS domain from the `ROS_DOMAIN_ID` environment variable (see [`domain_id_from`]).
pub fn domain_id_from_env() -> Result<u16, NodeError> {
    domain_id_from(std::env::var("ROS_DOMAIN_ID").ok().as_deref())
}

/// The ROS type name `pkg/msg/Type` as (`pkg`, `Type`).
fn split_type_name(full: &str) -> Result<(&str, &str), NodeError> {
    let mut parts = full.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(pkg), Some(_kind), Some(ty), None) if !pkg.is_empty() && !ty.is_empty() => Ok((pkg, ty)),
        _ => Err(NodeError::BadTypeName(full.to_string())),
    }
}

/// How a node is made, besides its names and command line: see [`GapNode::with_settings`].
#[derive(Clone, Debug)]
pub struct NodeSettings {
    /// The DDS domain (see [`domain_id_from`]).
    pub domain_id: u16,
    /// The service mapping of the parameter services (as `tool_server::service_mapping_for`
    /// picks it for the tools).
    pub service_mapping: ServiceMapping,
    /// The node's own parameters (`use_sim_time` is always declared as well).
    pub parameters: Vec<ParamDecl>,
}

impl NodeSettings {
    /// Domain `domain_id`, the `Enhanced` mapping (Fast DDS, the Jazzy default), no parameters.
    pub fn new(domain_id: u16) -> Self {
        NodeSettings { domain_id, service_mapping: ServiceMapping::Enhanced, parameters: Vec::new() }
    }

    pub fn service_mapping(mut self, mapping: ServiceMapping) -> Self {
        self.service_mapping = mapping;
        self
    }

    /// Adds declarations (a later one of the same name replaces an earlier one).
    pub fn parameters<D: Into<ParamDecl>>(mut self, decls: impl IntoIterator<Item = D>) -> Self {
        self.parameters.extend(decls.into_iter().map(Into::into));
        self
    }
}

/// How many change batches [`GapNode::parameter_changes`] receivers may lag behind.
const CHANGES_CAPACITY: usize = 64;

/// How often discovery data is compared with the node's endpoints' QoS.
const QOS_CHECK_PERIOD: Duration = Duration::from_secs(2);

/// Reports QoS mismatches of the node's endpoints while it lives.
async fn watch_qos(node: std::sync::Weak<Inner>) {
    loop {
        tokio::time::sleep(QOS_CHECK_PERIOD).await;
        let Some(inner) = node.upgrade() else { return };
        inner.qos_watch.check(&inner.context.domain_participant());
    }
}

// Fields drop in order: the node (which tells its spinner to stop) before the context.
struct Inner {
    node: Mutex<Node>,
    context: Context,
    args: RosArgs,
    name: String,
    namespace: String,
    fq_name: String,
    domain_id: u16,
    /// The declarations by name (fixed once the node is up).
    decls: BTreeMap<String, ParamDecl>,
    changes: tokio::sync::broadcast::Sender<Vec<Parameter>>,
    param_services: Mutex<Option<tokio::task::JoinHandle<()>>>,
    qos_watch: QosWatch,
}

impl Drop for Inner {
    fn drop(&mut self) {
        if let Some(task) = self.param_services.lock().unwrap_or_else(|p| p.into_inner()).take() {
            task.abort();
        }
        // The node's own Drop tells its spinner to stop (a second signal would only log an error).
    }
}

/// A running ROS 2 node: context, node, spinner, and the command line it was made from.
#[derive(Clone)]
pub struct GapNode {
    inner: Arc<Inner>,
}

/// A DDS entity (a server, a publisher, a set of them) that keeps its participant alive.
///
/// A task serving an entity is aborted when its node drops, and tokio drops the task some time
/// later. By then the participant may have stopped, and removing the entity fails (rustdds logs
/// an error per reader and writer). Fields drop in order: the entity before the participant.
pub struct KeepsParticipant<T> {
    entity: T,
    _participant: Context,
}

impl<T> std::ops::Deref for KeepsParticipant<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.entity
    }
}

/// A [`GapNode`] that does not keep the node alive ([`GapNode::downgrade`]).
#[derive(Clone)]
pub struct WeakGapNode {
    inner: Weak<Inner>,
}

impl WeakGapNode {
    /// The node, while any [`GapNode`] clone of it lives.
    pub fn upgrade(&self) -> Option<GapNode> {
        self.inner.upgrade().map(|inner| GapNode { inner })
    }
}

fn time_of_nanos(nanos: i64) -> gap_msgs::builtin_interfaces::Time {
    gap_msgs::builtin_interfaces::Time {
        sec: nanos.div_euclid(1_000_000_000) as i32,
        nanosec: nanos.rem_euclid(1_000_000_000) as u32,
    }
}

impl GapNode {
    /// Creates the node `default_name` (overridden by `__node`) in `default_namespace`
    /// (overridden by `__ns`) on domain `domain_id` (see [`domain_id_from`]), declares the
    /// command line's parameters, serves the parameter services with the service mapping of
    /// `RMW_IMPLEMENTATION` (see [`GapNode::with_settings`]), and starts its spinner (on a thread of
    /// its own); call it inside a tokio runtime.
    pub fn new(default_name: &str, default_namespace: &str, args: RosArgs, domain_id: u16) -> Result<Self, NodeError> {
        Self::with_parameters(default_name, default_namespace, args, domain_id, Vec::<ParamDecl>::new())
    }

    /// [`GapNode::new`] that also declares the node's own parameters (a [`ParamDecl`], or a
    /// `(name, value)` pair: a writable parameter without a description). A command-line value
    /// of the same name overrides the declared default.
    pub fn with_parameters<D: Into<ParamDecl>>(
        default_name: &str,
        default_namespace: &str,
        args: RosArgs,
        domain_id: u16,
        declared: impl IntoIterator<Item = D>,
    ) -> Result<Self, NodeError> {
        let settings = NodeSettings::new(domain_id)
            .service_mapping(crate::tool_server::service_mapping_from_env())
            .parameters(declared);
        Self::with_settings(default_name, default_namespace, args, settings)
    }

    /// The general constructor. Parameters: `use_sim_time` and `settings.parameters` are
    /// declared; each command-line value (`-p`, `--params-file`, in order) overrides the
    /// default of the parameter it names, converted to the declared type (see
    /// [`params::initial_value`]; a value that does not fit is a [`NodeError::Param`]), and
    /// declares the parameters the node did not. They are served on `~/get_parameters` and
    /// the other five services with `settings.service_mapping`.
    pub fn with_settings(
        default_name: &str,
        default_namespace: &str,
        args: RosArgs,
        settings: NodeSettings,
    ) -> Result<Self, NodeError> {
        let runtime = tokio::runtime::Handle::try_current().map_err(|_| NodeError::NoRuntime)?;
        let name = args.node_name_or(default_name).to_string();
        let namespace = args.namespace_or(default_namespace);
        let domain_id = settings.domain_id;

        let mut decls: BTreeMap<String, ParamDecl> = BTreeMap::new();
        for d in std::iter::once(ParamDecl::use_sim_time()).chain(settings.parameters) {
            decls.insert(d.name.clone(), d);
        }
        let mut values: BTreeMap<String, ParameterValue> =
            decls.values().map(|d| (d.name.clone(), d.default.clone())).collect();
        // Parameters only the command line names are declared with the type it gives them.
        let mut command_line_only = std::collections::BTreeSet::new();
        for (pname, value) in args.parameters_for(&namespace, &name, |p| std::fs::read_to_string(p))? {
            let value = match decls.get(&pname) {
                Some(decl) if !command_line_only.contains(&pname) => params::initial_value(decl, value)
                    .map_err(|reason| NodeError::Param { name: pname.clone(), reason })?,
                _ => {
                    let decl = ParamDecl::new(&pname, value.clone())
                        .description("Given on the command line; the node does not declare it");
                    decls.insert(pname.clone(), decl);
                    command_line_only.insert(pname.clone());
                    value
                }
            };
            values.insert(pname, value);
        }

        let context = Context::with_options(ContextOptions::new().domain_id(domain_id))
            .map_err(|e| NodeError::Context(format!("{e:?}")))?;
        let node_name = NodeName::new(&namespace, &name)
            .map_err(|e| NodeError::Node { node: format!("{namespace}/{name}"), reason: format!("{e:?}") })?;
        let fq_name = node_name.fully_qualified_name();
        // ros2-client keeps the values (use_sim_time drives its clock; it publishes
        // /parameter_events); gap serves the services itself, with descriptions and rules.
        // `/rosout` is gap's own publisher (crate::rosout, with rcl's QoS), not ros2-client's.
        let mut options = NodeOptions::new().enable_rosout(false).start_parameter_services(false);
        for (pname, value) in &values {
            options = options.declare_parameter(pname, value.clone());
        }
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| NodeError::Node { node: fq_name.clone(), reason: format!("{e:?}") })?;
        let spinner =
            node.spinner().map_err(|e| NodeError::Node { node: fq_name.clone(), reason: format!("{e:?}") })?;
        // The spinner runs on a thread of its own, not as a tokio task: a runtime shutting down
        // drops its tasks in any order, and a spinner dropped before its node makes the node's
        // stop signal fail (ros2-client logs an error). On its thread it ends when the node
        // drops, and its DDS entities go before the participant's last clone.
        let participant = context.clone();
        let spin_name = fq_name.clone();
        std::thread::Builder::new()
            .name("gap-spinner".into())
            .spawn(move || {
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    tracing::warn!("spinner of {spin_name} stopped: {e:?}");
                }
                drop(participant);
            })
            .map_err(|e| NodeError::Node { node: fq_name.clone(), reason: format!("starting its spinner: {e}") })?;
        let (changes, _) = tokio::sync::broadcast::channel(CHANGES_CAPACITY);
        let gap_node = GapNode {
            inner: Arc::new(Inner {
                context,
                node: Mutex::new(node),
                args,
                name,
                namespace,
                fq_name: fq_name.clone(),
                domain_id,
                decls,
                changes,
                param_services: Mutex::new(None),
                qos_watch: QosWatch::default(),
            }),
        };
        runtime.spawn(watch_qos(Arc::downgrade(&gap_node.inner)));
        let services = ParamServices::new(&gap_node, settings.service_mapping)?;
        let task = runtime
            .spawn(ParamServices::serve(gap_node.keeping_participant(services), Arc::downgrade(&gap_node.inner)));
        *gap_node.inner.param_services.lock().unwrap_or_else(|p| p.into_inner()) = Some(task);
        tracing::debug!("node {fq_name} up on ROS_DOMAIN_ID={domain_id}");
        Ok(gap_node)
    }

    /// [`GapNode::new`] with the domain from the `ROS_DOMAIN_ID` environment variable.
    pub fn from_env(default_name: &str, default_namespace: &str, args: RosArgs) -> Result<Self, NodeError> {
        Self::new(default_name, default_namespace, args, domain_id_from_env()?)
    }

    pub fn name(&self) -> &str {
        &self.inner.name
    }

    /// A handle that does not keep the node alive.
    pub fn downgrade(&self) -> WeakGapNode {
        WeakGapNode { inner: Arc::downgrade(&self.inner) }
    }

    pub fn namespace(&self) -> &str {
        &self.inner.namespace
    }

    /// `/ns/name`
    pub fn fully_qualified_name(&self) -> &str {
        &self.inner.fq_name
    }

    pub fn domain_id(&self) -> u16 {
        self.inner.domain_id
    }

    /// The node's clock: the latest `/clock` sample when the parameter `use_sim_time` is true
    /// (zero until one arrives), the system clock otherwise.
    pub fn now(&self) -> gap_msgs::builtin_interfaces::Time {
        time_of_nanos(self.lock().time_now().to_nanos())
    }

    /// [`GapNode::now`], or `None` while the node is locked (by this thread, say: the `/rosout`
    /// layer must not wait for a lock its own caller may hold).
    pub fn try_now(&self) -> Option<gap_msgs::builtin_interfaces::Time> {
        let node = self.inner.node.try_lock().ok()?;
        Some(time_of_nanos(node.time_now().to_nanos()))
    }

    /// The QoS mismatches found so far between this node's publishers/subscriptions and
    /// discovered remote endpoints (each is also logged once, as a warning).
    pub fn qos_mismatches(&self) -> Vec<String> {
        self.inner.qos_watch.reported()
    }

    /// Whether the parameter `use_sim_time` is true.
    pub fn uses_sim_time(&self) -> bool {
        matches!(self.lock().get_parameter("use_sim_time"), Some(ros2_client::ParameterValue::Boolean(true)))
    }

    pub fn args(&self) -> &RosArgs {
        &self.inner.args
    }

    pub fn context(&self) -> &Context {
        &self.inner.context
    }

    /// `entity` bundled with this node's participant, for a task that may outlive the node.
    pub fn keeping_participant<T>(&self, entity: T) -> KeepsParticipant<T> {
        KeepsParticipant { entity, _participant: self.inner.context.clone() }
    }

    /// The current value of parameter `name` (`None`: not declared).
    pub fn parameter(&self, name: &str) -> Option<ParameterValue> {
        self.lock().get_parameter(name)
    }

    /// The declaration of parameter `name`.
    pub fn parameter_decl(&self, name: &str) -> Option<&ParamDecl> {
        self.inner.decls.get(name)
    }

    /// Every declared parameter, by name.
    pub fn parameter_decls(&self) -> impl Iterator<Item = &ParamDecl> {
        self.inner.decls.values()
    }

    /// Sets parameter `name` under the same rules as a remote set (declared, same type, not
    /// read-only): what the node's own code uses to change its parameters.
    pub fn set_parameter(&self, name: &str, value: ParameterValue) -> Result<(), SetRefusal> {
        set_parameters(&self.inner, vec![Parameter { name: name.to_string(), value }], false).remove(0)
    }

    /// Every accepted change from now on, one batch per set request (a `set_parameters`
    /// request, an atomic set, or one [`GapNode::set_parameter`]). A receiver that falls more
    /// than 64 batches behind gets `RecvError::Lagged` and then the newest ones.
    pub fn parameter_changes(&self) -> tokio::sync::broadcast::Receiver<Vec<Parameter>> {
        self.inner.changes.subscribe()
    }

    /// The underlying ros2-client node, locked. Do not hold the guard across an `.await`.
    pub fn lock(&self) -> MutexGuard<'_, Node> {
        self.inner.node.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The fully qualified, remapped name of `name` for this node.
    pub fn resolve(&self, name: &str) -> Result<String, NodeError> {
        Ok(self.inner.args.resolve(&self.inner.namespace, &self.inner.name, name)?)
    }

    fn ros_name(&self, what: &'static str, name: &str) -> Result<Name, NodeError> {
        let fq = self.resolve(name)?;
        Name::parse(&fq).map_err(|e| NodeError::Entity { what, name: fq.clone(), reason: format!("{e:?}") })
    }

    fn topic<T: gap_msgs::Message>(&self, name: &str, qos: &QosProfile) -> Result<(rustdds::Topic, String), NodeError> {
        let ros_name = self.ros_name("topic", name)?;
        let (pkg, ty) = split_type_name(T::TYPE_NAME)?;
        let topic = self
            .lock()
            .create_topic(&ros_name, MessageTypeName::new(pkg, ty), qos)
            .map_err(|e| NodeError::Entity { what: "topic", name: ros_name.to_string(), reason: format!("{e:?}") })?;
        Ok((topic, ros_name.to_string()))
    }

    /// A publisher of `T` on `name` (resolved and remapped).
    pub fn publisher<T: gap_msgs::Message>(&self, name: &str, qos: QosProfile) -> Result<Publisher<T>, NodeError> {
        let (topic, fq) = self.topic::<T>(name, &qos)?;
        self.inner.qos_watch.add(&rustdds::TopicDescription::name(&topic), Side::Writer, &qos);
        self.lock().create_publisher(&topic, Some(qos)).map_err(|e| NodeError::Entity {
            what: "publisher",
            name: fq,
            reason: format!("{e:?}"),
        })
    }

    /// A subscription to `T` on `name` (resolved and remapped).
    pub fn subscription<T: gap_msgs::Message>(
        &self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<T>, NodeError> {
        let (topic, fq) = self.topic::<T>(name, &qos)?;
        self.inner.qos_watch.add(&rustdds::TopicDescription::name(&topic), Side::Reader, &qos);
        self.lock().create_subscription(&topic, Some(qos)).map_err(|e| NodeError::Entity {
            what: "subscription",
            name: fq,
            reason: format!("{e:?}"),
        })
    }

    /// A service server of `S` at `name` (resolved and remapped).
    #[allow(clippy::type_complexity)]
    pub fn server<S: gap_msgs::Service>(
        &self,
        name: &str,
        mapping: ServiceMapping,
    ) -> Result<ros2_client::Server<Wire<S::Request>, Wire<S::Response>>, NodeError> {
        let ros_name = self.ros_name("service", name)?;
        let (pkg, ty) = split_type_name(S::TYPE_NAME)?;
        self.lock()
            .create_server(mapping, &ros_name, &ServiceTypeName::new(pkg, ty), qos::services(), qos::services())
            .map_err(|e| NodeError::Entity { what: "service", name: ros_name.to_string(), reason: format!("{e:?}") })
    }

    /// A service client of `S` for `name` (resolved and remapped).
    #[allow(clippy::type_complexity)]
    pub fn client<S: gap_msgs::Service>(
        &self,
        name: &str,
        mapping: ServiceMapping,
    ) -> Result<ros2_client::Client<Wire<S::Request>, Wire<S::Response>>, NodeError> {
        let ros_name = self.ros_name("client", name)?;
        let (pkg, ty) = split_type_name(S::TYPE_NAME)?;
        self.lock()
            .create_client(mapping, &ros_name, &ServiceTypeName::new(pkg, ty), qos::services(), qos::services())
            .map_err(|e| NodeError::Entity { what: "client", name: ros_name.to_string(), reason: format!("{e:?}") })
    }

    /// An action server of `A` at `name` (resolved and remapped), with [`qos::action_server`].
    #[allow(clippy::type_complexity)]
    pub fn action_server<A: gap_msgs::Action>(
        &self,
        name: &str,
        mapping: ServiceMapping,
    ) -> Result<ActionServer<Wire<A::Goal>, Wire<A::Result>, Wire<A::Feedback>>, NodeError> {
        let ros_name = self.ros_name("action", name)?;
        let (pkg, ty) = split_type_name(A::TYPE_NAME)?;
        self.lock()
            .create_action_server(mapping, &ros_name, &ActionTypeName::new(pkg, ty), qos::action_server())
            .map_err(|e| NodeError::Entity {
                what: "action server",
                name: ros_name.to_string(),
                reason: format!("{e:?}"),
            })
    }

    /// An action client of `A` for `name` (resolved and remapped), with [`qos::action_client`].
    #[allow(clippy::type_complexity)]
    pub fn action_client<A: gap_msgs::Action>(
        &self,
        name: &str,
        mapping: ServiceMapping,
    ) -> Result<ActionClient<Wire<A::Goal>, Wire<A::Result>, Wire<A::Feedback>>, NodeError> {
        let ros_name = self.ros_name("action", name)?;
        let (pkg, ty) = split_type_name(A::TYPE_NAME)?;
        self.lock()
            .create_action_client(mapping, &ros_name, &ActionTypeName::new(pkg, ty), qos::action_client())
            .map_err(|e| NodeError::Entity {
                what: "action client",
                name: ros_name.to_string(),
                reason: format!("{e:?}"),
            })
    }

    /// Whether the DDS entities of service `fq_name` (absolute, already resolved) are
    /// discovered: someone reads `rq/<name>Request` and someone writes `rr/<name>Reply`.
    pub fn service_discovered(&self, fq_name: &str) -> bool {
        let base = fq_name.trim_start_matches('/');
        let (rq, rr) = (format!("rq/{base}Request"), format!("rr/{base}Reply"));
        let dp = self.inner.context.domain_participant();
        dp.discovered_readers().iter().any(|r| r.subscription_topic_data.topic_name == rq)
            && dp.discovered_writers().iter().any(|w| w.publication_topic_data.topic_name == rr)
    }
}

/// Applies `params` to the node under [`params::check_set`]: each on its own, or (`atomic`)
/// all or none. Returns one result per parameter (for `atomic`, the same result for each).
fn set_parameters(inner: &Inner, params: Vec<Parameter>, atomic: bool) -> Vec<Result<(), SetRefusal>> {
    let check = |p: &Parameter| params::check_set(&p.name, inner.decls.get(&p.name), &p.value);
    let node = inner.node.lock().unwrap_or_else(|p| p.into_inner());
    let apply = |p: &Parameter| {
        node.set_parameter(&p.name, p.value.clone())
            .map_err(|reason| SetRefusal::Rejected { name: p.name.clone(), reason })
    };
    let results: Vec<Result<(), SetRefusal>> = if atomic {
        let outcome = params.iter().map(check).collect::<Result<Vec<()>, _>>().and_then(|_| {
            // Checked as a whole: the store accepts what passed the rules (same type, declared).
            params.iter().try_for_each(apply)
        });
        vec![outcome; params.len()]
    } else {
        params.iter().map(|p| check(p).and_then(|()| apply(p))).collect()
    };
    drop(node);
    let accepted: Vec<Parameter> =
        params.into_iter().zip(&results).filter(|(_, r)| r.is_ok()).map(|(p, _)| p).collect();
    if !accepted.is_empty() {
        tracing::info!(
            "parameters of {} set: {}",
            inner.fq_name,
            accepted.iter().map(|p| format!("{}={:?}", p.name, p.value)).collect::<Vec<_>>().join(", ")
        );
        // No receivers is fine.
        let _ = inner.changes.send(accepted);
    }
    results
}

fn set_result(r: &Result<(), SetRefusal>) -> rcl::SetParametersResult {
    match r {
        Ok(()) => rcl::SetParametersResult { successful: true, reason: String::new() },
        Err(e) => rcl::SetParametersResult { successful: false, reason: e.to_string() },
    }
}

/// The parameters of a set request; one whose value has an unknown type code is refused.
fn request_params(parameters: &[rcl::Parameter]) -> Vec<Result<Parameter, SetRefusal>> {
    parameters
        .iter()
        .map(|p| {
            params::from_msg(&p.value)
                .map(|value| Parameter { name: p.name.clone(), value })
                .map_err(|code| SetRefusal::UnknownType { name: p.name.clone(), code })
        })
        .collect()
}

type RclServer<S> =
    ros2_client::Server<Wire<<S as gap_msgs::Service>::Request>, Wire<<S as gap_msgs::Service>::Response>>;

/// The six parameter services of a node.
struct ParamServices {
    list: RclServer<rcl_srv::ListParameters>,
    get: RclServer<rcl_srv::GetParameters>,
    types: RclServer<rcl_srv::GetParameterTypes>,
    describe: RclServer<rcl_srv::DescribeParameters>,
    set: RclServer<rcl_srv::SetParameters>,
    set_atomically: RclServer<rcl_srv::SetParametersAtomically>,
}

impl ParamServices {
    fn new(node: &GapNode, mapping: ServiceMapping) -> Result<Self, NodeError> {
        Ok(ParamServices {
            list: node.server::<rcl_srv::ListParameters>("~/list_parameters", mapping)?,
            get: node.server::<rcl_srv::GetParameters>("~/get_parameters", mapping)?,
            types: node.server::<rcl_srv::GetParameterTypes>("~/get_parameter_types", mapping)?,
            describe: node.server::<rcl_srv::DescribeParameters>("~/describe_parameters", mapping)?,
            set: node.server::<rcl_srv::SetParameters>("~/set_parameters", mapping)?,
            set_atomically: node.server::<rcl_srv::SetParametersAtomically>("~/set_parameters_atomically", mapping)?,
        })
    }

    /// Answers requests until the node is gone. Holds only a weak reference to it, so that
    /// the node drops (and aborts this task) when its last `GapNode` clone does; the services
    /// keep their participant, since tokio drops an aborted task some time later.
    async fn serve(services: KeepsParticipant<ParamServices>, node: Weak<Inner>) {
        let this = &*services;
        let (mut list, mut get, mut types) = (
            this.list.receive_request_stream(),
            this.get.receive_request_stream(),
            this.types.receive_request_stream(),
        );
        let (mut describe, mut set, mut set_atomically) = (
            this.describe.receive_request_stream(),
            this.set.receive_request_stream(),
            this.set_atomically.receive_request_stream(),
        );
        loop {
            // Each answer is computed synchronously (a short lock on the node); only sending
            // awaits.
            let sent = futures::select! {
                r = list.select_next_some() => match answer(&node, "list_parameters", r, answer_list) {
                    Some((id, resp)) => this.list.async_send_response(id, Wire(resp)).await,
                    None => continue,
                },
                r = get.select_next_some() => match answer(&node, "get_parameters", r, answer_get) {
                    Some((id, resp)) => this.get.async_send_response(id, Wire(resp)).await,
                    None => continue,
                },
                r = types.select_next_some() => match answer(&node, "get_parameter_types", r, answer_types) {
                    Some((id, resp)) => this.types.async_send_response(id, Wire(resp)).await,
                    None => continue,
                },
                r = describe.select_next_some() => match answer(&node, "describe_parameters", r, answer_describe) {
                    Some((id, resp)) => this.describe.async_send_response(id, Wire(resp)).await,
                    None => continue,
                },
                r = set.select_next_some() => match answer(&node, "set_parameters", r, answer_set) {
                    Some((id, resp)) => this.set.async_send_response(id, Wire(resp)).await,
                    None => continue,
                },
                r = set_atomically.select_next_some() => {
                    match answer(&node, "set_parameters_atomically", r, answer_set_atomically) {
                        Some((id, resp)) => this.set_atomically.async_send_response(id, Wire(resp)).await,
                        None => continue,
                    }
                }
            };
            if let Err(e) = sent {
                tracing::warn!("sending a parameter service response failed: {e:?}");
            }
        }
    }
}

/// The answer to one request, or `None` when the request is unreadable or the node is gone.
fn answer<Q, A, E: std::fmt::Debug>(
    node: &Weak<Inner>,
    service: &str,
    request: Result<(ros2_client::RmwRequestId, Wire<Q>), E>,
    f: impl FnOnce(&Inner, Q) -> A,
) -> Option<(ros2_client::RmwRequestId, A)> {
    let (id, Wire(req)) = request.map_err(|e| tracing::warn!("{service}: unreadable request: {e:?}")).ok()?;
    let inner = node.upgrade()?;
    Some((id, f(&inner, req)))
}

fn answer_list(inner: &Inner, req: rcl::ListParametersRequest) -> rcl::ListParametersResponse {
    let names = inner.node.lock().unwrap_or_else(|p| p.into_inner()).list_parameters();
    rcl::ListParametersResponse { result: params::list(names.iter().map(String::as_str), &req.prefixes, req.depth) }
}

fn answer_get(inner: &Inner, req: rcl::GetParametersRequest) -> rcl::GetParametersResponse {
    let values = current_values(inner, &req.names).map(|vs| vs.iter().map(params::to_msg).collect());
    rcl::GetParametersResponse { values: values.unwrap_or_default() }
}

fn answer_types(inner: &Inner, req: rcl::GetParameterTypesRequest) -> rcl::GetParameterTypesResponse {
    let node = inner.node.lock().unwrap_or_else(|p| p.into_inner());
    let codes: Vec<u8> = req
        .names
        .iter()
        .map(|name| node.get_parameter(name).as_ref().map_or(rcl::ParameterType::PARAMETER_NOT_SET, params::type_code))
        .collect();
    rcl::GetParameterTypesResponse { types: codes.into() }
}

fn answer_describe(inner: &Inner, req: rcl::DescribeParametersRequest) -> rcl::DescribeParametersResponse {
    let descriptors = current_values(inner, &req.names).map(|values| {
        req.names
            .iter()
            .zip(&values)
            .filter_map(|(name, value)| inner.decls.get(name).map(|d| params::descriptor(d, value)))
            .collect()
    });
    rcl::DescribeParametersResponse { descriptors: descriptors.unwrap_or_default() }
}

fn answer_set(inner: &Inner, req: rcl::SetParametersRequest) -> rcl::SetParametersResponse {
    let parsed = request_params(&req.parameters);
    let valid: Vec<Parameter> = parsed.iter().filter_map(|p| p.as_ref().ok().cloned()).collect();
    let mut applied = set_parameters(inner, valid, false).into_iter();
    let results = parsed
        .into_iter()
        .map(|p| match p {
            Ok(_) => applied.next().unwrap_or(Ok(())),
            Err(e) => Err(e),
        })
        .map(|r| set_result(&r))
        .collect();
    rcl::SetParametersResponse { results }
}

fn answer_set_atomically(
    inner: &Inner,
    req: rcl::SetParametersAtomicallyRequest,
) -> rcl::SetParametersAtomicallyResponse {
    let outcome =
        request_params(&req.parameters).into_iter().collect::<Result<Vec<Parameter>, SetRefusal>>().and_then(|ps| {
            if ps.is_empty() {
                return Ok(());
            }
            set_parameters(inner, ps, true).remove(0)
        });
    rcl::SetParametersAtomicallyResponse { result: set_result(&outcome) }
}

/// The values of `names`, or `None` when one is not declared (the request then gets an empty
/// answer, as from rclcpp).
fn current_values(inner: &Inner, names: &[String]) -> Option<Vec<ParameterValue>> {
    let node = inner.node.lock().unwrap_or_else(|p| p.into_inner());
    names.iter().map(|n| node.get_parameter(n)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_ids() {
        assert_eq!(domain_id_from(None).unwrap(), 0);
        assert_eq!(domain_id_from(Some(" 42 ")).unwrap(), 42);
        assert!(domain_id_from(Some("x")).is_err());
        assert!(domain_id_from(Some("300")).is_err());
    }

    #[test]
    fn profiles() {
        assert_eq!(qos::sensor_data().reliability, Reliability::BestEffort);
        assert_eq!(qos::sensor_data().history, History::KeepLast { depth: 5 });
        assert_eq!(qos::sensor_data_publisher(30.0, 0.1).history, History::KeepLast { depth: 5 });
        assert_eq!(qos::sensor_data_publisher(1000.0, 0.1).history, History::KeepLast { depth: 100 });
        assert_eq!(qos::sensor_data_publisher(50.0, 1.1).history, History::KeepLast { depth: 55 });
        assert_eq!(qos::sensor_data_publisher(f64::NAN, 0.1).history, History::KeepLast { depth: 5 });
        assert_eq!(qos::sensor_data_publisher(1000.0, 0.1).reliability, Reliability::BestEffort);
        assert_eq!(qos::latched().durability, Durability::TransientLocal);
        assert_eq!(qos::latched().history, History::KeepLast { depth: 1 });
        assert!(matches!(qos::services().reliability, Reliability::Reliable { .. }));
        assert_eq!(qos::reliable().durability, Durability::Volatile);
        assert_eq!(qos::tf().history, History::KeepLast { depth: 100 });
        assert_eq!(
            (qos::clock().reliability, qos::clock().history),
            (Reliability::BestEffort, History::KeepLast { depth: 1 })
        );
        assert_eq!(qos::action_server().status_publisher, qos::latched());
        assert_eq!(qos::action_client().status_subscription, qos::latched());
    }

    #[test]
    fn type_names_split() {
        assert_eq!(split_type_name("gap_msgs/srv/CallTool").unwrap(), ("gap_msgs", "CallTool"));
        assert!(split_type_name("CallTool").is_err());
        assert_eq!(
            split_type_name("control_msgs/action/FollowJointTrajectory").unwrap(),
            ("control_msgs", "FollowJointTrajectory")
        );
    }

    #[test]
    fn wire_serialises_as_inner() {
        let t = gap_msgs::builtin_interfaces::Time { sec: 3, nanosec: 4 };
        assert_eq!(gap_msgs::cdr::to_vec(&Wire(t)).unwrap(), gap_msgs::cdr::to_vec(&t).unwrap());
    }
}
