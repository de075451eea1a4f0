//! `gap record`: records topics of any ROS 2 publisher over DDS into a new bag, like
//! `ros2 bag record` (for real robots, or `sim_node` in another process; docs/recording.md).
//!
//! Runs until Ctrl-C (or `--duration`), then closes the bag: a recording stopped this way is
//! complete; one that is killed is readable up to its last flushed chunk (`gap dataset info`
//! says so, `gap dataset repair` completes it).

use std::path::PathBuf;
use std::time::Duration;

use gap_recorder::BagOptions;
use gap_recorder::dds::{DdsRecording, RecordingReport, check_topics};

/// Arguments of `gap record`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Topics to record (absolute names, e.g. /joint_states /agentview/image_raw).
    pub topics: Vec<String>,
    /// The bag directory to create.
    #[arg(long, short = 'o', value_name = "DIR")]
    pub output: PathBuf,
    /// Records every topic that is discovered (and whose type gap knows).
    #[arg(long, short = 'a')]
    pub all: bool,
    /// Stops after this many seconds (default: at Ctrl-C).
    #[arg(long, value_name = "SECS")]
    pub duration: Option<f64>,
    /// The `--ros-args ...` tail (node name, remaps, `-p use_sim_time:=true`).
    #[arg(skip)]
    pub ros_args: Vec<String>,
}

/// Records; 0 when the bag was closed complete, 1 on a failure, 2 on bad arguments.
pub async fn run(args: RecordArgs) -> u8 {
    if let Err(e) = check_topics(&args.topics, args.all) {
        eprintln!("error: {e} (pass --all to record every topic)");
        return 2;
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        eprintln!("error: --duration must be a positive number of seconds, got {d}");
        return 2;
    }
    let ros_args = match gap_ros::args::parse(&args.ros_args) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let node = match gap_ros::node::GapNode::from_env("gap_record", "/", ros_args) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("error: cannot start the ROS 2 node: {e}");
            return 1;
        }
    };
    let recording = match DdsRecording::start(&node, &args.output, BagOptions::default(), &args.topics, args.all).await
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    let Some(mut signals) = crate::stop_signals() else { return 1 };
    eprintln!("recording to {} (Ctrl-C stops)", args.output.display());
    match args.duration {
        Some(secs) => {
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_secs_f64(secs)) => {}
                _ = signals.recv() => {}
            }
        }
        None => signals.recv().await,
    }
    let finished = recording.finish().await;
    drop(node);
    match finished {
        Ok(report) => {
            print_report(&report);
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

fn print_report(report: &RecordingReport) {
    let s = &report.summary;
    for (name, ty, count) in &s.topics {
        println!("{name} ({ty}): {count}");
    }
    if report.topics.is_empty() {
        eprintln!("warning: no publisher of the requested topics was discovered");
    }
    println!("recorded {} messages ({:.1} MB) to {}", s.message_count, s.file_bytes as f64 / 1e6, s.dir.display());
}
