//! The policy manager: boots the policy servers a graph needs and tears them down.
//!
//! Each needed policy has a [`PolicySource`]: the bundle's serving recipe, or a `policies:`
//! override keyed by the bundle name — external `{url}` (never managed) or managed
//! `{command, env?, bundle_dir?}`. [`PolicyManager::start`] starts every managed server in
//! parallel: `{port}` in the argv becomes a free port on 127.0.0.1; a bundle directory with a
//! `pyproject.toml` runs the command inside the bundle's own environment
//! (`uv run --project <bundle_dir> -- <argv…>`, cwd = the bundle); each server gets its own
//! process group; the manager waits for TCP on `127.0.0.1:<port>` up to `startup_timeout`. Any
//! failure tears down everything started so far (all-or-nothing). [`PolicyManager::shutdown`]
//! sends SIGTERM to each process group, then SIGKILL after `evict_grace`; dropping the manager
//! SIGKILLs the process groups of what is left, and [`kill_all_managed`] does so from an exit path.
//! Should the owning process itself be SIGKILLed, each group's owner guard (a `sh` reading a
//! pipe from the owner) sees the pipe close and kills the group.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Stdio;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, killpg};
use nix::unistd::Pid;
use tokio::process::{Child, Command};

use crate::client::normalize_url;
use crate::error::PolicyError;

/// A managed launch: argv (with `{port}`), extra environment, optional bundle directory.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    /// The argv; `{port}` in any element becomes the chosen port.
    pub command: Vec<String>,
    /// Merged over the parent environment.
    pub env: BTreeMap<String, String>,
    /// cwd of the server; with a `pyproject.toml` inside, also the `uv run --project` wrapper.
    pub bundle_dir: Option<PathBuf>,
    /// The port for `{port}`; None picks a free one (`gap policy serve --port`).
    pub port: Option<u16>,
}

/// Where a policy's server comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicySource {
    /// Already running elsewhere (`ws://host:port`); never started or stopped by gap.
    External {
        /// `ws://host:port`.
        url: String,
    },
    /// Started and stopped by the manager.
    Managed(Recipe),
}

/// Timeouts of the manager (`policy_manager:` in a config).
#[derive(Debug, Clone, Copy)]
pub struct ManagerOptions {
    /// How long a server may take to accept TCP connections (default 120 s).
    pub startup_timeout: Duration,
    /// Between SIGTERM and SIGKILL at teardown (default 10 s).
    pub evict_grace: Duration,
}

impl Default for ManagerOptions {
    fn default() -> Self {
        ManagerOptions { startup_timeout: Duration::from_secs(120), evict_grace: Duration::from_secs(10) }
    }
}

/// Parses one `policies:` entry (JSON/YAML value) for bundle `name`.
pub fn parse_override(name: &str, entry: &serde_json::Value) -> Result<PolicySource, PolicyError> {
    let err = |detail: String| PolicyError::Config { name: name.to_string(), detail };
    let map = entry.as_object().ok_or_else(|| err("must be a map with 'url' or 'command'".into()))?;
    for key in map.keys() {
        if !["url", "command", "env", "bundle_dir"].contains(&key.as_str()) {
            return Err(err(format!("unknown key '{key}' (allowed: url, or command + env + bundle_dir)")));
        }
    }
    match (map.get("url"), map.get("command")) {
        (Some(_), Some(_)) => Err(err("give either 'url' (external) or 'command' (managed), not both".into())),
        (None, None) => Err(err("needs 'url' (external server) or 'command' (managed server)".into())),
        (Some(url), None) => {
            if map.contains_key("env") || map.contains_key("bundle_dir") {
                return Err(err("'env' and 'bundle_dir' only apply to a managed 'command'".into()));
            }
            let url = url.as_str().ok_or_else(|| err("'url' must be a string".into()))?;
            let url = normalize_url(url).map_err(|e| err(e.to_string()))?;
            Ok(PolicySource::External { url })
        }
        (None, Some(command)) => {
            let command: Vec<String> = command
                .as_array()
                .filter(|a| !a.is_empty())
                .and_then(|a| a.iter().map(|s| s.as_str().map(str::to_string)).collect::<Option<_>>())
                .ok_or_else(|| {
                    err("'command' must be a non-empty list of strings (an argv, not a shell string)".into())
                })?;
            let env = match map.get("env") {
                None | Some(serde_json::Value::Null) => BTreeMap::new(),
                Some(serde_json::Value::Object(m)) => m
                    .iter()
                    .map(|(k, v)| v.as_str().map(|v| (k.clone(), v.to_string())))
                    .collect::<Option<_>>()
                    .ok_or_else(|| err("'env' values must be strings".into()))?,
                Some(_) => return Err(err("'env' must be a map of strings".into())),
            };
            let bundle_dir = match map.get("bundle_dir") {
                None | Some(serde_json::Value::Null) => None,
                Some(serde_json::Value::String(s)) => Some(PathBuf::from(s)),
                Some(_) => return Err(err("'bundle_dir' must be a path string".into())),
            };
            Ok(PolicySource::Managed(Recipe { command, env, bundle_dir, port: None }))
        }
    }
}

