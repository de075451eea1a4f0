//! `gap_kinematics`: URDF serial chains — forward kinematics, the geometric Jacobian and
//! damped-least-squares IK, all in the chain's base frame, with nalgebra.
//!
//! How it fits: both connectors compute their arm's kinematics here. `gap_connector_sim` builds
//! its MuJoCo arm from the same URDF joints and solves `robot.solve_ik` / `go_to_pose` / the
//! policy step's differential IK with a [`FixedChain`] (7 joints, stack matrices);
//! `gap_connector_real` reads the URDF named in its config into a [`Chain`] of any number of
//! joints (dynamic matrices). It depends on no other gap crate.
//!
//! - [`joint`]: the URDF's joints ([`UrdfJoint`], [`JointKind`]);
//! - [`chain`]: the chain `base` → `tip` ([`Chain`]): names, limits, clamping, FK, the pose of
//!   any link, the Jacobian of the tip times a tool offset;
//! - [`ik`]: [`IkOptions`], [`IkSolution`], [`IkFailure`] and the solver: damped least squares
//!   from the seed, then the home configuration, then ChaCha8 random restarts, with joint limits
//!   at every step and a weak null-space pull toward the seed;
//! - [`fixed_chain`]: [`FixedChain`], a chain whose joint count is a compile-time constant, so
//!   joint values are arrays.
//!
//! Joint values are in **arm order**: the chain's order, or the order given to
//! [`Chain::from_urdf_str_ordered`] (a robot config's joint list), matched by name.

pub mod chain;
pub mod fixed_chain;
pub mod ik;
pub mod joint;

pub use chain::{Chain, KinematicsError};
pub use fixed_chain::FixedChain;
pub use ik::{IkFailure, IkOptions, IkSolution, rotation_error};
pub use joint::{JointKind, UrdfJoint};
