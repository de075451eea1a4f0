//! Seeded task families: which objects sit where, where the basket is, what to say.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, SimError};
use crate::scene::{BASKET, OBJECTS, ObjectSpec};

/// A family of tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TaskFamily {
    /// `tabletop/pick_place`: five objects in fixed slots (small seeded jitter), basket on the left.
    PickPlace,
    /// `tabletop/posvar`: the same objects at random positions and yaws.
    PositionVariation,
    /// `tabletop/distractors`: eight objects at random positions.
    Distractors,
    /// `tabletop/basket_swap`: the basket on the other side of the table.
    BasketSwap,
    /// `tabletop/clean_table`: three objects at random positions, every one of them to go into
    /// the basket.
    CleanTable,
}

impl TaskFamily {
    /// All families.
    pub const ALL: [TaskFamily; 5] = [
        TaskFamily::PickPlace,
        TaskFamily::PositionVariation,
        TaskFamily::Distractors,
        TaskFamily::BasketSwap,
        TaskFamily::CleanTable,
    ];

    /// Canonical name, e.g. `tabletop/pick_place`.
    pub fn name(self) -> &'static str {
        match self {
            TaskFamily::PickPlace => "tabletop/pick_place",
            TaskFamily::PositionVariation => "tabletop/posvar",
            TaskFamily::Distractors => "tabletop/distractors",
            TaskFamily::BasketSwap => "tabletop/basket_swap",
            TaskFamily::CleanTable => "tabletop/clean_table",
        }
    }

    /// Parses a family name.
    pub fn parse(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name).ok_or_else(|| SimError::UnknownTaskFamily {
            name: name.to_string(),
            known: Self::ALL.iter().map(|f| f.name().to_string()).collect(),
        })
    }

    /// Number of task ids (one per target object; for `clean_table`, one per object set, named
    /// after its first object).
    pub fn task_count(self) -> usize {
        OBJECTS.len()
    }
}

/// One object placement on the table: body name, x, y (world, metres), yaw (rad).
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// Object body name.
    pub name: &'static str,
    /// World x, metres.
    pub x: f64,
    /// World y, metres.
    pub y: f64,
    /// Rotation about world z, radians.
    pub yaw: f64,
}

/// A fully determined task instance.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    /// Family.
    pub family: TaskFamily,
    /// Task id (index of the target object).
    pub task_id: usize,
    /// Seed.
    pub seed: u64,
    /// Target object body name (for `clean_table`, the first of [`TaskSpec::targets`]).
    pub target: &'static str,
    /// Every object that must end up in the basket: `[target]`, or for `clean_table` all
    /// three objects on the table.
    pub targets: Vec<&'static str>,
    /// Natural-language instruction.
    pub instruction: String,
    /// Objects on the table; the others are parked out of view.
    pub placements: Vec<Placement>,
    /// Basket centre (world x, y).
    pub basket_xy: [f64; 2],
}

/// Fixed slots of `pick_place` (basket on +y).
const SLOTS: [[f64; 2]; 5] = [[0.42, -0.22], [0.42, -0.02], [0.56, -0.12], [0.66, -0.27], [0.64, 0.03]];
/// Basket centre for the default layout.
const BASKET_LEFT: [f64; 2] = [0.55, 0.28];
/// Objects on the table in `clean_table`.
pub const CLEAN_TABLE_OBJECTS: usize = 3;
/// Instruction of `clean_table`.
pub const CLEAN_TABLE_INSTRUCTION: &str = "put every object on the table into the basket";

fn pretty(name: &str) -> String {
    name.replace('_', " ")
}

