//! The MJCF scene: a Panda-class arm (bodies generated from the shipped URDF, primitive
//! geometry), a parallel gripper, a table, a basket and ten grocery objects, plus two cameras.

use std::fmt::Write as _;

use nalgebra::Vector3;

use crate::kinematics::{ArmKinematics, JointKind};

/// Shape of a grocery object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Box with half extents (x, y, z); x ≥ y, so local y is the narrow, graspable side.
    Box {
        /// Half extents, metres.
        half: [f64; 3],
    },
    /// Upright cylinder.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Half height, metres.
        half_height: f64,
    },
}

impl Shape {
    /// Half extents in the object frame.
    pub fn half_extents(&self) -> [f64; 3] {
        match *self {
            Shape::Box { half } => half,
            Shape::Cylinder { radius, half_height } => [radius, radius, half_height],
        }
    }

    /// Radius of the circle that bounds the footprint.
    pub fn footprint_radius(&self) -> f64 {
        match *self {
            Shape::Box { half } => half[0].hypot(half[1]),
            Shape::Cylinder { radius, .. } => radius,
        }
    }
}

/// A graspable object of the scene.
#[derive(Debug, Clone, Copy)]
pub struct ObjectSpec {
    /// Stable body name.
    pub name: &'static str,
    /// Geometry.
    pub shape: Shape,
    /// Colour.
    pub rgba: [f32; 4],
    /// Mass, kg.
    pub mass_kg: f64,
}

/// The ten grocery objects, in task-id order.
pub const OBJECTS: [ObjectSpec; 10] = [
    ObjectSpec {
        name: "alphabet_soup",
        shape: Shape::Cylinder { radius: 0.033, half_height: 0.05 },
        rgba: [0.85, 0.15, 0.12, 1.0],
        mass_kg: 0.30,
    },
    ObjectSpec {
        name: "cream_cheese",
        shape: Shape::Box { half: [0.045, 0.028, 0.022] },
        rgba: [0.55, 0.75, 0.95, 1.0],
        mass_kg: 0.15,
    },
    ObjectSpec {
        name: "ketchup",
        shape: Shape::Box { half: [0.03, 0.022, 0.06] },
        rgba: [0.75, 0.05, 0.05, 1.0],
        mass_kg: 0.25,
    },
    ObjectSpec {
        name: "milk",
        shape: Shape::Box { half: [0.032, 0.03, 0.06] },
        rgba: [0.95, 0.95, 0.95, 1.0],
        mass_kg: 0.30,
    },
    ObjectSpec {
        name: "butter",
        shape: Shape::Box { half: [0.045, 0.024, 0.018] },
        rgba: [0.98, 0.88, 0.35, 1.0],
        mass_kg: 0.12,
    },
    ObjectSpec {
        name: "orange_juice",
        shape: Shape::Box { half: [0.033, 0.031, 0.065] },
        rgba: [1.0, 0.55, 0.05, 1.0],
        mass_kg: 0.30,
    },
    ObjectSpec {
        name: "bbq_sauce",
        shape: Shape::Cylinder { radius: 0.027, half_height: 0.06 },
        rgba: [0.35, 0.18, 0.08, 1.0],
        mass_kg: 0.25,
    },
    ObjectSpec {
        name: "tomato_sauce",
        shape: Shape::Cylinder { radius: 0.03, half_height: 0.045 },
        rgba: [0.9, 0.3, 0.25, 1.0],
        mass_kg: 0.25,
    },
    ObjectSpec {
        name: "chocolate_pudding",
        shape: Shape::Box { half: [0.035, 0.026, 0.02] },
        rgba: [0.4, 0.22, 0.12, 1.0],
        mass_kg: 0.12,
    },
    ObjectSpec {
        name: "salad_dressing",
        shape: Shape::Cylinder { radius: 0.025, half_height: 0.065 },
        rgba: [0.55, 0.8, 0.3, 1.0],
        mass_kg: 0.22,
    },
];

/// Basket geometry: inner half extents (x, y), wall height, wall and floor thickness.
#[derive(Debug, Clone, Copy)]
pub struct BasketSpec {
    /// Inner half extent along x, metres.
    pub inner_half_x: f64,
    /// Inner half extent along y, metres.
    pub inner_half_y: f64,
    /// Wall height above the table, metres.
    pub wall_height: f64,
    /// Wall thickness, metres.
    pub wall: f64,
    /// Floor thickness, metres.
    pub floor: f64,
}

/// The basket used by every task.
pub const BASKET: BasketSpec =
    BasketSpec { inner_half_x: 0.11, inner_half_y: 0.11, wall_height: 0.08, wall: 0.01, floor: 0.01 };

/// Names of the cameras of the scene.
pub const CAMERAS: [&str; 2] = ["agentview", "robot0_eye_in_hand"];

