//! Structural validation of a loaded [`Workflow`] (workflow spec §10).
//!
//! [`validate`] returns every [`Issue`] it finds; the executor refuses to run a workflow with any
//! error and logs the warnings. Rule codes: `W*` workflow level, `S*` subgraph level, `T*` tool
//! arguments against the registry's schemas, `R*` scripts, `K*` skill references; `SK1`–`SK4`
//! check a subgraph against its skill bundle's contract (exits, canonical scripts and their
//! signatures). `docs/validation.md` lists them all.

use std::collections::{HashMap, HashSet, VecDeque};

use gap_core::ToolRegistry;
use gap_core::types::is_known_type;

use crate::issue::{Issue, Issues};
use crate::script::{Signature, read_signature};
use crate::skills::refs::skill_ref;
use crate::skills::{BundleKind, SkillBundle, SkillRegistry};
use crate::workflow::{Input, NodeKind, Scope, SubgraphDef, Workflow};

/// What the validator may consult besides the workflow.
#[derive(Default, Clone, Copy)]
pub struct ValidationContext<'a> {
    /// Tools available at run time; without it, tool checks are skipped.
    pub registry: Option<&'a ToolRegistry>,
    /// Names of initial inputs the caller supplies (`--inputs k=v`); they count as producers (W8).
    pub initial_inputs: &'a [String],
    /// Whether to compile scripts and check their entry points (R1–R3).
    pub check_scripts: bool,
    /// Bundles for `skill:` references (K1) and the skill contracts (S4, SK1–SK4).
    pub skills: Option<&'a SkillRegistry>,
}

/// Validates `wf`, returning all issues (errors and warnings).
pub fn validate(wf: &Workflow, cx: ValidationContext<'_>) -> Issues {
    let mut v = Validator { wf, cx, issues: Vec::new() };
    v.workflow_rules();
    for (name, sg) in &wf.subgraphs {
        v.subgraph_rules(name, sg);
    }
    if cx.check_scripts {
        v.script_rules();
    }
    Issues(v.issues)
}

struct Validator<'a> {
    wf: &'a Workflow,
    cx: ValidationContext<'a>,
    issues: Vec<Issue>,
}

/// Nodes reachable from `START` (excluding the pseudo nodes).
pub fn reachable(scope: &Scope) -> HashSet<&str> {
    Adjacency::of(scope).forward_from("START")
}

/// The successor lists of a scope, built in one pass over its edges (static targets in edge
/// order, then conditional mapping targets), so graph walks are linear in the graph's size.
pub struct Adjacency<'s> {
    targets: HashMap<&'s str, Vec<&'s str>>,
}

impl<'s> Adjacency<'s> {
    pub fn of(scope: &'s Scope) -> Self {
        let mut targets: HashMap<&str, Vec<&str>> = HashMap::new();
        for (a, b) in &scope.edges {
            targets.entry(a.as_str()).or_default().push(b.as_str());
        }
        for (src, ce) in &scope.conditional_edges {
            targets.entry(src.as_str()).or_default().extend(ce.mapping.values().map(String::as_str));
        }
        Adjacency { targets }
    }

    pub fn successors(&self, node: &str) -> &[&'s str] {
        self.targets.get(node).map(Vec::as_slice).unwrap_or_default()
    }

    pub fn has_outgoing(&self, node: &str) -> bool {
        !self.successors(node).is_empty()
    }

    /// Nodes reachable from `start` (not including `start` unless a cycle leads back to it).
    pub fn forward_from(&self, start: &str) -> HashSet<&'s str> {
        let mut seen = HashSet::new();
        let mut queue: VecDeque<&str> = VecDeque::from([start]);
        while let Some(n) = queue.pop_front() {
            for &t in self.successors(n) {
                if t != "END" && seen.insert(t) {
                    queue.push_back(t);
                }
            }
        }
        seen
    }
}

fn node_path(prefix: &str, node: &str) -> String {
    format!("{prefix}nodes.{node}")
}

impl<'a> Validator<'a> {
    fn error(&mut self, code: &'static str, path: impl Into<String>, message: impl Into<String>) {
        self.issues.push(Issue::error(code, path, message));
    }

