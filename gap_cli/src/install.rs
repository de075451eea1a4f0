//! `gap skills install PATH|ARCHIVE [--registry DIR] [--kind K] [--force]`: copies a bundle
//! into a registry after checking it.
//!
//! The source is a bundle directory, or a `.zip` / `.tar.gz` / `.tgz` archive holding one
//! (`SKILL.md` at the top, in one top-level directory, or under `<kind folder>/<name>/`). The
//! bundle must pass `gap skills check`; its kind is its parent folder's, else its frontmatter
//! `kind`, else `--kind`. The registry is `--registry DIR`, else the first one in the user
//! registry file (`gap registry list`). A bundle of the same name already in the registry (in any
//! kind folder) is an error unless `--force`, which replaces it. The copy lands under a hidden
//! name and is renamed into place, so a failed install never leaves a half bundle that loads.

use std::io::Read as _;
use std::path::{Component, Path, PathBuf};

use gap_executor::skills::discovery::DiscoveryInputs;
use gap_executor::skills::manifest::{kind_of_dir, read_bundle};
use gap_executor::skills::user_config;
use gap_executor::skills::{BundleKind, SkillBundle};

/// Folders never copied into a registry.
const SKIPPED: [&str; 5] = [".git", "__pycache__", ".venv", "node_modules", "target"];

/// Why an install did not happen; the exit code is 1 except for usage errors (2).
#[derive(Debug)]
pub struct InstallError {
    pub message: String,
    pub usage: bool,
}

fn failed(message: impl Into<String>) -> InstallError {
    InstallError { message: message.into(), usage: false }
}

fn usage(message: impl Into<String>) -> InstallError {
    InstallError { message: message.into(), usage: true }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> InstallError + '_ {
    move |e| failed(format!("{}: {e}", path.display()))
}

/// A bundle's `gap skills check` findings: errors, then warnings.
pub type Problems = (Vec<String>, Vec<String>);

/// What was installed.
pub struct Installed {
    pub name: String,
    pub kind: BundleKind,
    pub dir: PathBuf,
    pub replaced: Vec<PathBuf>,
    pub warnings: Vec<String>,
}

/// The registry to install into: `--registry`, else the first configured user registry.
pub fn target_registry(flag: Option<&Path>) -> Result<PathBuf, InstallError> {
    if let Some(dir) = flag {
        return if dir.is_dir() {
            Ok(dir.to_path_buf())
        } else {
            Err(usage(format!(
                "--registry {}: not a directory (create one with `gap registry init DIR`)",
                dir.display()
            )))
        };
    }
    let file = DiscoveryInputs::from_env(&[])
        .user_config_file()
        .ok_or_else(|| usage("neither XDG_CONFIG_HOME nor HOME is set; pass --registry DIR"))?;
    let entries = user_config::entries(&file).map_err(|e| failed(e.to_string()))?;
    let first = entries.into_iter().next().ok_or_else(|| {
        usage(format!(
            "no user registry is configured in {}; create one with `gap registry init DIR --add`, or pass --registry DIR",
            file.display()
        ))
    })?;
    if !first.path.is_dir() {
        return Err(failed(format!("user registry '{}' ({}) is not a directory", first.name, first.path.display())));
    }
    Ok(first.path)
}

enum Archive {
    Zip,
    TarGz,
}

fn archive_kind(path: &Path) -> Option<Archive> {
    let name = path.file_name()?.to_str()?.to_ascii_lowercase();
    if name.ends_with(".zip") {
        Some(Archive::Zip)
    } else if name.ends_with(".tar.gz") || name.ends_with(".tgz") {
        Some(Archive::TarGz)
    } else {
        None
    }
}

/// A relative path without `..`, root or prefix components (archive entries must stay inside).
fn safe_relative(path: &Path) -> Option<PathBuf> {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::Normal(p) => out.push(p),
            Component::CurDir => {}
            _ => return None,
        }
    }
    (!out.as_os_str().is_empty()).then_some(out)
}