/// Height of the table top (world z), metres.
pub const TABLE_TOP_Z: f64 = 0.0;

/// Agentview camera placement: eye and look-at point (world).
pub const AGENTVIEW_EYE: [f64; 3] = [1.25, 0.0, 0.78];
/// Agentview look-at point.
pub const AGENTVIEW_TARGET: [f64; 3] = [0.42, 0.03, 0.08];
/// Vertical field of view of the agentview camera, degrees.
pub const AGENTVIEW_FOVY_DEG: f64 = 45.0;
/// Vertical field of view of the wrist camera, degrees.
pub const WRIST_FOVY_DEG: f64 = 75.0;

fn f(v: f64) -> String {
    // Shortest representation that round-trips exactly.
    format!("{v:?}")
}

fn v3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", f(v.x), f(v.y), f(v.z))
}

/// Geometry (MJCF geoms) attached to each link frame of the arm.
fn link_geoms(link: &str) -> &'static str {
    match link {
        "panda_link0" => {
            r#"<geom class="robot" type="cylinder" pos="0 0 0.06" size="0.09 0.06"/>
        <geom class="robot" type="capsule" fromto="-0.04 0 0.14 0 0 0.22" size="0.065"/>"#
        }
        "panda_link1" => r#"<geom class="robot" type="capsule" fromto="0 0 -0.19 0 0 -0.06" size="0.062"/>"#,
        "panda_link2" => {
            r#"<geom class="robot" type="capsule" fromto="0 0 -0.05 0 0 0.05" size="0.06"/>
        <geom class="robot" type="capsule" fromto="0 -0.05 0 0 -0.23 0" size="0.055"/>"#
        }
        "panda_link3" => {
            r#"<geom class="robot" type="capsule" fromto="0 0 -0.13 0 0 -0.03" size="0.058"/>
        <geom class="robot" type="capsule" fromto="0.0825 0 -0.04 0.0825 0 0.04" size="0.052"/>"#
        }
        "panda_link4" => {
            r#"<geom class="robot" type="capsule" fromto="0 0 -0.04 0 0 0.04" size="0.052"/>
        <geom class="robot" type="capsule" fromto="-0.0825 0.07 0 -0.0825 0.2 0" size="0.05"/>"#
        }
        "panda_link5" => {
            r#"<geom class="robot" type="capsule" fromto="0 0 -0.22 0 0 -0.09" size="0.05"/>
        <geom class="robot" type="capsule" fromto="0 0.07 -0.22 0 0.05 -0.12" size="0.035"/>"#
        }
        "panda_link6" => {
            r#"<geom class="robot" type="capsule" fromto="0 0 -0.03 0 0 0.01" size="0.05"/>
        <geom class="robot" type="capsule" fromto="0.02 0 0 0.088 0 0" size="0.045"/>"#
        }
        "panda_link7" => r#"<geom class="robot" type="cylinder" fromto="0 0 0.0 0 0 0.075" size="0.045"/>"#,
        "panda_hand" => {
            r#"<geom class="robot" type="box" pos="0 0 0.028" size="0.025 0.095 0.028" rgba="0.85 0.85 0.88 1"/>
        <geom class="robot" type="cylinder" pos="0 0 -0.005" size="0.04 0.008"/>"#
        }
        "panda_leftfinger" => {
            r#"<geom class="robot" type="box" pos="0 0.009 0.01" size="0.009 0.009 0.012" rgba="0.2 0.2 0.22 1"/>
        <geom class="pad" name="left_pad" type="box" pos="0 0.006 0.045" size="0.009 0.006 0.024"/>"#
        }
        "panda_rightfinger" => {
            r#"<geom class="robot" type="box" pos="0 -0.009 0.01" size="0.009 0.009 0.012" rgba="0.2 0.2 0.22 1"/>
        <geom class="pad" name="right_pad" type="box" pos="0 -0.006 0.045" size="0.009 0.006 0.024"/>"#
        }
        _ => "",
    }
}

/// Servo gains per arm joint: (kp, kv, force limit).
const ARM_GAINS: [(f64, f64, f64); 7] = [
    (4500.0, 450.0, 87.0),
    (4500.0, 450.0, 87.0),
    (3500.0, 350.0, 87.0),
    (3500.0, 350.0, 87.0),
    (2000.0, 200.0, 12.0),
    (2000.0, 200.0, 12.0),
    (2000.0, 200.0, 12.0),
];

/// Gripper servo gain on the finger tendon (N/m) and its force limit (N).
pub const GRIPPER_KP: f64 = 2000.0;
/// Gripper force limit on the tendon, N (the per-finger force is half of it).
pub const GRIPPER_FORCE_LIMIT: f64 = 80.0;