    fn warning(&mut self, code: &'static str, path: impl Into<String>, message: impl Into<String>) {
        self.issues.push(Issue::warning(code, path, message));
    }

    fn workflow_rules(&mut self) {
        let top = &self.wf.top;
        if !top.edges.iter().any(|(a, _)| a == "START") {
            self.error("W2", "edges", "no edge leaves START; add [\"START\", \"<first node>\"]");
        }
        for (i, (a, b)) in top.edges.iter().enumerate() {
            for (end, name, pseudo_ok) in [("source", a, "START"), ("target", b, "END")] {
                if name != pseudo_ok && !top.nodes.contains_key(name) {
                    self.error("W3", format!("edges.{i}"), format!("edge {end} '{name}' is not a declared node"));
                }
            }
        }
        let adjacency = Adjacency::of(top);
        let reach = adjacency.forward_from("START");
        for (name, node) in &top.nodes {
            if node.kind.is_end() {
                continue;
            }
            if !reach.contains(name.as_str()) {
                self.error("W4", node_path("", name), format!("node '{name}' is not reachable from START"));
            }
            if !adjacency.has_outgoing(name) {
                self.error(
                    "W5",
                    node_path("", name),
                    format!("node '{name}' has no outgoing edge or conditional_edges entry"),
                );
            }
        }
        for (src, ce) in &top.conditional_edges {
            let path = format!("conditional_edges.{src}");
            if !top.nodes.contains_key(src) {
                self.error("W6", &path, format!("conditional edge source '{src}' is not a declared node"));
            }
            for (value, target) in &ce.mapping {
                if target != "END" && !top.nodes.contains_key(target) {
                    self.error(
                        "W6",
                        format!("{path}.mapping.{value}"),
                        format!("mapping target '{target}' is not a declared node"),
                    );
                }
            }
            self.router_field_rule(top, src, ce.router_field.as_deref(), &path);
        }
        for (name, node) in &top.nodes {
            if let NodeKind::Subgraph { subgraph } = &node.kind
                && !self.wf.subgraphs.contains_key(subgraph)
            {
                if let Some(skill) = skill_ref(subgraph) {
                    self.unknown_skill(name, skill);
                    continue;
                }
                let hint = gap_core::tool::closest(subgraph, self.wf.subgraphs.keys().map(String::as_str))
                    .map(|s| format!(" (did you mean '{s}'?)"))
                    .unwrap_or_default();
                self.error(
                    "W7",
                    format!("nodes.{name}.ref"),
                    format!("subgraph '{subgraph}' is not declared under 'subgraphs'{hint}"),
                );
            }
        }
        self.producer_rule(&reach);
        self.exit_mapping_rule();
        if !top.nodes.values().any(|n| n.kind.is_end()) {
            self.error(
                "W9",
                "nodes",
                "the workflow has no end node; add e.g. {\"done\": {\"type\": \"end\", \"status\": \"success\"}}",
            );
        }
        self.ref_rules(top, "", None);
        self.tool_rules(top, "");
        self.streaming_contract_rule(top, "");
    }

    /// W8: every declared input of every reachable subgraph has a producer.
    fn producer_rule(&mut self, reach: &HashSet<&str>) {
        let reachable_sgs: Vec<&str> = self
            .wf
            .top
            .nodes
            .iter()
            .filter(|(n, _)| reach.contains(n.as_str()))
            .filter_map(|(_, node)| match &node.kind {
                NodeKind::Subgraph { subgraph } => Some(subgraph.as_str()),
                _ => None,
            })
            .collect();
        let produced: HashSet<&str> = reachable_sgs
            .iter()
            .filter_map(|s| self.wf.subgraphs.get(*s))
            .flat_map(|sg| sg.outputs.keys().map(String::as_str))
            .chain(self.cx.initial_inputs.iter().map(String::as_str))
            .collect();
        let mut seen = HashSet::new();
        for sg_name in reachable_sgs {
            let Some(sg) = self.wf.subgraphs.get(sg_name) else { continue };
            if !seen.insert(sg_name) {
                continue;
            }
            for (input, ty) in &sg.inputs {
                let exempt = input == "observation_stream" && ty.ends_with("ObservationStream");
                if !exempt && !produced.contains(input.as_str()) {
                    self.error(
                        "W8",
                        format!("subgraphs.{sg_name}.inputs.{input}"),
                        format!("input '{input}' has no producer: no reachable subgraph declares an output named '{input}' (or pass it with --inputs {input}=...)"),
                    );
                }
            }
        }
    }

