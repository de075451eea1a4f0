//! World snapshots (ground truth for checkpoints) and the success check.

use mujoco_rs::prelude::*;

use crate::error::{Result, SimError};
use crate::pose::Pose;
use crate::scene::BASKET;
use crate::sim::{Sim, mat_to_quat};

/// An axis-aligned box in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Aabb {
    /// Minimum corner, metres.
    pub min: [f64; 3],
    /// Maximum corner, metres.
    pub max: [f64; 3],
}

impl Aabb {
    /// Whether a point lies inside, with a margin (positive grows the box).
    pub fn contains(&self, p: [f64; 3], margin: f64) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] - margin && p[i] <= self.max[i] + margin)
    }
}

/// State of one body.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyState {
    /// Body name.
    pub name: String,
    /// MuJoCo body id (matches segmentation values).
    pub id: usize,
    /// World position of the body frame.
    pub position: [f64; 3],
    /// World orientation, wxyz.
    pub quaternion_wxyz: [f64; 4],
    /// World AABB of the body's geoms.
    pub aabb: Aabb,
    /// Linear velocity, m/s (world).
    pub linear_velocity: [f64; 3],
    /// Angular velocity, rad/s (world).
    pub angular_velocity: [f64; 3],
    /// Half extents in the body frame, for graspable objects.
    pub half_extents: Option<[f64; 3]>,
}

impl BodyState {
    /// Speed, m/s.
    pub fn speed(&self) -> f64 {
        let v = self.linear_velocity;
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }
}

/// A named container cavity (world AABB).
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Container name (`basket`).
    pub name: String,
    /// Cavity box.
    pub aabb: Aabb,
}

/// One contact between two bodies.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    /// First body.
    pub body_a: String,
    /// Second body.
    pub body_b: String,
    /// First geom name (or `geom<id>`).
    pub geom_a: String,
    /// Second geom name.
    pub geom_b: String,
    /// Contact point, world.
    pub position: [f64; 3],
    /// Signed distance (negative = penetration), metres.
    pub distance: f64,
}

/// The robot part of a snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    /// Arm joint names.
    pub joint_names: Vec<String>,
    /// Arm joint positions, rad.
    pub joint_positions: Vec<f64>,
    /// `panda_hand` pose, world.
    pub ee_pose: Pose,
    /// TCP pose, world.
    pub tcp_pose: Pose,
    /// 0 closed, 1 open.
    pub gripper_fraction: f64,
    /// Finger joint positions, metres.
    pub gripper_qpos: [f64; 2],
}

/// Everything a checkpoint predicate may look at.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldSnapshot {
    /// Simulated time, s.
    pub time_s: f64,
    /// All named bodies except the world.
    pub bodies: Vec<BodyState>,
    /// Container cavities.
    pub containers: Vec<Region>,
    /// Active contacts.
    pub contacts: Vec<Contact>,
    /// Robot state.
    pub robot: RobotState,
    /// Target object of the task (the first one when the task has several).
    pub target: Option<String>,
    /// Task instruction.
    pub instruction: Option<String>,
}

impl WorldSnapshot {
    /// Body by exact name.
    pub fn body(&self, name: &str) -> Option<&BodyState> {
        self.bodies.iter().find(|b| b.name == name)
    }

    /// Whether any robot link (`panda_*`) touches `name`.
    pub fn is_grasped(&self, name: &str) -> bool {
        self.contacts.iter().any(|c| {
            (c.body_a == name && c.body_b.starts_with("panda_")) || (c.body_b == name && c.body_a.starts_with("panda_"))
        })
    }
}

/// `check_success` answer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SuccessReport {
    /// Every target in the basket cavity and at rest.
    pub task_completed: bool,
    /// 1.0 on success, else 0.0.
    pub reward: f64,
    /// Targets in the basket cavity and at rest.
    pub targets_in_basket: usize,
    /// Targets of the task.
    pub targets: usize,
}

/// Speed below which a body counts as resting, m/s.
pub const SETTLED_SPEED: f64 = 0.08;

impl Sim {
    /// The basket cavity (inside the walls, from the floor top to the wall top).
    pub fn basket_cavity(&self) -> Aabb {
        let p = self.data.xpos()[self.ids.basket_body];
        let b = BASKET;
        Aabb {
            min: [p[0] - b.inner_half_x, p[1] - b.inner_half_y, p[2] + b.floor],
            max: [p[0] + b.inner_half_x, p[1] + b.inner_half_y, p[2] + b.wall_height],
        }
    }

