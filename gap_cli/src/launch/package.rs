//! Finding packages and their executables without a ROS install: in a colcon install, in
//! this cargo workspace, on `PATH`.
//!
//! An executable `EXEC` of package `PKG` (a `node`'s `pkg` + `exec`, `$(exec-in-pkg)`) is the
//! first of:
//!
//! 1. `<prefix>/lib/PKG/EXEC` for each prefix of `AMENT_PREFIX_PATH`, then for each colcon
//!    install base of `COLCON_PREFIX_PATH` and `./install`: `<base>/PKG/lib/PKG/EXEC`
//!    (isolated layout) and `<base>/lib/PKG/EXEC` (merged layout);
//! 2. when `PKG` is a crate of the cargo workspace (found upwards from the launch file, then
//!    from the current directory) with a binary `EXEC`: `<target>/release/EXEC` or
//!    `<target>/debug/EXEC`, whichever was built more recently (release on a tie), where
//!    `<target>` is `CARGO_TARGET_DIR` or `<workspace>/target`;
//! 3. `EXEC` on `PATH`.
//!
//! `$(find-pkg-share PKG)` is `<prefix>/share/PKG` of the first install prefix that has it,
//! else the crate's directory; `$(find-pkg-prefix PKG)` is that install prefix, else the
//! crate's directory.

use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// The inputs of the search, taken as values so the search is testable.
#[derive(Clone, Debug, Default)]
pub struct PackageSearch {
    pub ament_prefix_path: Option<String>,
    pub colcon_prefix_path: Option<String>,
    pub cargo_target_dir: Option<String>,
    pub cwd: PathBuf,
    /// Where to start looking upwards for the cargo workspace, in order.
    pub workspace_hints: Vec<PathBuf>,
}

impl PackageSearch {
    /// The search as the environment of this process sets it up.
    pub fn from_env(cwd: &Path, workspace_hints: Vec<PathBuf>) -> PackageSearch {
        let var = |name: &str| std::env::var(name).ok().filter(|v| !v.is_empty());
        PackageSearch {
            ament_prefix_path: var("AMENT_PREFIX_PATH"),
            colcon_prefix_path: var("COLCON_PREFIX_PATH"),
            cargo_target_dir: var("CARGO_TARGET_DIR"),
            cwd: cwd.to_path_buf(),
            workspace_hints,
        }
    }
}

/// The places packages are found in.
#[derive(Debug)]
pub struct Packages {
    /// Package install prefixes, in search order (each may hold `lib/PKG`, `share/PKG`).
    install_prefixes: Vec<InstallPrefix>,
    workspace: Option<Workspace>,
    target_dir: Option<PathBuf>,
}

/// One place a package may be installed in.
#[derive(Debug)]
enum InstallPrefix {
    /// An ament prefix: `<p>/lib/PKG`, `<p>/share/PKG`.
    Ament(PathBuf),
    /// A colcon install base: `<b>/PKG/...` (isolated) or `<b>/...` (merged).
    Colcon(PathBuf),
}

#[derive(Debug)]
struct Workspace {
    root: PathBuf,
    crates: BTreeMap<String, Crate>,
}

#[derive(Debug)]
struct Crate {
    dir: PathBuf,
    bins: Vec<String>,
}

impl Packages {
    pub fn new(search: &PackageSearch) -> Packages {
        let split = |v: &Option<String>| -> Vec<PathBuf> {
            v.as_deref().unwrap_or_default().split(':').filter(|p| !p.is_empty()).map(PathBuf::from).collect()
        };
        let mut install_prefixes: Vec<InstallPrefix> =
            split(&search.ament_prefix_path).into_iter().map(InstallPrefix::Ament).collect();
        install_prefixes.extend(split(&search.colcon_prefix_path).into_iter().map(InstallPrefix::Colcon));
        install_prefixes.push(InstallPrefix::Colcon(search.cwd.join("install")));
        let workspace = search.workspace_hints.iter().find_map(|dir| Workspace::find(dir));
        let target_dir = match (&search.cargo_target_dir, &workspace) {
            (Some(t), _) => Some(search.cwd.join(t)),
            (None, Some(ws)) => Some(ws.root.join("target")),
            (None, None) => None,
        };
        Packages { install_prefixes, workspace, target_dir }
    }

