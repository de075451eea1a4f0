//! Running the planned processes the way `ros2 launch` does, with its log lines:
//! `[INFO] [sim_node-1]: process started with pid [N]`, each output line as
//! `[sim_node-1] line` (stdout lines on stdout, stderr lines on stderr), then
//! `process has finished cleanly [pid N]` or `process has died [pid N, exit code C, cmd '...']`
//! (a negative code is the signal that killed it).
//!
//! Every process starts in its own process group, as `gap __launch-exec`, which arms
//! `PR_SET_PDEATHSIG` (SIGKILL) and then executes the real command: if `gap launch` itself is
//! killed, the kernel kills its direct children. (The signal fires when the *thread* that
//! spawned the child ends; children are spawned from the runtime's worker threads, which live
//! as long as the launch.)
//!
//! The launch ends when every process has exited (respawning ones included) — or, on
//! SIGINT, SIGTERM or SIGHUP, on `on_exit: shutdown` or with `--exit-on-first-exit`, after
//! stopping them all: SIGINT to each process group, SIGTERM after `sigterm_timeout`, SIGKILL
//! after `sigkill_timeout` more. A second signal skips the waiting. Whatever a process leaves
//! behind in its group when it exits is stopped the same way before `gap launch` returns.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, killpg};
use nix::unistd::Pid;
use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};
use tokio::sync::mpsc;

use super::plan::{Plan, ProcessSpec, Step};
use super::substitute::shell_join;

/// How long after SIGKILL a group may take to disappear before we give up on it.
const KILL_WAIT: Duration = Duration::from_secs(2);
/// How often a stopping group is checked.
const POLL: Duration = Duration::from_millis(20);
/// How long output may keep arriving after a process exited before its exit is reported.
const OUTPUT_DRAIN: Duration = Duration::from_millis(500);

#[derive(Clone, Copy, Debug)]
pub struct RunOptions {
    pub sigterm_timeout: Duration,
    pub sigkill_timeout: Duration,
    pub exit_on_first_exit: bool,
}

/// One process group we started.
#[derive(Clone, Debug)]
struct Group {
    name: String,
    pgid: i32,
    sigterm_timeout: Option<Duration>,
    sigkill_timeout: Option<Duration>,
}

/// What every supervisor shares.
struct Launch {
    /// The `gap` executable, which every process starts as.
    shim: std::path::PathBuf,
    options: RunOptions,
    groups: Mutex<Groups>,
    /// Set by a second signal: stop waiting between escalations.
    hurry: AtomicBool,
}

#[derive(Default)]
struct Groups {
    /// Once set, nothing more is started.
    stopping: bool,
    all: Vec<Group>,
}

/// A process run ended.
struct Exit {
    clean: bool,
    shutdown_launch: bool,
}

/// A launcher log line on stdout. Write errors are ignored: a closed stdout must not stop
/// the launcher from stopping its processes.
fn log(level: &str, logger: &str, message: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "[{level}] [{logger}]: {message}");
}

/// Runs the plan; returns the exit code (0 when every process exited with status 0).
pub async fn run(plan: Plan, options: RunOptions) -> u8 {
    let mut signals = match Signals::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: cannot install the signal handlers: {e}");
            return 1;
        }
    };
    let shim = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: cannot find the gap executable: {e}");
            return 1;
        }
    };
    let launch = Arc::new(Launch { shim, options, groups: Mutex::default(), hurry: AtomicBool::new(false) });
    let (tx, mut rx) = mpsc::channel::<Exit>(64);
    for step in plan.steps {
        match step {
            Step::Log(message) => log("INFO", "launch.user", &message),
            Step::Process(spec) => {
                tokio::spawn(supervise(launch.clone(), spec, tx.clone()));
            }
        }
    }
    drop(tx);
    let mut all_clean = true;
    let mut stopper: Option<tokio::task::JoinHandle<()>> = None;
    loop {
        tokio::select! {
            exit = rx.recv() => {
                let Some(exit) = exit else { break };
                all_clean &= exit.clean;
                if (exit.shutdown_launch || options.exit_on_first_exit) && stopper.is_none() {
                    stopper = Some(tokio::spawn(stop_all(launch.clone())));
                }
            }
            signal = signals.recv() => {
                if stopper.is_none() {
                    log("WARNING", "launch", &interrupted(signal));
                    stopper = Some(tokio::spawn(stop_all(launch.clone())));
                } else {
                    log("WARNING", "launch", &format!("{} while stopping: killing every process now", interrupted(signal)));
                    launch.hurry.store(true, Ordering::SeqCst);
                }
            }
        }
    }
    if let Some(stopper) = stopper {
        let _ = stopper.await;
    }
    // Every process has exited: stop whatever their groups left behind.
    stop_all(launch).await;
    if all_clean { 0 } else { 1 }
}

fn interrupted(signal: Signal) -> String {
    match signal {
        Signal::SIGINT => "user interrupted with ctrl-c (SIGINT)".into(),
        other => format!("caught {}, stopping every process", other.as_str()),
    }
}

