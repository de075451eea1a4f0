//! The workflow format, version 3: the typed model and its loader.
//!
//! A workflow is a directory holding `workflow.json` (or `workflow.yaml`/`.yml`), `scripts/` and
//! optional `checkpoints/`. [`load_path`] reads a file or a directory, fills `{{placeholders}}`
//! (see [`crate::template`]), and builds a [`Workflow`]. The loader is strict: unknown keys,
//! wrong shapes, reserved names and legacy v2 constructs are all reported — every one of them,
//! each as an [`Issue`] with a rule code and the path of the offending field.

use std::path::{Path, PathBuf};

use gap_core::Value;
use indexmap::IndexMap;
use serde_json::Value as J;

use crate::issue::{Issue, Issues};
use crate::template;

/// Names that no node may take.
pub const RESERVED_NODE_NAMES: [&str; 3] = ["START", "END", "in"];

/// A loaded workflow.
#[derive(Clone, Debug)]
pub struct Workflow {
    pub meta: serde_json::Map<String, J>,
    /// The top-level graph: `subgraph` and `end` nodes (other types are accepted too).
    pub top: Scope,
    pub subgraphs: IndexMap<String, SubgraphDef>,
    /// The directory scripts and checkpoints resolve against.
    pub dir: PathBuf,
    /// The workflow as JSON after placeholder substitution (copied into traces).
    pub source: J,
}

impl Workflow {
    /// The directory scripts of `subgraph` (or of the top level, `None`) resolve against.
    pub fn scope_dir(&self, subgraph: Option<&str>) -> &Path {
        subgraph.and_then(|s| self.subgraphs.get(s)).and_then(|sg| sg.dir.as_deref()).unwrap_or(&self.dir)
    }

    /// The `checkpoints/` directory for `subgraph`'s sidecar.
    pub fn checkpoints_dir(&self, subgraph: &str) -> PathBuf {
        self.scope_dir(Some(subgraph)).join("checkpoints")
    }
}

/// Nodes and edges of one scope (the top level or one subgraph).
#[derive(Clone, Debug, Default)]
pub struct Scope {
    pub nodes: IndexMap<String, NodeDef>,
    pub edges: Vec<(String, String)>,
    pub conditional_edges: IndexMap<String, ConditionalEdge>,
}

/// `conditional_edges[src]`.
#[derive(Clone, Debug)]
pub struct ConditionalEdge {
    /// `None` for routers; `"exit"` for subgraph nodes; an output field otherwise.
    pub router_field: Option<String>,
    pub mapping: IndexMap<String, String>,
}

#[derive(Clone, Debug)]
pub struct SubgraphDef {
    pub skill: String,
    /// Declared inputs: name → type name.
    pub inputs: IndexMap<String, String>,
    /// Bound outputs: name → ref into the subgraph's scope.
    pub outputs: IndexMap<String, RefPath>,
    pub scope: Scope,
    pub exit: Exit,
    pub on_error: Option<String>,
    pub stage: Option<String>,
    /// Where this subgraph's scripts and `checkpoints/` resolve: `None` for the workflow
    /// directory, a skill bundle's directory for a subgraph inlined from `skill:<name>`.
    pub dir: Option<PathBuf>,
}

#[derive(Clone, Debug)]
pub struct Exit {
    pub router_field: Option<String>,
    pub success_values: Vec<String>,
}

#[derive(Clone, Debug)]
pub struct NodeDef {
    pub kind: NodeKind,
    pub inputs: IndexMap<String, Input>,
    pub streaming: bool,
    /// Per-node wall-time limit (`timeout_s`, a gap extension of the v3 node keys).
    pub timeout_s: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EndStatus {
    Success,
    Failure,
}

impl EndStatus {
    pub fn as_str(&self) -> &'static str {
        match self {
            EndStatus::Success => "success",
            EndStatus::Failure => "failure",
        }
    }
}

/// A literal tool call run by an `end` node.
#[derive(Clone, Debug)]
pub struct ToolCall {
    pub tool: String,
    pub inputs: gap_core::ValueMap,
}