fn unpack_zip(archive: &Path, into: &Path) -> Result<(), InstallError> {
    let file = std::fs::File::open(archive).map_err(io(archive))?;
    let mut zip =
        zip::ZipArchive::new(file).map_err(|e| failed(format!("{}: not a zip archive: {e}", archive.display())))?;
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| failed(format!("{}: {e}", archive.display())))?;
        let Some(relative) = entry.enclosed_name().and_then(|p| safe_relative(&p)) else {
            return Err(failed(format!("{}: entry '{}' leaves the archive", archive.display(), entry.name())));
        };
        let out = into.join(relative);
        if entry.is_dir() {
            std::fs::create_dir_all(&out).map_err(io(&out))?;
            continue;
        }
        if entry.is_symlink() {
            continue;
        }
        if let Some(parent) = out.parent() {
            std::fs::create_dir_all(parent).map_err(io(parent))?;
        }
        let mut bytes = Vec::new();
        entry.read_to_end(&mut bytes).map_err(|e| failed(format!("{}: {}: {e}", archive.display(), entry.name())))?;
        std::fs::write(&out, bytes).map_err(io(&out))?;
    }
    Ok(())
}

fn unpack_tar_gz(archive: &Path, into: &Path) -> Result<(), InstallError> {
    let file = std::fs::File::open(archive).map_err(io(archive))?;
    let mut tar = tar::Archive::new(flate2::read::GzDecoder::new(file));
    let bad = |e: std::io::Error| failed(format!("{}: not a readable .tar.gz: {e}", archive.display()));
    for entry in tar.entries().map_err(bad)? {
        let mut entry = entry.map_err(bad)?;
        let kind = entry.header().entry_type();
        if !(kind.is_file() || kind.is_dir()) {
            continue; // links, devices: never unpacked
        }
        let path = entry.path().map_err(bad)?.into_owned();
        if safe_relative(&path).is_none() {
            return Err(failed(format!("{}: entry '{}' leaves the archive", archive.display(), path.display())));
        }
        // unpack_in refuses anything that would land outside `into`.
        entry.unpack_in(into).map_err(bad)?;
    }
    Ok(())
}

/// The one bundle directory inside an unpacked archive at `root`: `root` itself (moved to a
/// directory named after the frontmatter's `name`), its single top-level directory, or a single
/// `<kind folder>/<name>/`.
fn bundle_in(root: &Path, archive: &Path) -> Result<PathBuf, InstallError> {
    if root.join("SKILL.md").is_file() {
        let text = std::fs::read_to_string(root.join("SKILL.md")).map_err(io(root))?;
        let name = frontmatter_name(&text)
            .ok_or_else(|| failed(format!("{}: SKILL.md: key 'name': is required", archive.display())))?;
        if !gap_executor::skills::manifest::valid_name(&name) {
            return Err(failed(format!(
                "{}: SKILL.md: key 'name': '{name}' must be lowercase letters, digits and single hyphens",
                archive.display()
            )));
        }
        let named = root.with_file_name(&name);
        std::fs::rename(root, &named).map_err(io(&named))?;
        return Ok(named);
    }
    let dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(io(root))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && !SKIPPED.iter().any(|s| p.ends_with(s)))
        .collect();
    match dirs.as_slice() {
        [one] if one.join("SKILL.md").is_file() => Ok(one.clone()),
        [one] => bundle_in_kind_folder(one).ok_or_else(|| no_bundle(archive)),
        _ => Err(no_bundle(archive)),
    }
}

fn bundle_in_kind_folder(dir: &Path) -> Option<PathBuf> {
    let folder = dir.file_name()?.to_str()?;
    BundleKind::ALL.iter().find(|k| k.folder() == folder)?;
    let mut bundles =
        std::fs::read_dir(dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.join("SKILL.md").is_file());
    let first = bundles.next()?;
    bundles.next().is_none().then_some(first)
}

fn no_bundle(archive: &Path) -> InstallError {
    failed(format!(
        "{}: no bundle found: the archive must hold SKILL.md at its top, in one top-level directory, or under one <skills|tools|policies>/<name>/",
        archive.display()
    ))
}

/// The `name:` of a frontmatter, without validating the rest.
fn frontmatter_name(text: &str) -> Option<String> {
    let (front, _) = gap_executor::bundle::split_frontmatter(text).ok()?;
    let yaml: serde_json::Value = serde_yaml_ng::from_str(front).ok()?;
    yaml.get("name")?.as_str().map(str::to_string)
}

