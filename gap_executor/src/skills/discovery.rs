//! Which registry roots to read, in precedence order (`shared/spec/tools-and-skills.md` §5).
//!
//! 1. `--skills PATH` (repeatable): a full override, paths taken as they are.
//! 2. `GAP_SKILLS_PATH` (OS path-separator list): a full override; every entry must be a
//!    registry (a directory with a populated `skills/`, `tools/` or `policies/` root).
//! 3. The user registry file `$XDG_CONFIG_HOME/gap/registries.toml` (default
//!    `~/.config/gap/registries.toml`): `[[registry]] name = "...", path = "..."` entries.
//! 4. The repository's shipped `skills/` directory.
//!
//! Layers 3 and 4 merge, deduplicated by resolved path. Everything here is a pure function of
//! [`DiscoveryInputs`]; [`DiscoveryInputs::from_env`] reads the process environment.

use std::path::{Path, PathBuf};

use super::{BundleKind, SkillError};

/// Where a registry root came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layer {
    Flag,
    EnvPath,
    UserConfig,
    Shipped,
}

impl Layer {
    pub fn as_str(self) -> &'static str {
        match self {
            Layer::Flag => "--skills",
            Layer::EnvPath => "GAP_SKILLS_PATH",
            Layer::UserConfig => "user registries.toml",
            Layer::Shipped => "shipped",
        }
    }
}

/// One registry: a directory with `skills/`, `tools/` and/or `policies/` roots.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RegistryRoot {
    pub name: String,
    pub path: PathBuf,
    pub layer: Layer,
}

/// The values discovery depends on.
#[derive(Clone, Debug, Default)]
pub struct DiscoveryInputs {
    /// `--skills` paths, in order.
    pub flags: Vec<PathBuf>,
    /// The value of `GAP_SKILLS_PATH`.
    pub env_path: Option<String>,
    /// `XDG_CONFIG_HOME`.
    pub config_home: Option<PathBuf>,
    /// `HOME`.
    pub home: Option<PathBuf>,
    /// The shipped registry (the repository's `skills/`), if there is one.
    pub shipped: Option<PathBuf>,
}

/// The shipped registry of this checkout: `<repo>/skills`.
pub fn shipped_registry() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).parent()?.join("skills");
    dir.is_dir().then_some(dir)
}

impl DiscoveryInputs {
    /// Reads `GAP_SKILLS_PATH`, `XDG_CONFIG_HOME` and `HOME` from the process environment.
    pub fn from_env(flags: &[PathBuf]) -> Self {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        DiscoveryInputs {
            flags: flags.to_vec(),
            env_path: var("GAP_SKILLS_PATH"),
            config_home: var("XDG_CONFIG_HOME").map(PathBuf::from),
            home: var("HOME").map(PathBuf::from),
            shipped: shipped_registry(),
        }
    }

    /// The user registry file.
    pub fn user_config_file(&self) -> Option<PathBuf> {
        let base = self.config_home.clone().or_else(|| self.home.as_ref().map(|h| h.join(".config")))?;
        Some(base.join("gap").join("registries.toml"))
    }
}

/// Whether `dir` has at least one bundle root with a subdirectory in it.
pub fn is_populated_registry(dir: &Path) -> bool {
    BundleKind::ALL.iter().any(|k| {
        std::fs::read_dir(dir.join(k.folder()))
            .map(|mut entries| entries.any(|e| e.is_ok_and(|e| e.path().is_dir())))
            .unwrap_or(false)
    })
}

/// A registry name from a directory: lowercase, other characters turned into hyphens.
fn name_from_dir(path: &Path) -> String {
    let raw = path.file_name().and_then(|n| n.to_str()).unwrap_or("registry").to_lowercase();
    let cleaned: String = raw.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '-' }).collect();
    let parts: Vec<&str> = cleaned.split('-').filter(|p| !p.is_empty()).collect();
    if parts.is_empty() { "registry".into() } else { parts.join("-") }
}

/// Gives clashing names `-2`, `-3`, … in order.
fn dedupe_names(roots: &mut [RegistryRoot]) {
    let mut taken: Vec<String> = Vec::new();
    for root in roots.iter_mut() {
        let base = root.name.clone();
        let mut n = 1;
        while taken.contains(&root.name) {
            n += 1;
            root.name = format!("{base}-{n}");
        }
        taken.push(root.name.clone());
    }
}