    /// The installed package prefixes of `pkg` that exist, in search order.
    fn installed(&self, pkg: &str) -> Vec<PathBuf> {
        let mut out = Vec::new();
        for prefix in &self.install_prefixes {
            let candidates = match prefix {
                InstallPrefix::Ament(p) => vec![p.clone()],
                InstallPrefix::Colcon(b) => vec![b.join(pkg), b.clone()],
            };
            out.extend(
                candidates
                    .into_iter()
                    .filter(|p| p.join("lib").join(pkg).is_dir() || p.join("share").join(pkg).is_dir()),
            );
        }
        out
    }

    fn workspace_crate(&self, pkg: &str) -> Option<&Crate> {
        self.workspace.as_ref().and_then(|ws| ws.crates.get(pkg))
    }

    /// The program of `exec` in `pkg`; `path` is the `PATH` the process will have.
    pub fn executable(&self, pkg: &str, exec: &str, path: Option<&str>) -> Result<PathBuf, String> {
        if exec.contains('/') {
            return Err(format!("exec '{exec}' of package '{pkg}' must be a name, not a path"));
        }
        let mut looked = Vec::new();
        for prefix in self.installed(pkg) {
            let candidate = prefix.join("lib").join(pkg).join(exec);
            if is_executable(&candidate) {
                return Ok(candidate);
            }
            looked.push(candidate.display().to_string());
        }
        let mut hint = String::new();
        match (self.workspace_crate(pkg), &self.target_dir) {
            (Some(krate), Some(target)) if krate.bins.iter().any(|b| b == exec) => {
                if let Some(found) = newest_build(target, exec) {
                    return Ok(found);
                }
                looked.push(format!("{}/{{release,debug}}/{exec}", target.display()));
                hint = format!("; build it: cargo build -p {pkg} --bin {exec}");
            }
            (Some(krate), _) => {
                hint = format!("; crate {pkg} has no binary '{exec}' (binaries: {})", krate.bins.join(", "));
            }
            _ => {}
        }
        if let Ok(found) = find_on_path(exec, path) {
            return Ok(found);
        }
        looked.push("PATH".into());
        Err(format!("no executable '{exec}' in package '{pkg}' (looked in {}){hint}", looked.join(", ")))
    }

    /// `$(find-pkg-share pkg)`.
    pub fn share(&self, pkg: &str) -> Result<PathBuf, String> {
        if let Some(p) = self.installed(pkg).into_iter().map(|p| p.join("share").join(pkg)).find(|p| p.is_dir()) {
            return Ok(p);
        }
        self.workspace_crate(pkg).map(|c| c.dir.clone()).ok_or_else(|| self.not_found(pkg))
    }

    /// `$(find-pkg-prefix pkg)`.
    pub fn prefix(&self, pkg: &str) -> Result<PathBuf, String> {
        if let Some(p) = self.installed(pkg).into_iter().next() {
            return Ok(p);
        }
        self.workspace_crate(pkg).map(|c| c.dir.clone()).ok_or_else(|| self.not_found(pkg))
    }

