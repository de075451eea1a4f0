//! A registry served over `CallTool` while a managed node is active: the piece every connector
//! node needs to be a lifecycle node. Unmanaged nodes call [`ManagedTools::serve`] once.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use gap_core::{CancellationToken, ToolRegistry};
use ros2_client::service::ServiceMapping;

use crate::lifecycle::{CallbackReturn, Lifecycle};
use crate::node::GapNode;
use crate::tool_server::{ServeError, ToolServer, serve_registry};

/// How long `shutdown` waits before firing the node's stop token, so the transition is
/// answered before the process goes.
const SHUTDOWN_GRACE: Duration = Duration::from_millis(500);

/// The tools of a node and whether it serves them now (cheap to clone; clones share).
#[derive(Clone)]
pub struct ManagedTools {
    inner: Arc<Mutex<Inner>>,
}

struct Inner {
    node: GapNode,
    registry: Arc<ToolRegistry>,
    filter: Vec<String>,
    mapping: ServiceMapping,
    server: Option<ToolServer>,
}

impl ManagedTools {
    /// `registry`'s tools matching `filter` (`serve_registry` patterns; empty: all) on `node`.
    pub fn new(node: &GapNode, registry: Arc<ToolRegistry>, filter: Vec<String>, mapping: ServiceMapping) -> Self {
        let inner = Inner { node: node.clone(), registry, filter, mapping, server: None };
        ManagedTools { inner: Arc::new(Mutex::new(inner)) }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Starts serving (services and catalog); does nothing when already serving.
    pub fn serve(&self) -> Result<(), ServeError> {
        let mut inner = self.lock();
        if inner.server.is_none() {
            let filter: Vec<&str> = inner.filter.iter().map(String::as_str).collect();
            let server = serve_registry(&inner.node, inner.registry.clone(), &filter, inner.mapping)?;
            inner.server = Some(server);
        }
        Ok(())
    }

    /// Stops serving: running calls are cancelled and an empty catalog is published.
    pub fn withdraw(&self) {
        if let Some(mut server) = self.lock().server.take()
            && let Err(e) = server.withdraw()
        {
            tracing::warn!("withdrawing the tools: {e}");
        }
    }

    pub fn is_serving(&self) -> bool {
        self.lock().server.is_some()
    }

    /// Lifecycle callbacks for a connector node: `activate` serves the tools, `deactivate` and
    /// `cleanup` withdraw them, `shutdown` withdraws them and then fires `stop` (the node's
    /// signal to exit).
    pub fn lifecycle(&self, stop: CancellationToken) -> Lifecycle {
        let (on_activate, on_deactivate, on_cleanup, on_shutdown) =
            (self.clone(), self.clone(), self.clone(), self.clone());
        Lifecycle::new()
            .on_activate(move |_| {
                let result = on_activate.serve();
                async move {
                    match result {
                        Ok(()) => CallbackReturn::Success,
                        Err(e) => {
                            tracing::error!("activate: serving the tools failed: {e}");
                            CallbackReturn::Failure
                        }
                    }
                }
            })
            .on_deactivate(move |_| {
                on_deactivate.withdraw();
                async { CallbackReturn::Success }
            })
            .on_cleanup(move |_| {
                on_cleanup.withdraw();
                async { CallbackReturn::Success }
            })
            .on_shutdown(move |_| {
                on_shutdown.withdraw();
                let stop = stop.clone();
                async move {
                    tokio::spawn(async move {
                        tokio::time::sleep(SHUTDOWN_GRACE).await;
                        stop.cancel();
                    });
                    CallbackReturn::Success
                }
            })
    }
}