/// The registry roots to read, in precedence order, plus warnings about skipped entries.
pub fn discover_roots(inputs: &DiscoveryInputs) -> Result<(Vec<RegistryRoot>, Vec<String>), SkillError> {
    let mut warnings = Vec::new();
    let mut roots = if !inputs.flags.is_empty() {
        flag_roots(&inputs.flags)?
    } else if let Some(list) = &inputs.env_path {
        env_roots(list)?
    } else {
        let mut merged = inputs.user_config_file().map(|f| config_roots(&f, &mut warnings)).unwrap_or_default();
        if let Some(shipped) = &inputs.shipped {
            merged.push(RegistryRoot { name: "shipped".into(), path: shipped.clone(), layer: Layer::Shipped });
        }
        dedupe_paths(merged)
    };
    dedupe_names(&mut roots);
    Ok((roots, warnings))
}

fn flag_roots(flags: &[PathBuf]) -> Result<Vec<RegistryRoot>, SkillError> {
    flags
        .iter()
        .map(|p| {
            if !p.is_dir() {
                return Err(SkillError::Registry { root: p.clone(), message: "--skills: not a directory".into() });
            }
            Ok(RegistryRoot { name: name_from_dir(p), path: p.clone(), layer: Layer::Flag })
        })
        .collect()
}

fn env_roots(list: &str) -> Result<Vec<RegistryRoot>, SkillError> {
    std::env::split_paths(list)
        .filter(|p| !p.as_os_str().is_empty())
        .map(|p| {
            if !is_populated_registry(&p) {
                return Err(SkillError::Registry {
                    root: p,
                    message: "GAP_SKILLS_PATH entry is not a registry (no populated skills/, tools/ or policies/)"
                        .into(),
                });
            }
            Ok(RegistryRoot { name: name_from_dir(&p), path: p, layer: Layer::EnvPath })
        })
        .collect()
}

#[derive(serde::Deserialize)]
struct ConfigFile {
    #[serde(default)]
    registry: Vec<toml::Value>,
}

/// Entries of the user registry file; a missing file is empty, bad entries are skipped.
fn config_roots(file: &Path, warnings: &mut Vec<String>) -> Vec<RegistryRoot> {
    let Ok(text) = std::fs::read_to_string(file) else { return vec![] };
    let parsed: ConfigFile = match toml::from_str(&text) {
        Ok(c) => c,
        Err(e) => {
            warnings.push(format!("{}: not readable as TOML, ignored: {e}", file.display()));
            return vec![];
        }
    };
    let base = file.parent().unwrap_or(Path::new("."));
    let mut roots = Vec::new();
    for (i, entry) in parsed.registry.iter().enumerate() {
        let Some(path) = entry.get("path").and_then(toml::Value::as_str) else {
            warnings.push(format!("{}: registry[{i}] has no 'path'; skipped", file.display()));
            continue;
        };
        let path = base.join(path);
        if !path.is_dir() {
            warnings.push(format!("{}: registry[{i}] {} is not a directory; skipped", file.display(), path.display()));
            continue;
        }
        let name = match entry.get("name").and_then(toml::Value::as_str) {
            Some(n) if super::manifest::valid_name(n) => n.to_string(),
            Some(n) => {
                warnings
                    .push(format!("{}: registry[{i}] name '{n}' is invalid; using the directory name", file.display()));
                name_from_dir(&path)
            }
            None => name_from_dir(&path),
        };
        roots.push(RegistryRoot { name, path, layer: Layer::UserConfig });
    }
    roots
}