    /// K1: a `skill:` reference that no registry resolves.
    fn unknown_skill(&mut self, node: &str, skill: &str) {
        let path = format!("nodes.{node}.ref");
        let Some(skills) = self.cx.skills else {
            self.error("K1", path, format!("skill '{skill}' cannot be resolved: no skill registry was given"));
            return;
        };
        let message = if let Some(f) = skills.failure(skill) {
            format!("skill '{skill}' could not be loaded: {}", f.error)
        } else if let Some(b) = skills.get(skill).filter(|b| b.kind != BundleKind::Skill) {
            format!("'{skill}' is a {} bundle, not a skill; only skills ship a subgraph", b.kind.as_str())
        } else {
            let skill_names = skills.bundles().filter(|b| b.kind == BundleKind::Skill).map(|b| b.name.as_str());
            let hint = gap_core::tool::closest(skill, skill_names)
                .map(|s| format!(" (did you mean 'skill:{s}'?)"))
                .unwrap_or_default();
            format!("skill '{skill}' is not in any registry{hint}; searched {}", skills.describe_roots())
        };
        self.error("K1", path, message);
    }

    /// W10: every exit a subgraph can take (success values and `on_error`) is in the mapping of
    /// the parent's conditional edge on `exit`.
    fn exit_mapping_rule(&mut self) {
        for (node, ce) in &self.wf.top.conditional_edges {
            let Some(NodeKind::Subgraph { subgraph }) = self.wf.top.nodes.get(node).map(|n| &n.kind) else { continue };
            let Some(sg) = self.wf.subgraphs.get(subgraph) else { continue };
            if ce.router_field.as_deref() != Some("exit") {
                continue;
            }
            let exits = sg.exit.success_values.iter().chain(sg.on_error.iter());
            let missing: Vec<&String> = exits.filter(|v| !ce.mapping.contains_key(*v)).collect();
            for value in missing {
                self.issues.push(Issue::error(
                    "W10",
                    format!("conditional_edges.{node}.mapping"),
                    format!("subgraph '{subgraph}' can exit with '{value}', which this mapping does not route; add \"{value}\": \"<node>\""),
                ));
            }
        }
    }

    /// SK1: a subgraph's exit values against its skill bundle's `exit_conditions`.
    fn skill_exit_rule(&mut self, prefix: &str, sg: &SubgraphDef) {
        let Some(bundle) = self.cx.skills.and_then(|s| s.get(&sg.skill)) else { return };
        let declared = &bundle.gap.exit_conditions;
        if declared.is_empty() {
            return;
        }
        let known = declared.keys().map(String::as_str).collect::<Vec<_>>().join(", ");
        for (i, value) in sg.exit.success_values.iter().enumerate() {
            if declared.contains_key(value) {
                continue;
            }
            let path = format!("{prefix}exit.success_values.{i}");
            let message = format!("exit '{value}' is not among skill '{}' exit_conditions ({known})", bundle.name);
            if sg.exit.router_field.is_some() {
                self.error("SK1", path, message);
            } else {
                self.warning("SK1", path, message);
            }
        }
        if let Some(on_error) = sg.on_error.as_ref().filter(|v| !declared.contains_key(*v)) {
            self.warning(
                "SK1",
                format!("{prefix}on_error"),
                format!("on_error '{on_error}' is not among skill '{}' exit_conditions ({known})", bundle.name),
            );
        }
    }

