//! `SKILL.md` frontmatter: the Agent Skills keys plus the `gap:` extension block
//! (`shared/spec/tools-and-skills.md` §4). Every error names the file and the key.

use std::path::{Path, PathBuf};

use indexmap::IndexMap;
use serde_json::Value as J;

use super::{BundleKind, SkillError};
use crate::bundle::split_frontmatter;

/// Longest allowed `name`.
pub const MAX_NAME_LEN: usize = 64;
/// Longest allowed `description`.
pub const MAX_DESCRIPTION_LEN: usize = 1024;
/// Top-level keys of older formats, rejected with a hint.
const LEGACY_TOP_LEVEL: [&str; 6] = ["runtime", "shape", "composes", "category", "tags", "contract"];
/// Keys of the `gap:` block this parser reads (others only warn).
const GAP_KEYS: [&str; 16] = [
    "allowed_tools",
    "exit_conditions",
    "produces_outputs",
    "required_inputs",
    "canonical_scripts",
    "prompts",
    "references",
    "examples",
    "errors",
    "tips",
    "hard_rules",
    "streaming",
    "tools",
    "requires",
    "serving",
    "subgraph",
];
const REQUIRES_KEYS: [&str; 4] = ["gpu", "env", "env_any", "weights"];
const SERVING_KEYS: [&str; 5] = ["command", "protocol", "env", "requires_gpu", "weights_uri"];
const PROTOCOLS: [&str; 3] = ["in-process", "stdio-msgpack", "websocket"];

/// One parsed bundle.
#[derive(Clone, Debug)]
pub struct SkillBundle {
    pub name: String,
    pub kind: BundleKind,
    pub dir: PathBuf,
    pub description: String,
    /// Everything after the frontmatter, verbatim.
    pub body: String,
    pub license: Option<String>,
    pub compatibility: Option<String>,
    pub category: Option<String>,
    pub tags: Vec<String>,
    pub gap: GapBlock,
    /// Non-fatal findings (missing "Use when", unknown `gap.` keys).
    pub warnings: Vec<String>,
    /// The name of the registry the bundle came from (set by the registry).
    pub registry: String,
}

/// The `gap:` extension block.
#[derive(Clone, Debug, Default)]
pub struct GapBlock {
    pub allowed_tools: Vec<String>,
    /// Exit value → meaning.
    pub exit_conditions: IndexMap<String, String>,
    pub produces_outputs: IndexMap<String, String>,
    pub required_inputs: IndexMap<String, String>,
    /// Logical name → path inside the bundle.
    pub canonical_scripts: Vec<(String, String)>,
    pub prompts: IndexMap<String, String>,
    pub references: Vec<DocRef>,
    pub examples: Vec<DocRef>,
    pub errors: Vec<String>,
    pub tips: Option<String>,
    pub hard_rules: Vec<String>,
    pub streaming: bool,
    /// Catalog entries `<bundle>.<func>` → summary.
    pub tools: Vec<(String, String)>,
    /// `None`: undeclared. `Some(default)`: explicitly nothing.
    pub requires: Option<Requires>,
    pub serving: Option<Serving>,
    /// The subgraph definition of a skill, relative to the bundle (default `subgraph.json`).
    pub subgraph: Option<String>,
}

/// `gap.requires`, probed by `gap check`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Requires {
    pub gpu: bool,
    /// Every one must be set.
    pub env: Vec<String>,
    /// At least one must be set.
    pub env_any: Vec<String>,
    /// Files or directories that must exist (relative to the bundle directory, or absolute).
    pub weights: Vec<String>,
}

/// `gap.serving`: how to start the bundle out of process.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Serving {
    pub command: Vec<String>,
    pub protocol: String,
    pub env: Vec<(String, String)>,
    pub requires_gpu: bool,
    pub weights_uri: Option<String>,
}

