//! The skill registry: bundles in the Agent Skills format, found by path in registry roots.
//!
//! A registry is a directory with up to three bundle roots, `skills/`, `tools/` and
//! `policies/`; the folder decides the bundle's [`BundleKind`]. A bundle is a directory holding a
//! `SKILL.md` (directories without one, or whose name starts with `_`, are skipped). The
//! frontmatter is parsed by [`manifest`]; which registries are read, in which order, is decided
//! by [`discovery`]. [`SkillRegistry::load`] reads them: across registries the first bundle of a
//! name wins and later ones are *shadowed* (with a warning); within one registry a duplicate name
//! is an error. A bundle that does not parse is kept as a [`Failure`] naming the file and key, so
//! `gap skills check` can report it and a `skill:` reference to it explains why it is missing.
//!
//! [`refs`] inlines `{"type": "subgraph", "ref": "skill:<name>"}` nodes into a workflow, and
//! [`readiness`] probes a bundle's `gap.requires` for `gap check`. See `docs/skills.md`.

pub mod discovery;
pub mod manifest;
pub mod refs;
pub mod user_config;

use std::path::{Path, PathBuf};

use indexmap::IndexMap;

pub use discovery::{DiscoveryInputs, Layer, RegistryRoot, discover_roots};
pub use manifest::{GapBlock, Requires, Serving, SkillBundle};

/// Tool, skill or policy: the bundle root a bundle sits in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BundleKind {
    Tool,
    Skill,
    Policy,
}

impl BundleKind {
    /// In the order registries are scanned.
    pub const ALL: [BundleKind; 3] = [BundleKind::Skill, BundleKind::Tool, BundleKind::Policy];

    pub fn as_str(self) -> &'static str {
        match self {
            BundleKind::Tool => "tool",
            BundleKind::Skill => "skill",
            BundleKind::Policy => "policy",
        }
    }

    /// `skill`, `tool` or `policy`.
    pub fn parse(text: &str) -> Option<BundleKind> {
        BundleKind::ALL.into_iter().find(|k| k.as_str() == text)
    }

    /// The bundle root folder of this kind.
    pub fn folder(self) -> &'static str {
        match self {
            BundleKind::Tool => "tools",
            BundleKind::Skill => "skills",
            BundleKind::Policy => "policies",
        }
    }
}

/// Why a bundle or a registry could not be read.
#[derive(Clone, Debug, thiserror::Error, PartialEq, Eq)]
#[non_exhaustive]
pub enum SkillError {
    #[error("{}: key '{key}': {message}", file.display())]
    Key { file: PathBuf, key: String, message: String },
    #[error("{}: {message}", file.display())]
    File { file: PathBuf, message: String },
    #[error("registry {}: {message}", root.display())]
    Registry { root: PathBuf, message: String },
}

/// A bundle skipped because an earlier registry has one of the same name.
#[derive(Clone, Debug)]
pub struct Shadowed {
    pub name: String,
    pub kind: BundleKind,
    pub dir: PathBuf,
    pub registry: String,
    /// The registry whose bundle wins.
    pub by: String,
}

/// A bundle that could not be loaded.
#[derive(Clone, Debug)]
pub struct Failure {
    /// The directory name (the bundle's intended name).
    pub name: String,
    pub kind: BundleKind,
    pub dir: PathBuf,
    pub registry: String,
    pub error: String,
}

/// Every bundle of every registry, after precedence.
#[derive(Clone, Debug, Default)]
pub struct SkillRegistry {
    pub roots: Vec<RegistryRoot>,
    bundles: IndexMap<String, SkillBundle>,
    pub shadowed: Vec<Shadowed>,
    pub failures: Vec<Failure>,
    /// Discovery and shadowing warnings.
    pub warnings: Vec<String>,
}

/// A bundle directory found in a registry root, before it is parsed.
struct Candidate {
    name: String,
    kind: BundleKind,
    dir: PathBuf,
}

/// Bundle directories of one registry, in kind order then name order.
fn candidates(root: &Path) -> Vec<Candidate> {
    let mut out = Vec::new();
    for kind in BundleKind::ALL {
        let Ok(entries) = std::fs::read_dir(root.join(kind.folder())) else { continue };
        let mut dirs: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        dirs.sort();
        for dir in dirs {
            let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
            if dir.is_dir() && !name.starts_with('_') && !name.starts_with('.') && dir.join("SKILL.md").is_file() {
                out.push(Candidate { name, kind, dir });
            }
        }
    }
    out
}