    /// S4: a tool node calling a registered bundle's `run` streams exactly when the bundle does.
    fn streaming_contract_rule(&mut self, scope: &Scope, prefix: &str) {
        let Some(skills) = self.cx.skills else { return };
        for (n, node) in &scope.nodes {
            let NodeKind::Tool { tool } = &node.kind else { continue };
            let name = tool.strip_suffix(".run").unwrap_or(tool);
            let Some(bundle) = skills.get(name) else { continue };
            if bundle.gap.streaming != node.streaming {
                self.error(
                    "S4",
                    format!("{prefix}nodes.{n}.streaming"),
                    format!(
                        "'{tool}' is bundle '{name}', whose streaming contract is {}; set \"streaming\": {}",
                        bundle.gap.streaming, bundle.gap.streaming
                    ),
                );
            }
        }
    }

    /// S8 (also applied at the top level): routers have `router_field: null`, others a field.
    fn router_field_rule(&mut self, scope: &Scope, src: &str, field: Option<&str>, path: &str) {
        let Some(node) = scope.nodes.get(src) else { return };
        match (&node.kind, field) {
            (NodeKind::Router { .. }, Some(f)) => {
                self.error("S8", format!("{path}.router_field"), format!("'{src}' is a router: its router_field must be null (it routes on its returned 'route'), not '{f}'"))
            }
            (NodeKind::Router { .. }, None) => {}
            (_, None) => self.error(
                "S8",
                format!("{path}.router_field"),
                format!("'{src}' is not a router: set router_field to the output field to route on ('exit' for a subgraph node)"),
            ),
            _ => {}
        }
    }

    fn subgraph_rules(&mut self, name: &str, sg: &SubgraphDef) {
        let prefix = format!("subgraphs.{name}.");
        let scope = &sg.scope;
        if !scope.edges.iter().any(|(a, _)| a == "START") {
            self.error("S1", format!("{prefix}edges"), "no edge leaves START inside this subgraph");
        }
        for (i, (a, b)) in scope.edges.iter().enumerate() {
            for (end, n, pseudo_ok) in [("source", a, "START"), ("target", b, "END")] {
                if n != pseudo_ok && !scope.nodes.contains_key(n) {
                    self.error(
                        "S5",
                        format!("{prefix}edges.{i}"),
                        format!("edge {end} '{n}' is not a node of subgraph '{name}'"),
                    );
                }
            }
        }
        let adjacency = Adjacency::of(scope);
        let reach = adjacency.forward_from("START");
        for (n, node) in &scope.nodes {
            let path = node_path(&prefix, n);
            if !reach.contains(n.as_str()) {
                self.error("S2", &path, format!("node '{n}' is not reachable from START"));
            }
            if node.streaming {
                if adjacency.has_outgoing(n) {
                    self.error("S3", &path, format!("streaming node '{n}' must have no outgoing edge or conditional entry (it runs detached; read it with $ref)"));
                }
            } else if !adjacency.has_outgoing(n) {
                self.error("S13", &path, format!("node '{n}' has no outgoing edge or conditional_edges entry"));
            }
        }
        for (src, ce) in &scope.conditional_edges {
            let path = format!("{prefix}conditional_edges.{src}");
            if !scope.nodes.contains_key(src) {
                self.error("S5", &path, format!("conditional edge source '{src}' is not a node of subgraph '{name}'"));
            }
            for (value, target) in &ce.mapping {
                if target != "END" && !scope.nodes.contains_key(target) {
                    self.error(
                        "S5",
                        format!("{path}.mapping.{value}"),
                        format!("mapping target '{target}' is not a node of subgraph '{name}'"),
                    );
                }
            }
            self.router_field_rule(scope, src, ce.router_field.as_deref(), &path);
        }
        self.ref_rules(scope, &prefix, Some(sg));
        for (out, r) in &sg.outputs {
            if !scope.nodes.contains_key(&r.head) {
                self.error(
                    "S6",
                    format!("{prefix}outputs.{out}"),
                    format!("output '{out}' binds '{}', whose head '{}' is not a node of this subgraph", r.raw, r.head),
                );
            }
        }
        if sg.exit.success_values.is_empty() {
            self.error(
                "S7",
                format!("{prefix}exit.success_values"),
                "success_values must list at least one exit value",
            );
        }
        if let Some(on_error) = &sg.on_error {
            if scope.nodes.contains_key(on_error) {
                self.error(
                    "S9",
                    format!("{prefix}on_error"),
                    format!("on_error '{on_error}' is a node name; it must be a pure exit symbol"),
                );
            }
            if scope.conditional_edges.values().any(|ce| ce.mapping.values().any(|t| t == on_error)) {
                self.error(
                    "S10",
                    format!("{prefix}on_error"),
                    format!("on_error '{on_error}' is used as a mapping target"),
                );
            }
        }
        for (i, value) in sg.exit.success_values.iter().enumerate() {
            let path = format!("{prefix}exit.success_values.{i}");
            match &sg.exit.router_field {
                None if !matches!(scope.nodes.get(value).map(|n| &n.kind), Some(NodeKind::Noop)) => self.error(
                    "S11",
                    path,
                    format!("with router_field null the exit is the terminal node's name, so '{value}' must be a declared noop node"),
                ),
                Some(field) if scope.nodes.contains_key(value) => self.error(
                    "S11",
                    path,
                    format!("with router_field '{field}' the exit is an output value, so '{value}' must not be a node name"),
                ),
                _ => {}
            }
        }
        for (input, ty) in &sg.inputs {
            if !is_known_type(ty) {
                self.error(
                    "S14",
                    format!("{prefix}inputs.{input}"),
                    format!("type '{ty}' of input '{input}' is not a known type name"),
                );
            }
        }
        self.ordering_rule(scope, &adjacency, &prefix);
        self.tool_rules(scope, &prefix);
        self.streaming_contract_rule(scope, &prefix);
        self.skill_exit_rule(&prefix, sg);
        if let Some(bundle) = self.cx.skills.and_then(|s| s.get(&sg.skill)) {
            self.issues.extend(canonical_script_issues(&prefix, sg, bundle));
        }
    }