/// A `{title, path}` entry (a bare path has its path as the title).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DocRef {
    pub title: String,
    pub path: String,
}

/// Whether `name` follows the naming rule (`^[a-z0-9]+(?:-[a-z0-9]+)*$`, at most 64 characters).
pub fn valid_name(name: &str) -> bool {
    name.len() <= MAX_NAME_LEN && gap_core::registry::is_bundle_name(name)
}

/// Reads `<dir>/SKILL.md` as a bundle of `kind`.
pub fn read_bundle(dir: &Path, kind: BundleKind) -> Result<SkillBundle, SkillError> {
    let file = dir.join("SKILL.md");
    let text = std::fs::read_to_string(&file)
        .map_err(|e| SkillError::File { file: file.clone(), message: format!("cannot read: {e}") })?;
    parse_bundle(&text, dir, kind)
}

/// The kind of a bundle directory that may sit outside a registry (`gap skills check DIR`,
/// `gap skills install`): its parent folder when that is `skills/`, `tools/` or `policies/`,
/// else the frontmatter's `kind` key.
pub fn kind_of_dir(dir: &Path) -> Result<BundleKind, SkillError> {
    let parent = dir.parent().and_then(Path::file_name).and_then(|n| n.to_str()).unwrap_or_default();
    if let Some(kind) = BundleKind::ALL.into_iter().find(|k| k.folder() == parent) {
        return Ok(kind);
    }
    let file = dir.join("SKILL.md");
    let text = std::fs::read_to_string(&file)
        .map_err(|e| SkillError::File { file: file.clone(), message: format!("cannot read: {e}") })?;
    let p = Parser { file: file.clone() };
    let (front, _) = split_frontmatter(&text).map_err(|m| p.file_err(m))?;
    let yaml: J = serde_yaml_ng::from_str(front).map_err(|e| p.file_err(format!("invalid YAML frontmatter: {e}")))?;
    match yaml.get("kind") {
        Some(J::String(k)) => BundleKind::parse(k)
            .ok_or_else(|| p.key_err("kind", format!("'{k}' is not one of skill, tool, policy"))),
        Some(_) => Err(p.key_err("kind", "must be a string (skill, tool or policy)")),
        None => Err(p.key_err(
            "kind",
            "is needed for a bundle outside a registry: add 'kind: skill|tool|policy', or put the directory under skills/, tools/ or policies/",
        )),
    }
}

/// Parses the text of `<dir>/SKILL.md`.
pub fn parse_bundle(text: &str, dir: &Path, kind: BundleKind) -> Result<SkillBundle, SkillError> {
    let p = Parser { file: dir.join("SKILL.md") };
    let (front, body) = split_frontmatter(text).map_err(|m| p.file_err(m))?;
    let yaml: J = serde_yaml_ng::from_str(front).map_err(|e| p.file_err(format!("invalid YAML frontmatter: {e}")))?;
    let top = match &yaml {
        J::Object(m) => m,
        J::Null => return Err(p.file_err("the frontmatter is empty; it needs at least 'name' and 'description'")),
        _ => return Err(p.file_err("the frontmatter must be a YAML map")),
    };
    p.reject_legacy(top)?;
    let name = p.name(top.get("name"), dir)?;
    if let Some(k) = top.get("kind") {
        p.kind(k, kind)?;
    }
    let mut warnings = Vec::new();
    let description = p.description(top.get("description"), &mut warnings)?;
    let (category, tags) = p.metadata(top.get("metadata"))?;
    let gap = match top.get("gap") {
        None | Some(J::Null) => GapBlock::default(),
        Some(J::Object(g)) => p.gap_block(g, &mut warnings)?,
        Some(_) => return Err(p.key_err("gap", "must be a map")),
    };
    Ok(SkillBundle {
        name,
        kind,
        dir: dir.to_path_buf(),
        description,
        body: body.to_string(),
        license: p.opt_string(top.get("license"), "license")?,
        compatibility: p.opt_string(top.get("compatibility"), "compatibility")?,
        category,
        tags,
        gap,
        warnings,
        registry: String::new(),
    })
}