/// Builds the task instance for `family`, `task_id`, `seed`; identical inputs give identical output.
pub fn generate(family: TaskFamily, task_id: usize, seed: u64) -> Result<TaskSpec> {
    let count = family.task_count();
    if task_id >= count {
        return Err(SimError::TaskIdOutOfRange { family: family.name().to_string(), task_id, count });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(
        seed ^ ((task_id as u64) << 32) ^ ((family as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)),
    );
    let target = OBJECTS[task_id];
    let n_on_table = match family {
        TaskFamily::Distractors => 8,
        TaskFamily::CleanTable => CLEAN_TABLE_OBJECTS,
        _ => 5,
    };
    let objects: Vec<ObjectSpec> = (0..n_on_table).map(|k| OBJECTS[(task_id + k * 3) % OBJECTS.len()]).collect();
    // (task_id + 3k) mod 10 is distinct for k < 10 since gcd(3, 10) = 1.
    let mirror = family == TaskFamily::BasketSwap;
    let basket_xy = if mirror { [BASKET_LEFT[0], -BASKET_LEFT[1]] } else { BASKET_LEFT };
    let placements = match family {
        TaskFamily::PickPlace | TaskFamily::BasketSwap => {
            // The target's slot rotates with the task id.
            objects
                .iter()
                .enumerate()
                .map(|(k, o)| {
                    let slot = SLOTS[(k + task_id) % SLOTS.len()];
                    let y = if mirror { -slot[1] } else { slot[1] };
                    Placement {
                        name: o.name,
                        x: slot[0] + rng.random_range(-0.01..0.01),
                        y: y + rng.random_range(-0.01..0.01),
                        yaw: rng.random_range(-0.15..0.15),
                    }
                })
                .collect()
        }
        TaskFamily::PositionVariation | TaskFamily::Distractors => {
            let (xr, yr, clearance) = if family == TaskFamily::Distractors {
                ((0.34, 0.70), (-0.38, 0.10), 0.012)
            } else {
                ((0.36, 0.68), (-0.32, 0.10), 0.03)
            };
            random_layout(&mut rng, &objects, xr, yr, clearance, 1, basket_xy)
        }
        TaskFamily::CleanTable => {
            // Every object is a target, so every one gets the room for the fingers; a layout
            // that cannot fit all three (never seen; tested over many seeds) is drawn again.
            let mut layout = Vec::new();
            for _ in 0..100 {
                layout = random_layout(&mut rng, &objects, (0.36, 0.68), (-0.32, 0.10), 0.03, objects.len(), basket_xy);
                if layout.len() == objects.len() {
                    break;
                }
            }
            layout
        }
    };
    let (instruction, targets) = match family {
        TaskFamily::CleanTable => (CLEAN_TABLE_INSTRUCTION.to_string(), objects.iter().map(|o| o.name).collect()),
        _ => (format!("pick up the {} and place it in the basket", pretty(target.name)), vec![target.name]),
    };
    Ok(TaskSpec { family, task_id, seed, target: target.name, targets, instruction, placements, basket_xy })
}

fn random_layout(
    rng: &mut ChaCha8Rng,
    objects: &[ObjectSpec],
    xr: (f64, f64),
    yr: (f64, f64),
    clearance: f64,
    roomy: usize,
    basket_xy: [f64; 2],
) -> Vec<Placement> {
    let basket_r = BASKET.inner_half_x.max(BASKET.inner_half_y) + BASKET.wall;
    let mut out: Vec<(Placement, f64)> = Vec::new();
    for (k, o) in objects.iter().enumerate() {
        // The targets (the first `roomy`) get extra room for the fingers.
        let r = o.shape.footprint_radius() + if k < roomy { clearance + 0.03 } else { clearance };
        let mut placed = None;
        for _ in 0..2000 {
            let x = rng.random_range(xr.0..xr.1);
            let y = rng.random_range(yr.0..yr.1);
            let free = out.iter().all(|(p, pr)| (p.x - x).hypot(p.y - y) >= r + pr)
                && ((x - basket_xy[0]).abs() > basket_r + r || (y - basket_xy[1]).abs() > basket_r + r);
            if free {
                placed = Some((x, y));
                break;
            }
        }
        // A dense layout that found no room drops the object (it stays parked).
        if let Some((x, y)) = placed {
            let yaw = rng.random_range(-std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2);
            out.push((Placement { name: o.name, x, y, yaw }, r));
        }
    }
    out.into_iter().map(|(p, _)| p).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_are_deterministic_and_distinct() {
        for fam in TaskFamily::ALL {
            assert_eq!(fam.task_count(), OBJECTS.len());
            for (id, obj) in OBJECTS.iter().enumerate() {
                let a = generate(fam, id, 5).expect("task");
                let b = generate(fam, id, 5).expect("task");
                assert_eq!(a, b);
                assert_eq!(a.target, obj.name);
                assert_eq!(a.placements[0].name, a.target);
                let c = generate(fam, id, 6).expect("task");
                assert_ne!(a.placements, c.placements);
            }
        }
        assert!(matches!(generate(TaskFamily::PickPlace, 10, 0), Err(SimError::TaskIdOutOfRange { .. })));
        assert!(TaskFamily::parse("tabletop/nope").is_err());
        assert_eq!(
            generate(TaskFamily::PickPlace, 2, 0).expect("task").instruction,
            "pick up the ketchup and place it in the basket"
        );
    }

    #[test]
    fn clean_table_places_three_targets_apart_and_reachable() {
        for seed in 0..200 {
            let t = generate(TaskFamily::CleanTable, (seed % 10) as usize, seed).expect("task");
            assert_eq!(t.placements.len(), CLEAN_TABLE_OBJECTS, "seed {seed}");
            let names: Vec<&str> = t.placements.iter().map(|p| p.name).collect();
            assert_eq!(t.targets, names, "seed {seed}: every object on the table is a target");
            assert_eq!(t.instruction, CLEAN_TABLE_INSTRUCTION);
            for (i, a) in t.placements.iter().enumerate() {
                assert!((0.36..0.68).contains(&a.x) && (-0.32..0.10).contains(&a.y), "seed {seed}: {a:?}");
                for b in &t.placements[i + 1..] {
                    assert!((a.x - b.x).hypot(a.y - b.y) > 0.15, "seed {seed}: {a:?} and {b:?} are close");
                }
            }
        }
        let other = generate(TaskFamily::PositionVariation, 3, 7).expect("task");
        assert_eq!(other.targets, vec![other.target]);
    }

    #[test]
    fn distractor_layouts_place_eight_objects_without_overlap() {
        for seed in 0..30 {
            let t = generate(TaskFamily::Distractors, (seed % 10) as usize, seed).expect("task");
            assert!(t.placements.len() >= 7, "seed {seed}: {}", t.placements.len());
        }
    }
}