    /// S5 (and the top-level analogue): every `$ref` head is a node of the scope or `in.<input>`.
    fn ref_rules(&mut self, scope: &Scope, prefix: &str, sg: Option<&SubgraphDef>) {
        for (n, node) in &scope.nodes {
            for (key, input) in &node.inputs {
                for r in input.refs() {
                    let path = format!("{prefix}nodes.{n}.inputs.{key}");
                    if r.head == "in" {
                        match (r.first_key(), sg) {
                            (None, _) => self.error("S5", path, "'$ref: in' needs a field: in.<input name>"),
                            (Some("observation_stream"), _) | (Some(_), None) => {}
                            (Some(field), Some(sg)) if !sg.inputs.contains_key(field) => self.error(
                                "S5",
                                path,
                                format!(
                                    "'{}' reads input '{field}', which this subgraph does not declare under 'inputs'",
                                    r.raw
                                ),
                            ),
                            _ => {}
                        }
                    } else if !scope.nodes.contains_key(&r.head) {
                        let hint = gap_core::tool::closest(&r.head, scope.nodes.keys().map(String::as_str))
                            .map(|s| format!(" (did you mean '{s}'?)"))
                            .unwrap_or_default();
                        self.error(
                            "S5",
                            path,
                            format!("'{}' refers to '{}', which is not a node in this scope{hint}", r.raw, r.head),
                        );
                    }
                }
            }
        }
    }

    /// S12: a node that reads a producer must not be able to run before it.
    fn ordering_rule(&mut self, scope: &Scope, adjacency: &Adjacency<'_>, prefix: &str) {
        let mut preds: HashMap<&str, Vec<&str>> = HashMap::new();
        for n in scope.nodes.keys() {
            for &t in adjacency.successors(n) {
                preds.entry(t).or_default().push(n.as_str());
            }
        }
        let start_targets: HashSet<&str> = adjacency.successors("START").iter().copied().collect();
        let mut descendants: HashMap<&str, HashSet<&str>> = HashMap::new();
        for (n, node) in &scope.nodes {
            let producers: HashSet<&str> = node
                .inputs
                .values()
                .flat_map(Input::refs)
                .map(|r| r.head.as_str())
                .filter(|h| *h != "in" && *h != n)
                .filter(|h| scope.nodes.get(*h).is_some_and(|p| !p.streaming))
                .collect();
            for p in producers {
                let path = node_path(prefix, n);
                if start_targets.contains(n.as_str()) {
                    self.error(
                        "S12",
                        path,
                        format!("'{n}' starts at START but reads '{p}', which may not have run yet"),
                    );
                    continue;
                }
                let after_p = descendants.entry(p).or_insert_with(|| adjacency.forward_from(p));
                for source in preds.get(n.as_str()).into_iter().flatten().filter(|s| **s != p) {
                    if !after_p.contains(source) {
                        self.issues.push(Issue::error(
                            "S12",
                            path.clone(),
                            format!("'{n}' reads '{p}' but can be reached from '{source}' without '{p}' having run (no join barrier); route through '{p}' first"),
                        ));
                    }
                }
            }
        }
    }