/// SIGINT, SIGTERM and SIGHUP.
struct Signals {
    int: tokio::signal::unix::Signal,
    term: tokio::signal::unix::Signal,
    hup: tokio::signal::unix::Signal,
}

impl Signals {
    fn install() -> std::io::Result<Signals> {
        use tokio::signal::unix::{SignalKind, signal};
        Ok(Signals {
            int: signal(SignalKind::interrupt())?,
            term: signal(SignalKind::terminate())?,
            hup: signal(SignalKind::hangup())?,
        })
    }

    async fn recv(&mut self) -> Signal {
        tokio::select! {
            _ = self.int.recv() => Signal::SIGINT,
            _ = self.term.recv() => Signal::SIGTERM,
            _ = self.hup.recv() => Signal::SIGHUP,
        }
    }
}

impl Launch {
    fn groups(&self) -> std::sync::MutexGuard<'_, Groups> {
        self.groups.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn stopping(&self) -> bool {
        self.groups().stopping
    }

    /// Starts `spec` in a new process group, unless the launch is stopping (`Ok(None)`).
    /// Checked and recorded under one lock, so a stop never misses a group.
    fn spawn(&self, spec: &ProcessSpec) -> std::io::Result<Option<tokio::process::Child>> {
        let mut groups = self.groups();
        if groups.stopping {
            return Ok(None);
        }
        let mut command = tokio::process::Command::new(&self.shim);
        command
            .arg("__launch-exec")
            .arg("--parent-pid")
            .arg(std::process::id().to_string())
            .arg("--")
            .args(&spec.cmd)
            .env_clear()
            .envs(&spec.env)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .process_group(0);
        if let Some(dir) = &spec.cwd {
            command.current_dir(dir);
        }
        let child = command.spawn()?;
        if let Some(pid) = child.id().and_then(|p| i32::try_from(p).ok()) {
            groups.all.push(Group {
                name: spec.name.clone(),
                pgid: pid,
                sigterm_timeout: spec.sigterm_timeout_secs.map(Duration::from_secs_f64),
                sigkill_timeout: spec.sigkill_timeout_secs.map(Duration::from_secs_f64),
            });
        }
        Ok(Some(child))
    }
}

/// Runs one process (again and again if it respawns) and reports each exit.
async fn supervise(launch: Arc<Launch>, spec: ProcessSpec, tx: mpsc::Sender<Exit>) {
    let mut respawns: u64 = 0;
    loop {
        let clean = match launch.spawn(&spec) {
            Ok(Some(child)) => watch(child, &spec).await,
            Ok(None) => return,
            Err(e) => {
                log("ERROR", &spec.name, &format!("cannot start '{}': {e}", shell_join(&spec.cmd)));
                // Not respawned: it would fail the same way.
                let _ = tx.send(Exit { clean: false, shutdown_launch: spec.shutdown_on_exit }).await;
                return;
            }
        };
        let _ = tx.send(Exit { clean, shutdown_launch: spec.shutdown_on_exit }).await;
        let retries_left = spec.respawn_max_retries.is_none_or(|max| respawns < max);
        if !spec.respawn || !retries_left || !respawn_delay(&launch, spec.respawn_delay_secs).await {
            return;
        }
        respawns += 1;
    }
}

/// Waits `secs` before a respawn; `false` when the launch started stopping meanwhile.
async fn respawn_delay(launch: &Launch, secs: f64) -> bool {
    let until = Instant::now() + Duration::from_secs_f64(secs);
    loop {
        if launch.stopping() {
            return false;
        }
        if Instant::now() >= until {
            return true;
        }
        tokio::time::sleep(POLL).await;
    }
}

/// Prints the child's output and its exit; whether it exited with status 0.
async fn watch(mut child: tokio::process::Child, spec: &ProcessSpec) -> bool {
    let pid = child.id().unwrap_or_default();
    log("INFO", &spec.name, &format!("process started with pid [{pid}]"));
    let out = child.stdout.take().map(|s| tokio::spawn(relay(s, spec.name.clone(), false)));
    let err = child.stderr.take().map(|s| tokio::spawn(relay(s, spec.name.clone(), true)));
    let code = match child.wait().await {
        Ok(status) => exit_code(status),
        Err(e) => {
            log("ERROR", &spec.name, &format!("cannot wait for pid {pid}: {e}"));
            return false;
        }
    };
    // The pipes close when the process exits, unless something it started keeps them open.
    let _ = tokio::time::timeout(OUTPUT_DRAIN, async {
        for relay in [out, err].into_iter().flatten() {
            let _ = relay.await;
        }
    })
    .await;
    if code == 0 {
        log("INFO", &spec.name, &format!("process has finished cleanly [pid {pid}]"));
    } else {
        log(
            "ERROR",
            &spec.name,
            &format!("process has died [pid {pid}, exit code {code}, cmd '{}'].", shell_join(&spec.cmd)),
        );
    }
    code == 0
}

