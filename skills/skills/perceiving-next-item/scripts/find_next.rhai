// Finds the next object to put away and where in the container it should go, with one camera.
//
// Every name in `targets` is located with `perception.locate_object` (segmented depth pixels
// back-projected into the world, a yaw-aligned box fitted to them); so is the container. An
// object whose box centre lies over the container's cavity is already in it; one whose centre
// is far below the table top fell off; one the camera cannot see is unseen. Of the objects on
// the table, the one with the largest footprint goes first (big items first pack best).
//
// Where it goes: the drop zone is the free spot of the cavity nearest the container corner that
// is closest to the robot, for the item's footprint as it will hang in the gripper (a top-down
// grasp keeps its yaw; the fingers add their thickness across its narrow side), clear of the
// walls and of the boxes of the objects already inside. When no spot is clear, the spot with the
// largest clearance. The zone's box spans the container's floor up to the higher of its rim and
// the tallest object inside, so a planner that carries over `container_obb` clears both.
//
// inputs: targets (list of scene names), container (scene name), camera (optional, default agentview)
// returns: verdict ("found" | "none"), target, target_obb, container_obb (drop zone),
//          whole_container_obb, on_table, in_container, unseen, fallen (lists of names),
//          clearance (m, of the chosen spot; negative when nothing was clear)

fn settings() {
    #{
        camera: "agentview",
        wall: 0.012,         // wall thickness of the container (its box includes the walls)
        finger: 0.016,       // finger thickness beside the held object, across its narrow side
        square_slack: 0.008, // footprints this close to square may be gripped across either side
        wall_gap: 0.006,     // wanted gap between the held object (with fingers) and a wall
        item_gap: 0.01,      // wanted gap between it and an object already inside
        inside_slack: 0.01,  // a centre this far outside the cavity still counts as inside
        grid_step: 0.01,     // spacing of the candidate spots
        fallen_below_z: -0.05 // a box centre this far below the table top fell off the table
    }
}

fn signature() {
    #{
        inputs: #{targets: "list[str]", container: "str", camera: "str"},
        outputs: #{
            verdict: "str",
            target: #{type: "str", required: false},
            target_obb: #{type: "OrientedBoundingBox", required: false},
            container_obb: "OrientedBoundingBox",
            whole_container_obb: "OrientedBoundingBox",
            on_table: "list[str]",
            in_container: "list[str]",
            unseen: "list[str]",
            fallen: "list[str]",
            clearance: #{type: "float", required: false}
        }
    }
}

