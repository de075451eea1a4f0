//! The standard parameter services of a gap node, called from this process over DDS as
//! `ros2 param` calls them: a `gap_tool_server` process is started with `-p` values, and its
//! `~/list_parameters`, `~/get_parameters`, `~/get_parameter_types`, `~/describe_parameters`,
//! `~/set_parameters` and `~/set_parameters_atomically` are called with `rcl_interfaces` types.

use std::process::Command;
use std::time::Duration;

use gap_msgs::Service;
use gap_msgs::rcl_interfaces::srv::*;
use gap_msgs::rcl_interfaces::{self as rcl, ParameterType as T};
use gap_ros::args::RosArgs;
use gap_ros::node::{GapNode, Wire, qos};
use gap_ros::params;
use ros2_client::parameters::ParameterValue as P;
use ros2_client::service::ServiceMapping;

use crate::{call, remote_registry, spawn_server};
use gap_ros::testing::DomainLease;

const NODE: &str = "/params_srv";

/// Calls service `S` at `{NODE}/{service}`: waits for it to be discovered, sends, and resends
/// once a second without a reply (a request right after discovery can be lost).
async fn call_srv<S: Service>(node: &GapNode, service: &str, request: S::Request) -> S::Response {
    let name = format!("{NODE}/{service}");
    let client = node.client::<S>(&name, ServiceMapping::Enhanced).unwrap();
    tokio::time::timeout(Duration::from_secs(15), async {
        while !node.service_discovered(&name) {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        loop {
            let id = client.async_send_request(Wire(request.clone())).await.unwrap();
            if let Ok(reply) = tokio::time::timeout(Duration::from_secs(1), client.async_receive_response(id)).await {
                return reply.unwrap().0;
            }
        }
    })
    .await
    .unwrap_or_else(|_| panic!("{name} did not answer"))
}

fn param(name: &str, value: P) -> rcl::Parameter {
    rcl::Parameter { name: name.into(), value: params::to_msg(&value) }
}

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

async fn get(node: &GapNode, list: &[&str]) -> Vec<P> {
    let resp =
        call_srv::<GetParameters>(node, "get_parameters", rcl::GetParametersRequest { names: names(list) }).await;
    resp.values.iter().map(|v| params::from_msg(v).unwrap()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parameter_services_over_dds() {
    let lease = DomainLease::take();
    let d = lease.id;
    // `sleep_scale` is declared a double: the integer 2 is taken as 2.0. `extra` is not
    // declared by the node: the command line declares it.
    let _server =
        spawn_server(d, &["--ros-args", "-r", "__node:=params_srv", "-p", "sleep_scale:=2", "-p", "extra:=[1, 2]"]);
    let node = GapNode::new("gap_ros_param_test", "/", RosArgs::default(), d).unwrap();
    let events = node.subscription::<rcl::ParameterEvent>("/parameter_events", qos::latched()).unwrap();

    // ros2 param list
    let listed = call_srv::<ListParameters>(&node, "list_parameters", rcl::ListParametersRequest::default()).await;
    let expected = [
        "diagnostic_updater.period",
        "diagnostic_updater.use_fqn",
        "extra",
        "managed",
        "max_list_len",
        "sleep_scale",
        "use_sim_time",
    ];
    assert_eq!(listed.result.names, expected);

    // ros2 param get: typed values; an undeclared name gets an empty answer.
    assert_eq!(
        get(&node, &["sleep_scale", "max_list_len", "extra", "use_sim_time"]).await,
        [P::Double(2.0), P::Integer(10_000_000), P::IntegerArray(vec![1, 2]), P::Boolean(false)]
    );
    assert_eq!(get(&node, &["sleep_scale", "nope"]).await, []);
    let types = call_srv::<GetParameterTypes>(
        &node,
        "get_parameter_types",
        rcl::GetParameterTypesRequest { names: names(&["sleep_scale", "max_list_len", "nope"]) },
    )
    .await;
    assert_eq!(types.types.0, [T::PARAMETER_DOUBLE, T::PARAMETER_INTEGER, T::PARAMETER_NOT_SET]);

    // ros2 param describe: type, description, constraints, read-only.
    let described = call_srv::<DescribeParameters>(
        &node,
        "describe_parameters",
        rcl::DescribeParametersRequest { names: names(&["sleep_scale", "max_list_len", "use_sim_time"]) },
    )
    .await;
    let [scale, max, sim_time] = described.descriptors.as_slice() else { panic!("{described:?}") };
    assert_eq!((scale.name.as_str(), scale.r#type, scale.read_only), ("sleep_scale", T::PARAMETER_DOUBLE, false));
    assert_eq!(scale.description, "Factor applied to the `secs` argument of test.sleep");
    assert_eq!(scale.additional_constraints, ">= 0");
    assert_eq!((max.r#type, max.read_only), (T::PARAMETER_INTEGER, true));
    assert_eq!(sim_time.r#type, T::PARAMETER_BOOL);
    assert!(!sim_time.description.is_empty());

    // ros2 param set: each parameter on its own.
    let set = call_srv::<SetParameters>(
        &node,
        "set_parameters",
        rcl::SetParametersRequest {
            parameters: vec![
                param("sleep_scale", P::Double(0.5)),
                param("max_list_len", P::Integer(5)),
                param("sleep_scale", P::String("fast".into())),
                param("nope", P::Integer(1)),
            ],
        },
    )
    .await;
    let outcome: Vec<(bool, &str)> = set.results.iter().map(|r| (r.successful, r.reason.as_str())).collect();
    assert_eq!(
        outcome,
        [
            (true, ""),
            (false, "parameter 'max_list_len' cannot be set because it is read-only"),
            (false, "parameter 'sleep_scale' is of type double; setting it to a value of type string is not allowed"),
            (false, "parameter 'nope' cannot be set because it was not declared"),
        ]
    );
    assert_eq!(get(&node, &["sleep_scale", "max_list_len"]).await, [P::Double(0.5), P::Integer(10_000_000)]);

    // The node's own code sees the new value (test.params reads them through GapNode).
    let (tools, _client) = remote_registry(d, NODE, Default::default()).await;
    let seen = call(&tools, "test.params", serde_json::json!({})).await.unwrap().to_json();
    assert_eq!(seen["sleep_scale"], 0.5);
    assert_eq!(seen["max_list_len"], 10_000_000);

    // And the change went out on /parameter_events.
    let event = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            let (ev, _) = events.async_take().await.unwrap();
            if ev.changed_parameters.iter().any(|p| p.name == "sleep_scale") {
                return ev;
            }
        }
    })
    .await
    .expect("a ParameterEvent for sleep_scale");
    assert_eq!(event.node, NODE);

    // Atomically: all or nothing.
    let refused = call_srv::<SetParametersAtomically>(
        &node,
        "set_parameters_atomically",
        rcl::SetParametersAtomicallyRequest {
            parameters: vec![param("sleep_scale", P::Double(3.0)), param("max_list_len", P::Integer(1))],
        },
    )
    .await;
    assert!(!refused.result.successful);
    assert_eq!(refused.result.reason, "parameter 'max_list_len' cannot be set because it is read-only");
    assert_eq!(get(&node, &["sleep_scale"]).await, [P::Double(0.5)]);
    let accepted = call_srv::<SetParametersAtomically>(
        &node,
        "set_parameters_atomically",
        rcl::SetParametersAtomicallyRequest {
            parameters: vec![param("sleep_scale", P::Double(3.0)), param("use_sim_time", P::Boolean(true))],
        },
    )
    .await;
    assert!(accepted.result.successful, "{:?}", accepted.result);
    assert_eq!(get(&node, &["sleep_scale", "use_sim_time"]).await, [P::Double(3.0), P::Boolean(true)]);
}

/// The node's own code: reads, sets under the same rules, and hears of accepted changes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_node_reads_sets_and_watches_its_parameters() {
    let args = gap_ros::args::parse(&names(&["--ros-args", "-p", "rate:=5", "-p", "mode:=yes"])).unwrap();
    let decls = vec![
        params::ParamDecl::new("rate", P::Double(1.0)).description("Hz"),
        params::ParamDecl::new("mode", P::Boolean(false)).read_only(),
    ];
    let lease = DomainLease::take();
    let node = GapNode::with_parameters("local", "/", args, lease.id, decls).unwrap();
    // Command-line values, converted to the declared types.
    assert_eq!(node.parameter("rate"), Some(P::Double(5.0)));
    assert_eq!(node.parameter("mode"), Some(P::Boolean(true)));
    assert_eq!(node.parameter("use_sim_time"), Some(P::Boolean(false)));
    assert_eq!(node.parameter_decl("rate").map(|d| d.description.as_str()), Some("Hz"));

    let mut changes = node.parameter_changes();
    node.set_parameter("rate", P::Double(7.5)).unwrap();
    let batch = changes.recv().await.unwrap();
    assert_eq!((batch[0].name.as_str(), &batch[0].value), ("rate", &P::Double(7.5)));
    assert_eq!(node.parameter("rate"), Some(P::Double(7.5)));
    assert!(matches!(node.set_parameter("mode", P::Boolean(false)), Err(params::SetRefusal::ReadOnly { .. })));
    assert!(matches!(node.set_parameter("rate", P::Integer(1)), Err(params::SetRefusal::WrongType { .. })));
    assert!(changes.try_recv().is_err(), "refused sets are not changes");
}

#[test]
fn a_command_line_value_of_the_wrong_type_stops_the_node() {
    let lease = DomainLease::take();
    let out = Command::new(env!("CARGO_BIN_EXE_gap_tool_server"))
        .args(["--ros-args", "-p", "max_list_len:=lots"])
        .env("ROS_DOMAIN_ID", lease.env_value())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("parameter 'max_list_len': declared as integer, but the command line gives a string"),
        "{err}"
    );
}
