//! `gap sweep`: one workflow over many seeds of a simulator task family, each trial in its own
//! worker process ([`crate::trial`], so a crash loses one trial, not the sweep).
//!
//! Seed `s` runs task `s % task_count`. A trial succeeds when `sim.check_success` says the task
//! is done after the run — never because of the end node reached. The summary gives the success
//! rate, the mean wall time per trial and the failures by node, and is written to
//! `<out>/sweep_summary.json` next to one trace per trial.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use gap_core::CancellationToken;
use tokio::sync::Semaphore;

use crate::trial::{self, TrialEnd, TrialResult, TrialSpec};

/// Arguments of `gap sweep`.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Workflow file or directory.
    pub workflow: PathBuf,
    /// Task family, e.g. tabletop/pick_place.
    #[arg(long)]
    pub sim: String,
    /// Number of seeds.
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// First seed (seeds run first..first+N).
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Worker processes running trials at once.
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Where traces and the summary go (default `outputs/sweep_<timestamp>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Placeholder values passed to every trial.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// What failing checkpoints do in each trial.
    #[arg(long, default_value = "warn", value_parser = ["off", "warn", "raise"])]
    pub checkpoints: String,
    /// Skill registry directories passed to every trial (see `gap run --skills`).
    #[arg(long = "skills", visible_alias = "registry", value_name = "PATH")]
    pub skills: Vec<PathBuf>,
}

#[derive(Debug, serde::Serialize)]
struct Trial {
    seed: u64,
    task: usize,
    #[serde(flatten)]
    result: TrialResult,
    trace_dir: String,
}

/// Runs the sweep; returns the exit code (0 when every trial ran, whatever their outcome; 130
/// after Ctrl-C, which kills the running trials).
pub async fn run(args: SweepArgs) -> u8 {
    let family = match gap_connector_sim::TaskFamily::parse(&args.sim) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: --sim {}: {e}", args.sim);
            return 2;
        }
    };
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("outputs").join(format!("sweep_{}", timestamp())));
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("error: cannot create {}: {e}", out.display());
        return 1;
    }
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: cannot find the gap executable: {e}");
            return 1;
        }
    };
    let started = Instant::now();
    let workers = Arc::new(Semaphore::new(args.workers.max(1)));
    let Some(signals) = crate::stop_signals() else { return 1 };
    let cancel = CancellationToken::new();
    let ctrl_c = signals.cancel_on_stop(cancel.clone(), None);
    let mut tasks = tokio::task::JoinSet::new();
    for seed in args.first_seed..args.first_seed + args.seeds {
        let task = (seed as usize) % family.task_count();
        let trace = out.join(format!("seed_{seed:03}"));
        let spec = TrialSpec {
            workflow: args.workflow.clone(),
            sim: format!("{}/{task}:{seed}", family.name()),
            trace_dir: trace.clone(),
            set: args.set.clone(),
            skills: args.skills.clone(),
            checkpoints: args.checkpoints.clone(),
            timeout: None,
            video: None,
        };
        let (workers, exe, cancel) = (workers.clone(), exe.clone(), cancel.clone());
        tasks.spawn(async move {
            let _slot = workers.acquire_owned().await;
            match trial::run(&exe, &spec, &cancel).await {
                TrialEnd::Done(result) => Some(Trial { seed, task, result, trace_dir: trace.display().to_string() }),
                TrialEnd::Cancelled => None,
            }
        });
    }
    let mut trials = Vec::new();
    while let Some(joined) = tasks.join_next().await {
        let Ok(Some(trial)) = joined else { continue };
        let mark = if trial.result.task_completed { "pass" } else { "FAIL" };
        let why = trial.result.failed_node.as_deref().map(|n| format!(" at {n}")).unwrap_or_default();
        eprintln!(
            "  seed {:>3} task {}: {mark} ({}{why}, {:.1} s)",
            trial.seed, trial.task, trial.result.status, trial.result.wall_s
        );
        trials.push(trial);
    }
    ctrl_c.abort();
    if cancel.is_cancelled() {
        eprintln!("interrupted: the running trials were killed; {} finished, no summary written", trials.len());
        return 130;
    }
    trials.sort_by_key(|t| t.seed);
    let summary = summarize(&args, &trials, started.elapsed().as_secs_f64());
    println!("{}", summary_text(&summary));
    let written = serde_json::to_vec_pretty(&serde_json::json!({"summary": summary, "trials": trials}))
        .map_err(std::io::Error::other)
        .and_then(|bytes| std::fs::write(out.join("sweep_summary.json"), bytes));
    if let Err(e) = written {
        eprintln!("error: cannot write the summary: {e}");
        return 1;
    }
    println!("sweep: {} trials; summary: {}", trials.len(), out.join("sweep_summary.json").display());
    0
}

fn timestamp() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    secs.to_string()
}

#[derive(Debug, serde::Serialize)]
struct Summary {
    workflow: String,
    family: String,
    trials: usize,
    successes: usize,
    success_rate: f64,
    end_node_success_rate: f64,
    mean_wall_s: f64,
    sweep_wall_s: f64,
    failures_by_node: BTreeMap<String, usize>,
}

fn summarize(args: &SweepArgs, trials: &[Trial], sweep_wall_s: f64) -> Summary {
    let n = trials.len().max(1) as f64;
    let successes = trials.iter().filter(|t| t.result.task_completed).count();
    let mut failures_by_node = BTreeMap::new();
    for t in trials.iter().map(|t| &t.result).filter(|t| !t.task_completed) {
        let key = t
            .failed_node
            .clone()
            .or_else(|| t.end_node.clone().map(|e| format!("end:{e}")))
            .unwrap_or_else(|| t.status.clone());
        *failures_by_node.entry(key).or_insert(0) += 1;
    }
    Summary {
        workflow: args.workflow.display().to_string(),
        family: args.sim.clone(),
        trials: trials.len(),
        successes,
        success_rate: successes as f64 / n,
        end_node_success_rate: trials.iter().filter(|t| t.result.completed()).count() as f64 / n,
        mean_wall_s: trials.iter().map(|t| t.result.wall_s).sum::<f64>() / n,
        sweep_wall_s,
        failures_by_node,
    }
}

fn summary_text(s: &Summary) -> String {
    let mut text = format!(
        "{} on {}: success {}/{} = {:.1}% (sim.check_success); end-node success {:.1}%; mean wall time per trial {:.2} s; sweep {:.1} s",
        s.workflow,
        s.family,
        s.successes,
        s.trials,
        100.0 * s.success_rate,
        100.0 * s.end_node_success_rate,
        s.mean_wall_s,
        s.sweep_wall_s
    );
    if !s.failures_by_node.is_empty() {
        text.push_str("\nfailures by node:");
        for (node, count) in &s.failures_by_node {
            text.push_str(&format!("\n  {node}: {count}"));
        }
    }
    text
}
