//! The checkpoint view of the simulator: a [`WorldSnapshot`] turned into gap_core's
//! [`World`] vocabulary.
//!
//! Bodies are the task's objects on the table plus the basket (with its cavity); robot links are
//! not bodies but appear in contact pairs under their `panda_*` names (`panda_leftfinger`), and
//! contacts with the static scene name the geom (`table`, `floor`). Objects parked off the table
//! by the task are not part of the scene.

use gap_core::world::{Aabb as CoreAabb, Body, Robot, World};

use crate::sim::Sim;
use crate::world::{Aabb, BodyState, Contact, WorldSnapshot};

/// The container of every task.
pub const BASKET: &str = "basket";

/// Names of the bodies of the current task's scene: the objects placed on the table, then the
/// basket. Empty before the first reset.
pub fn scene_body_names(sim: &Sim) -> Vec<String> {
    let Some(task) = sim.task() else {
        return Vec::new();
    };
    task.placements.iter().map(|p| p.name.to_string()).chain(std::iter::once(BASKET.to_string())).collect()
}

/// The checkpoint world now, with `initial_positions` recorded at the episode start.
pub fn core_world(sim: &Sim, initial_positions: &[(String, [f64; 3])]) -> World {
    let snap = sim.world_snapshot();
    let names = scene_body_names(sim);
    let bodies = names.iter().filter_map(|n| snap.body(n)).map(|b| core_body(b, &snap)).collect();
    World {
        bodies,
        regions: Vec::new(),
        robot: core_robot(&snap),
        contacts: contact_pairs(&snap.contacts),
        initial_positions: initial_positions.to_vec(),
        history: Vec::new(),
    }
}

fn core_aabb(a: &Aabb) -> CoreAabb {
    CoreAabb { min: a.min, max: a.max }
}

fn core_body(b: &BodyState, snap: &WorldSnapshot) -> Body {
    let cavity = snap.containers.iter().find(|c| c.name == b.name).map(|c| core_aabb(&c.aabb));
    Body {
        name: b.name.clone(),
        position: b.position,
        quaternion_wxyz: b.quaternion_wxyz,
        aabb: core_aabb(&b.aabb),
        linear_velocity: b.linear_velocity,
        cavity,
    }
}

fn core_robot(snap: &WorldSnapshot) -> Robot {
    let r = &snap.robot;
    Robot {
        joint_pos: r.joint_positions.clone(),
        ee_position: r.ee_pose.position,
        ee_quaternion_wxyz: r.ee_pose.rotation_wxyz,
        gripper_open_fraction: r.gripper_fraction,
    }
}

/// The static scene is MuJoCo's `world` body; name its side of a contact by the geom.
fn contact_side(body: &str, geom: &str) -> String {
    if body == "world" { geom.to_string() } else { body.to_string() }
}

/// Distinct body-name pairs in contact, in first-seen order.
fn contact_pairs(contacts: &[Contact]) -> Vec<(String, String)> {
    let mut pairs: Vec<(String, String)> = Vec::new();
    for c in contacts {
        let pair = (contact_side(&c.body_a, &c.geom_a), contact_side(&c.body_b, &c.geom_b));
        let seen = pairs.iter().any(|(a, b)| (a, b) == (&pair.0, &pair.1) || (a, b) == (&pair.1, &pair.0));
        if !seen {
            pairs.push(pair);
        }
    }
    pairs
}