impl SkillRegistry {
    /// Discovers the registry roots from `inputs` and loads them.
    pub fn discover(inputs: &DiscoveryInputs) -> Result<SkillRegistry, SkillError> {
        let (roots, warnings) = discover_roots(inputs)?;
        let mut reg = SkillRegistry::load(roots);
        reg.warnings.splice(0..0, warnings);
        Ok(reg)
    }

    /// [`SkillRegistry::discover`] from the process environment and `--skills` flags.
    pub fn from_env(flags: &[PathBuf]) -> Result<SkillRegistry, SkillError> {
        SkillRegistry::discover(&DiscoveryInputs::from_env(flags))
    }

    /// Loads the bundles of `roots`, the first registry taking precedence.
    pub fn load(roots: Vec<RegistryRoot>) -> SkillRegistry {
        let mut reg = SkillRegistry { roots: roots.clone(), ..Default::default() };
        for root in &roots {
            let mut here: Vec<String> = Vec::new();
            for c in candidates(&root.path) {
                reg.add_candidate(c, &root.name, &mut here);
            }
        }
        reg
    }

    fn owner_of(&self, name: &str) -> Option<&str> {
        self.bundles
            .get(name)
            .map(|b| b.registry.as_str())
            .or_else(|| self.failures.iter().find(|f| f.name == name).map(|f| f.registry.as_str()))
    }

    fn add_candidate(&mut self, c: Candidate, registry: &str, here: &mut Vec<String>) {
        if here.contains(&c.name) {
            let error =
                format!("duplicate bundle name '{}' in registry '{registry}' (another kind folder has it too)", c.name);
            if let Some(first) = self.bundles.shift_remove(&c.name) {
                self.failures.push(Failure {
                    name: first.name,
                    kind: first.kind,
                    dir: first.dir,
                    registry: registry.into(),
                    error: error.clone(),
                });
            }
            self.failures.push(Failure { name: c.name, kind: c.kind, dir: c.dir, registry: registry.into(), error });
            return;
        }
        if let Some(by) = self.owner_of(&c.name).map(str::to_string) {
            self.warnings.push(format!(
                "bundle '{}' in registry '{registry}' ({}) is shadowed by registry '{by}'",
                c.name,
                c.dir.display()
            ));
            self.shadowed.push(Shadowed { name: c.name, kind: c.kind, dir: c.dir, registry: registry.into(), by });
            return;
        }
        here.push(c.name.clone());
        match manifest::read_bundle(&c.dir, c.kind) {
            Ok(mut b) => {
                b.registry = registry.to_string();
                self.bundles.insert(b.name.clone(), b);
            }
            Err(e) => self.failures.push(Failure {
                name: c.name,
                kind: c.kind,
                dir: c.dir,
                registry: registry.into(),
                error: e.to_string(),
            }),
        }
    }

    /// The bundle called `name`.
    pub fn get(&self, name: &str) -> Option<&SkillBundle> {
        self.bundles.get(name)
    }

    /// The load failure of the bundle called `name`.
    pub fn failure(&self, name: &str) -> Option<&Failure> {
        self.failures.iter().find(|f| f.name == name)
    }

    /// Every loaded bundle, in precedence and directory order.
    pub fn bundles(&self) -> impl Iterator<Item = &SkillBundle> {
        self.bundles.values()
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.bundles.keys().map(String::as_str)
    }

    /// Whether nothing was found at all (no bundle, no failure).
    pub fn is_empty(&self) -> bool {
        self.bundles.is_empty() && self.failures.is_empty()
    }

    /// The roots as `name (path)`, for messages.
    pub fn describe_roots(&self) -> String {
        if self.roots.is_empty() {
            return "no registry".into();
        }
        self.roots.iter().map(|r| format!("{} ({})", r.name, r.path.display())).collect::<Vec<_>>().join(", ")
    }
}

/// What `gap check` knows about the machine.
pub struct Probe<'a> {
    pub gpu: bool,
    pub env: &'a dyn Fn(&str) -> Option<String>,
}

/// Whether a bundle can run here, and why not.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Readiness {
    pub ready: bool,
    pub reasons: Vec<String>,
}