/// A free TCP port on 127.0.0.1 (bound, then released).
pub fn free_port() -> Result<u16, PolicyError> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| PolicyError::io("no free port", e))?;
    l.local_addr().map(|a| a.port()).map_err(|e| PolicyError::io("no free port", e))
}

/// The argv to execute for `recipe` on `port`, and the working directory.
pub fn command_line(recipe: &Recipe, port: u16) -> (Vec<String>, Option<PathBuf>) {
    let port = port.to_string();
    let mut argv: Vec<String> = recipe.command.iter().map(|a| a.replace("{port}", &port)).collect();
    if let Some(program) = argv.first_mut() {
        *program = resolve_program(program);
    }
    match &recipe.bundle_dir {
        Some(dir) if dir.join("pyproject.toml").is_file() => {
            let mut wrapped =
                vec!["uv".to_string(), "run".into(), "--project".into(), dir.display().to_string(), "--".into()];
            wrapped.extend(argv);
            (wrapped, Some(dir.clone()))
        }
        Some(dir) => (argv, Some(dir.clone())),
        None => (argv, None),
    }
}

/// A bare program name that sits next to the running executable (`gap`, `gap_policy_replay`
/// in `target/debug/`) is taken from there; anything else is left to `PATH` / the cwd.
fn resolve_program(program: &str) -> String {
    if program.contains('/') {
        return program.to_string();
    }
    let sibling = std::env::current_exe().ok().and_then(|exe| exe.parent().map(|d| d.join(program)));
    match sibling {
        Some(p) if p.is_file() => p.display().to_string(),
        _ => program.to_string(),
    }
}

/// Process groups of live managed servers in this process, for [`kill_all_managed`].
static LIVE_GROUPS: Mutex<Vec<i32>> = Mutex::new(Vec::new());

fn track(pgid: i32, live: bool) {
    if let Ok(mut g) = LIVE_GROUPS.lock() {
        g.retain(|p| *p != pgid);
        if live {
            g.push(pgid);
        }
    }
}

/// SIGKILLs every managed server group of this process at once (for `process::exit` paths,
/// where destructors do not run).
pub fn kill_all_managed() {
    if let Ok(mut g) = LIVE_GROUPS.lock() {
        for pgid in g.drain(..) {
            let _ = killpg(Pid::from_raw(pgid), Signal::SIGKILL);
        }
    }
}

/// One running managed server.
#[derive(Debug)]
pub struct ManagedServer {
    /// The policy bundle's name.
    pub name: String,
    /// `ws://127.0.0.1:<port>`.
    pub url: String,
    /// The port substituted for `{port}`.
    pub port: u16,
    /// Also the process group id.
    pub pid: i32,
    child: Child,
    /// Kills the group should this process die without stopping it ([`spawn_owner_guard`]).
    guard: Option<Child>,
    stopped: bool,
}

impl ManagedServer {
    /// The pid of the owner guard, a member of the server's process group (None if it could not
    /// be started).
    pub fn guard_pid(&self) -> Option<i32> {
        self.guard.as_ref().and_then(Child::id).and_then(|p| i32::try_from(p).ok())
    }
}

/// The servers of one run. Dropping it (instead of [`PolicyManager::shutdown`]) SIGKILLs every
/// server's process group.
#[derive(Debug, Default)]
pub struct PolicyManager {
    urls: BTreeMap<String, String>,
    servers: Vec<ManagedServer>,
    evict_grace: Duration,
}

impl PolicyManager {
    /// Starts (managed) or records (external) every policy; all or nothing.
    pub async fn start(
        policies: Vec<(String, PolicySource)>,
        options: ManagerOptions,
    ) -> Result<PolicyManager, PolicyError> {
        let mut manager =
            PolicyManager { urls: BTreeMap::new(), servers: Vec::new(), evict_grace: options.evict_grace };
        let mut pending = Vec::new();
        for (name, source) in policies {
            match source {
                PolicySource::External { url } => {
                    manager.urls.insert(name, url);
                }
                PolicySource::Managed(recipe) => match spawn(&name, &recipe) {
                    Ok(server) => pending.push(server),
                    Err(e) => {
                        manager.servers.extend(pending);
                        manager.shutdown().await;
                        return Err(e);
                    }
                },
            }
        }
        let waits = pending.iter_mut().map(|s| wait_ready(s, options.startup_timeout));
        let results = futures::future::join_all(waits).await;
        let failure = results.into_iter().find_map(Result::err);
        for s in &pending {
            manager.urls.insert(s.name.clone(), s.url.clone());
        }
        manager.servers.extend(pending);
        if let Some(e) = failure {
            manager.shutdown().await;
            return Err(e);
        }
        Ok(manager)
    }

