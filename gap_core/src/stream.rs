//! Stream handles: values that change while a graph runs (the observation stream, a streaming
//! node's published snapshots). Consumers read the newest value with [`StreamHandle::latest`].

use std::fmt;
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::future::BoxFuture;

use crate::error::ToolError;
use crate::value::Value;

/// Something that has a newest value.
pub trait LatestValue: Send + Sync {
    /// The stream's name (`observation_stream`, or the streaming node's name).
    fn name(&self) -> &str;

    /// Waits up to `timeout` for the first value, then returns the newest one with its sample
    /// time. Never blocks once a first value exists.
    fn latest_with_age(&self, timeout: Duration) -> BoxFuture<'_, Result<(Value, Instant), ToolError>>;
}

/// A cheap-to-clone handle on a stream; it can travel inside a [`Value`].
#[derive(Clone)]
pub struct StreamHandle(Arc<dyn LatestValue>);

impl StreamHandle {
    pub fn new(inner: Arc<dyn LatestValue>) -> Self {
        StreamHandle(inner)
    }

    pub fn name(&self) -> &str {
        self.0.name()
    }

    /// The newest value, waiting up to `timeout` for the first one.
    pub async fn latest(&self, timeout: Duration) -> Result<Value, ToolError> {
        Ok(self.0.latest_with_age(timeout).await?.0)
    }

    /// The newest value and when it was sampled.
    pub async fn latest_with_age(&self, timeout: Duration) -> Result<(Value, Instant), ToolError> {
        self.0.latest_with_age(timeout).await
    }

    /// Whether two handles read the same stream.
    pub fn same_stream(&self, other: &StreamHandle) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl fmt::Debug for StreamHandle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "<stream {}>", self.name())
    }
}