    /// T1/T2: tool nodes and recovery calls against the registry's schemas.
    fn tool_rules(&mut self, scope: &Scope, prefix: &str) {
        let Some(registry) = self.cx.registry else { return };
        for (n, node) in &scope.nodes {
            let calls: Vec<(String, &str, gap_core::ValueMap, Vec<String>)> = match &node.kind {
                NodeKind::Tool { tool } => {
                    let literals = node
                        .inputs
                        .iter()
                        .map(|(k, i)| (k.clone(), i.literal().cloned().unwrap_or_default()))
                        .collect();
                    let refs =
                        node.inputs.iter().filter(|(_, i)| i.literal().is_none()).map(|(k, _)| k.clone()).collect();
                    vec![(format!("{prefix}nodes.{n}"), tool.as_str(), literals, refs)]
                }
                NodeKind::End { recovery, .. } => recovery
                    .iter()
                    .enumerate()
                    .map(|(i, c)| {
                        (format!("{prefix}nodes.{n}.recovery.{i}"), c.tool.as_str(), c.inputs.clone(), vec![])
                    })
                    .collect(),
                _ => vec![],
            };
            for (path, tool, args, refs) in calls {
                let Some(t) = registry.get(tool) else {
                    let hint = gap_core::tool::closest(tool, registry.names())
                        .map(|s| format!(" (did you mean '{s}'?)"))
                        .unwrap_or_default();
                    self.warning(
                        "T2",
                        format!("{path}.tool"),
                        format!("tool '{tool}' is not registered here{hint}; it must be provided at run time"),
                    );
                    continue;
                };
                let is_literal = |k: &str| !refs.iter().any(|r| r == k);
                for problem in t.descriptor().arg_problems(&args, &is_literal) {
                    self.error("T1", format!("{path}.inputs"), format!("{tool}: {problem}"));
                }
            }
        }
    }

    /// R1–R3: scripts exist, compile, and define `run`.
    fn script_rules(&mut self) {
        let scopes = std::iter::once(("".to_string(), None, &self.wf.top))
            .chain(self.wf.subgraphs.iter().map(|(n, sg)| (format!("subgraphs.{n}."), Some(n.as_str()), &sg.scope)));
        let mut found = Vec::new();
        for (prefix, sg, scope) in scopes {
            for (n, node) in &scope.nodes {
                if let NodeKind::Script { script } | NodeKind::Router { script } = &node.kind {
                    found.push((format!("{prefix}nodes.{n}.script"), self.wf.scope_dir(sg), script.clone()));
                }
            }
        }
        for (path, dir, script) in found {
            if let Err(issue) = crate::script::check_script(dir, &script, &path) {
                self.issues.push(issue);
            }
        }
    }
}

/// The file name of a script path (`scripts/plan.rhai` → `plan.rhai`).
fn file_name(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}

