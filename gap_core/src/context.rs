//! The context a tool or script runs in: which node it belongs to, the cancel token, the tool
//! registry for sub-calls, and (for streaming nodes) the publisher.

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use tokio_util::sync::CancellationToken;

use crate::error::ToolError;
use crate::registry::ToolRegistry;
use crate::value::{Value, ValueMap};

/// Receives every sub-call a node makes through [`ToolContext::tool`] (the trace writer is one).
pub trait CallRecorder: Send + Sync {
    /// Called after each sub-call with its sequence number (from 0 per node visit).
    fn record_call(&self, node_id: &str, seq: u32, tool: &str, args: &ValueMap, result: &Result<Value, ToolError>);
}

/// Receives the snapshots a streaming node publishes.
pub trait Publisher: Send + Sync {
    fn publish(&self, value: Value);
}

/// Per-node execution context. Cheap to clone; clones share the sub-call counter.
#[derive(Clone)]
pub struct ToolContext {
    node_id: Arc<str>,
    cancel: CancellationToken,
    registry: Arc<ToolRegistry>,
    recorder: Option<Arc<dyn CallRecorder>>,
    publisher: Option<Arc<dyn Publisher>>,
    next_seq: Arc<AtomicU32>,
}

impl ToolContext {
    pub fn new(node_id: impl Into<Arc<str>>, registry: Arc<ToolRegistry>, cancel: CancellationToken) -> Self {
        ToolContext {
            node_id: node_id.into(),
            cancel,
            registry,
            recorder: None,
            publisher: None,
            next_seq: Arc::new(AtomicU32::new(0)),
        }
    }

    pub fn with_recorder(mut self, recorder: Arc<dyn CallRecorder>) -> Self {
        self.recorder = Some(recorder);
        self
    }

    pub fn with_publisher(mut self, publisher: Arc<dyn Publisher>) -> Self {
        self.publisher = Some(publisher);
        self
    }

    /// The trace id of the node this context belongs to (`place_sg.reach`).
    pub fn node_id(&self) -> &str {
        &self.node_id
    }

    pub fn cancel_token(&self) -> &CancellationToken {
        &self.cancel
    }

    /// Returns [`ToolError::Cancelled`] once the run or the node has been cancelled; long loops
    /// call this once per iteration.
    pub fn raise_if_cancelled(&self) -> Result<(), ToolError> {
        if self.cancel.is_cancelled() { Err(ToolError::Cancelled) } else { Ok(()) }
    }

    pub fn registry(&self) -> &Arc<ToolRegistry> {
        &self.registry
    }

    /// Calls another tool as a recorded sub-call of this node (guards apply).
    pub async fn tool(&self, name: &str, args: ValueMap) -> Result<Value, ToolError> {
        let seq = self.next_seq.fetch_add(1, Ordering::SeqCst);
        let result = self.registry.call(self.clone(), name, args.clone()).await;
        if let Some(recorder) = &self.recorder {
            recorder.record_call(&self.node_id, seq, name, &args, &result);
        }
        result
    }

    /// Publishes a snapshot; only streaming nodes may.
    pub fn publish(&self, value: Value) -> Result<(), ToolError> {
        match &self.publisher {
            Some(p) => {
                p.publish(value);
                Ok(())
            }
            None => {
                Err(ToolError::failed(self.node_id.to_string(), "publish() called from a node that is not streaming"))
            }
        }
    }

    pub fn is_streaming(&self) -> bool {
        self.publisher.is_some()
    }
}