/// Camera orientation for MJCF `xyaxes` looking from `eye` to `target` with world z up.
pub fn look_at_xyaxes(eye: [f64; 3], target: [f64; 3]) -> String {
    let e = Vector3::from(eye);
    let t = Vector3::from(target);
    let fwd = (t - e).normalize();
    let right = fwd.cross(&Vector3::z()).normalize();
    let up = right.cross(&fwd);
    format!("{} {}", v3(&right), v3(&up))
}

fn arm_bodies(kin: &ArmKinematics, link: &str, depth: usize, out: &mut String) {
    let pad = "  ".repeat(depth);
    for j in kin.joints().iter().filter(|j| j.parent == link) {
        if j.child == "panda_hand_tcp" {
            continue;
        }
        let pos = j.origin.translation.vector;
        let q = j.origin.rotation.quaternion();
        let _ = writeln!(
            out,
            "{pad}<body name=\"{}\" pos=\"{}\" quat=\"{} {} {} {}\" gravcomp=\"1\">",
            j.child,
            v3(&pos),
            f(q.w),
            f(q.i),
            f(q.j),
            f(q.k)
        );
        match j.kind {
            JointKind::Revolute => {
                let _ = writeln!(
                    out,
                    "{pad}  <joint name=\"{}\" type=\"hinge\" axis=\"{}\" range=\"{} {}\" class=\"arm\"/>",
                    j.name,
                    v3(&j.axis),
                    f(j.lower),
                    f(j.upper)
                );
            }
            JointKind::Prismatic => {
                let _ = writeln!(
                    out,
                    "{pad}  <joint name=\"{}\" type=\"slide\" axis=\"{}\" range=\"{} {}\" class=\"finger\"/>",
                    j.name,
                    v3(&j.axis),
                    f(j.lower),
                    f(j.upper)
                );
            }
            JointKind::Fixed => {}
        }
        let geoms = link_geoms(&j.child);
        if !geoms.is_empty() {
            let _ = writeln!(out, "{pad}  {geoms}");
        }
        if j.child == "panda_hand" {
            let tcp = kin.hand_to_tcp.translation.vector;
            let _ = writeln!(out, "{pad}  <site name=\"hand_site\" pos=\"0 0 0\" size=\"0.01\" group=\"4\"/>");
            let _ = writeln!(out, "{pad}  <site name=\"tcp_site\" pos=\"{}\" size=\"0.01\" group=\"4\"/>", v3(&tcp));
            let _ = writeln!(
                out,
                "{pad}  <camera name=\"robot0_eye_in_hand\" pos=\"0.05 0 0.0\" xyaxes=\"0 -1 0 -1 0 0\" fovy=\"{}\"/>",
                f(WRIST_FOVY_DEG)
            );
        }
        arm_bodies(kin, &j.child, depth + 1, out);
        let _ = writeln!(out, "{pad}</body>");
    }
}

/// Renders the full MJCF document. `offscreen` is the offscreen buffer size (≥ render size).
pub fn mjcf(kin: &ArmKinematics, offscreen: (usize, usize)) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<mujoco model="gap_tabletop">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <size memory="20M"/>
  <visual>
    <quality shadowsize="1024" offsamples="0"/>
    <global offwidth="{ow}" offheight="{oh}"/>
    <map znear="0.01" zfar="50"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <default>
    <default class="robot">
      <geom contype="2" conaffinity="1" rgba="0.92 0.92 0.94 1" density="600" friction="1 0.01 0.001"/>
    </default>
    <default class="pad">
      <geom contype="2" conaffinity="1" condim="4" friction="1.5 0.02 0.002" solref="0.005 1" solimp="0.95 0.99 0.001" rgba="0.15 0.15 0.15 1" density="1000" priority="1"/>
    </default>
    <default class="arm">
      <joint armature="0.1" damping="1" limited="true"/>
    </default>
    <default class="finger">
      <joint armature="0.01" damping="20" limited="true"/>
    </default>
    <default class="object">
      <geom contype="1" conaffinity="1" condim="4" friction="1 0.01 0.001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
    </default>
    <default class="static">
      <geom contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001"/>
    </default>
  </default>
  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.3 0.32 0.35" rgb2="0.22 0.24 0.27" width="256" height="256"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light name="key" pos="0.6 -0.4 2.0" dir="-0.2 0.2 -1" directional="true" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <geom name="floor" class="static" type="plane" pos="0 0 -0.75" size="5 5 0.1" material="floor_mat"/>
    <geom name="table" class="static" type="box" pos="0.35 0 -0.375" size="0.75 0.8 0.375" rgba="0.62 0.5 0.38 1"/>
    <camera name="agentview" pos="{eye}" xyaxes="{xy}" fovy="{fovy}"/>
    <body name="panda_link0" pos="0 0 {base_z}">
      {link0}