fn dedupe_paths(roots: Vec<RegistryRoot>) -> Vec<RegistryRoot> {
    let mut seen: Vec<PathBuf> = Vec::new();
    roots
        .into_iter()
        .filter(|r| {
            let key = r.path.canonicalize().unwrap_or_else(|_| r.path.clone());
            let fresh = !seen.contains(&key);
            seen.push(key);
            fresh
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn registry(parent: &Path, name: &str) -> PathBuf {
        let dir = parent.join(name);
        std::fs::create_dir_all(dir.join("skills").join("some-skill")).expect("mkdir");
        dir
    }

    #[test]
    fn flags_override_everything() {
        let t = tempfile::tempdir().expect("tmp");
        let a = registry(t.path(), "a");
        let inputs = DiscoveryInputs {
            flags: vec![a.clone()],
            env_path: Some(registry(t.path(), "b").display().to_string()),
            shipped: Some(registry(t.path(), "s")),
            ..Default::default()
        };
        let (roots, _) = discover_roots(&inputs).expect("ok");
        assert_eq!(roots, vec![RegistryRoot { name: "a".into(), path: a, layer: Layer::Flag }]);
        let missing = DiscoveryInputs { flags: vec![t.path().join("nope")], ..Default::default() };
        assert!(discover_roots(&missing).is_err());
    }

    #[test]
    fn env_path_overrides_config_and_shipped_and_must_be_valid() {
        let t = tempfile::tempdir().expect("tmp");
        let b = registry(t.path(), "b");
        let c = registry(t.path(), "c");
        let list = std::env::join_paths([&b, &c]).expect("join").into_string().expect("utf8");
        let inputs =
            DiscoveryInputs { env_path: Some(list), shipped: Some(registry(t.path(), "s")), ..Default::default() };
        let (roots, _) = discover_roots(&inputs).expect("ok");
        assert_eq!(roots.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(), vec!["b", "c"]);
        std::fs::create_dir_all(t.path().join("empty")).expect("mkdir");
        let bad =
            DiscoveryInputs { env_path: Some(t.path().join("empty").display().to_string()), ..Default::default() };
        assert!(discover_roots(&bad).expect_err("invalid").to_string().contains("GAP_SKILLS_PATH"));
    }

    #[test]
    fn user_config_comes_before_shipped_and_dedupes() {
        let t = tempfile::tempdir().expect("tmp");
        let mine = registry(t.path(), "mine");
        let shipped = registry(t.path(), "skills");
        let cfg = t.path().join("cfg").join("gap");
        std::fs::create_dir_all(&cfg).expect("mkdir");
        std::fs::write(
            cfg.join("registries.toml"),
            format!(
                "[[registry]]\nname = \"my-reg\"\npath = \"{}\"\n[[registry]]\npath = \"{}\"\n[[registry]]\nname = \"x\"\n[[registry]]\npath = \"/does/not/exist\"\n",
                mine.display(),
                shipped.display()
            ),
        )
        .expect("write");
        let inputs = DiscoveryInputs {
            config_home: Some(t.path().join("cfg")),
            shipped: Some(shipped.clone()),
            ..Default::default()
        };
        let (roots, warnings) = discover_roots(&inputs).expect("ok");
        let names: Vec<_> = roots.iter().map(|r| (r.name.as_str(), r.layer)).collect();
        assert_eq!(names, vec![("my-reg", Layer::UserConfig), ("skills", Layer::UserConfig)]);
        assert_eq!(warnings.len(), 2, "{warnings:?}");
    }

    #[test]
    fn config_file_location_and_bad_toml() {
        let inputs = DiscoveryInputs { home: Some("/home/u".into()), ..Default::default() };
        assert_eq!(inputs.user_config_file(), Some(PathBuf::from("/home/u/.config/gap/registries.toml")));
        let t = tempfile::tempdir().expect("tmp");
        std::fs::create_dir_all(t.path().join("gap")).expect("mkdir");
        std::fs::write(t.path().join("gap/registries.toml"), "[[registry\n").expect("write");
        let inputs = DiscoveryInputs { config_home: Some(t.path().into()), ..Default::default() };
        let (roots, warnings) = discover_roots(&inputs).expect("ok");
        assert!(roots.is_empty() && warnings[0].contains("TOML"), "{warnings:?}");
    }

    #[test]
    fn clashing_names_get_suffixes() {
        let t = tempfile::tempdir().expect("tmp");
        let a = registry(&t.path().join("1"), "reg");
        let b = registry(&t.path().join("2"), "reg");
        let (roots, _) = discover_roots(&DiscoveryInputs { flags: vec![a, b], ..Default::default() }).expect("ok");
        assert_eq!(roots.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(), vec!["reg", "reg-2"]);
    }
}
