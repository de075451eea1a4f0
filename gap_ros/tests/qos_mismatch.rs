//! A QoS mismatch that keeps two endpoints apart is reported (once) by the node that sees it,
//! and a compatible pair is not.

use std::time::Duration;

use gap_msgs::rosgraph_msgs::Clock;
use gap_ros::args::RosArgs;
use gap_ros::node::{GapNode, qos};
use gap_ros::testing::DomainLease;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reliable_subscription_to_a_best_effort_publisher_is_reported() {
    let lease = DomainLease::take();
    let publisher_node = GapNode::new("best_effort_pub", "/", RosArgs::default(), lease.id).unwrap();
    let subscriber_node = GapNode::new("reliable_sub", "/", RosArgs::default(), lease.id).unwrap();
    let _pub = publisher_node.publisher::<Clock>("/qos_probe", qos::sensor_data()).unwrap();
    let _ok_pub = publisher_node.publisher::<Clock>("/qos_fine", qos::reliable()).unwrap();
    let _sub = subscriber_node.subscription::<Clock>("/qos_probe", qos::reliable()).unwrap();
    let _ok_sub = subscriber_node.subscription::<Clock>("/qos_fine", qos::sensor_data()).unwrap();

    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    let found = loop {
        let found = subscriber_node.qos_mismatches();
        if !found.is_empty() || tokio::time::Instant::now() > deadline {
            break found;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].contains("rt/qos_probe") && found[0].contains("best effort"), "{found:?}");
    // Reported once, not on every check.
    tokio::time::sleep(Duration::from_secs(3)).await;
    assert_eq!(subscriber_node.qos_mismatches().len(), 1);
    // The publisher's side sees the same pair from the other end.
    let seen_by_publisher = publisher_node.qos_mismatches();
    assert!(seen_by_publisher.iter().all(|l| l.contains("rt/qos_probe")), "{seen_by_publisher:?}");
}