struct Parser {
    file: PathBuf,
}

type Map = serde_json::Map<String, J>;

impl Parser {
    fn file_err(&self, message: impl Into<String>) -> SkillError {
        SkillError::File { file: self.file.clone(), message: message.into() }
    }

    fn key_err(&self, key: &str, message: impl Into<String>) -> SkillError {
        SkillError::Key { file: self.file.clone(), key: key.to_string(), message: message.into() }
    }

    fn reject_legacy(&self, top: &Map) -> Result<(), SkillError> {
        for key in top.keys() {
            if LEGACY_TOP_LEVEL.contains(&key.as_str()) {
                let hint = match key.as_str() {
                    "category" | "tags" => format!("move it under 'metadata: {{{key}: ...}}'"),
                    _ => "it is a legacy key; the gap extensions live under 'gap:'".to_string(),
                };
                return Err(self.key_err(key, format!("is not allowed at the top level: {hint}")));
            }
            if GAP_KEYS.contains(&key.as_str()) {
                return Err(self.key_err(key, format!("belongs under 'gap:' (write 'gap: {{{key}: ...}}')")));
            }
        }
        Ok(())
    }

    fn name(&self, value: Option<&J>, dir: &Path) -> Result<String, SkillError> {
        let name = match value {
            None => return Err(self.key_err("name", "is required")),
            Some(J::String(s)) => s.clone(),
            Some(_) => return Err(self.key_err("name", "must be a string")),
        };
        if !valid_name(&name) {
            return Err(self.key_err(
                "name",
                format!("'{name}' must be lowercase letters and digits in hyphen-separated parts, at most {MAX_NAME_LEN} characters"),
            ));
        }
        let dir_name = dir.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        if name != dir_name {
            return Err(self.key_err("name", format!("'{name}' must equal the directory name '{dir_name}'")));
        }
        Ok(name)
    }

    fn kind(&self, value: &J, folder: BundleKind) -> Result<(), SkillError> {
        match value.as_str() {
            Some(k) if k == folder.as_str() => Ok(()),
            Some(k) => Err(self.key_err(
                "kind",
                format!(
                    "says '{k}' but the bundle sits under '{}/' (the kind is the folder; drop the key)",
                    folder.folder()
                ),
            )),
            None => Err(self.key_err("kind", "must be a string (tool, skill or policy)")),
        }
    }

    fn description(&self, value: Option<&J>, warnings: &mut Vec<String>) -> Result<String, SkillError> {
        let text = match value {
            None => return Err(self.key_err("description", "is required")),
            Some(J::String(s)) if s.trim().is_empty() => return Err(self.key_err("description", "must not be empty")),
            Some(J::String(s)) => s.trim().to_string(),
            Some(_) => return Err(self.key_err("description", "must be a string")),
        };
        if text.chars().count() > MAX_DESCRIPTION_LEN {
            return Err(self.key_err(
                "description",
                format!("is {} characters long; at most {MAX_DESCRIPTION_LEN} are allowed", text.chars().count()),
            ));
        }
        if !text.contains("Use when") {
            warnings.push(format!(
                "{}: key 'description': should contain a \"Use when ...\" sentence",
                self.file.display()
            ));
        }
        Ok(text)
    }

    fn opt_string(&self, value: Option<&J>, key: &str) -> Result<Option<String>, SkillError> {
        match value {
            None | Some(J::Null) => Ok(None),
            Some(J::String(s)) => Ok(Some(s.clone())),
            Some(_) => Err(self.key_err(key, "must be a string")),
        }
    }