#[derive(Clone, Debug)]
pub enum NodeKind {
    Tool { tool: String },
    Script { script: String },
    Router { script: String },
    Subgraph { subgraph: String },
    Noop,
    End { status: EndStatus, recovery: Vec<ToolCall> },
}

impl NodeKind {
    pub fn type_name(&self) -> &'static str {
        match self {
            NodeKind::Tool { .. } => "tool",
            NodeKind::Script { .. } => "script",
            NodeKind::Router { .. } => "router",
            NodeKind::Subgraph { .. } => "subgraph",
            NodeKind::Noop => "noop",
            NodeKind::End { .. } => "end",
        }
    }

    pub fn is_end(&self) -> bool {
        matches!(self, NodeKind::End { .. })
    }
}

/// A node input: a literal, a `$ref`, or a list resolved element-wise.
#[derive(Clone, Debug)]
pub enum Input {
    Literal(Value),
    Ref(RefPath),
    List(Vec<Input>),
}

impl Input {
    /// Every ref inside this input.
    pub fn refs(&self) -> Vec<&RefPath> {
        match self {
            Input::Literal(_) => vec![],
            Input::Ref(r) => vec![r],
            Input::List(items) => items.iter().flat_map(Input::refs).collect(),
        }
    }

    pub fn literal(&self) -> Option<&Value> {
        match self {
            Input::Literal(v) => Some(v),
            _ => None,
        }
    }
}

/// One segment after the head of a `$ref` path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Segment {
    Index(i64),
    Key(String),
}

/// `{"$ref": "head.seg.seg"}`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RefPath {
    pub head: String,
    pub segments: Vec<Segment>,
    pub raw: String,
}

impl RefPath {
    pub fn parse(raw: &str) -> RefPath {
        let mut parts = raw.split('.');
        let head = parts.next().unwrap_or_default().to_string();
        let segments = parts
            .map(|p| {
                let digits = p.strip_prefix('-').unwrap_or(p);
                match (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()), p.parse::<i64>()) {
                    (true, Ok(i)) => Segment::Index(i),
                    _ => Segment::Key(p.to_string()),
                }
            })
            .collect();
        RefPath { head, segments, raw: raw.to_string() }
    }

    /// The first segment as a key (`in.<name>` → `name`).
    pub fn first_key(&self) -> Option<&str> {
        match self.segments.first() {
            Some(Segment::Key(k)) => Some(k),
            _ => None,
        }
    }
}

/// Reads a `{"$ref": "..."}` object: exactly one key, a string value. Anything else is a literal.
pub fn as_ref_object(j: &J) -> Option<&str> {
    match j {
        J::Object(o) if o.len() == 1 => o.get("$ref").and_then(J::as_str),
        _ => None,
    }
}

/// Where a workflow file lives: a directory gets `workflow.json` (or `.yaml`/`.yml`) appended.
pub fn resolve_workflow_file(path: &Path) -> Result<PathBuf, Issue> {
    if path.is_dir() {
        for name in ["workflow.json", "workflow.yaml", "workflow.yml"] {
            let candidate = path.join(name);
            if candidate.is_file() {
                return Ok(candidate);
            }
        }
        return Err(Issue::error(
            "L1",
            "",
            format!("{} holds no workflow.json, workflow.yaml or workflow.yml", path.display()),
        ));
    }
    if path.is_file() {
        Ok(path.to_path_buf())
    } else {
        Err(Issue::error("L1", "", format!("{} does not exist", path.display())))
    }
}

/// Loads a workflow file or directory, substituting `placeholders` (`--set key=value`).
pub fn load_path(path: &Path, placeholders: &IndexMap<String, String>) -> Result<Workflow, Issues> {
    let file = resolve_workflow_file(path).map_err(Issues::one)?;
    let text = std::fs::read_to_string(&file)
        .map_err(|e| Issues::one(Issue::error("L1", "", format!("cannot read {}: {e}", file.display()))))?;
    let is_yaml = matches!(file.extension().and_then(|e| e.to_str()), Some("yaml" | "yml"));
    let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
    load_text(&text, is_yaml, dir, placeholders)
}