// Rotation about world z of a quaternion's x axis.
fn yaw_of(q) {
    atan(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

fn yaw_quat(yaw) {
    #{w: cos(yaw / 2.0), x: 0.0, y: 0.0, z: sin(yaw / 2.0)}
}

// The box of `object` seen by `camera`, or () when the camera cannot see it.
fn locate(ctx, object, camera) {
    try {
        return ctx.tool("perception.locate_object", #{object: object, camera: camera}).obb;
    } catch (err) {
        print(`${object}: ${err}`);
    }
    ()
}

// A point in the container's frame: [u, v] along its local x and y.
fn to_local(c, x, y) {
    let yaw = yaw_of(c.orientation);
    let dx = x - c.center.x;
    let dy = y - c.center.y;
    [cos(yaw) * dx + sin(yaw) * dy, -sin(yaw) * dx + cos(yaw) * dy]
}

fn to_world(c, u, v) {
    let yaw = yaw_of(c.orientation);
    [c.center.x + cos(yaw) * u - sin(yaw) * v, c.center.y + sin(yaw) * u + cos(yaw) * v]
}

// A footprint rectangle in the container's frame: centre, half extents, angle.
fn rect(u, v, hx, hy, angle) {
    #{u: u, v: v, hx: hx, hy: hy, a: angle}
}

fn rect_of(c, obb) {
    let p = to_local(c, obb.center.x, obb.center.y);
    rect(p[0], p[1], obb.extent.x, obb.extent.y, yaw_of(obb.orientation) - yaw_of(c.orientation))
}

// Half width of a rectangle projected on the axis at `angle`.
fn reach(r, angle) {
    let d = r.a - angle;
    r.hx * abs(cos(d)) + r.hy * abs(sin(d))
}

// Separating-axis gap between two rectangles: positive when apart (a lower bound of their
// distance), negative when they overlap.
fn gap(a, b) {
    let best = -1000000000.0;
    for angle in [a.a, a.a + PI() / 2.0, b.a, b.a + PI() / 2.0] {
        let d = abs((b.u - a.u) * cos(angle) + (b.v - a.v) * sin(angle));
        let g = d - reach(a, angle) - reach(b, angle);
        if g > best {
            best = g;
        }
    }
    best
}

// How far a rectangle stays inside the cavity (negative: it crosses a wall).
fn wall_gap(r, ix, iy) {
    let gx = ix - abs(r.u) - reach(r, 0.0);
    let gy = iy - abs(r.v) - reach(r, PI() / 2.0);
    min(gx, gy)
}

// The held item's footprint at (u, v): its box plus the fingers across its narrow side.
fn held_rect(c, obb, u, v) {
    let s = settings();
    let hx = obb.extent.x;
    let hy = obb.extent.y + s.finger;
    if obb.extent.x - obb.extent.y < s.square_slack {
        hx += s.finger;
    }
    rect(u, v, hx, hy, yaw_of(obb.orientation) - yaw_of(c.orientation))
}

// The drop spot [u, v, clearance] for `obb` in container `c` with `inside` boxes.
fn drop_spot(c, obb, inside) {
    let s = settings();
    let ix = c.extent.x - s.wall;
    let iy = c.extent.y - s.wall;
    // The cavity corner nearest the robot base (world origin).
    let corner = [0.0, 0.0];
    let nearest = 1000000000.0;
    for su in [-1.0, 1.0] {
        for sv in [-1.0, 1.0] {
            let w = to_world(c, su * ix, sv * iy);
            let d = sqrt(w[0] * w[0] + w[1] * w[1]);
            if d < nearest {
                nearest = d;
                corner = [su * ix, sv * iy];
            }
        }
    }
    let others = [];
    for o in inside {
        others.push(rect_of(c, o));
    }
    let best_clear = [0.0, 0.0, -1000000000.0];
    let best_near = ();
    let n_u = (ix / s.grid_step).floor().to_int();
    let n_v = (iy / s.grid_step).floor().to_int();
    for i in -n_u..=n_u {
        for j in -n_v..=n_v {
            let u = i.to_float() * s.grid_step;
            let v = j.to_float() * s.grid_step;
            let r = held_rect(c, obb, u, v);
            let clear = wall_gap(r, ix, iy) - s.wall_gap;
            for o in others {
                clear = min(clear, gap(r, o) - s.item_gap);
            }
            if clear > best_clear[2] {
                best_clear = [u, v, clear];
            }
            if clear >= 0.0 {
                let du = u - corner[0];
                let dv = v - corner[1];
                let d = sqrt(du * du + dv * dv);
                if type_of(best_near) == "()" || d < best_near[3] {
                    best_near = [u, v, clear, d];
                }
            }
        }
    }
    if type_of(best_near) == "()" { best_clear } else { [best_near[0], best_near[1], best_near[2]] }
}

// The drop zone as a box: at the spot, the held item's footprint, from the container's floor up
// to the higher of its rim and the tallest object inside.
fn zone(c, obb, spot, inside) {
    let floor = c.center.z - c.extent.z;
    let top = c.center.z + c.extent.z;
    for o in inside {
        top = max(top, o.center.z + o.extent.z);
    }
    let w = to_world(c, spot[0], spot[1]);
    #{
        center: #{x: w[0], y: w[1], z: (floor + top) / 2.0},
        extent: #{x: obb.extent.x, y: obb.extent.y, z: (top - floor) / 2.0},
        orientation: obb.orientation
    }
}

fn footprint(obb) {
    obb.extent.x * obb.extent.y
}

fn run(ctx, inputs) {
    let s = settings();
    let camera = if "camera" in inputs { inputs.camera } else { s.camera };
    // No container in view is an error (the skill's on_error exit).
    let c = ctx.tool("perception.locate_object", #{object: inputs.container, camera: camera}).obb;
    let on_table = [];
    let in_container = [];
    let inside = [];
    let unseen = [];
    let fallen = [];
    let next = ();
    for name in inputs.targets {
        let obb = locate(ctx, name, camera);
        if type_of(obb) == "()" {
            unseen.push(name);
            continue;
        }
        let p = to_local(c, obb.center.x, obb.center.y);
        let ix = c.extent.x - s.wall + s.inside_slack;
        let iy = c.extent.y - s.wall + s.inside_slack;
        if abs(p[0]) <= ix && abs(p[1]) <= iy {
            in_container.push(name);
            inside.push(obb);
        } else if obb.center.z < s.fallen_below_z {
            fallen.push(name);
        } else {
            on_table.push(name);
            if type_of(next) == "()" || footprint(obb) > footprint(next.obb) {
                next = #{name: name, obb: obb};
            }
        }
    }
    let report = #{
        verdict: "none",
        container_obb: c,
        whole_container_obb: c,
        on_table: on_table,
        in_container: in_container,
        unseen: unseen,
        fallen: fallen
    };
    if type_of(next) == "()" {
        return report;
    }
    let spot = drop_spot(c, next.obb, inside);
    report["verdict"] = "found";
    report["target"] = next.name;
    report["target_obb"] = next.obb;
    report["container_obb"] = zone(c, next.obb, spot, inside);
    report["clearance"] = spot[2];
    report
}