    fn metadata(&self, value: Option<&J>) -> Result<(Option<String>, Vec<String>), SkillError> {
        let m = match value {
            None | Some(J::Null) => return Ok((None, vec![])),
            Some(J::Object(m)) => m,
            Some(_) => return Err(self.key_err("metadata", "must be a map")),
        };
        let category = self.opt_string(m.get("category"), "metadata.category")?;
        let tags = self.string_list(m.get("tags"), "metadata.tags")?;
        Ok((category, tags))
    }

    fn gap_block(&self, g: &Map, warnings: &mut Vec<String>) -> Result<GapBlock, SkillError> {
        for key in g.keys().filter(|k| !GAP_KEYS.contains(&k.as_str())) {
            warnings.push(format!("{}: key 'gap.{key}' is not a known gap extension; ignored", self.file.display()));
        }
        Ok(GapBlock {
            allowed_tools: self.string_list(g.get("allowed_tools"), "gap.allowed_tools")?,
            exit_conditions: self.string_map(g.get("exit_conditions"), "gap.exit_conditions")?,
            produces_outputs: self.string_map(g.get("produces_outputs"), "gap.produces_outputs")?,
            required_inputs: self.string_map(g.get("required_inputs"), "gap.required_inputs")?,
            canonical_scripts: self.canonical_scripts(g.get("canonical_scripts"))?,
            prompts: self.string_map(g.get("prompts"), "gap.prompts")?,
            references: self.doc_refs(g.get("references"), "gap.references")?,
            examples: self.doc_refs(g.get("examples"), "gap.examples")?,
            errors: self.string_list(g.get("errors"), "gap.errors")?,
            tips: self.opt_string(g.get("tips"), "gap.tips")?,
            hard_rules: self.string_list(g.get("hard_rules"), "gap.hard_rules")?,
            streaming: self.bool(g.get("streaming"), "gap.streaming")?,
            tools: self.tool_catalog(g.get("tools"))?,
            requires: self.requires(g)?,
            serving: self.serving(g)?,
            subgraph: self.opt_string(g.get("subgraph"), "gap.subgraph")?,
        })
    }

    fn bool(&self, value: Option<&J>, key: &str) -> Result<bool, SkillError> {
        match value {
            None | Some(J::Null) => Ok(false),
            Some(J::Bool(b)) => Ok(*b),
            Some(_) => Err(self.key_err(key, "must be true or false")),
        }
    }

    fn string_list(&self, value: Option<&J>, key: &str) -> Result<Vec<String>, SkillError> {
        match value {
            None | Some(J::Null) => Ok(vec![]),
            Some(J::Array(items)) => items
                .iter()
                .map(|v| v.as_str().map(str::to_string).ok_or_else(|| self.key_err(key, "must be a list of strings")))
                .collect(),
            Some(_) => Err(self.key_err(key, "must be a list of strings")),
        }
    }

    fn string_map(&self, value: Option<&J>, key: &str) -> Result<IndexMap<String, String>, SkillError> {
        match value {
            None | Some(J::Null) => Ok(IndexMap::new()),
            Some(J::Object(m)) => m
                .iter()
                .map(|(k, v)| match scalar_text(v) {
                    Some(s) => Ok((k.clone(), s)),
                    None => Err(self.key_err(&format!("{key}.{k}"), "must be a string")),
                })
                .collect(),
            Some(_) => Err(self.key_err(key, "must be a map of name → string")),
        }
    }

    /// A list of single-key `{logical: path}` maps, `{name, path}` maps, or one map.
    fn canonical_scripts(&self, value: Option<&J>) -> Result<Vec<(String, String)>, SkillError> {
        const KEY: &str = "gap.canonical_scripts";
        let entry = |i: usize, v: &J| -> Result<(String, String), SkillError> {
            let bad = || self.key_err(&format!("{KEY}.{i}"), "must be {logical: path} or {name, path}");
            let m = v.as_object().ok_or_else(bad)?;
            if let (Some(J::String(n)), Some(J::String(p))) = (m.get("name"), m.get("path")) {
                return Ok((n.clone(), p.clone()));
            }
            match m.iter().next() {
                Some((k, J::String(p))) if m.len() == 1 => Ok((k.clone(), p.clone())),
                _ => Err(bad()),
            }
        };
        match value {
            None | Some(J::Null) => Ok(vec![]),
            Some(J::Array(items)) => items.iter().enumerate().map(|(i, v)| entry(i, v)).collect(),
            Some(J::Object(_)) => Ok(self.string_map(value, KEY)?.into_iter().collect()),
            Some(_) => Err(self.key_err(KEY, "must be a list of {logical: path} entries")),
        }
    }

