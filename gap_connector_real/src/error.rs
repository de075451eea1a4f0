//! What can stop the connector from starting. Failures of single tool calls are
//! `gap_core::ToolError`s (see [`crate::connector`]).

use crate::config::ConfigError;

/// Why the connector could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConnectorError {
    /// The config is unreadable or invalid, or does not fit its URDF.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Creating a subscription or an action client failed.
    #[error(transparent)]
    Node(#[from] gap_ros::node::NodeError),
    /// The registry refused a tool (a name collision: another connector already registered
    /// `robot.*`).
    #[error(transparent)]
    Registry(#[from] gap_core::RegistryError),
}