"#,
        ow = offscreen.0,
        oh = offscreen.1,
        eye = format_args!("{} {} {}", AGENTVIEW_EYE[0], AGENTVIEW_EYE[1], AGENTVIEW_EYE[2]),
        xy = look_at_xyaxes(AGENTVIEW_EYE, AGENTVIEW_TARGET),
        fovy = f(AGENTVIEW_FOVY_DEG),
        base_z = f(TABLE_TOP_Z),
        link0 = link_geoms("panda_link0"),
    );
    arm_bodies(kin, "panda_link0", 3, &mut s);
    s.push_str("    </body>\n");

    // Basket: a mocap body, so tasks can move it between resets.
    let b = BASKET;
    let wx = b.inner_half_x + b.wall / 2.0;
    let wy = b.inner_half_y + b.wall / 2.0;
    let hz = b.wall_height / 2.0;
    let _ = write!(
        s,
        r#"    <body name="basket" mocap="true" pos="0.55 0.28 {z0}">
      <geom name="basket_floor" class="static" type="box" pos="0 0 {fz}" size="{ox} {oy} {fh}" rgba="0.45 0.3 0.15 1"/>
      <geom name="basket_wall_px" class="static" type="box" pos="{wx} 0 {hz}" size="{hw} {oy} {hz}" rgba="0.55 0.38 0.2 1"/>
      <geom name="basket_wall_nx" class="static" type="box" pos="-{wx} 0 {hz}" size="{hw} {oy} {hz}" rgba="0.55 0.38 0.2 1"/>
      <geom name="basket_wall_py" class="static" type="box" pos="0 {wy} {hz}" size="{ix} {hw} {hz}" rgba="0.55 0.38 0.2 1"/>
      <geom name="basket_wall_ny" class="static" type="box" pos="0 -{wy} {hz}" size="{ix} {hw} {hz}" rgba="0.55 0.38 0.2 1"/>
    </body>
"#,
        z0 = f(TABLE_TOP_Z),
        fz = f(b.floor / 2.0),
        fh = f(b.floor / 2.0),
        ox = f(b.inner_half_x + b.wall),
        oy = f(b.inner_half_y + b.wall),
        ix = f(b.inner_half_x),
        wx = f(wx),
        wy = f(wy),
        hz = f(hz),
        hw = f(b.wall / 2.0),
    );

    for (i, o) in OBJECTS.iter().enumerate() {
        let [r, g, bl, a] = o.rgba;
        let geom = match o.shape {
            Shape::Box { half } => {
                format!("type=\"box\" size=\"{} {} {}\"", f(half[0]), f(half[1]), f(half[2]))
            }
            Shape::Cylinder { radius, half_height } => {
                format!("type=\"cylinder\" size=\"{} {}\"", f(radius), f(half_height))
            }
        };
        let _ = writeln!(
            s,
            "    <body name=\"{n}\" pos=\"{x} 2.0 -0.6\">\n      <freejoint name=\"{n}_joint\"/>\n      <geom name=\"{n}_geom\" class=\"object\" {geom} mass=\"{m}\" rgba=\"{r} {g} {bl} {a}\"/>\n    </body>",
            n = o.name,
            x = f(2.0 + 0.2 * i as f64),
            m = f(o.mass_kg),
        );
    }
    s.push_str("  </worldbody>\n");

    // Fingers move together: tendon + equality, one position actuator.
    s.push_str(
        r#"  <tendon>
    <fixed name="finger_split">
      <joint joint="panda_finger_joint1" coef="0.5"/>
      <joint joint="panda_finger_joint2" coef="0.5"/>
    </fixed>
  </tendon>
  <equality>
    <joint joint1="panda_finger_joint1" joint2="panda_finger_joint2" solimp="0.95 0.99 0.001" solref="0.005 1"/>
  </equality>
  <contact>
    <exclude body1="panda_link0" body2="panda_link1"/>
  </contact>
  <actuator>
"#,
    );
    for (k, (kp, kv, fr)) in ARM_GAINS.iter().enumerate() {
        let _ = writeln!(
            s,
            "    <position name=\"actuator{n}\" joint=\"panda_joint{n}\" kp=\"{kp}\" kv=\"{kv}\" forcerange=\"-{fr} {fr}\"/>",
            n = k + 1
        );
    }
    let _ = writeln!(
        s,
        "    <position name=\"gripper\" tendon=\"finger_split\" kp=\"{}\" kv=\"40\" ctrlrange=\"0 0.04\" forcerange=\"-{} {}\"/>",
        f(GRIPPER_KP),
        f(GRIPPER_FORCE_LIMIT),
        f(GRIPPER_FORCE_LIMIT)
    );
    s.push_str("  </actuator>\n</mujoco>\n");
    s
}