/// Probes `bundle`'s `gap.requires` (and `gap.serving.requires_gpu`) against `probe`.
pub fn readiness(bundle: &SkillBundle, probe: &Probe<'_>) -> Readiness {
    let mut reasons = Vec::new();
    let set = |v: &String| (probe.env)(v).is_some_and(|x| !x.is_empty());
    let requires = bundle.gap.requires.clone().unwrap_or_default();
    let needs_gpu = requires.gpu || bundle.gap.serving.as_ref().is_some_and(|s| s.requires_gpu);
    if needs_gpu && !probe.gpu {
        reasons.push("needs a GPU (none found)".to_string());
    }
    for v in requires.env.iter().filter(|v| !set(v)) {
        reasons.push(format!("env {v} is not set"));
    }
    if !requires.env_any.is_empty() && !requires.env_any.iter().any(set) {
        reasons.push(format!("set one of {}", requires.env_any.join(", ")));
    }
    for w in &requires.weights {
        if !bundle.dir.join(w).exists() {
            reasons.push(format!("weights '{w}' not found"));
        }
    }
    Readiness { ready: reasons.is_empty(), reasons }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundle(root: &Path, kind: &str, name: &str, front: &str) {
        let dir = root.join(kind).join(name);
        std::fs::create_dir_all(&dir).expect("mkdir");
        std::fs::write(
            dir.join("SKILL.md"),
            format!("---\nname: {name}\ndescription: D. Use when testing.\n{front}---\n"),
        )
        .expect("write");
    }

    fn root(path: &Path, name: &str) -> RegistryRoot {
        RegistryRoot { name: name.into(), path: path.into(), layer: Layer::Flag }
    }

    #[test]
    fn kinds_shadowing_duplicates_and_failures() {
        let t = tempfile::tempdir().expect("tmp");
        let (a, b) = (t.path().join("a"), t.path().join("b"));
        bundle(&a, "skills", "grasping", "");
        bundle(&a, "tools", "geometry", "");
        bundle(&a, "skills", "twin", "");
        bundle(&a, "policies", "twin", "");
        bundle(&b, "skills", "grasping", "");
        bundle(&b, "policies", "pi-zero", "gap: {requires: {bogus: 1}}\n");
        std::fs::create_dir_all(a.join("skills/_draft")).expect("mkdir");
        std::fs::write(a.join("skills/_draft/SKILL.md"), "broken").expect("write");
        let reg = SkillRegistry::load(vec![root(&a, "a"), root(&b, "b")]);
        let kinds: Vec<_> = reg.bundles().map(|b| (b.name.as_str(), b.kind, b.registry.as_str())).collect();
        assert_eq!(kinds, vec![("grasping", BundleKind::Skill, "a"), ("geometry", BundleKind::Tool, "a")]);
        assert_eq!(reg.shadowed.len(), 1);
        assert_eq!((reg.shadowed[0].registry.as_str(), reg.shadowed[0].by.as_str()), ("b", "a"));
        assert!(reg.warnings.iter().any(|w| w.contains("shadowed")));
        let twins: Vec<_> = reg.failures.iter().filter(|f| f.name == "twin").collect();
        assert_eq!(twins.len(), 2);
        assert!(twins[0].error.contains("duplicate"));
        let pi = reg.failure("pi-zero").expect("failed");
        assert!(pi.error.contains("SKILL.md") && pi.error.contains("gap.requires.bogus"), "{}", pi.error);
    }

    #[test]
    fn readiness_explains() {
        let t = tempfile::tempdir().expect("tmp");
        bundle(t.path(), "tools", "vlm", "gap:\n  requires: {gpu: true, env: [A], env_any: [B, C], weights: w.bin}\n");
        let reg = SkillRegistry::load(vec![root(t.path(), "t")]);
        let b = reg.get("vlm").expect("loaded");
        let none = |_: &str| None;
        let r = readiness(b, &Probe { gpu: false, env: &none });
        assert!(!r.ready);
        assert_eq!(r.reasons.len(), 4, "{:?}", r.reasons);
        std::fs::write(b.dir.join("w.bin"), "x").expect("write");
        let all = |_: &str| Some("1".to_string());
        assert_eq!(readiness(b, &Probe { gpu: true, env: &all }), Readiness { ready: true, reasons: vec![] });
    }
}