    /// The websocket url of policy `name`.
    pub fn url(&self, name: &str) -> Option<&str> {
        self.urls.get(name).map(String::as_str)
    }

    /// Every policy and its url.
    pub fn urls(&self) -> &BTreeMap<String, String> {
        &self.urls
    }

    /// The managed servers.
    pub fn servers(&self) -> &[ManagedServer] {
        &self.servers
    }

    /// Waits until some managed server exits (for `gap policy serve`); its name and status.
    pub async fn wait_any_exit(&mut self) -> Option<(String, String)> {
        if self.servers.is_empty() {
            return None;
        }
        let waits = self.servers.iter_mut().map(|s| Box::pin(async move { (s.name.clone(), s.child.wait().await) }));
        let ((name, status), _, _) = futures::future::select_all(waits).await;
        Some((name, status.map(|s| s.to_string()).unwrap_or_else(|e| e.to_string())))
    }

    /// SIGTERM to every group, SIGKILL after the grace period, reap.
    pub async fn shutdown(mut self) {
        let servers = std::mem::take(&mut self.servers);
        let grace = self.evict_grace;
        futures::future::join_all(servers.into_iter().map(|s| stop(s, grace))).await;
    }
}

/// A server dropped without [`PolicyManager::shutdown`] (an error path, a cancelled start, a
/// panic) takes its whole process group with it.
impl Drop for ManagedServer {
    fn drop(&mut self) {
        if !self.stopped {
            let _ = killpg(Pid::from_raw(self.pid), Signal::SIGKILL);
            let _ = self.child.start_kill();
            let _ = self.child.try_wait();
        }
        track(self.pid, false);
    }
}

fn spawn(name: &str, recipe: &Recipe) -> Result<ManagedServer, PolicyError> {
    let port = match recipe.port {
        Some(p) => p,
        None => free_port()?,
    };
    let (argv, cwd) = command_line(recipe, port);
    let startup = |detail: String| PolicyError::Startup { name: name.to_string(), detail };
    let Some((program, args)) = argv.split_first() else {
        return Err(PolicyError::Config { name: name.into(), detail: "empty command".into() });
    };
    let mut cmd = Command::new(program);
    cmd.args(args).envs(&recipe.env).process_group(0).stdin(Stdio::null()).kill_on_drop(true);
    if let Some(dir) = &cwd {
        cmd.current_dir(dir);
    }
    // Server output goes to our stderr, so a caller's stdout (JSON results) stays clean.
    if let Ok(fd) = std::os::fd::AsFd::as_fd(&std::io::stderr()).try_clone_to_owned() {
        cmd.stdout(Stdio::from(fd));
    }
    let child = cmd.spawn().map_err(|e| startup(format!("cannot run '{}': {e}", argv.join(" "))))?;
    let pid = child.id().and_then(|p| i32::try_from(p).ok()).ok_or_else(|| startup("no pid".into()))?;
    track(pid, true);
    tracing::info!("policy '{name}': started `{}` (pid {pid})", argv.join(" "));
    let guard = spawn_owner_guard(pid)
        .inspect_err(|e| {
            tracing::warn!("policy '{name}': no owner guard ({e}); a SIGKILL of this process would leave the server up")
        })
        .ok();
    Ok(ManagedServer {
        name: name.to_string(),
        url: format!("ws://127.0.0.1:{port}"),
        port,
        pid,
        child,
        guard,
        stopped: false,
    })
}

/// A `sh` in the server's process group that blocks reading a pipe whose only write end this
/// process holds (std pipes are close-on-exec, so no other child inherits it). When this process
/// dies in a way no destructor sees (SIGKILL, the OOM killer), the kernel closes the pipe, the
/// read returns, and the guard kills its whole group: the server and whatever it started.
/// `PR_SET_PDEATHSIG` would need an `unsafe` pre-exec hook, and it fires when the spawning
/// *thread* exits, which a runtime's worker thread may do long before the process.
fn spawn_owner_guard(pgid: i32) -> std::io::Result<Child> {
    Command::new("/bin/sh")
        .args(["-c", "read -r _line; kill -s KILL 0"])
        .process_group(pgid)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .kill_on_drop(true)
        .spawn()
}

