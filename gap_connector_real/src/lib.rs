//! `gap_connector_real`: gap's `robot.*` tools on top of an **existing ROS 2 driver** — the
//! same tool names, argument schemas and result shapes as the simulator connector's, so a graph
//! that runs on `gap_connector_sim` runs unchanged on a robot.
//!
//! What the driver must provide (names come from a YAML [`Config`]):
//!
//! | what | ROS interface | used for |
//! |---|---|---|
//! | arm state | `sensor_msgs/JointState` (e.g. `/joint_states`) | joints, FK, gripper opening |
//! | arm motion | `control_msgs/action/FollowJointTrajectory` (a ros2_control JTC) | every motion tool |
//! | gripper | `control_msgs/action/GripperCommand` | `robot.open_gripper` / `close_gripper` |
//! | cameras | `sensor_msgs/Image` (colour, depth) + `CameraInfo` | `robot.get_observation` |
//! | frames | `/tf`, `/tf_static` | camera poses |
//!
//! The pieces:
//! - [`config`]: the YAML schema ([`Config::load`]; unknown keys are errors naming file and key);
//! - kinematics: the URDF chain, FK, Jacobian and damped-least-squares IK are
//!   `gap_kinematics`' [`Chain`] (the simulator's own implementation);
//! - [`trajectory`]: minimum-jerk time parameterisation within joint velocity and acceleration
//!   limits, and the `FollowJointTrajectory` goal;
//! - [`action`]: goals that survive lost DDS requests and are cancelled with their caller;
//! - [`io`], [`tf`], [`images`]: the subscriptions, a small tf buffer, image conversion;
//! - [`connector`]: [`RealConnector`] and [`attach`]; [`tools`]: the `robot.*` descriptors.
//!
//! It registers **no `sim.*` tools** and has no world snapshot, so checkpoints are skipped on a
//! real robot. The binary `real_connector_node` serves the tools over `CallTool` (with a
//! `ToolCatalog`), the deployment shape; [`attach`] is the in-process one. Tested against
//! `gap_connector_sim`'s `sim_node` acting as the driver (`config/sim_panda.yaml`).
//!
//! Conventions: SI units, radians; every pose the graph sees is in the config's `base_frame`
//! (REP 103: x forward, y left, z up), quaternions **w, x, y, z** (ROS messages' x, y, z, w
//! are converted at the boundary); camera poses are camera-to-base of the optical frame (REP
//! 103 optical: z forward, x right, y down).
//!
//! ```
//! use gap_connector_real::{Chain, Config};
//! let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
//! let config = Config::load(&dir.join("franka_fr3.yaml")).unwrap();
//! let urdf = std::fs::read_to_string(&config.urdf).unwrap();
//! let chain = Chain::from_urdf_str_ordered(&urdf, &config.base_frame, &config.ee_frame, &config.arm.joints).unwrap();
//! let hand = chain.fk(config.arm.home.as_deref().unwrap());
//! assert!(hand.translation.z > 0.3, "the ready pose holds the hand above the base");
//! ```
#![deny(missing_docs)]

pub mod action;
pub mod config;
pub mod connector;
pub mod error;
pub mod images;
pub mod io;
pub mod tf;
pub mod tools;
pub mod trajectory;

pub use config::{Config, ConfigError};
pub use connector::{RealConnector, attach};
pub use error::ConnectorError;
pub use gap_kinematics::{Chain, IkOptions, IkSolution};
