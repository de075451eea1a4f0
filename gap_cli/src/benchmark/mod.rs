//! `gap benchmark CONFIG`: grids of modes × families/variations × tasks × seeds (docs/benchmark.md).
//!
//! [`config`] reads the YAML into cells; [`mode`] turns a cell into one workflow per task; each
//! trial runs in its own worker process ([`crate::trial`]), `num_workers` at a time; [`report`]
//! writes `cell_result.json` per finished cell and the summaries, and decides the gate.
//!
//! The run directory is `<output_dir>/<YYYYMMDD_HHMMSS>/`. A cell is persisted only when all its
//! trials ended, so Ctrl-C (which kills the running trials and removes the unfinished cell's
//! directory) leaves a directory `--resume` completes without re-running finished cells.

pub mod chart;
pub mod config;
pub mod mode;
pub mod report;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use gap_core::CancellationToken;
use indicatif::{ProgressBar, ProgressStyle};
use tokio::sync::Semaphore;

use crate::trial::{self, TrialEnd, TrialSpec};
use config::{Benchmark, Cell, Overrides};
use report::{CellResult, Gate, TrialRecord};

/// Arguments of `gap benchmark`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchmarkArgs {
    /// The benchmark config (YAML with a `benchmark:` block).
    pub config: PathBuf,
    /// Exits 1 unless ≥ 1 trial ran, no cell errored and the pooled success rate reaches
    /// `gate_threshold`.
    #[arg(long)]
    pub gate: bool,
    /// Continues the latest run directory: cells with a `cell_result.json` are not run again.
    #[arg(long)]
    pub resume: bool,
    /// Replaces `benchmark.families` (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub families: Option<Vec<String>>,
    /// Replaces `benchmark.modes` (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub modes: Option<Vec<String>>,
    /// Replaces `benchmark.output_dir`.
    #[arg(long)]
    pub output_dir: Option<PathBuf>,
    /// No progress bar and no per-cell lines (for CI); the summary and the gate line still print.
    #[arg(long, short)]
    pub quiet: bool,
    /// One line per trial.
    #[arg(long, short)]
    pub verbose: bool,
}

/// Exit code after Ctrl-C.
const INTERRUPTED: u8 = 130;

/// Runs the benchmark; returns the exit code: 0 done (and with `--gate`, gate PASS), 1 gate FAIL
/// or an I/O failure, 2 a bad config, 130 interrupted.
pub async fn run(args: BenchmarkArgs) -> u8 {
    let overrides =
        Overrides { families: args.families.clone(), modes: args.modes.clone(), output_dir: args.output_dir.clone() };
    let bench = match config::load(&args.config, &overrides) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    match run_grid(&args, &bench).await {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

/// The latest `YYYYMMDD_HHMMSS[_N]` directory under `root`.
pub fn latest_run_dir(root: &Path) -> Option<PathBuf> {
    let mut stamps: Vec<String> = std::fs::read_dir(root)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| is_stamp(n))
        .collect();
    stamps.sort();
    stamps.pop().map(|s| root.join(s))
}

fn is_stamp(name: &str) -> bool {
    let (Some(base), rest) = (name.get(..15), name.get(15..).unwrap_or("")) else { return false };
    let b = base.as_bytes();
    let base_ok = b[8] == b'_' && b.iter().enumerate().all(|(i, c)| i == 8 || c.is_ascii_digit());
    let rest_ok = rest.is_empty()
        || rest.strip_prefix('_').is_some_and(|n| !n.is_empty() && n.bytes().all(|c| c.is_ascii_digit()));
    base_ok && rest_ok
}

fn new_run_dir(root: &Path) -> PathBuf {
    let stamp = chrono::Local::now().format("%Y%m%d_%H%M%S").to_string();
    let base = root.join(&stamp);
    if !base.exists() {
        return base;
    }
    (2..).map(|i| root.join(format!("{stamp}_{i}"))).find(|p| !p.exists()).unwrap_or(base)
}

/// Live counters for the progress bar.
struct Progress {
    bar: ProgressBar,
    done: AtomicUsize,
    success: AtomicUsize,
    quiet: bool,
    verbose: bool,
}

impl Progress {
    fn new(total: usize, quiet: bool, verbose: bool) -> Progress {
        let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(total as u64) };
        if let Ok(style) = ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30.cyan/blue} {pos}/{len} trials · {msg} · ETA {eta}",
        ) {
            bar.set_style(style);
        }
        bar.set_message("success -");
        Progress { bar, done: AtomicUsize::new(0), success: AtomicUsize::new(0), quiet, verbose }
    }

    fn trial_done(&self, cell: &Cell, record: &TrialRecord) {
        let done = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        let success = self.success.fetch_add(usize::from(record.result.task_completed), Ordering::SeqCst)
            + usize::from(record.result.task_completed);
        self.bar.inc(1);
        self.bar.set_message(format!("success {:.1}% ({success}/{done})", 100.0 * success as f64 / done as f64));
        if self.verbose {
            let mark = if record.result.task_completed { "pass" } else { "FAIL" };
            let why = record.failure.as_ref().map(|f| format!(" at {} ({})", f.node, f.kind)).unwrap_or_default();
            self.say(&format!(
                "  {} {} task {:02} seed {:03}: {mark}{why} in {:.1} s",
                cell.row(),
                cell.column(),
                record.task_id,
                record.seed,
                record.result.wall_s
            ));
        }
    }

    fn say(&self, line: &str) {
        if !self.quiet {
            self.bar.suspend(|| eprintln!("{line}"));
        }
    }
}

