//! `gap skills new NAME --kind skill|tool|policy [--dir DIR]`: a new bundle that
//! `gap skills check` accepts as it is, ready to be edited.
//!
//! - **skill**: `SKILL.md` (frontmatter and `gap:` block), `subgraph.json` (a tool node, the
//!   canonical script, a noop exit) and `scripts/main.rhai` with a `signature()`;
//! - **tool**: `SKILL.md` serving `server.py` over stdio-msgpack, `server.py` with one tool, and
//!   `gap_stdio.py` (the wire protocol in the Python standard library);
//! - **policy**: `SKILL.md` with a websocket serving recipe and a `serve_policy.py` stub.

use std::path::{Path, PathBuf};

use gap_executor::skills::BundleKind;
use gap_executor::skills::manifest::{MAX_NAME_LEN, valid_name};

/// The stdio-msgpack helper every scaffolded tool bundle gets (the same file as
/// `skills/tools/vlm/gap_stdio.py`; a test keeps the two identical).
pub const GAP_STDIO_PY: &str = include_str!("../templates/gap_stdio.py");

/// Why a bundle could not be created.
#[derive(Debug)]
pub enum ScaffoldError {
    /// The name breaks the naming rule (exit 2).
    BadName(String),
    /// The directory exists (exit 1).
    Exists(PathBuf),
    /// Writing failed (exit 1).
    Io(PathBuf, std::io::Error),
}

impl std::fmt::Display for ScaffoldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ScaffoldError::BadName(n) => write!(
                f,
                "invalid bundle name '{n}': use lowercase letters, digits and single hyphens (^[a-z0-9]+(-[a-z0-9]+)*$), at most {MAX_NAME_LEN} characters"
            ),
            ScaffoldError::Exists(p) => {
                write!(f, "{} already exists; choose another name or directory (nothing was written)", p.display())
            }
            ScaffoldError::Io(p, e) => write!(f, "{}: {e}", p.display()),
        }
    }
}

/// Where `NAME` goes under `dir`: `dir/<kind folder>/NAME` when `dir` is a registry (has a
/// `skills/`, `tools/` or `policies/` folder), else `dir/NAME`.
pub fn target_dir(dir: &Path, name: &str, kind: BundleKind) -> PathBuf {
    let is_registry = BundleKind::ALL.iter().any(|k| dir.join(k.folder()).is_dir());
    if is_registry { dir.join(kind.folder()).join(name) } else { dir.join(name) }
}

/// Creates the bundle and returns its directory.
pub fn create(name: &str, kind: BundleKind, dir: &Path) -> Result<PathBuf, ScaffoldError> {
    if !valid_name(name) {
        return Err(ScaffoldError::BadName(name.to_string()));
    }
    let target = target_dir(dir, name, kind);
    if target.exists() {
        return Err(ScaffoldError::Exists(target));
    }
    // In a registry a name is unique across the kind folders.
    if let Some(other) = BundleKind::ALL.iter().map(|k| dir.join(k.folder()).join(name)).find(|p| p.exists()) {
        return Err(ScaffoldError::Exists(other));
    }
    let files = match kind {
        BundleKind::Skill => skill_files(name),
        BundleKind::Tool => tool_files(name),
        BundleKind::Policy => policy_files(name),
    };
    // Written to a hidden sibling first, so a failure leaves no half bundle behind.
    let parent = target.parent().unwrap_or(Path::new("."));
    let staging = parent.join(format!(".{name}.new"));
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |e| ScaffoldError::Io(p, e)
    };
    let _ = std::fs::remove_dir_all(&staging);
    for (relative, text) in &files {
        let file = staging.join(relative);
        if let Some(d) = file.parent() {
            std::fs::create_dir_all(d).map_err(io(d))?;
        }
        std::fs::write(&file, text).map_err(io(&file))?;
    }
    std::fs::rename(&staging, &target).map_err(io(&target))?;
    Ok(target)
}

fn skill_files(name: &str) -> Vec<(&'static str, String)> {
    let skill_md = format!(
        r#"---
name: {name}
kind: skill
description: TODO say in one sentence what this skill does. Use when TODO (the situation in which a planner should choose it).
license: Apache-2.0
metadata: {{category: manipulation, tags: []}}
gap:
  allowed_tools: [robot.get_ee_pose]
  required_inputs: {{target: str}}
  produces_outputs: {{result: str}}
  exit_conditions:
    done: The skill finished.
    failed: Any raise (on_error).
  canonical_scripts:
    - main: scripts/main.rhai
  requires: {{}}
  streaming: false
  hard_rules: []
  tips: TODO one practical hint for whoever composes this skill into a graph.
---
# {name}

TODO: the strategy, step by step, and what each exit means. The body is passed verbatim to the
agent that composes graphs from this skill.

- `subgraph.json` is what a `{{"type": "subgraph", "ref": "skill:{name}"}}` node runs: here it
  reads the hand pose, runs `scripts/main.rhai` and exits `done` (any raise exits `failed`).
- `scripts/main.rhai` is the canonical script: its `signature()` is the contract the validator
  checks every node that runs it against (SK3, SK4).
- Check the bundle with `gap skills check <this dir>`, install it with `gap skills install <this dir>`.
"#
    );
    let subgraph = format!(
        r#"{{
  "skill": "{name}",
  "inputs": {{"target": "str"}},
  "outputs": {{"result": {{"$ref": "main.result"}}}},
  "nodes": {{
    "hand": {{"type": "tool", "tool": "robot.get_ee_pose"}},
    "main": {{
      "type": "script",
      "script": "scripts/main.rhai",
      "inputs": {{"target": {{"$ref": "in.target"}}, "hand": {{"$ref": "hand.pose"}}}}
    }},
    "done": {{"type": "noop"}}
  }},
  "edges": [["START", "hand"], ["hand", "main"], ["main", "done"], ["done", "END"]],
  "exit": {{"router_field": null, "success_values": ["done"]}},
  "on_error": "failed"
}}
"#
    );
    let script = format!(
        r#"// {name}: the skill's canonical script (see docs/scripts.md).

fn signature() {{
    #{{inputs: #{{target: "str", hand: "Se3Pose"}}, outputs: #{{result: "str"}}}}
}}

fn run(ctx, inputs) {{
    let z = inputs.hand.position.z;
    #{{result: `${{inputs.target}}: the hand is at z = ${{z}} m`}}
}}
"#
    );
    vec![("SKILL.md", skill_md), ("subgraph.json", subgraph), ("scripts/main.rhai", script)]
}