/// Copies `from` into `to` (which must not exist), skipping [`SKIPPED`] folders; symlinks to
/// files are copied as files, symlinks to directories are skipped (with a warning).
fn copy_tree(from: &Path, to: &Path, warnings: &mut Vec<String>) -> Result<(), InstallError> {
    std::fs::create_dir_all(to).map_err(io(to))?;
    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(from).map_err(io(from))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for path in entries {
        let Some(name) = path.file_name() else { continue };
        let meta = std::fs::symlink_metadata(&path).map_err(io(&path))?;
        let target = to.join(name);
        if meta.is_dir() {
            if SKIPPED.iter().any(|s| name == *s) {
                continue;
            }
            copy_tree(&path, &target, warnings)?;
        } else if meta.file_type().is_symlink() {
            if path.is_file() {
                std::fs::copy(&path, &target).map_err(io(&path))?;
            } else {
                warnings.push(format!("{}: a symlink that is not to a file; not copied", path.display()));
            }
        } else {
            std::fs::copy(&path, &target).map_err(io(&path))?;
        }
    }
    Ok(())
}

/// Reads and checks the bundle at `dir`, its kind from the folder, the frontmatter or `kind`.
fn checked_bundle(
    dir: &Path,
    kind: Option<BundleKind>,
    check: &dyn Fn(&SkillBundle) -> Problems,
) -> Result<(SkillBundle, Vec<String>), InstallError> {
    let kind = match (kind_of_dir(dir), kind) {
        (Ok(found), Some(flag)) if found != flag => {
            return Err(usage(format!(
                "{} is a {} bundle (its folder or its frontmatter 'kind' says so), not --kind {}",
                dir.display(),
                found.as_str(),
                flag.as_str()
            )));
        }
        (Ok(found), _) => found,
        (Err(_), Some(flag)) => flag,
        (Err(e), None) => return Err(failed(format!("{e} (or pass --kind)"))),
    };
    let bundle = read_bundle(dir, kind).map_err(|e| failed(format!("the bundle does not load: {e}")))?;
    let (errors, warnings) = check(&bundle);
    if !errors.is_empty() {
        return Err(failed(format!(
            "bundle '{}' fails gap skills check, not installed:\n  {}",
            bundle.name,
            errors.join("\n  ")
        )));
    }
    Ok((bundle, warnings))
}

/// Installs `source` into `registry`. `check` returns a bundle's errors and warnings (the
/// `gap skills check` rules).
pub fn install(
    source: &Path,
    registry: &Path,
    kind: Option<BundleKind>,
    force: bool,
    check: &dyn Fn(&SkillBundle) -> Problems,
) -> Result<Installed, InstallError> {
    let unpacked = tempfile::tempdir().map_err(|e| failed(format!("cannot create a temporary directory: {e}")))?;
    let dir = if source.is_dir() {
        if !source.join("SKILL.md").is_file() {
            return Err(usage(format!("{} has no SKILL.md: not a bundle directory", source.display())));
        }
        source.canonicalize().map_err(io(source))?
    } else if source.is_file() {
        let root = unpacked.path().join("unpacked");
        std::fs::create_dir_all(&root).map_err(io(&root))?;
        match archive_kind(source) {
            Some(Archive::Zip) => unpack_zip(source, &root)?,
            Some(Archive::TarGz) => unpack_tar_gz(source, &root)?,
            None => return Err(usage(format!("{}: not a directory, .zip, .tar.gz or .tgz", source.display()))),
        }
        bundle_in(&root, source)?
    } else {
        return Err(usage(format!("{}: no such file or directory", source.display())));
    };
    let (bundle, mut warnings) = checked_bundle(&dir, kind, check)?;
    let existing: Vec<PathBuf> =
        BundleKind::ALL.iter().map(|k| registry.join(k.folder()).join(&bundle.name)).filter(|p| p.exists()).collect();
    if !existing.is_empty() && !force {
        let shown: Vec<String> = existing.iter().map(|p| p.display().to_string()).collect();
        return Err(failed(format!(
            "registry {} already has a bundle named '{}' ({}); pass --force to replace it",
            registry.display(),
            bundle.name,
            shown.join(", ")
        )));
    }
    let target = registry.join(bundle.kind.folder()).join(&bundle.name);
    if let Ok(same) = dir.canonicalize()
        && target.canonicalize().is_ok_and(|t| t == same)
    {
        return Err(usage(format!("{} is already installed there (it is the source)", target.display())));
    }
    let staging = registry.join(bundle.kind.folder()).join(format!(".{}.installing", bundle.name));
    let _ = std::fs::remove_dir_all(&staging);
    if let Err(e) = copy_tree(&dir, &staging, &mut warnings) {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    for old in &existing {
        std::fs::remove_dir_all(old).map_err(io(old))?;
    }
    std::fs::rename(&staging, &target).map_err(io(&target))?;
    Ok(Installed { name: bundle.name, kind: bundle.kind, dir: target, replaced: existing, warnings })
}