async fn run_grid(args: &BenchmarkArgs, bench: &Benchmark) -> Result<u8, String> {
    let io = |what: &str, p: &Path, e: std::io::Error| format!("cannot {what} {}: {e}", p.display());
    let run_dir = match args.resume.then(|| latest_run_dir(&bench.output_dir)).flatten() {
        Some(dir) => dir,
        None => {
            if args.resume {
                eprintln!("note: no earlier run under {} to resume; starting a new one", bench.output_dir.display());
            }
            new_run_dir(&bench.output_dir)
        }
    };
    std::fs::create_dir_all(&run_dir).map_err(|e| io("create", &run_dir, e))?;
    let stamp = run_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let _ = std::fs::copy(&bench.config, run_dir.join("config.yaml"));
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the gap executable: {e}"))?;

    let finished: Vec<Option<CellResult>> = bench
        .cells
        .iter()
        .map(|c| if args.resume { CellResult::read(&run_dir.join(c.rel_dir()).join("cell_result.json")) } else { None })
        .collect();
    let reused = finished.iter().filter(|c| c.is_some()).count();
    let to_run: usize = bench.cells.iter().zip(&finished).filter(|(_, f)| f.is_none()).map(|(c, _)| c.n_trials()).sum();
    let progress = Arc::new(Progress::new(to_run, args.quiet, args.verbose));
    progress.say(&format!(
        "benchmark {}: {} cells ({reused} finished earlier), {to_run} trials to run, in {}",
        bench.config.display(),
        bench.cells.len(),
        run_dir.display()
    ));

    let signals = gap_core::stop::StopSignals::install().map_err(|e| e.to_string())?;
    let cancel = CancellationToken::new();
    let ctrl_c = signals.cancel_on_stop(cancel.clone(), None);
    let started = Instant::now();
    let mut results = Vec::new();
    for (cell, done) in bench.cells.iter().zip(finished) {
        if let Some(done) = done {
            results.push(done);
            continue;
        }
        let cell_dir = run_dir.join(cell.rel_dir());
        let t0 = Instant::now();
        match run_cell(&exe, bench, cell, &run_dir, &progress, &cancel).await {
            CellEnd::Done(trials) => {
                let result = CellResult::from_trials(cell, trials, t0.elapsed().as_secs_f64());
                result.write(&cell_dir.join("cell_result.json")).map_err(|e| io("write", &cell_dir, e))?;
                progress.say(&format!(
                    "  {} {}: success {}/{} ({} errors) in {:.1} s",
                    cell.row(),
                    cell.column(),
                    result.n_success,
                    result.n_trials,
                    result.n_errors,
                    result.wall_clock_s
                ));
                results.push(result);
            }
            CellEnd::Error(e) => {
                progress.say(&format!("  {} {}: ERROR {e}", cell.row(), cell.column()));
                results.push(CellResult::errored(cell, e));
            }
            CellEnd::Interrupted => {
                // The unfinished cell leaves nothing behind: a resume runs it from scratch.
                let _ = std::fs::remove_dir_all(&cell_dir);
                progress.bar.abandon();
                let kept = results.iter().filter(|r| r.error.is_none()).count();
                eprintln!(
                    "interrupted: the running trials were killed; {kept} finished cells are kept in {} (continue with --resume)",
                    run_dir.display()
                );
                return Ok(INTERRUPTED);
            }
        }
    }
    ctrl_c.abort();
    progress.bar.finish_and_clear();

    let videos = link_videos(&run_dir, &results);
    let gate = Gate::of(&results, bench.gate_threshold);
    report::write_all(bench, &run_dir, &stamp, &results, &gate, &videos).map_err(|e| io("write", &run_dir, e))?;
    let flag = format!("done {} cells in {:.1} s\n", results.len(), started.elapsed().as_secs_f64());
    for m in &bench.modes {
        let dir = run_dir.join(m.name());
        if dir.is_dir() {
            let _ = std::fs::write(dir.join("aaa_done_flag.txt"), &flag);
        }
    }
    std::fs::write(run_dir.join("aaa_done_flag.txt"), &flag).map_err(|e| io("write", &run_dir, e))?;

    print!("{}", report::pivot_text(&results));
    let failures = report::Failures::of(&results);
    if let Some((skill, n)) = failures.ranked().first() {
        println!("most failures: {skill} ({n} of {} failed trials)", failures.n_failed);
    }
    println!(
        "benchmark: {} trials in {} cells, success {}/{} = {:.1}%; report: {}",
        gate.n_trials,
        results.len(),
        gate.n_success,
        gate.n_trials,
        100.0 * gate.success_rate,
        run_dir.join("report.md").display()
    );
    if args.gate {
        println!("{}", gate.line());
        return Ok(if gate.pass { 0 } else { 1 });
    }
    Ok(0)
}