    fn doc_refs(&self, value: Option<&J>, key: &str) -> Result<Vec<DocRef>, SkillError> {
        let entry = |i: usize, v: &J| -> Result<DocRef, SkillError> {
            match v {
                J::String(p) => Ok(DocRef { title: p.clone(), path: p.clone() }),
                J::Object(m) => match (m.get("path").and_then(J::as_str), m.get("title").and_then(J::as_str)) {
                    (Some(p), t) => Ok(DocRef { title: t.unwrap_or(p).to_string(), path: p.to_string() }),
                    (None, _) => Err(self.key_err(&format!("{key}.{i}"), "needs a 'path'")),
                },
                _ => Err(self.key_err(&format!("{key}.{i}"), "must be a path or {title, path}")),
            }
        };
        match value {
            None | Some(J::Null) => Ok(vec![]),
            Some(J::Array(items)) => items.iter().enumerate().map(|(i, v)| entry(i, v)).collect(),
            Some(_) => Err(self.key_err(key, "must be a list of paths or {title, path} entries")),
        }
    }

    /// A list of `{<bundle>.<func>: summary}` maps, or one map.
    fn tool_catalog(&self, value: Option<&J>) -> Result<Vec<(String, String)>, SkillError> {
        match value {
            None | Some(J::Null) => Ok(vec![]),
            Some(J::Object(_)) => Ok(self.string_map(value, "gap.tools")?.into_iter().collect()),
            Some(J::Array(items)) => {
                let mut out = Vec::new();
                for (i, v) in items.iter().enumerate() {
                    match v {
                        J::String(name) => out.push((name.clone(), String::new())),
                        J::Object(_) => out.extend(self.string_map(Some(v), &format!("gap.tools.{i}"))?),
                        _ => return Err(self.key_err(&format!("gap.tools.{i}"), "must be {<bundle>.<func>: summary}")),
                    }
                }
                Ok(out)
            }
            Some(_) => Err(self.key_err("gap.tools", "must be a list of {<bundle>.<func>: summary} entries")),
        }
    }

    fn requires(&self, g: &Map) -> Result<Option<Requires>, SkillError> {
        let m = match g.get("requires") {
            None => return Ok(None),
            Some(J::Null) => return Ok(Some(Requires::default())),
            Some(J::Object(m)) => m,
            Some(_) => return Err(self.key_err("gap.requires", "must be a map {gpu, env, env_any, weights}")),
        };
        if let Some(key) = m.keys().find(|k| !REQUIRES_KEYS.contains(&k.as_str())) {
            return Err(self.key_err(
                &format!("gap.requires.{key}"),
                format!("is not allowed (allowed: {})", REQUIRES_KEYS.join(", ")),
            ));
        }
        let env = self.env_list(m.get("env"), "gap.requires.env")?;
        let env_any = self.env_list(m.get("env_any"), "gap.requires.env_any")?;
        let weights = match m.get("weights") {
            Some(J::String(s)) => vec![s.clone()],
            other => self.string_list(other, "gap.requires.weights")?,
        };
        Ok(Some(Requires { gpu: self.bool(m.get("gpu"), "gap.requires.gpu")?, env, env_any, weights }))
    }

