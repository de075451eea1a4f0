//! Streams: the observation stream polled from the connector, and the slots of streaming nodes.
//!
//! Both are [`gap_core::LatestValue`]s: consumers get the newest value without blocking once a
//! first value exists.

use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::future::BoxFuture;
use gap_core::{
    CancellationToken, LatestValue, Publisher, StreamHandle, ToolContext, ToolError, ToolRegistry, Value, ValueMap,
};
use tokio::sync::watch;

#[derive(Clone)]
enum SlotState {
    Empty,
    Ready(Value, Instant),
    Failed(String),
}

/// A stream fed by `publish` calls (a streaming node) or by a poller (the observation stream).
pub struct StreamSlot {
    name: String,
    tx: watch::Sender<SlotState>,
    /// The error given when a value is asked for before the first one arrives.
    unavailable: Box<dyn Fn(String) -> ToolError + Send + Sync>,
}

impl StreamSlot {
    pub fn new(name: &str) -> Arc<Self> {
        let (tx, _) = watch::channel(SlotState::Empty);
        let stream = name.to_string();
        Arc::new(StreamSlot {
            name: name.to_string(),
            tx,
            unavailable: Box::new(move |detail| ToolError::StreamUnavailable { stream: stream.clone(), detail }),
        })
    }

    pub fn handle(self: &Arc<Self>) -> StreamHandle {
        StreamHandle::new(self.clone())
    }

    pub fn set(&self, value: Value) {
        self.tx.send_replace(SlotState::Ready(value, Instant::now()));
    }

    /// Marks the stream failed unless it already has a value (stale values stay readable).
    pub fn fail(&self, why: String) {
        self.tx.send_if_modified(|s| match s {
            SlotState::Empty => {
                *s = SlotState::Failed(why);
                true
            }
            _ => false,
        });
    }

    pub fn has_value(&self) -> bool {
        matches!(*self.tx.borrow(), SlotState::Ready(..))
    }
}

impl Publisher for StreamSlot {
    fn publish(&self, value: Value) {
        self.set(value);
    }
}

impl LatestValue for StreamSlot {
    fn name(&self) -> &str {
        &self.name
    }

    fn latest_with_age(&self, timeout: Duration) -> BoxFuture<'_, Result<(Value, Instant), ToolError>> {
        Box::pin(async move {
            let mut rx = self.tx.subscribe();
            let wait = rx.wait_for(|s| !matches!(s, SlotState::Empty));
            match tokio::time::timeout(timeout, wait).await {
                Ok(Ok(state)) => match &*state {
                    SlotState::Ready(v, t) => Ok((v.clone(), *t)),
                    SlotState::Failed(why) => Err((self.unavailable)(why.clone())),
                    SlotState::Empty => Err((self.unavailable)("no value".into())),
                },
                Ok(Err(_)) => Err((self.unavailable)("stream closed".into())),
                Err(_) => Err((self.unavailable)(format!("no value within {:.1} s", timeout.as_secs_f64()))),
            }
        })
    }
}

/// Rate of the observation stream: `meta.observation_stream_hz` → `GAP_OBSERVATION_STREAM_HZ`
/// → `default_hz`. Unparsable values fall through; a rate ≤ 0 gives 10 Hz; the period is ≥ 1 ms.
pub fn observation_period(meta_hz: Option<&serde_json::Value>, env_hz: Option<String>, default_hz: f64) -> Duration {
    let parse = |v: &serde_json::Value| v.as_f64().or_else(|| v.as_str().and_then(|s| s.trim().parse().ok()));
    let hz = meta_hz.and_then(parse).or_else(|| env_hz.and_then(|s| s.trim().parse().ok())).unwrap_or(default_hz);
    let period = if hz <= 0.0 { 0.1 } else { 1.0 / hz };
    Duration::from_secs_f64(period.max(0.001))
}

/// Polls `robot.get_observation` every `period` into a slot until `cancel` fires. Poll errors
/// keep the last good value and back off from 0.1 s, doubling to 1 s.
pub fn spawn_observation_poller(
    registry: Arc<ToolRegistry>,
    period: Duration,
    cancel: CancellationToken,
) -> (StreamHandle, tokio::task::JoinHandle<()>) {
    let slot = StreamSlot::new("observation_stream");
    let handle = slot.handle();
    let task = tokio::spawn(async move {
        let mut backoff = Duration::from_millis(100);
        loop {
            let started = Instant::now();
            let ctx = ToolContext::new("observation_stream", registry.clone(), cancel.clone());
            let wait = match registry.call(ctx, "robot.get_observation", ValueMap::new()).await {
                Ok(obs) => {
                    slot.set(obs);
                    backoff = Duration::from_millis(100);
                    period.saturating_sub(started.elapsed())
                }
                Err(e) => {
                    tracing::debug!("observation poll failed: {e}");
                    slot.fail(e.to_string());
                    let wait = backoff;
                    backoff = (backoff * 2).min(Duration::from_secs(1));
                    wait
                }
            };
            tokio::select! {
                _ = cancel.cancelled() => break,
                _ = tokio::time::sleep(wait) => {}
            }
        }
    });
    (handle, task)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn slot_waits_for_first_value_then_is_stale_tolerant() {
        let slot = StreamSlot::new("s");
        let h = slot.handle();
        let reader = tokio::spawn({
            let h = h.clone();
            async move { h.latest(Duration::from_secs(5)).await }
        });
        tokio::time::sleep(Duration::from_millis(20)).await;
        slot.set(Value::Int(1));
        assert_eq!(reader.await.unwrap().unwrap(), Value::Int(1));
        slot.fail("later failure".into());
        assert_eq!(h.latest(Duration::from_millis(1)).await.unwrap(), Value::Int(1));
    }

    #[tokio::test]
    async fn slot_times_out() {
        let slot = StreamSlot::new("s");
        let err = slot.handle().latest(Duration::from_millis(10)).await.unwrap_err();
        assert!(matches!(err, ToolError::StreamUnavailable { .. }));
    }

    #[test]
    fn observation_rate_precedence() {
        let meta = serde_json::json!("20");
        assert_eq!(observation_period(Some(&meta), Some("5".into()), 10.0), Duration::from_millis(50));
        assert_eq!(observation_period(None, Some("5".into()), 10.0), Duration::from_millis(200));
        assert_eq!(observation_period(Some(&serde_json::json!("x")), None, 10.0), Duration::from_millis(100));
        assert_eq!(observation_period(None, Some("0".into()), 10.0), Duration::from_millis(100));
    }
}