enum CellEnd {
    Done(Vec<TrialRecord>),
    Error(String),
    Interrupted,
}

/// Runs every trial of `cell`, `num_workers` at a time.
async fn run_cell(
    exe: &Path,
    bench: &Benchmark,
    cell: &Cell,
    run_dir: &Path,
    progress: &Arc<Progress>,
    cancel: &CancellationToken,
) -> CellEnd {
    let cell_dir = run_dir.join(cell.rel_dir());
    let wf_dir = cell_dir.with_file_name(format!("{}__wf", cell.variation));
    if cell_dir.exists()
        && let Err(e) = std::fs::remove_dir_all(&cell_dir)
    {
        return CellEnd::Error(format!("cannot clear {}: {e}", cell_dir.display()));
    }
    if let Err(e) = std::fs::create_dir_all(&cell_dir) {
        return CellEnd::Error(format!("cannot create {}: {e}", cell_dir.display()));
    }
    let plans = match mode::prepare(cell, &wf_dir, &bench.llm, &bench.skills).await {
        Ok(p) => p,
        Err(e) => return CellEnd::Error(e),
    };
    let workers = Arc::new(Semaphore::new(cell.num_workers));
    let mut tasks = tokio::task::JoinSet::new();
    for plan in plans {
        for seed in 1..=cell.n_seeds {
            let rel = cell.rel_dir().join(format!("task_{:02}", plan.task_id)).join(format!("trial_{seed:03}"));
            let dir = run_dir.join(&rel);
            let spec = TrialSpec {
                workflow: plan.workflow.clone(),
                sim: format!("{}/{}:{seed}", cell.task_family.name(), plan.task_id),
                trace_dir: dir.clone(),
                set: plan.set.clone(),
                skills: bench.skills.clone(),
                checkpoints: bench.checkpoints.clone(),
                timeout: cell.timeout,
                video: cell.record_video.then(|| dir.join("video.mp4")),
            };
            let (workers, exe, cancel, progress, cell) =
                (workers.clone(), exe.to_path_buf(), cancel.clone(), progress.clone(), cell.clone());
            let (task_id, run_dir) = (plan.task_id, run_dir.to_path_buf());
            tasks.spawn(async move {
                let _slot = tokio::select! {
                    slot = workers.acquire_owned() => slot,
                    _ = cancel.cancelled() => return None,
                };
                let _ = std::fs::create_dir_all(&spec.trace_dir);
                let TrialEnd::Done(result) = trial::run(&exe, &spec, &cancel).await else { return None };
                let record = finish_trial(&run_dir, &rel, task_id, seed, result);
                progress.trial_done(&cell, &record);
                Some(record)
            });
        }
    }
    let mut records = Vec::new();
    while let Some(joined) = tasks.join_next().await {
        match joined {
            Ok(Some(r)) => records.push(r),
            Ok(None) => {}
            Err(e) => return CellEnd::Error(format!("a trial task failed: {e}")),
        }
    }
    if cancel.is_cancelled() { CellEnd::Interrupted } else { CellEnd::Done(records) }
}