    fn env_list(&self, value: Option<&J>, key: &str) -> Result<Vec<String>, SkillError> {
        let list = self.string_list(value, key)?;
        if list.iter().any(|v| v.trim().is_empty()) {
            return Err(self.key_err(key, "entries must be non-empty variable names"));
        }
        Ok(list)
    }

    fn serving(&self, g: &Map) -> Result<Option<Serving>, SkillError> {
        const KEY: &str = "gap.serving";
        let m = match g.get("serving") {
            None => return Ok(None),
            Some(J::Object(m)) => m,
            Some(J::Null) => return Err(self.key_err(KEY, "must not be null (omit the block to stay in process)")),
            Some(_) => return Err(self.key_err(KEY, "must be a map")),
        };
        if let Some(key) = m.keys().find(|k| !SERVING_KEYS.contains(&k.as_str())) {
            return Err(self.key_err(&format!("{KEY}.{key}"), format!("is not allowed ({})", SERVING_KEYS.join(", "))));
        }
        let command = match m.get("command") {
            Some(J::Array(a)) if !a.is_empty() && a.iter().all(J::is_string) => {
                a.iter().filter_map(|v| v.as_str().map(str::to_string)).collect()
            }
            _ => {
                return Err(self.key_err(
                    "gap.serving.command",
                    "must be a non-empty list of strings (an argv, not a shell string)",
                ));
            }
        };
        let protocol =
            self.opt_string(m.get("protocol"), "gap.serving.protocol")?.unwrap_or_else(|| "in-process".into());
        if !PROTOCOLS.contains(&protocol.as_str()) {
            return Err(
                self.key_err("gap.serving.protocol", format!("'{protocol}' is not one of {}", PROTOCOLS.join(", ")))
            );
        }
        let env = self.string_map(m.get("env"), "gap.serving.env")?.into_iter().collect();
        Ok(Some(Serving {
            command,
            protocol,
            env,
            requires_gpu: self.bool(m.get("requires_gpu"), "gap.serving.requires_gpu")?,
            weights_uri: self.opt_string(m.get("weights_uri"), "gap.serving.weights_uri")?,
        }))
    }
}