/// SK2–SK4 for subgraph `sg` (paths under `prefix`) against the canonical scripts of `bundle`:
///
/// - SK2: when the bundle declares `canonical_scripts`, some script or router node runs one of
///   them (matched by file name);
/// - SK3: a node that runs a canonical script binds every required input of the script's
///   `signature()` and no input it does not declare (unless it declares `"**"`);
/// - SK4: an output bound to `<canonical node>.<field>` names an output the signature declares.
///
/// A canonical script without `signature()` has no contract to check; one whose signature
/// cannot be read is a warning. Also used by `gap skills check` on a bundle's own subgraph.
pub fn canonical_script_issues(prefix: &str, sg: &SubgraphDef, bundle: &SkillBundle) -> Vec<Issue> {
    let canonical = &bundle.gap.canonical_scripts;
    let mut issues = Vec::new();
    if canonical.is_empty() {
        return issues;
    }
    let scripts: Vec<(&str, &str)> = sg
        .scope
        .nodes
        .iter()
        .filter_map(|(n, node)| match &node.kind {
            NodeKind::Script { script } | NodeKind::Router { script } => Some((n.as_str(), script.as_str())),
            _ => None,
        })
        .collect();
    let canonical_of = |script: &str| canonical.iter().find(|(_, path)| file_name(path) == file_name(script));
    if !scripts.iter().any(|(_, script)| canonical_of(script).is_some()) {
        let names: Vec<&str> = canonical.iter().map(|(_, p)| file_name(p)).collect();
        issues.push(Issue::error(
            "SK2",
            format!("{prefix}skill"),
            format!(
                "skill '{}' declares canonical_scripts ({}), but no script node of this subgraph runs one; run one of them, or set \"skill\": \"generic\"",
                bundle.name,
                names.join(", ")
            ),
        ));
        return issues;
    }
    let mut signatures: HashMap<&str, Option<Signature>> = HashMap::new();
    for (n, script) in &scripts {
        let Some((logical, path)) = canonical_of(script) else { continue };
        if signatures.contains_key(path.as_str()) {
            continue;
        }
        let sig = read_signature(&bundle.dir.join(path)).unwrap_or_else(|why| {
            issues.push(Issue::warning(
                "SK3",
                format!("{prefix}nodes.{n}.script"),
                format!("the signature of skill '{}' canonical script '{logical}' cannot be read: {why}", bundle.name),
            ));
            None
        });
        signatures.insert(path.as_str(), sig);
    }
    // (node, logical name, signature) of every node that runs a canonical script with a contract.
    let contracts: Vec<(&str, &str, &Signature)> = scripts
        .iter()
        .filter_map(|(n, script)| {
            let (logical, path) = canonical_of(script)?;
            let sig = signatures.get(path.as_str())?.as_ref()?;
            Some((*n, logical.as_str(), sig))
        })
        .collect();
    for (n, logical, sig) in &contracts {
        let Some(node) = sg.scope.nodes.get(*n) else { continue };
        let path = format!("{prefix}nodes.{n}.inputs");
        let declared = sig.inputs.keys().map(String::as_str).collect::<Vec<_>>().join(", ");
        if !sig.variadic {
            for key in node.inputs.keys().filter(|k| !sig.inputs.contains_key(*k)) {
                let hint = gap_core::tool::closest(key, sig.inputs.keys().map(String::as_str))
                    .map(|s| format!(" (did you mean '{s}'?)"))
                    .unwrap_or_default();
                issues.push(Issue::error(
                    "SK3",
                    &path,
                    format!("canonical script '{logical}' takes no input '{key}'{hint}; it declares: {declared}"),
                ));
            }
        }
        for (input, _) in sig.inputs.iter().filter(|(k, required)| **required && !node.inputs.contains_key(*k)) {
            issues.push(Issue::error(
                "SK3",
                &path,
                format!("canonical script '{logical}' requires input '{input}', which node '{n}' does not bind"),
            ));
        }
    }
    for (out, r) in &sg.outputs {
        let Some((_, logical, sig)) = contracts.iter().find(|(n, _, _)| *n == r.head) else { continue };
        let Some(field) = r.first_key() else { continue };
        if sig.outputs.is_empty() || sig.outputs.contains_key(field) {
            continue;
        }
        let returned = sig.outputs.keys().map(String::as_str).collect::<Vec<_>>().join(", ");
        issues.push(Issue::error(
            "SK4",
            format!("{prefix}outputs.{out}"),
            format!(
                "output '{out}' binds '{}', but canonical script '{logical}' returns no field '{field}'; it returns: {returned}",
                r.raw
            ),
        ));
    }
    issues
}