    fn not_found(&self, pkg: &str) -> String {
        let crates = match &self.workspace {
            Some(ws) => format!(
                "the workspace at {} has crates {}",
                ws.root.display(),
                ws.crates.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
            None => "no cargo workspace found".into(),
        };
        format!(
            "package '{pkg}' not found: not installed (AMENT_PREFIX_PATH, COLCON_PREFIX_PATH, ./install) and {crates}"
        )
    }
}

/// `<target>/release/exec` or `<target>/debug/exec`, the more recently built (release on a tie).
fn newest_build(target: &Path, exec: &str) -> Option<PathBuf> {
    let built = |profile: &str| {
        let p = target.join(profile).join(exec);
        let modified = std::fs::metadata(&p).and_then(|m| m.modified()).ok();
        is_executable(&p).then_some(()).and(modified).map(|m| (m, p))
    };
    match (built("release"), built("debug")) {
        (Some((r, release)), Some((d, debug))) => Some(if d > r { debug } else { release }),
        (Some((_, p)), None) | (None, Some((_, p))) => Some(p),
        (None, None) => None,
    }
}

pub fn is_executable(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// `name` on `path` (a `PATH` value); a name with a `/` is taken as a path.
pub fn find_on_path(name: &str, path: Option<&str>) -> Result<PathBuf, String> {
    if name.contains('/') {
        let p = PathBuf::from(name);
        return if is_executable(&p) { Ok(p) } else { Err(format!("'{name}' is not an executable file")) };
    }
    path.unwrap_or_default()
        .split(':')
        .filter(|d| !d.is_empty())
        .map(|d| Path::new(d).join(name))
        .find(|p| is_executable(p))
        .ok_or_else(|| format!("'{name}' not found on PATH"))
}

impl Workspace {
    /// The first cargo workspace at or above `dir`.
    fn find(dir: &Path) -> Option<Workspace> {
        dir.ancestors().find_map(|d| {
            let manifest = read_toml(&d.join("Cargo.toml"))?;
            let members = manifest.get("workspace")?.get("members").and_then(toml::Value::as_array).cloned();
            let mut crates = BTreeMap::new();
            let mut dirs: Vec<PathBuf> = Vec::new();
            if manifest.get("package").is_some() {
                dirs.push(d.to_path_buf());
            }
            for m in members.unwrap_or_default().iter().filter_map(toml::Value::as_str) {
                dirs.extend(member_dirs(d, m));
            }
            for dir in dirs {
                if let Some((name, krate)) = Crate::read(&dir) {
                    crates.insert(name, krate);
                }
            }
            Some(Workspace { root: d.to_path_buf(), crates })
        })
    }
}

/// A `members` entry: a directory, or `dir/*`.
fn member_dirs(root: &Path, member: &str) -> Vec<PathBuf> {
    match member.strip_suffix("/*") {
        Some(parent) => std::fs::read_dir(root.join(parent))
            .map(|rd| rd.filter_map(Result::ok).map(|e| e.path()).filter(|p| p.join("Cargo.toml").is_file()).collect())
            .unwrap_or_default(),
        None => vec![root.join(member)],
    }
}

fn read_toml(path: &Path) -> Option<toml::Value> {
    let text = std::fs::read_to_string(path).ok()?;
    toml::from_str(&text).ok()
}

impl Crate {
    /// The crate in `dir`: its name and binaries (`[[bin]]`, `src/main.rs`, `src/bin/`).
    fn read(dir: &Path) -> Option<(String, Crate)> {
        let manifest = read_toml(&dir.join("Cargo.toml"))?;
        let package = manifest.get("package")?;
        let name = package.get("name")?.as_str()?.to_string();
        let explicit: Vec<(String, Option<PathBuf>)> = manifest
            .get("bin")
            .and_then(toml::Value::as_array)
            .map(|bins| {
                let entry = |b: &toml::Value| {
                    let path = b.get("path").and_then(toml::Value::as_str).map(|p| dir.join(p));
                    Some((b.get("name")?.as_str()?.to_string(), path))
                };
                bins.iter().filter_map(entry).collect()
            })
            .unwrap_or_default();
        let taken = |p: &Path| explicit.iter().any(|(_, path)| path.as_deref() == Some(p));
        let mut bins: Vec<String> = explicit.iter().map(|(n, _)| n.clone()).collect();
        let autobins = package.get("autobins").and_then(toml::Value::as_bool).unwrap_or(true);
        if autobins {
            let main = dir.join("src/main.rs");
            if main.is_file() && !taken(&main) {
                bins.push(name.clone());
            }
            for entry in std::fs::read_dir(dir.join("src/bin")).into_iter().flatten().filter_map(Result::ok) {
                let p = entry.path();
                let stem = p.file_stem().and_then(|s| s.to_str()).map(str::to_string);
                let is_bin = p.extension().is_some_and(|e| e == "rs") || p.join("main.rs").is_file();
                if let (true, Some(stem)) = (is_bin && !taken(&p), stem) {
                    bins.push(stem);
                }
            }
        }
        bins.sort();
        bins.dedup();
        Some((name, Crate { dir: dir.to_path_buf(), bins }))
    }
}
