//! `gap collect`: the workflow as a scripted expert — runs it for N episodes of a simulator
//! task family and records every episode into one bag (docs/recording.md).
//!
//! One simulator, one bag: before each episode the simulator loads the episode's task and seed
//! (seed `s` runs task `s % task_count`, as `gap sweep`, unless `--sim` names a task), the
//! recorder writes a start marker, the graph runs with the simulator's frames, tf and applied
//! actions going straight into the bag, and the end marker carries the simulator's verdict
//! (`sim.check_success`), never the end node's. Ctrl-C ends the current episode as failed and
//! closes the bag.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use gap_connector_sim::{RecordingOptions, SimConnector, SimSpec, TaskFamily};
use gap_core::recording::MessageSink;
use gap_core::{CancellationToken, ToolRegistry};
use gap_executor::checkpoint::CheckpointMode;
use gap_executor::cli::{self, Run};
use gap_executor::recording::{EventRecorder, episode_success};
use gap_executor::trace::RunObserver;
use gap_recorder::{BagOptions, EpisodeTask, Recorder};

/// Arguments of `gap collect`.
#[derive(Debug, Clone, clap::Args)]
pub struct CollectArgs {
    /// Workflow file or directory (the scripted expert).
    pub workflow: PathBuf,
    /// Task family, optionally with a fixed task: tabletop/pick_place or tabletop/pick_place/3.
    #[arg(long)]
    pub sim: String,
    /// Number of episodes.
    #[arg(long, default_value_t = 10)]
    pub episodes: u64,
    /// First seed (episodes use seeds first..first+N).
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// The bag directory to create (default `outputs/bags/collect_<timestamp>`).
    #[arg(long, short = 'o', value_name = "BAG")]
    pub out: Option<PathBuf>,
    /// Cameras are recorded every this many 20 Hz control steps (2: 10 Hz).
    #[arg(long, default_value_t = 2)]
    pub camera_every: u32,
    /// Records no depth images.
    #[arg(long)]
    pub no_depth: bool,
    /// Placeholder values for the workflow.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Skill registry directories (see `gap run --skills`).
    #[arg(long = "skills", visible_alias = "registry", value_name = "PATH")]
    pub skills: Vec<PathBuf>,
    /// What failing checkpoints do.
    #[arg(long, default_value = "warn", value_parser = ["off", "warn", "raise"])]
    pub checkpoints: String,
}

/// Runs the collection; 0 when every episode was recorded (whatever their outcome), 1 on a
/// failure to set up or to write the bag, 2 on bad arguments.
pub async fn run(args: CollectArgs) -> u8 {
    match collect(&args).await {
        Ok(()) => 0,
        Err(cli::CliError::Usage(m)) => {
            eprintln!("error: {m}");
            2
        }
        Err(cli::CliError::Failed(m)) => {
            eprintln!("error: {m}");
            1
        }
    }
}

fn failed(what: &str) -> impl FnOnce(String) -> cli::CliError + '_ {
    move |e| cli::CliError::Failed(format!("{what}: {e}"))
}

async fn collect(args: &CollectArgs) -> Result<(), cli::CliError> {
    if args.episodes == 0 {
        return Err(cli::CliError::Usage("--episodes must be at least 1".into()));
    }
    let spec = SimSpec::parse(&args.sim).map_err(|e| cli::CliError::Usage(format!("--sim {}: {e}", args.sim)))?;
    let fixed_task =
        args.sim.trim().rsplit('/').next().is_some_and(|l| !l.is_empty() && l.bytes().all(|b| b.is_ascii_digit()));
    let task_count = TaskFamily::parse(&spec.family).map(|f| f.task_count()).unwrap_or(1);
    let mode: CheckpointMode = args.checkpoints.parse().map_err(cli::CliError::Usage)?;
    let (wf, skills) = cli::load_workflow(&args.workflow, &args.set, &args.skills)?;
    let name = wf.meta.get("name").and_then(|n| n.as_str()).unwrap_or("collect").to_string();

    let connector = SimConnector::start(spec.clone()).map_err(|e| failed("--sim")(e.to_string()))?;
    let mut registry = ToolRegistry::new();
    connector.register_tools(&mut registry).map_err(|e| failed("--sim")(e.to_string()))?;
    let mut setup = cli::build_registry(None, &[], skills.as_deref(), None, registry).await?;
    setup.world = Some(connector.world_source());

    let out = args.out.clone().unwrap_or_else(|| cli::new_run_dir(&PathBuf::from("outputs/bags")));
    let recorder = Arc::new(Recorder::create(&out, BagOptions::default()).map_err(|e| failed("-o")(e.to_string()))?);
    let options =
        RecordingOptions { camera_every: args.camera_every.max(1), depth: !args.no_depth, ..Default::default() };
    connector
        .attach_recording(Some((recorder.clone() as Arc<dyn MessageSink>, options)))
        .await
        .map_err(|e| failed("recording")(e.to_string()))?;

    let signals = gap_core::stop::StopSignals::install().map_err(|e| cli::CliError::Failed(e.to_string()))?;
    let cancel = CancellationToken::new();
    let ctrl_c =
        signals.cancel_on_stop(cancel.clone(), Some("interrupted: ending this episode as failed and closing the bag"));
    let started = Instant::now();
    let mut successes = 0;
    let mut done = 0;
    for k in 0..args.episodes {
        if cancel.is_cancelled() {
            break;
        }
        let seed = args.first_seed + k;
        let task_id = if fixed_task { spec.task_id } else { (seed % task_count as u64) as usize };
        let info = connector.reset_episode(task_id, seed).await.map_err(|e| failed("reset")(e.to_string()))?;
        let episode = EpisodeTask { task: info.instruction.clone(), family: info.family.clone(), seed };
        let index = recorder.begin_episode(episode).map_err(|e| failed("recording")(e.to_string()))?;
        let run_id = format!("{name}_episode_{index}");
        let observer = Arc::new(EventRecorder::new(recorder.clone(), &run_id)) as Arc<dyn RunObserver>;
        let run = Run {
            wf: wf.clone(),
            inputs: Default::default(),
            mode,
            skills: skills.clone(),
            trace_dir: None,
            quiet: true,
        };
        let t0 = Instant::now();
        let finished = cli::execute(run, &setup, cancel.clone(), vec![observer], None).await;
        let (success, reason) = match &finished {
            Ok(f) if cancel.is_cancelled() => (false, format!("interrupted ({})", cli::status_word(&f.outcome))),
            Ok(f) => episode_success(f.outcome.success, f.task_check.as_ref()),
            Err(e) => (false, format!("{e:?}")),
        };
        recorder.end_episode(success, &reason).map_err(|e| failed("recording")(e.to_string()))?;
        successes += usize::from(success);
        done += 1;
        let verdict = if success { "success".to_string() } else { format!("failed: {reason}") };
        eprintln!(
            "episode {}/{} task {task_id} seed {seed}: {verdict} ({:.1} s)",
            k + 1,
            args.episodes,
            t0.elapsed().as_secs_f64()
        );
    }
    ctrl_c.abort();
    let _ = connector.attach_recording(None).await;
    let summary = recorder.close().map_err(|e| failed("closing the bag")(e.to_string()))?;
    println!(
        "collected {done} episodes ({successes} successful) in {:.1} s: {} messages, {:.1} MB in {}",
        started.elapsed().as_secs_f64(),
        summary.message_count,
        summary.file_bytes as f64 / 1e6,
        summary.dir.display()
    );
    Ok(())
}