/// Loads a workflow from text (JSON, or YAML when `is_yaml`).
pub fn load_text(
    text: &str,
    is_yaml: bool,
    dir: PathBuf,
    placeholders: &IndexMap<String, String>,
) -> Result<Workflow, Issues> {
    let parsed: Result<J, String> = if is_yaml {
        serde_yaml_ng::from_str(text).map_err(|e| e.to_string())
    } else {
        serde_json::from_str(text).map_err(|e| e.to_string())
    };
    let mut json = parsed.map_err(|e| {
        Issues::one(Issue::error("L1", "", format!("not valid {}: {e}", if is_yaml { "YAML" } else { "JSON" })))
    })?;
    let missing = template::substitute(&mut json, placeholders);
    if !missing.is_empty() {
        return Err(Issues(
            missing
                .into_iter()
                .map(|(path, name)| {
                    Issue::error(
                        "L9",
                        path,
                        format!("placeholder '{{{{{name}}}}}' has no value; pass --set {name}=VALUE"),
                    )
                })
                .collect(),
        ));
    }
    load_value(json, dir)
}

/// Builds a [`Workflow`] from parsed JSON, collecting every loader issue.
pub fn load_value(json: J, dir: PathBuf) -> Result<Workflow, Issues> {
    let mut loader = Loader { issues: Vec::new() };
    let workflow = loader.workflow(&json, dir);
    if loader.issues.is_empty() {
        workflow.ok_or_else(|| Issues::one(Issue::error("L1", "", "workflow could not be loaded")))
    } else {
        Err(Issues(loader.issues))
    }
}

/// Loads one subgraph definition (the value of a `subgraphs.<name>` entry) from a JSON or
/// YAML file, as a skill bundle ships it. Issue paths start with `path_prefix`.
pub fn load_subgraph_file(file: &Path, path_prefix: &str) -> Result<SubgraphDef, Issues> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| Issues::one(Issue::error("L1", path_prefix, format!("cannot read {}: {e}", file.display()))))?;
    let is_yaml = matches!(file.extension().and_then(|e| e.to_str()), Some("yaml" | "yml"));
    let parsed: Result<J, String> = if is_yaml {
        serde_yaml_ng::from_str(&text).map_err(|e| e.to_string())
    } else {
        serde_json::from_str(&text).map_err(|e| e.to_string())
    };
    let json = parsed
        .map_err(|e| Issues::one(Issue::error("L1", path_prefix, format!("{} does not parse: {e}", file.display()))))?;
    let mut loader = Loader { issues: Vec::new() };
    let sg = loader.subgraph(&json, path_prefix);
    match sg {
        Some(sg) if loader.issues.is_empty() => Ok(sg),
        _ if loader.issues.is_empty() => {
            Err(Issues::one(Issue::error("L1", path_prefix, "subgraph could not be loaded")))
        }
        _ => Err(Issues(loader.issues)),
    }
}

struct Loader {
    issues: Vec<Issue>,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() { key.to_string() } else { format!("{path}.{key}") }
}

fn kind_of(j: &J) -> &'static str {
    match j {
        J::Null => "null",
        J::Bool(_) => "a boolean",
        J::Number(_) => "a number",
        J::String(_) => "a string",
        J::Array(_) => "a list",
        J::Object(_) => "an object",
    }
}

const ROOT_KEYS: [&str; 6] = ["version", "meta", "nodes", "edges", "conditional_edges", "subgraphs"];
const SUBGRAPH_KEYS: [&str; 10] =
    ["skill", "agent", "inputs", "outputs", "nodes", "edges", "conditional_edges", "exit", "on_error", "stage"];
const NODE_KEYS: [&str; 9] =
    ["type", "inputs", "streaming", "script", "tool", "ref", "status", "recovery", "timeout_s"];
const RECOVERY_KEYS: [&str; 2] = ["tool", "inputs"];
const CONDITIONAL_KEYS: [&str; 2] = ["router_field", "mapping"];
const EXIT_KEYS: [&str; 2] = ["router_field", "success_values"];

impl Loader {
    fn err(&mut self, code: &'static str, path: impl Into<String>, message: impl Into<String>) {
        self.issues.push(Issue::error(code, path, message));
    }

