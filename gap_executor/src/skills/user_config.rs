//! Editing the user registry file (`$XDG_CONFIG_HOME/gap/registries.toml`): what
//! `gap registry add/remove/list` change. The file is a list of `[[registry]] name = "..."
//! path = "..."` entries in precedence order; [`super::discovery`] reads it.

use std::path::{Path, PathBuf};

use super::BundleKind;
use super::manifest::valid_name;

/// One `[[registry]]` entry.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RegistryEntry {
    pub name: String,
    pub path: PathBuf,
}

#[derive(Default, serde::Serialize, serde::Deserialize)]
struct File {
    #[serde(default)]
    registry: Vec<RegistryEntry>,
}

/// Why the user registry file could not be changed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UserConfigError {
    #[error("registry name '{0}' is invalid: lowercase letters, digits and single hyphens")]
    BadName(String),
    #[error("a registry named '{0}' is already configured")]
    Duplicate(String),
    #[error("no registry named '{0}' is configured")]
    Unknown(String),
    #[error("{0} is not a directory")]
    NotADirectory(PathBuf),
    #[error("{0} already holds a skills/ or tools/ folder")]
    AlreadyARegistry(PathBuf),
    #[error("{file}: {message}")]
    Io { file: PathBuf, message: String },
}

fn io(file: &Path, e: impl std::fmt::Display) -> UserConfigError {
    UserConfigError::Io { file: file.to_path_buf(), message: e.to_string() }
}

/// The configured entries, in precedence order (a missing file has none).
pub fn entries(file: &Path) -> Result<Vec<RegistryEntry>, UserConfigError> {
    match std::fs::read_to_string(file) {
        Ok(text) => toml::from_str::<File>(&text).map(|f| f.registry).map_err(|e| io(file, e)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(vec![]),
        Err(e) => Err(io(file, e)),
    }
}

fn save(file: &Path, registry: Vec<RegistryEntry>) -> Result<(), UserConfigError> {
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    }
    let text = toml::to_string_pretty(&File { registry }).map_err(|e| io(file, e))?;
    std::fs::write(file, text).map_err(|e| io(file, e))
}

/// Appends a registry (lowest precedence of the configured ones). The path is stored absolute.
pub fn add(file: &Path, name: &str, path: &Path) -> Result<RegistryEntry, UserConfigError> {
    if !valid_name(name) {
        return Err(UserConfigError::BadName(name.to_string()));
    }
    if !path.is_dir() {
        return Err(UserConfigError::NotADirectory(path.to_path_buf()));
    }
    let mut registry = entries(file)?;
    if registry.iter().any(|e| e.name == name) {
        return Err(UserConfigError::Duplicate(name.to_string()));
    }
    let entry = RegistryEntry { name: name.to_string(), path: path.canonicalize().map_err(|e| io(path, e))? };
    registry.push(entry.clone());
    save(file, registry)?;
    Ok(entry)
}

/// Removes the registry called `name`.
pub fn remove(file: &Path, name: &str) -> Result<RegistryEntry, UserConfigError> {
    let mut registry = entries(file)?;
    let index =
        registry.iter().position(|e| e.name == name).ok_or_else(|| UserConfigError::Unknown(name.to_string()))?;
    let removed = registry.remove(index);
    save(file, registry)?;
    Ok(removed)
}

/// Creates an empty registry at `dir`: `skills/`, `tools/`, `policies/` and a README.
pub fn init(dir: &Path) -> Result<(), UserConfigError> {
    if ["skills", "tools"].iter().any(|f| dir.join(f).exists()) {
        return Err(UserConfigError::AlreadyARegistry(dir.to_path_buf()));
    }
    for kind in BundleKind::ALL {
        let root = dir.join(kind.folder());
        std::fs::create_dir_all(&root).map_err(|e| io(&root, e))?;
    }
    let readme = dir.join("README.md");
    if !readme.exists() {
        let text = "# gap skill registry\n\nBundles live in `skills/<name>/`, `tools/<name>/` and `policies/<name>/`, each \
                    with a `SKILL.md`. Make this registry visible with `gap registry add <this dir>`; see \
                    docs/skills.md of gap for the bundle format.\n";
        std::fs::write(&readme, text).map_err(|e| io(&readme, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn add_list_remove_round_trip() {
        let t = tempfile::tempdir().unwrap();
        let file = t.path().join("cfg/gap/registries.toml");
        let reg = t.path().join("my-skills");
        init(&reg).unwrap();
        assert!(reg.join("skills").is_dir() && reg.join("policies").is_dir());
        assert!(matches!(init(&reg), Err(UserConfigError::AlreadyARegistry(_))));

        add(&file, "mine", &reg).unwrap();
        assert!(matches!(add(&file, "mine", &reg), Err(UserConfigError::Duplicate(_))));
        assert!(matches!(add(&file, "Bad_Name", &reg), Err(UserConfigError::BadName(_))));
        assert!(matches!(add(&file, "other", &t.path().join("nope")), Err(UserConfigError::NotADirectory(_))));
        let listed = entries(&file).unwrap();
        assert_eq!(listed.len(), 1);
        assert_eq!(listed[0].name, "mine");
        assert!(listed[0].path.is_absolute());

        remove(&file, "mine").unwrap();
        assert!(entries(&file).unwrap().is_empty());
        assert!(matches!(remove(&file, "mine"), Err(UserConfigError::Unknown(_))));
    }

    #[test]
    fn the_file_is_what_discovery_reads() {
        let t = tempfile::tempdir().unwrap();
        let file = t.path().join("gap/registries.toml");
        let reg = t.path().join("reg");
        init(&reg).unwrap();
        std::fs::create_dir_all(reg.join("skills/demo-skill")).unwrap();
        add(&file, "demo", &reg).unwrap();
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(text.contains("[[registry]]") && text.contains("name = \"demo\""), "{text}");
    }
}