fn tool_files(name: &str) -> Vec<(&'static str, String)> {
    let skill_md = format!(
        r#"---
name: {name}
kind: tool
description: TODO say in one sentence what these tools compute. Use when TODO (the situation in which a graph should call them).
license: Apache-2.0
metadata: {{category: perception, tags: []}}
gap:
  tools:
    - {name}.hello: Greets someone (replace with the bundle's real tools).
  requires: {{}}
  serving:
    protocol: stdio-msgpack
    command: [python3, -B, server.py]
---
# {name}

TODO: what each tool takes and returns, with units and frames.

`server.py` serves the tools over gap's stdio-msgpack protocol with `gap_stdio.py` (standard
library only). Try it with `gap tools list --no-sim --tools <this dir>`, use it in a run with
`gap run WORKFLOW --tools <this dir>`. Declare environment variables, GPUs or weights the tools
need under `gap.requires` so `gap check` can tell whether they run on a machine.
"#
    );
    let server = format!(
        r#""""{name}: a gap tool bundle served over stdio-msgpack (gap_stdio.py)."""

import gap_stdio
from gap_stdio import ToolFailure


def hello(args):
    who = args.get("name")
    if not isinstance(who, str) or not who:
        raise ToolFailure("parameter 'name' must be a non-empty string")
    return {{"greeting": f"hello {{who}}"}}


TOOLS = [
    {{
        "name": "hello",
        "description": "Greets someone; returns {{greeting}}",
        "input_schema": {{
            "type": "object",
            "properties": {{"name": {{"type": "string"}}}},
            "required": ["name"],
            "additionalProperties": False,
        }},
        "tags": [],
    }},
]


if __name__ == "__main__":
    gap_stdio.serve(TOOLS, {{"hello": hello}})
"#
    );
    vec![("SKILL.md", skill_md), ("server.py", server), ("gap_stdio.py", GAP_STDIO_PY.to_string())]
}

fn policy_files(name: &str) -> Vec<(&'static str, String)> {
    let skill_md = format!(
        r#"---
name: {name}
kind: policy
description: TODO name the checkpoint and the tasks it was trained on. Use when TODO (the tasks and scenes it handles).
license: Apache-2.0
metadata: {{category: policy, tags: [vla]}}
gap:
  tools:
    - {name}.run: Runs the policy in closed loop until a termination condition fires.
  requires: {{}}
  serving:
    protocol: websocket
    command: [python3, serve_policy.py, --port, "{{port}}"]
    requires_gpu: false
---
# {name}

TODO: the checkpoint, its observation keys and action space, and when it succeeds.

The serving recipe starts `serve_policy.py` with a free port for `{{port}}`; the server speaks the
openpi websocket protocol (msgpack frames: metadata first, then one observation → one action
chunk per request). Replace the stub with your checkpoint's server, set `requires_gpu: true`
when it needs one, and `weights_uri` to say where its weights come from.
"#
    );
    let server = format!(
        r#""""{name}: start the policy server here (openpi websocket protocol on --port).

A stub: replace it with the checkpoint's server, e.g. openpi's serve_policy.py with its
WebsocketPolicyServer, listening on 127.0.0.1:<port>.
"""

import argparse
import sys

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--port", type=int, required=True)
args = parser.parse_args()
sys.exit(f"{name}: serve_policy.py is a stub; put the checkpoint's websocket server here (port {{args.port}})")
"#
    );
    vec![("SKILL.md", skill_md), ("serve_policy.py", server)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stdio_helper_matches_the_vlm_bundles_copy() {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../skills/tools/vlm/gap_stdio.py");
        let shipped = std::fs::read_to_string(shipped).unwrap();
        assert!(shipped == GAP_STDIO_PY, "gap_cli/templates/gap_stdio.py and skills/tools/vlm/gap_stdio.py differ");
    }

    #[test]
    fn names_and_existing_directories_are_refused() {
        let t = tempfile::tempdir().unwrap();
        for bad in ["Bad_Name", "-x", "a--b", "", &"a".repeat(65)] {
            assert!(matches!(create(bad, BundleKind::Skill, t.path()), Err(ScaffoldError::BadName(_))), "{bad}");
        }
        let made = create("ok-name", BundleKind::Tool, t.path()).unwrap();
        assert!(made.join("server.py").is_file() && made.join("gap_stdio.py").is_file());
        assert!(matches!(create("ok-name", BundleKind::Skill, t.path()), Err(ScaffoldError::Exists(_))));
        // Into a registry: under its kind folder.
        std::fs::create_dir_all(t.path().join("reg/skills")).unwrap();
        let made = create("in-reg", BundleKind::Policy, &t.path().join("reg")).unwrap();
        assert_eq!(made, t.path().join("reg/policies/in-reg"));
    }
}