    fn object<'a>(&mut self, j: &'a J, path: &str, allowed: &[&str]) -> Option<&'a serde_json::Map<String, J>> {
        let Some(obj) = j.as_object() else {
            self.err("L4", path, format!("expected an object, found {}", kind_of(j)));
            return None;
        };
        for key in obj.keys().filter(|k| !allowed.contains(&k.as_str())) {
            let hint = gap_core::tool::closest(key, allowed.iter().copied())
                .map(|s| format!(" (did you mean '{s}'?)"))
                .unwrap_or_default();
            self.err("L2", join(path, key), format!("unknown key '{key}'{hint}; allowed: {}", allowed.join(", ")));
        }
        Some(obj)
    }

    fn string(&mut self, j: &J, path: &str) -> Option<String> {
        match j.as_str() {
            Some(s) => Some(s.to_string()),
            None => {
                self.err("L4", path, format!("expected a string, found {}", kind_of(j)));
                None
            }
        }
    }

    fn workflow(&mut self, j: &J, dir: PathBuf) -> Option<Workflow> {
        let root = self.object(j, "", &ROOT_KEYS)?;
        match root.get("version") {
            None => self.err("W1", "version", "missing 'version'; this loader reads version 3"),
            Some(v) if v.as_i64() == Some(3) => {}
            Some(J::Number(n)) if n.as_i64() == Some(2) => {
                self.err("W1", "version", "version 2 workflows are no longer read; migrate to version 3 (nodes call tools by flat name, subgraphs declare an `exit`)")
            }
            Some(v) => self.err("W1", "version", format!("version must be 3, found {v}")),
        }
        let meta = match root.get("meta") {
            None => serde_json::Map::new(),
            Some(J::Object(m)) => m.clone(),
            Some(other) => {
                self.err("L4", "meta", format!("expected an object, found {}", kind_of(other)));
                serde_json::Map::new()
            }
        };
        let top = self.scope(root, "", false);
        let mut subgraphs = IndexMap::new();
        if let Some(sgs) = root.get("subgraphs") {
            if let Some(obj) = sgs.as_object() {
                for (name, def) in obj {
                    let path = join("subgraphs", name);
                    if let Some(sg) = self.subgraph(def, &path) {
                        subgraphs.insert(name.clone(), sg);
                    }
                }
            } else {
                self.err("L4", "subgraphs", format!("expected an object, found {}", kind_of(sgs)));
            }
        }
        Some(Workflow { meta, top: top?, subgraphs, dir, source: j.clone() })
    }

    fn subgraph(&mut self, j: &J, path: &str) -> Option<SubgraphDef> {
        let obj = self.object(j, path, &SUBGRAPH_KEYS)?;
        let skill = match obj.get("skill").or_else(|| obj.get("agent")) {
            None => String::new(),
            Some(s) => self.string(s, &join(path, "skill")).unwrap_or_default(),
        };
        let mut inputs = IndexMap::new();
        if let Some(ins) = obj.get("inputs") {
            let p = join(path, "inputs");
            match ins.as_object() {
                Some(ins) => {
                    for (name, ty) in ins {
                        if let Some(t) = self.string(ty, &join(&p, name)) {
                            inputs.insert(name.clone(), t);
                        }
                    }
                }
                None => self.err("L4", p, format!("expected an object of name → type, found {}", kind_of(ins))),
            }
        }
        let mut outputs = IndexMap::new();
        if let Some(outs) = obj.get("outputs") {
            let p = join(path, "outputs");
            match outs.as_object() {
                Some(outs) => {
                    for (name, r) in outs {
                        match as_ref_object(r) {
                            Some(raw) => {
                                outputs.insert(name.clone(), RefPath::parse(raw));
                            }
                            None => self.err(
                                "L4",
                                join(&p, name),
                                "an output binding must be a {\"$ref\": \"node.field\"} object",
                            ),
                        }
                    }
                }
                None => self.err("L4", p, format!("expected an object, found {}", kind_of(outs))),
            }
        }
        let scope = self.scope(obj, path, true);
        let exit = match obj.get("exit") {
            None => {
                self.err(
                    "L3",
                    join(path, "exit"),
                    "a subgraph needs an 'exit' block: {\"router_field\": null, \"success_values\": [...]}",
                );
                None
            }
            Some(e) => self.exit(e, &join(path, "exit")),
        };
        let on_error = obj.get("on_error").and_then(|v| self.string(v, &join(path, "on_error")));
        let stage = obj.get("stage").and_then(|v| self.string(v, &join(path, "stage")));
        Some(SubgraphDef { skill, inputs, outputs, scope: scope?, exit: exit?, on_error, stage, dir: None })
    }

    fn exit(&mut self, j: &J, path: &str) -> Option<Exit> {
        if let Some(obj) = j.as_object()
            && obj.contains_key("values")
        {
            self.err("L5", join(path, "values"), "'exit.values' is the v2 form; rename it to 'exit.success_values'");
            return None;
        }
        let obj = self.object(j, path, &EXIT_KEYS)?;
        let router_field = self.router_field(obj, path);
        let mut success_values = Vec::new();
        match obj.get("success_values") {
            None => {}
            Some(J::Array(vals)) => {
                for (i, v) in vals.iter().enumerate() {
                    if let Some(s) = self.string(v, &join(&join(path, "success_values"), &i.to_string())) {
                        success_values.push(s);
                    }
                }
            }
            Some(other) => self.err(
                "L4",
                join(path, "success_values"),
                format!("expected a list of strings, found {}", kind_of(other)),
            ),
        }
        Some(Exit { router_field: router_field?, success_values })
    }

    fn router_field(&mut self, obj: &serde_json::Map<String, J>, path: &str) -> Option<Option<String>> {
        match obj.get("router_field") {
            None | Some(J::Null) => Some(None),
            Some(J::String(s)) => Some(Some(s.clone())),
            Some(other) => {
                self.err(
                    "L4",
                    join(path, "router_field"),
                    format!("expected a string or null, found {}", kind_of(other)),
                );
                None
            }
        }
    }

    fn scope(&mut self, obj: &serde_json::Map<String, J>, path: &str, inner: bool) -> Option<Scope> {
        let mut scope = Scope::default();
        let nodes_path = join(path, "nodes");
        match obj.get("nodes") {
            None => self.err("L3", &nodes_path, "missing 'nodes'"),
            Some(J::Object(nodes)) if nodes.is_empty() => self.err("L4", &nodes_path, "'nodes' must not be empty"),
            Some(J::Object(nodes)) => {
                for (name, def) in nodes {
                    let p = join(&nodes_path, name);
                    self.node_name(name, &p, inner);
                    if let Some(node) = self.node(def, &p, inner) {
                        scope.nodes.insert(name.clone(), node);
                    }
                }
            }
            Some(other) => self.err("L4", &nodes_path, format!("expected an object, found {}", kind_of(other))),
        }
        if let Some(edges) = obj.get("edges") {
            let p = join(path, "edges");
            match edges.as_array() {
                Some(list) => {
                    for (i, e) in list.iter().enumerate() {
                        match e.as_array().map(Vec::as_slice) {
                            Some([J::String(a), J::String(b)]) => scope.edges.push((a.clone(), b.clone())),
                            _ => self.err(
                                "L4",
                                join(&p, &i.to_string()),
                                format!("an edge is a [source, target] pair of node names, found {e}"),
                            ),
                        }
                    }
                }
                None => {
                    self.err("L4", p, format!("expected a list of [source, target] pairs, found {}", kind_of(edges)))
                }
            }
        }
        if let Some(conds) = obj.get("conditional_edges") {
            let p = join(path, "conditional_edges");
            match conds.as_object() {
                Some(map) => {
                    for (src, c) in map {
                        if let Some(ce) = self.conditional(c, &join(&p, src)) {
                            scope.conditional_edges.insert(src.clone(), ce);
                        }
                    }
                }
                None => self.err("L4", p, format!("expected an object, found {}", kind_of(conds))),
            }
        }
        Some(scope)
    }

    fn conditional(&mut self, j: &J, path: &str) -> Option<ConditionalEdge> {
        let obj = self.object(j, path, &CONDITIONAL_KEYS)?;
        let router_field = self.router_field(obj, path);
        let mp = join(path, "mapping");
        let mut mapping = IndexMap::new();
        match obj.get("mapping") {
            None => self.err("L3", &mp, "missing 'mapping' (value → target node)"),
            Some(J::Object(m)) if m.is_empty() => self.err("L4", &mp, "'mapping' must not be empty"),
            Some(J::Object(m)) => {
                for (value, target) in m {
                    if let Some(t) = self.string(target, &join(&mp, value)) {
                        mapping.insert(value.clone(), t);
                    }
                }
            }
            Some(other) => self.err("L4", &mp, format!("expected an object, found {}", kind_of(other))),
        }
        Some(ConditionalEdge { router_field: router_field?, mapping })
    }

    fn node_name(&mut self, name: &str, path: &str, inner: bool) {
        if RESERVED_NODE_NAMES.contains(&name) {
            let scope = if inner { "a subgraph" } else { "the top level" };
            self.err("L6", path, format!("'{name}' is a reserved name and cannot name a node in {scope}"));
        } else if name.is_empty() || name.contains('.') || name.contains('#') {
            self.err("L6", path, format!("node name '{name}' must be non-empty and contain no '.' or '#' (they separate trace ids and $ref paths)"));
        }
    }

    fn node(&mut self, j: &J, path: &str, inner: bool) -> Option<NodeDef> {
        let obj = self.object(j, path, &NODE_KEYS)?;
        let type_path = join(path, "type");
        let ty = match obj.get("type") {
            None => {
                self.err("L3", &type_path, "missing 'type' (tool, script, router, subgraph, noop or end)");
                return None;
            }
            Some(t) => self.string(t, &type_path)?,
        };
        let required = |this: &mut Loader, key: &str| -> Option<String> {
            match obj.get(key) {
                None => {
                    this.err("L3", join(path, key), format!("a {ty} node needs '{key}'"));
                    None
                }
                Some(J::String(s)) if s.is_empty() => {
                    this.err("L4", join(path, key), format!("'{key}' must not be empty"));
                    None
                }
                Some(v) => this.string(v, &join(path, key)),
            }
        };
        let kind = match ty.as_str() {
            "tool" => NodeKind::Tool { tool: required(self, "tool")? },
            "script" => NodeKind::Script { script: required(self, "script")? },
            "router" => NodeKind::Router { script: required(self, "script")? },
            "subgraph" => NodeKind::Subgraph { subgraph: required(self, "ref")? },
            "noop" => NodeKind::Noop,
            "end" => {
                let status = match obj.get("status").and_then(J::as_str) {
                    Some("success") => EndStatus::Success,
                    Some("failure") => EndStatus::Failure,
                    None if !obj.contains_key("status") => {
                        self.err("L3", join(path, "status"), "an end node needs 'status': success or failure");
                        return None;
                    }
                    _ => {
                        self.err("L8", join(path, "status"), "status must be 'success' or 'failure'");
                        return None;
                    }
                };
                NodeKind::End { status, recovery: self.recovery(obj.get("recovery"), &join(path, "recovery"))? }
            }
            "service" | "skill" | "policy" => {
                self.err("L5", &type_path, format!("node type '{ty}' is the v2 form; use type 'tool' with a flat name, e.g. {{\"type\": \"tool\", \"tool\": \"robot.go_to_pose\"}} (a skill or policy is called as '<name>.run')"));
                return None;
            }
            other => {
                self.err(
                    "L8",
                    &type_path,
                    format!("unknown node type '{other}'; expected tool, script, router, subgraph, noop or end"),
                );
                return None;
            }
        };
        if inner && matches!(kind, NodeKind::Subgraph { .. } | NodeKind::End { .. }) {
            self.err("L8", &type_path, format!("{} '{ty}' node cannot sit inside a subgraph (subgraphs do not nest; end nodes belong to the top level)", if ty == "end" { "an" } else { "a" }));
        }
        let streaming = match obj.get("streaming") {
            None => false,
            Some(J::Bool(b)) => *b,
            Some(other) => {
                self.err("L4", join(path, "streaming"), format!("expected a boolean, found {}", kind_of(other)));
                false
            }
        };
        if streaming && !matches!(kind, NodeKind::Tool { .. } | NodeKind::Script { .. }) {
            self.err("L7", join(path, "streaming"), format!("only tool and script nodes can stream, not {ty} nodes"));
        }
        let inputs = match obj.get("inputs") {
            None => IndexMap::new(),
            Some(J::Object(m)) => m.iter().map(|(k, v)| (k.clone(), parse_input(v))).collect(),
            Some(other) => {
                self.err("L4", join(path, "inputs"), format!("expected an object, found {}", kind_of(other)));
                IndexMap::new()
            }
        };
        let timeout_s = match obj.get("timeout_s") {
            None | Some(J::Null) => None,
            Some(J::Number(n)) if n.as_f64().is_some_and(|t| t > 0.0) => n.as_f64(),
            Some(other) => {
                self.err(
                    "L4",
                    join(path, "timeout_s"),
                    format!("expected a positive number of seconds, found {other}"),
                );
                None
            }
        };
        Some(NodeDef { kind, inputs, streaming, timeout_s })
    }

    fn recovery(&mut self, j: Option<&J>, path: &str) -> Option<Vec<ToolCall>> {
        let Some(j) = j else { return Some(Vec::new()) };
        let Some(list) = j.as_array() else {
            self.err("L4", path, format!("expected a list of {{tool, inputs}} calls, found {}", kind_of(j)));
            return None;
        };
        let mut calls = Vec::new();
        for (i, entry) in list.iter().enumerate() {
            let p = join(path, &i.to_string());
            if let Some(obj) = entry.as_object()
                && (obj.contains_key("service") || obj.contains_key("method"))
            {
                self.err("L5", &p, "recovery entries with 'service'/'method' are the v2 form; write {\"tool\": \"<namespace>.<function>\", \"inputs\": {...}}");
                continue;
            }
            let Some(obj) = self.object(entry, &p, &RECOVERY_KEYS) else { continue };
            let tool = match obj.get("tool") {
                Some(J::String(s)) if !s.is_empty() => s.clone(),
                _ => {
                    self.err("L3", join(&p, "tool"), "a recovery call needs a non-empty 'tool'");
                    continue;
                }
            };
            let inputs = match obj.get("inputs") {
                None => gap_core::ValueMap::new(),
                Some(J::Object(m)) => m.iter().map(|(k, v)| (k.clone(), Value::from(v))).collect(),
                Some(other) => {
                    self.err(
                        "L4",
                        join(&p, "inputs"),
                        format!("expected an object of literals, found {}", kind_of(other)),
                    );
                    continue;
                }
            };
            calls.push(ToolCall { tool, inputs });
        }
        Some(calls)
    }
}