async fn wait_ready(server: &mut ManagedServer, timeout: Duration) -> Result<(), PolicyError> {
    let started = Instant::now();
    let startup = |detail: String| PolicyError::Startup { name: server.name.clone(), detail };
    loop {
        if let Ok(Some(status)) = server.child.try_wait() {
            return Err(startup(format!("the server exited ({status}) before listening on port {}", server.port)));
        }
        if tokio::net::TcpStream::connect(("127.0.0.1", server.port)).await.is_ok() {
            return Ok(());
        }
        if started.elapsed() >= timeout {
            return Err(startup(format!(
                "nothing listens on 127.0.0.1:{} after {:.1} s (startup_timeout_s)",
                server.port,
                timeout.as_secs_f64()
            )));
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn stop(mut s: ManagedServer, grace: Duration) {
    let group = Pid::from_raw(s.pid);
    let _ = killpg(group, Signal::SIGTERM);
    if tokio::time::timeout(grace, s.child.wait()).await.is_err() {
        tracing::warn!("policy '{}' ignored SIGTERM for {:.1} s: SIGKILL", s.name, grace.as_secs_f64());
    }
    // Whatever else is left in the group (a `uv` wrapper's child, a worker) goes too.
    let _ = killpg(group, Signal::SIGKILL);
    let _ = s.child.wait().await;
    if let Some(guard) = s.guard.as_mut() {
        let _ = guard.wait().await;
    }
    s.stopped = true;
}

/// Whether any live process of group `pgid` remains. Zombies do not count: a container's init
/// may never reap a server's reparented children, and `kill(-pgid, 0)` still sees those.
/// Without `/proc` this falls back to `kill(-pgid, 0)`.
pub fn group_alive(pgid: i32) -> bool {
    match group_members(pgid) {
        Some(members) => !members.is_empty(),
        None => killpg(Pid::from_raw(pgid), None).is_ok(),
    }
}

/// The live (non-zombie) processes of group `pgid`, from `/proc` (None without `/proc`).
pub fn group_members(pgid: i32) -> Option<Vec<i32>> {
    let entries = std::fs::read_dir("/proc").ok()?;
    let mut out = Vec::new();
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else { continue };
        // "pid (comm) state ppid pgrp ..."; comm may hold spaces and parentheses.
        let Some(rest) = stat.rfind(')').map(|i| &stat[i + 1..]) else { continue };
        let fields: Vec<&str> = rest.split_whitespace().collect();
        if fields.len() > 2 && fields[0] != "Z" && fields[2].parse() == Ok(pgid) {
            out.push(pid);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use serde_json::json;

    #[test]
    fn overrides_follow_the_spec() {
        assert_eq!(
            parse_override("p", &json!({"url": "localhost:9000"})).unwrap(),
            PolicySource::External { url: "ws://localhost:9000".into() }
        );
        let m =
            parse_override("p", &json!({"command": ["srv", "{port}"], "env": {"A": "1"}, "bundle_dir": "/b"})).unwrap();
        assert!(matches!(m, PolicySource::Managed(Recipe { ref command, .. }) if command.len() == 2));
        for (bad, want) in [
            (json!({"url": "h:1", "command": ["x"]}), "not both"),
            (json!({}), "needs 'url'"),
            (json!({"url": "h"}), "port is mandatory"),
            (json!({"command": "python serve.py"}), "not a shell string"),
            (json!({"command": []}), "non-empty"),
            (json!({"url": "h:1", "env": {}}), "only apply"),
            (json!({"start_cmd": "x"}), "unknown key 'start_cmd'"),
            (json!({"command": ["x"], "env": {"A": 1}}), "must be strings"),
        ] {
            let e = parse_override("p", &bad).unwrap_err().to_string();
            assert!(e.contains(want) && e.starts_with("policy config 'p'"), "{bad}: {e}");
        }
    }

    #[test]
    fn port_is_substituted_and_pyproject_bundles_use_uv() {
        let dir = tempfile::tempdir().unwrap();
        let r = Recipe {
            command: vec!["python".into(), "--port={port}".into()],
            env: BTreeMap::new(),
            bundle_dir: Some(dir.path().into()),
            port: None,
        };
        let (argv, cwd) = command_line(&r, 4242);
        assert_eq!(argv, vec!["python".to_string(), "--port=4242".into()]);
        assert_eq!(cwd.as_deref(), Some(dir.path()));
        std::fs::write(dir.path().join("pyproject.toml"), "[project]\nname='x'\n").unwrap();
        let (argv, _) = command_line(&r, 4242);
        assert_eq!(&argv[..3], &["uv", "run", "--project"]);
        assert_eq!(&argv[4..], &["--", "python", "--port=4242"]);
    }
}