/// The exit code, or minus the signal that ended the process (as Python reports it).
fn exit_code(status: std::process::ExitStatus) -> i32 {
    use std::os::unix::process::ExitStatusExt;
    status.code().or_else(|| status.signal().map(|s| -s)).unwrap_or(-1)
}

/// Copies one output stream line by line, each line prefixed with `[name] `.
async fn relay(stream: impl AsyncRead + Unpin, name: String, to_stderr: bool) {
    use std::io::Write;
    let mut reader = BufReader::new(stream);
    let mut line = Vec::new();
    loop {
        line.clear();
        match reader.read_until(b'\n', &mut line).await {
            Ok(0) | Err(_) => return,
            Ok(_) => {
                let text = String::from_utf8_lossy(&line);
                let text = text.trim_end_matches(['\n', '\r']);
                // A closed stdout/stderr of our own is no reason to stop the children.
                let _ = if to_stderr {
                    writeln!(std::io::stderr().lock(), "[{name}] {text}")
                } else {
                    writeln!(std::io::stdout().lock(), "[{name}] {text}")
                };
            }
        }
    }
}

/// Stops every process group that still has processes, all at once.
async fn stop_all(launch: Arc<Launch>) {
    let groups = {
        let mut groups = launch.groups();
        groups.stopping = true;
        groups.all.clone()
    };
    let tasks: Vec<_> = groups
        .into_iter()
        .filter(|g| group_alive(g.pgid))
        .map(|g| tokio::spawn(stop_group(launch.clone(), g)))
        .collect();
    for task in tasks {
        let _ = task.await;
    }
}

/// SIGINT, then SIGTERM, then SIGKILL to the group, each after the previous had its time.
async fn stop_group(launch: Arc<Launch>, group: Group) {
    let options = launch.options;
    let steps = [
        (Signal::SIGINT, group.sigterm_timeout.unwrap_or(options.sigterm_timeout)),
        (Signal::SIGTERM, group.sigkill_timeout.unwrap_or(options.sigkill_timeout)),
        (Signal::SIGKILL, KILL_WAIT),
    ];
    let name = &group.name;
    let mut previous: Option<(Signal, Duration)> = None;
    for (signal, wait) in steps {
        match previous {
            None => log("INFO", name, &format!("sending signal '{}' to process[{name}]", signal.as_str())),
            Some((prev, _)) if launch.hurry.load(Ordering::SeqCst) => log(
                "ERROR",
                name,
                &format!(
                    "process[{name}] is not waited for after '{}', escalating to '{}'",
                    prev.as_str(),
                    signal.as_str()
                ),
            ),
            Some((prev, waited)) => log(
                "ERROR",
                name,
                &format!(
                    "process[{name}] failed to terminate '{}' seconds after receiving '{}', escalating to '{}'",
                    waited.as_secs_f64(),
                    prev.as_str(),
                    signal.as_str()
                ),
            ),
        }
        // ESRCH: the group emptied since the last check.
        let _ = killpg(Pid::from_raw(group.pgid), signal);
        if wait_gone(&launch, group.pgid, wait, signal != Signal::SIGKILL).await {
            return;
        }
        previous = Some((signal, wait));
    }
    log("ERROR", name, &format!("process group {} of process[{name}] is still there after SIGKILL", group.pgid));
}

/// Waits until the group has no live process, for at most `wait` (less when hurried, if
/// `hurryable`); whether it is gone.
async fn wait_gone(launch: &Launch, pgid: i32, wait: Duration, hurryable: bool) -> bool {
    let until = Instant::now() + wait;
    loop {
        if !group_alive(pgid) {
            return true;
        }
        if Instant::now() >= until || (hurryable && launch.hurry.load(Ordering::SeqCst)) {
            return false;
        }
        tokio::time::sleep(POLL).await;
    }
}

/// Whether any process of group `pgid` is alive (zombies waiting to be reaped are not).
/// Cheap while the group's leader runs; scans `/proc` only for what a leader left behind.
fn group_alive(pgid: i32) -> bool {
    if killpg(Pid::from_raw(pgid), None).is_err() {
        return false;
    }
    if let Some((state, pgrp)) = proc_stat(&format!("/proc/{pgid}/stat"))
        && pgrp == pgid
        && !is_dead(&state)
    {
        return true;
    }
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return true;
    };
    entries.filter_map(Result::ok).any(|e| {
        let stat = proc_stat(&e.path().join("stat").display().to_string());
        stat.is_some_and(|(state, pgrp)| pgrp == pgid && !is_dead(&state))
    })
}

fn is_dead(state: &str) -> bool {
    matches!(state, "Z" | "X")
}

/// The state and process group in a `/proc/<pid>/stat` file.
fn proc_stat(path: &str) -> Option<(String, i32)> {
    let stat = std::fs::read_to_string(path).ok()?;
    // `pid (comm) state ppid pgrp ...`; comm may contain anything but ends at the last ')'.
    let mut fields = stat.rsplit_once(')')?.1.split_whitespace();
    let state = fields.next()?.to_string();
    let pgrp = fields.nth(1)?.parse().ok()?;
    Some((state, pgrp))
}