/// Parses an input value: a ref object, a list resolved element-wise, or a literal.
/// Literal objects are never searched for refs (workflow spec §7.4).
pub fn parse_input(j: &J) -> Input {
    if let Some(raw) = as_ref_object(j) {
        return Input::Ref(RefPath::parse(raw));
    }
    match j {
        J::Array(items) if items.iter().any(contains_ref) => Input::List(items.iter().map(parse_input).collect()),
        other => Input::Literal(Value::from(other)),
    }
}

fn contains_ref(j: &J) -> bool {
    as_ref_object(j).is_some() || j.as_array().is_some_and(|a| a.iter().any(contains_ref))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ref_paths_parse_indices() {
        let r = RefPath::parse("obs.cameras.-1.name");
        assert_eq!(r.head, "obs");
        assert_eq!(r.segments, vec![Segment::Key("cameras".into()), Segment::Index(-1), Segment::Key("name".into())]);
        assert_eq!(RefPath::parse("a.1x").segments, vec![Segment::Key("1x".into())]);
    }

    #[test]
    fn literal_objects_are_not_searched() {
        let j = serde_json::json!({"pose": {"position": {"$ref": "p"}}});
        assert!(matches!(parse_input(&j), Input::Literal(_)));
        let l = serde_json::json!(["a", {"$ref": "x.y"}]);
        assert!(matches!(parse_input(&l), Input::List(_)));
        let not_ref = serde_json::json!({"$ref": "x", "other": 1});
        assert!(matches!(parse_input(&not_ref), Input::Literal(_)));
    }
}