/// Strings as they are; numbers and booleans as their text (YAML `yes:` keys and values).
fn scalar_text(v: &J) -> Option<String> {
    match v {
        J::String(s) => Some(s.clone()),
        J::Number(n) => Some(n.to_string()),
        J::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(dir_name: &str, front: &str) -> Result<SkillBundle, SkillError> {
        let dir = PathBuf::from("/reg/skills").join(dir_name);
        parse_bundle(&format!("---\n{front}\n---\nBody.\n"), &dir, BundleKind::Skill)
    }

    fn err(dir_name: &str, front: &str) -> String {
        parse(dir_name, front).expect_err("must fail").to_string()
    }

    #[test]
    fn full_frontmatter_parses() {
        let b = parse(
            "wiping-surfaces",
            "name: wiping-surfaces\ndescription: Wipes. Use when cleaning.\nmetadata: {category: manipulation, tags: [contact]}\n\
             gap:\n  allowed_tools: [robot.get_ee_pose]\n  exit_conditions: {wiped: Done., failed: Raised.}\n  \
             required_inputs: {region_obb: OrientedBoundingBox}\n  canonical_scripts:\n    - stroke_plan: scripts/stroke.rhai\n  \
             requires: {gpu: true, env: [KEY], weights: w.bin}\n  streaming: false\n  tips: Go slow.\n  hard_rules: [Never press hard.]\n  \
             tools:\n    - wiping-surfaces.run: Wipes.\n  examples: [examples/a.json, {title: B, path: examples/b.json}]",
        )
        .expect("parses");
        assert_eq!(b.name, "wiping-surfaces");
        assert_eq!(b.tags, vec!["contact"]);
        assert_eq!(b.gap.exit_conditions.keys().collect::<Vec<_>>(), vec!["wiped", "failed"]);
        assert_eq!(b.gap.canonical_scripts, vec![("stroke_plan".into(), "scripts/stroke.rhai".into())]);
        let r = b.gap.requires.expect("declared");
        assert!(r.gpu && r.env == vec!["KEY"] && r.weights == vec!["w.bin"]);
        assert_eq!(b.gap.examples[1], DocRef { title: "B".into(), path: "examples/b.json".into() });
        assert_eq!(b.gap.tools[0].0, "wiping-surfaces.run");
        assert!(b.warnings.is_empty(), "{:?}", b.warnings);
        assert_eq!(b.body, "Body.\n");
    }

    #[test]
    fn name_rules() {
        assert!(err("x", "description: d").contains("key 'name': is required"));
        assert!(err("Bad_Name", "name: Bad_Name\ndescription: d").contains("lowercase"));
        assert!(err("other", "name: mine\ndescription: d").contains("must equal the directory name 'other'"));
        let long = "a".repeat(65);
        assert!(err(&long, &format!("name: {long}\ndescription: d")).contains("at most 64"));
    }

    #[test]
    fn description_rules() {
        let long = "x".repeat(1025);
        assert!(err("a", &format!("name: a\ndescription: {long}")).contains("at most 1024"));
        let b = parse("a", "name: a\ndescription: Does a thing.").expect("parses");
        assert!(b.warnings[0].contains("Use when"), "{:?}", b.warnings);
    }

    #[test]
    fn errors_name_the_file_and_the_key() {
        let e = err("a", "name: a\ndescription: d\ngap: {requires: {gpus: true}}");
        assert!(e.contains("/reg/skills/a/SKILL.md") && e.contains("key 'gap.requires.gpus'"), "{e}");
        let e = err("a", "name: a\ndescription: d\ngap: {requires: {env: ['']}}");
        assert!(e.contains("gap.requires.env"), "{e}");
        let e = err("a", "name: a\ndescription: d\ngap: {serving: {command: python x.py}}");
        assert!(e.contains("gap.serving.command"), "{e}");
        let e = err("a", "name: a\ndescription: d\ngap: {serving: null}");
        assert!(e.contains("gap.serving"), "{e}");
        let e = err("a", "name: a\ndescription: d\ngap: {exit_conditions: [a, b]}");
        assert!(e.contains("gap.exit_conditions"), "{e}");
    }

    #[test]
    fn legacy_and_misplaced_keys_are_rejected() {
        assert!(err("a", "name: a\ndescription: d\nruntime: python").contains("key 'runtime'"));
        assert!(err("a", "name: a\ndescription: d\ntags: [x]").contains("metadata"));
        assert!(err("a", "name: a\ndescription: d\nexit_conditions: {a: b}").contains("belongs under 'gap:'"));
        assert!(err("a", "name: a\ndescription: d\nkind: tool").contains("key 'kind'"));
        assert!(parse("a", "name: a\ndescription: d\nkind: skill").is_ok());
    }

    #[test]
    fn requires_forms() {
        let none = parse("a", "name: a\ndescription: d").expect("parses");
        assert_eq!(none.gap.requires, None);
        let empty = parse("a", "name: a\ndescription: d\ngap: {requires: {}}").expect("parses");
        assert_eq!(empty.gap.requires, Some(Requires::default()));
        let null = parse("a", "name: a\ndescription: d\ngap: {requires: null}").expect("parses");
        assert_eq!(null.gap.requires, Some(Requires::default()));
    }

    #[test]
    fn malformed_files() {
        let dir = PathBuf::from("/reg/skills/a");
        for text in ["name: a\n", "---\nname: a\n", "---\n[1, 2]\n---\n", "---\nname: [\n---\n"] {
            let e = parse_bundle(text, &dir, BundleKind::Skill).expect_err(text).to_string();
            assert!(e.starts_with("/reg/skills/a/SKILL.md: "), "{e}");
        }
    }
}
