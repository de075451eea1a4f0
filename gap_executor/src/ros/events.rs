//! `/gap/events`: every event of a run, published as it happens, in batches of whatever the
//! executor emitted since the last publish (a super-step's events usually travel together).

use std::sync::atomic::{AtomicBool, Ordering};

use gap_msgs::builtin_interfaces::Time;
use gap_msgs::gap::{NodeEvent, NodeEventArray};
use gap_msgs::std_msgs::Header;
use gap_ros::node::{GapNode, KeepsParticipant, NodeError, qos};
use tokio::sync::{mpsc, oneshot};

use crate::trace::{Event, RunObserver, epoch_secs};

/// Where run events go (remappable like any topic name).
pub const EVENTS_TOPIC: &str = "/gap/events";

/// Events buffered between the executor and the publishing task; beyond this they are dropped
/// (with one warning) rather than slowing the run down.
const EVENT_BUFFER: usize = 4096;
/// Most events in one `NodeEventArray`.
const MAX_BATCH: usize = 256;

enum Item {
    Event(NodeEvent),
    Flush(oneshot::Sender<()>),
}

/// A [`RunObserver`] that publishes each event of one run on [`EVENTS_TOPIC`].
pub struct EventPublisher {
    run_id: String,
    tx: mpsc::Sender<Item>,
    warned: AtomicBool,
    /// Under `use_sim_time`, events are stamped with the node's (simulated) clock.
    sim_clock: Option<GapNode>,
}

impl EventPublisher {
    /// Creates the publisher of run `run_id` on `node`; its task runs on the current runtime.
    pub fn start(node: &GapNode, run_id: &str) -> Result<Self, NodeError> {
        // The task may be dropped after the node (at exit): see [`KeepsParticipant`].
        let publisher = node.keeping_participant(node.publisher::<NodeEventArray>(EVENTS_TOPIC, qos::events())?);
        let (tx, rx) = mpsc::channel(EVENT_BUFFER);
        let sim_clock = node.uses_sim_time().then(|| node.clone());
        tokio::spawn(publish_loop(publisher, run_id.to_string(), sim_clock.clone(), rx));
        Ok(EventPublisher { run_id: run_id.to_string(), tx, warned: AtomicBool::new(false), sim_clock })
    }

    /// Waits until every event observed so far has been handed to DDS.
    pub async fn flush(&self) {
        let (done, wait) = oneshot::channel();
        if self.tx.send(Item::Flush(done)).await.is_ok() {
            let _ = wait.await;
        }
    }
}

impl RunObserver for EventPublisher {
    fn on_event(&self, event: &Event) {
        let mut msg = node_event(&self.run_id, event);
        if let Some(clock) = &self.sim_clock {
            msg.stamp = clock.now();
        }
        if self.tx.try_send(Item::Event(msg)).is_err() && !self.warned.swap(true, Ordering::Relaxed) {
            tracing::warn!("{EVENTS_TOPIC}: publisher fell behind; dropping events of run {}", self.run_id);
        }
    }
}

pub use crate::recording::node_event;

async fn publish_loop(
    publisher: KeepsParticipant<ros2_client::Publisher<NodeEventArray>>,
    run_id: String,
    sim_clock: Option<GapNode>,
    mut rx: mpsc::Receiver<Item>,
) {
    let mut step = 0u32;
    let mut flushes = Vec::new();
    while let Some(first) = rx.recv().await {
        let mut events = Vec::new();
        let mut next = Some(first);
        while let Some(item) = next.take() {
            match item {
                Item::Event(e) => events.push(e),
                Item::Flush(done) => flushes.push(done),
            }
            if events.len() < MAX_BATCH {
                next = rx.try_recv().ok();
            }
        }
        if !events.is_empty() {
            let stamp = sim_clock.as_ref().map(GapNode::now).unwrap_or_else(|| Time::from_secs_f64(epoch_secs()));
            let header = Header { stamp, frame_id: String::new() };
            let batch = NodeEventArray { header, run_id: run_id.clone(), step, events };
            if let Err(e) = publisher.async_publish(batch).await {
                tracing::warn!("{EVENTS_TOPIC}: {e:?}");
            }
            step += 1;
        }
        for done in flushes.drain(..) {
            let _ = done.send(());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trace_events_become_node_events() {
        let e = Event {
            seq: 7,
            event_type: "node_started".into(),
            timestamp: 1.5,
            node_id: Some("grasp.approach".into()),
            node_name: Some("approach".into()),
            status: Some("running".into()),
            detail: serde_json::json!({"attempt": 1}),
        };
        let m = node_event("run_1", &e);
        assert_eq!((m.seq, m.run_id.as_str(), m.node_id.as_str()), (7, "run_1", "grasp.approach"));
        assert_eq!((m.stamp.sec, m.stamp.nanosec), (1, 500_000_000));
        assert_eq!(m.detail_json, r#"{"attempt":1}"#);
        let bare = Event { node_id: None, node_name: None, status: None, detail: serde_json::Value::Null, ..e };
        let m = node_event("r", &bare);
        assert_eq!((m.node_id.as_str(), m.status.as_str(), m.detail_json.as_str()), ("", "", "{}"));
    }
}
