//! # gap_tools — in-process implementations of the shipped tool bundles
//!
//! A tool bundle is a directory `tools/<name>/` of a skill registry with a `SKILL.md`
//! (docs/skills.md). One that declares no `gap.serving` block runs **in process**: its tools
//! are Rust functions linked into gap, found by the bundle's name in [`IN_PROCESS`]. Whenever a
//! registry that gap reads holds a tool bundle of that name, a run registers the tools as
//! `<name>.<function>` (provider `bundle '<name>'`), so a graph can call them without starting
//! a process. A bundle of the same name in a registry read earlier (a user's own `geometry`
//! served over stdio, say) shadows the shipped one, and then its own tools are used instead.
//!
//! Shipped here:
//! - [`geometry`] (`skills/tools/geometry`): `geometry.mask_to_points`,
//!   `geometry.points_to_obb`, `geometry.grasp_candidates`.
//!
//! What this crate is not: a connector (it registers no `robot.*`/`sim.*` tool and reads no
//! ground truth) and not the bundle format (that is `gap_executor::skills`). Out-of-process
//! bundles in any language speak stdio-msgpack instead (`gap_executor::bundle`).
//!
//! ```
//! use gap_core::ToolRegistry;
//!
//! let mut registry = ToolRegistry::new();
//! let geometry = gap_tools::in_process("geometry").expect("linked");
//! (geometry.register)(&mut registry).unwrap();
//! assert!(registry.contains("geometry.points_to_obb"));
//! assert!(gap_tools::in_process("vlm").is_none(), "vlm is served over stdio");
//! ```
#![deny(missing_docs)]

pub mod geometry;

use gap_core::{RegistryError, ToolRegistry};

/// One tool bundle implemented in this crate.
#[derive(Clone, Copy, Debug)]
pub struct InProcessBundle {
    /// The bundle's name: its directory under `tools/` and its tools' namespace.
    pub name: &'static str,
    /// The tools it registers, `<name>.<function>`.
    pub tools: &'static [&'static str],
    /// Registers every tool of the bundle (provider `bundle '<name>'`).
    pub register: fn(&mut ToolRegistry) -> Result<(), RegistryError>,
}

/// Every in-process tool bundle linked into this build.
pub const IN_PROCESS: &[InProcessBundle] = &[InProcessBundle {
    name: geometry::BUNDLE,
    tools: &[geometry::MASK_TO_POINTS, geometry::POINTS_TO_OBB, geometry::GRASP_CANDIDATES],
    register: geometry::register,
}];

/// The in-process implementation of the tool bundle called `name`, if this build links one.
pub fn in_process(name: &str) -> Option<&'static InProcessBundle> {
    IN_PROCESS.iter().find(|b| b.name == name)
}
