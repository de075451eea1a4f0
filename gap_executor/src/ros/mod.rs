//! The executor's ROS 2 face (feature `ros`): tools served by other nodes in the registry
//! ([`remote`]), every run's events on `/gap/events` ([`events`]), and the `RunGraph` action
//! server of `executor_node` ([`action`]).
//!
//! The rest of the library never names this module: `run_graph --ros` and `executor_node` reach
//! it through [`crate::cli`], and a build without the feature has no DDS in it at all.

pub mod action;
pub mod events;
pub mod remote;

pub use events::EventPublisher;
pub use remote::{RemoteToolsError, attach_remote_tools, tools_named_by};
