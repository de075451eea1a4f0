//! # gap_core — the authoring surface of gap
//!
//! Every other crate of gap builds on this one. It holds what a graph, a tool and a connector
//! have to agree on, and nothing that needs ROS, MuJoCo or a network:
//!
//! - [`Value`] — the dynamic data that flows along edges (JSON-like, plus n-d arrays for images
//!   and point clouds, plus stream handles);
//! - [`types`] — the data vocabulary (poses with **w,x,y,z** quaternions, type names);
//! - [`Tool`], [`ToolDescriptor`], [`FnTool`] — typed async tools with JSON-Schema arguments;
//! - [`ToolRegistry`] — one namespace of tools with naming rules, collision rejection and
//!   guards ([`GuardLimits`]);
//! - [`ToolContext`] — what a running node sees: its id, its cancel token, sub-calls;
//! - [`ToolError`] — the one error a tool returns; guard limits and cancellation are terminal;
//! - [`robot_surface`] — the argument schemas of the `robot.*` tools every connector serves;
//! - [`stop`] — Ctrl-C and SIGTERM, the signals every gap binary stops on.
//!
//! The executor (`gap_executor`) dispatches graph nodes through a [`ToolRegistry`]; connectors
//! (`gap_connector_sim`, `gap_connector_real`) and bundles register tools into it.
//!
//! ```
//! use std::sync::Arc;
//! use gap_core::{FnTool, Provider, ToolContext, ToolDescriptor, ToolRegistry, Value, ValueMap};
//! use tokio_util::sync::CancellationToken;
//!
//! let mut registry = ToolRegistry::new();
//! let add_one = FnTool::blocking(
//!     ToolDescriptor::new("math.add_one", "Adds one").with_schema(serde_json::json!({
//!         "type": "object",
//!         "properties": {"x": {"type": "integer"}},
//!         "required": ["x"],
//!         "additionalProperties": false
//!     })),
//!     |_ctx, args| Ok(Value::Int(args["x"].as_i64().unwrap_or(0) + 1)),
//! );
//! registry.register(Arc::new(add_one), Provider::Builtin).unwrap();
//! let registry = Arc::new(registry);
//!
//! let rt = tokio::runtime::Runtime::new().unwrap();
//! let ctx = ToolContext::new("demo", registry.clone(), CancellationToken::new());
//! let mut args = ValueMap::new();
//! args.insert("x".into(), Value::Int(41));
//! let out = rt.block_on(registry.call(ctx, "math.add_one", args)).unwrap();
//! assert_eq!(out, Value::Int(42));
//! ```

pub mod context;
pub mod error;
pub mod msgpack;
pub mod recording;
pub mod registry;
pub mod robot_surface;
pub mod ros;
pub mod stop;
pub mod stream;
pub mod testing;
pub mod tool;
pub mod types;
pub mod value;
pub mod world;

pub use context::{CallRecorder, Publisher, ToolContext};
pub use error::{FailureKind, ToolError};
pub use registry::{GuardLimits, Provider, RegistryError, ToolRegistry};
pub use stream::{LatestValue, StreamHandle};
pub use tokio_util::sync::CancellationToken;
pub use tool::{FnTool, Tool, ToolDescriptor};
pub use value::{DType, NdArray, Value, ValueMap};