    fn body_aabb(&self, body: usize) -> Aabb {
        let geom_body = self.model.geom_bodyid();
        let aabb = self.model.geom_aabb();
        let xpos = self.data.geom_xpos();
        let xmat = self.data.geom_xmat();
        let mut out = Aabb { min: [f64::INFINITY; 3], max: [f64::NEG_INFINITY; 3] };
        let mut any = false;
        for g in 0..geom_body.len() {
            if geom_body[g] as usize != body {
                continue;
            }
            any = true;
            let m = xmat[g];
            let a = aabb[g];
            for i in 0..3 {
                let c = xpos[g][i] + m[3 * i] * a[0] + m[3 * i + 1] * a[1] + m[3 * i + 2] * a[2];
                let h = m[3 * i].abs() * a[3] + m[3 * i + 1].abs() * a[4] + m[3 * i + 2].abs() * a[5];
                out.min[i] = out.min[i].min(c - h);
                out.max[i] = out.max[i].max(c + h);
            }
        }
        if !any {
            let p = self.data.xpos()[body];
            out = Aabb { min: p, max: p };
        }
        out
    }

    fn geom_name(&self, g: i32) -> String {
        if g < 0 {
            return "none".into();
        }
        self.model.id_to_name(MjtObjBase::mjOBJ_GEOM, g as usize).map_or_else(|| format!("geom{g}"), str::to_string)
    }

    fn body_state(&self, id: usize, name: String) -> BodyState {
        let vel = self.data.object_velocity(MjtObjBase::mjOBJ_BODY, id, false);
        let q = mat_to_quat(&self.data.xmat()[id]);
        let qq = q.quaternion();
        BodyState {
            half_extents: self.ids.objects.iter().find(|o| o.body == id).map(|o| o.half),
            name,
            id,
            position: self.data.xpos()[id],
            quaternion_wxyz: [qq.w, qq.i, qq.j, qq.k],
            aabb: self.body_aabb(id),
            linear_velocity: [vel[3], vel[4], vel[5]],
            angular_velocity: [vel[0], vel[1], vel[2]],
        }
    }

    /// State of one named body.
    pub fn body_state_by_name(&self, name: &str) -> Result<BodyState> {
        let id = self.body_id(name)?;
        Ok(self.body_state(id, name.to_string()))
    }

    /// Active contacts between bodies.
    pub fn contacts(&self) -> Vec<Contact> {
        let geom_body = self.model.geom_bodyid();
        let name = |b: i32| self.body_name(b).unwrap_or_else(|| "world".into());
        self.data
            .contact()
            .iter()
            .filter(|c| c.geom1 >= 0 && c.geom2 >= 0)
            .map(|c| Contact {
                body_a: name(geom_body[c.geom1 as usize]),
                body_b: name(geom_body[c.geom2 as usize]),
                geom_a: self.geom_name(c.geom1),
                geom_b: self.geom_name(c.geom2),
                position: c.pos,
                distance: c.dist,
            })
            .collect()
    }

    /// Ground-truth snapshot of the world.
    pub fn world_snapshot(&self) -> WorldSnapshot {
        let nbody = self.model.ffi().nbody as usize;
        let bodies = (1..nbody).filter_map(|i| self.body_name(i as i32).map(|n| self.body_state(i, n))).collect();
        let js = self.joint_state();
        WorldSnapshot {
            time_s: self.data.time(),
            bodies,
            containers: vec![Region { name: "basket".into(), aabb: self.basket_cavity() }],
            contacts: self.contacts(),
            robot: RobotState {
                joint_names: js.names[..7].to_vec(),
                joint_positions: js.positions[..7].to_vec(),
                ee_pose: self.ee_pose(),
                tcp_pose: self.tcp_pose(),
                gripper_fraction: self.gripper_fraction(),
                gripper_qpos: self.gripper_qpos(),
            },
            target: self.task.as_ref().map(|t| t.target.to_string()),
            instruction: self.task.as_ref().map(|t| t.instruction.clone()),
        }
    }

    /// Whether object `name` is inside the basket cavity (centroid within the walls with
    /// 1 cm slack, bottom above the floor minus 1 cm, centroid below the wall top plus 5 cm)
    /// and resting.
    pub fn is_in_basket(&self, name: &str) -> Result<bool> {
        let o = self.object(name)?;
        let s = self.body_state(o.body, name.to_string());
        let cav = self.basket_cavity();
        let c = s.position;
        let inside_xy = (0..2).all(|i| c[i] >= cav.min[i] - 0.01 && c[i] <= cav.max[i] + 0.01);
        let inside_z = s.aabb.min[2] >= cav.min[2] - 0.01 && c[2] <= cav.max[2] + 0.05;
        Ok(inside_xy && inside_z && s.speed() < SETTLED_SPEED)
    }

    /// Task success: every target rests inside the basket cavity.
    pub fn check_success(&self) -> Result<SuccessReport> {
        let t = self.task.as_ref().ok_or(SimError::NoTask)?;
        let mut inside = 0;
        for name in &t.targets {
            inside += usize::from(self.is_in_basket(name)?);
        }
        let ok = inside == t.targets.len();
        Ok(SuccessReport {
            task_completed: ok,
            reward: if ok { 1.0 } else { 0.0 },
            targets_in_basket: inside,
            targets: t.targets.len(),
        })
    }
}
