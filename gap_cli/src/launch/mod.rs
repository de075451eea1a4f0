//! `gap launch FILE [name:=value ...]`: runs ROS 2 YAML launch files without a ROS install.
//!
//! The file is read strictly ([`file`]: unknown actions and keys are errors), evaluated in
//! order into the processes to start ([`plan`]: arguments, includes, groups, conditions,
//! substitutions ([`substitute`]), programs found by [`package`]), and then either printed
//! (`--print`) or run ([`process`]: one process group each, prefixed output, SIGINT →
//! SIGTERM → SIGKILL on shutdown). What is supported and how it differs from `ros2 launch`:
//! `docs/launch.md`.
//!
//! Exit codes: 0 when every process exited with status 0, 1 when any did not (or could not
//! be started), 2 when the launch file or the command line is wrong (nothing was started).

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

mod file;
mod package;
mod plan;
mod process;
mod substitute;

use plan::{Plan, Planner, ProcessSpec, Step};
use substitute::{shell_join, shell_quote};

/// Arguments of `gap launch`.
#[derive(Debug, Clone, clap::Args)]
pub struct LaunchArgs {
    /// The YAML launch file.
    pub file: PathBuf,
    /// Launch arguments, as for `ros2 launch`.
    #[arg(value_name = "NAME:=VALUE")]
    pub args: Vec<String>,
    /// Prints the command line of every process (as a shell script) instead of running them.
    #[arg(long, visible_alias = "dry-run")]
    pub print: bool,
    /// Seconds a process has to exit after SIGINT before it gets SIGTERM (a process's own
    /// `sigterm_timeout` wins).
    #[arg(long, value_name = "SECS", default_value_t = 5.0, value_parser = seconds)]
    pub sigterm_timeout: f64,
    /// Seconds after SIGTERM before SIGKILL (a process's own `sigkill_timeout` wins).
    #[arg(long, value_name = "SECS", default_value_t = 5.0, value_parser = seconds)]
    pub sigkill_timeout: f64,
    /// Ends the launch (stopping the other processes) as soon as any process exits.
    #[arg(long)]
    pub exit_on_first_exit: bool,
}

fn seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && s >= 0.0 => Ok(s),
        _ => Err(format!("'{text}' is not a non-negative number of seconds")),
    }
}

/// The hidden `gap __launch-exec` that every launched process starts as (see [`exec_child`]).
#[derive(Debug, Clone, clap::Args)]
pub struct ExecArgs {
    /// The pid of the `gap launch` that started this process.
    #[arg(long)]
    pub parent_pid: u32,
    /// The command to execute.
    #[arg(last = true, required = true)]
    pub cmd: Vec<OsString>,
}

/// Why a launch could not start: the file, the key path in it, and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct LaunchError {
    pub file: PathBuf,
    /// E.g. `launch[2].node.param[0].value`; `None` for the file as a whole.
    pub key: Option<String>,
    pub message: String,
}

impl LaunchError {
    pub fn new(file: &Path, key: Option<String>, message: String) -> LaunchError {
        LaunchError { file: file.to_path_buf(), key, message }
    }
}

impl fmt::Display for LaunchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.key {
            Some(key) => write!(f, "{}: {key}: {}", self.file.display(), self.message),
            None => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}

/// Runs `gap launch`; returns the exit code.
pub async fn run(args: LaunchArgs) -> u8 {
    let plan = match prepare(&args) {
        Ok(plan) => plan,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    if args.print {
        use std::io::Write;
        let _ = std::io::stdout().lock().write_all(script(&plan, &base_env()).as_bytes());
        return 0;
    }
    let options = process::RunOptions {
        sigterm_timeout: Duration::from_secs_f64(args.sigterm_timeout),
        sigkill_timeout: Duration::from_secs_f64(args.sigkill_timeout),
        exit_on_first_exit: args.exit_on_first_exit,
    };
    process::run(plan, options).await
}

fn base_env() -> BTreeMap<String, String> {
    std::env::vars().collect()
}

/// Reads and evaluates the launch file.
fn prepare(args: &LaunchArgs) -> Result<Plan, LaunchError> {
    let cwd = std::env::current_dir()
        .map_err(|e| LaunchError::new(&args.file, None, format!("cannot read the current directory: {e}")))?;
    let cli_args = cli_args(&args.file, &args.args)?;
    let root = file::load(&args.file, &cwd)?;
    let hints: Vec<PathBuf> = root.path.parent().map(Path::to_path_buf).into_iter().chain([cwd.clone()]).collect();
    let packages = package::Packages::new(&package::PackageSearch::from_env(&cwd, hints));
    Planner::new(&packages, &cwd, base_env()).plan(&root, &cli_args)
}

/// `name:=value` arguments.
fn cli_args(file: &Path, args: &[String]) -> Result<Vec<(String, String)>, LaunchError> {
    args.iter()
        .map(|a| match a.split_once(":=") {
            Some((name, value)) if !name.is_empty() => Ok((name.to_string(), value.to_string())),
            _ => Err(LaunchError::new(file, None, format!("'{a}' is not a launch argument: expected NAME:=VALUE"))),
        })
        .collect()
}

/// The plan as a shell script: a comment naming each process, then its command line.
fn script(plan: &Plan, base_env: &BTreeMap<String, String>) -> String {
    let mut out = String::new();
    for step in &plan.steps {
        match step {
            Step::Log(message) => out.push_str(&format!("# log: {message}\n")),
            Step::Process(p) => {
                out.push_str(&format!("# {} ({})\n", p.name, p.origin));
                out.push_str(&command_line(p, base_env));
                out.push('\n');
            }
        }
    }
    out
}

/// `[cd DIR &&] [env -u X A=1] cmd...`: what differs from `base_env`, then the command.
fn command_line(p: &ProcessSpec, base_env: &BTreeMap<String, String>) -> String {
    let mut words: Vec<String> = Vec::new();
    let unset: Vec<&String> = base_env.keys().filter(|k| !p.env.contains_key(*k)).collect();
    let set: Vec<String> = p
        .env
        .iter()
        .filter(|(k, v)| base_env.get(*k) != Some(v))
        .map(|(k, v)| format!("{k}={}", shell_quote(v)))
        .collect();
    if !unset.is_empty() {
        words.push("env".into());
        for k in unset {
            words.extend(["-u".into(), shell_quote(k)]);
        }
    }
    words.extend(set);
    words.push(shell_join(&p.cmd));
    let line = words.join(" ");
    match &p.cwd {
        Some(dir) => format!("cd {} && {line}", shell_quote(&dir.display().to_string())),
        None => line,
    }
}

/// `gap __launch-exec --parent-pid N -- CMD...`: asks the kernel to SIGKILL this process
/// when the launcher dies (`PR_SET_PDEATHSIG`, kept across `exec`), checks the launcher is
/// still there, and becomes `CMD`. Returns only when that fails.
pub fn exec_child(args: ExecArgs) -> ExitCode {
    use std::os::unix::process::CommandExt;
    if let Err(e) = nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGKILL) {
        eprintln!("gap launch: cannot set the parent-death signal: {e}");
        return ExitCode::from(1);
    }
    if std::os::unix::process::parent_id() != args.parent_pid {
        // The launcher died before the signal was armed.
        return ExitCode::from(1);
    }
    let Some((program, rest)) = args.cmd.split_first() else {
        return ExitCode::from(2);
    };
    let err = std::process::Command::new(program).args(rest).exec();
    eprintln!("gap launch: cannot execute {}: {err}", Path::new(program).display());
    ExitCode::from(127)
}