/// Attributes the failure, renames the trial directory to `trial_SSS_{pass,fail}` and writes
/// its `trial_result.json`.
fn finish_trial(run_dir: &Path, rel: &Path, task_id: usize, seed: u64, mut result: trial::TrialResult) -> TrialRecord {
    let dir = run_dir.join(rel);
    let failure = trial::attribute(&dir, &result);
    let mark = if result.task_completed { "pass" } else { "fail" };
    let name = format!("{}_{mark}", rel.file_name().map(|n| n.to_string_lossy()).unwrap_or_default());
    let new_rel = rel.with_file_name(name);
    let new_dir = run_dir.join(&new_rel);
    let rel = match std::fs::rename(&dir, &new_dir) {
        Ok(()) => new_rel,
        Err(_) => rel.to_path_buf(),
    };
    if let Some(video) = result.video.take() {
        let file = Path::new(&video).file_name().map(|f| rel.join(f));
        result.video = file.map(|f| f.display().to_string());
    }
    let record = TrialRecord { task_id, seed, dir: rel.display().to_string(), result, failure };
    if let Ok(bytes) = serde_json::to_vec_pretty(&record) {
        let _ = std::fs::write(run_dir.join(&rel).join("trial_result.json"), bytes);
    }
    record
}

/// Hard-links (or copies) every trial video into `videos/` under a flat name; returns the names.
fn link_videos(run_dir: &Path, cells: &[CellResult]) -> Vec<String> {
    let mut names = Vec::new();
    for c in cells {
        for t in &c.trials {
            let Some(video) = &t.result.video else { continue };
            let src = run_dir.join(video);
            if !src.is_file() {
                continue;
            }
            let flat = Path::new(video).components().map(|p| p.as_os_str().to_string_lossy()).collect::<Vec<_>>();
            let name = flat.join("__");
            let dir = run_dir.join("videos");
            if std::fs::create_dir_all(&dir).is_err() {
                continue;
            }
            let dst = dir.join(&name);
            let linked = dst.exists() || std::fs::hard_link(&src, &dst).is_ok() || std::fs::copy(&src, &dst).is_ok();
            if linked {
                names.push(name);
            }
        }
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_directories_are_stamps() {
        assert!(is_stamp("20261219_174501"));
        assert!(is_stamp("20261219_174501_2"));
        assert!(!is_stamp("20261219_17450"));
        assert!(!is_stamp("run_20261219_174501"));
        assert!(!is_stamp("20261219_174501_"));
        let root = tempfile::tempdir().expect("tempdir");
        for d in ["20261219_174501", "20261219_184501", "notes", "20261219_184501_2"] {
            std::fs::create_dir(root.path().join(d)).expect("mkdir");
        }
        assert_eq!(latest_run_dir(root.path()), Some(root.path().join("20261219_184501_2")));
    }
}
