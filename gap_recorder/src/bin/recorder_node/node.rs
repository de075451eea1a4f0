//! The node of `recorder_node` (see `main.rs`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use gap_recorder::dds::{DdsRecording, RecordingReport, check_topics};
use gap_recorder::{BagOptions, Queued, Recorder};
use gap_ros::diagnostics::{Diagnostics, DiagnosticsOptions, Status};
use gap_ros::node::GapNode;
use gap_ros::params::ParamDecl;
use gap_ros::process::{Failure, StopSignals};
use ros2_client::parameters::ParameterValue;

const NODE_NAME: &str = "recorder_node";
const USAGE: &str =
    "usage: recorder_node --ros-args -p output:=DIR -p topics:=\"[/a, /b]\" | -p all:=true [-p use_sim_time:=true]";

pub fn main() -> ExitCode {
    gap_ros::process::main(NODE_NAME, run, || {})
}

/// The node's parameters (all read once at start).
pub fn declarations() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new("output", ParameterValue::String(String::new()))
            .description("The bag directory to create (empty: rosbag2_<YYYY_MM_DD-HH_MM_SS> in the working directory)")
            .read_only(),
        ParamDecl::new("topics", ParameterValue::StringArray(Vec::new()))
            .description("Absolute names of the topics to record")
            .read_only(),
        ParamDecl::new("all", ParameterValue::Boolean(false))
            .description("Record every discovered topic whose type gap knows")
            .read_only(),
        ParamDecl::new("flush_interval", ParameterValue::Double(0.5))
            .description("Seconds between chunk flushes (the most a killed recording loses)")
            .constraints("> 0")
            .read_only(),
    ]
}

/// What the parameters say to record.
struct Config {
    output: PathBuf,
    topics: Vec<String>,
    all: bool,
    flush_interval: Duration,
}

impl Config {
    /// From the command line's parameters (the last value of a name wins), checked before the
    /// node exists so that a bad one costs one line and no DDS traffic.
    fn from_params(params: &[(String, ParameterValue)]) -> Result<Config, String> {
        let given = |name: &str| params.iter().rev().find(|(n, _)| n == name).map(|(_, v)| v.clone());
        let output = match given("output") {
            None => String::new(),
            Some(ParameterValue::String(s)) => s,
            Some(other) => return Err(format!("parameter 'output' must be a string, not {other:?}")),
        };
        let output = match output.is_empty() {
            true => PathBuf::from(chrono::Local::now().format("rosbag2_%Y_%m_%d-%H_%M_%S").to_string()),
            false => PathBuf::from(output),
        };
        let topics = match given("topics") {
            None => Vec::new(),
            Some(ParameterValue::StringArray(t)) => t,
            Some(ParameterValue::String(t)) => vec![t],
            Some(other) => return Err(format!("parameter 'topics' must be a list of names, not {other:?}")),
        };
        let all = match given("all") {
            None => false,
            Some(ParameterValue::Boolean(b)) => b,
            Some(other) => return Err(format!("parameter 'all' must be true or false, not {other:?}")),
        };
        check_topics(&topics, all).map_err(|e| format!("{e} (-p topics:=\"[/a, /b]\" or -p all:=true)"))?;
        let flush_interval = match given("flush_interval") {
            None => BagOptions::default().flush_interval,
            Some(ParameterValue::Double(s)) if s.is_finite() && s > 0.0 => Duration::from_secs_f64(s),
            Some(ParameterValue::Integer(s)) if s > 0 => Duration::from_secs(s as u64),
            Some(other) => {
                return Err(format!("parameter 'flush_interval' must be a positive number of seconds, not {other:?}"));
            }
        };
        Ok(Config { output, topics, all, flush_interval })
    }
}

async fn run(rosout: gap_ros::rosout::Rosout) -> Result<(), Failure> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let args = gap_ros::args::parse(&argv).map_err(|e| Failure::Usage(e.to_string()))?;
    if args.user_args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return Ok(());
    }
    if let Some(other) = args.user_args.first() {
        return Err(Failure::Usage(format!("unknown argument `{other}`\n{USAGE}")));
    }
    let params = args
        .parameters_for(&args.namespace_or("/"), args.node_name_or(NODE_NAME), |p| std::fs::read_to_string(p))
        .map_err(|e| Failure::Usage(e.to_string()))?;
    let config = Config::from_params(&params).map_err(Failure::Usage)?;
    let diagnostics_options =
        DiagnosticsOptions::new("none").with_parameters(&params).map_err(|e| Failure::Usage(e.to_string()))?;
    let mut declared = declarations();
    declared.extend(diagnostics_options.parameters());
    let domain = gap_ros::node::domain_id_from_env().map_err(|e| Failure::Usage(e.to_string()))?;
    let node =
        GapNode::with_parameters(NODE_NAME, "/", args, domain, declared).map_err(|e| Failure::Usage(e.to_string()))?;
    let _rosout = rosout.attach(&node).map_err(|e| Failure::Run(e.to_string()))?;

    let options = BagOptions { flush_interval: config.flush_interval, ..BagOptions::default() };
    let recording = DdsRecording::start(&node, &config.output, options, &config.topics, config.all)
        .await
        .map_err(|e| Failure::Run(e.to_string()))?;
    let diagnostics =
        Diagnostics::start(&node, diagnostics_options).map_err(|e| Failure::Run(format!("/diagnostics: {e}")))?;
    add_recording_status(&diagnostics, &recording, &config);
    tracing::info!("recording to {}", config.output.display());
    let mut stop = StopSignals::install()?;
    println!("READY {}", node.fully_qualified_name());
    stop.recv().await;
    diagnostics.remove("recording");
    let report = recording.finish().await.map_err(|e| Failure::Run(e.to_string()))?;
    log_report(&report);
    Ok(())
}

/// The message rate between two diagnostics updates.
struct Rate {
    last: Mutex<(Instant, u64)>,
}

impl Rate {
    fn per_second(&self, messages: u64) -> f64 {
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        let (t0, n0) = *last;
        let secs = t0.elapsed().as_secs_f64();
        *last = (Instant::now(), messages);
        if secs > 0.0 { messages.saturating_sub(n0) as f64 / secs } else { 0.0 }
    }
}

/// `<node>: recording`: error once the writer failed, warn while nothing is subscribed yet.
fn add_recording_status(diagnostics: &Diagnostics, recording: &DdsRecording, config: &Config) {
    let recorder: Arc<Recorder> = recording.recorder().clone();
    let requested = if config.all { "all".to_string() } else { config.topics.join(", ") };
    let dir = config.output.display().to_string();
    let rate = Rate { last: Mutex::new((Instant::now(), 0)) };
    let subscribed = recording.subscribed();
    diagnostics.add("recording", move || {
        let Queued { messages, bytes } = recorder.queued();
        let subscribed = subscribed.list().len();
        let status = match (recorder.failure(), subscribed) {
            (Some(e), _) => Status::error(format!("recording stopped: {e}")),
            (None, 0) => Status::warn("no publisher of the requested topics discovered yet"),
            (None, n) => Status::ok(format!("recording {n} topics")),
        };
        status
            .with("bag", &dir)
            .with("requested", &requested)
            .with("topics subscribed", subscribed)
            .with("messages", messages)
            .with("MB", format!("{:.2}", bytes as f64 / 1e6))
            .with("messages/s", format!("{:.1}", rate.per_second(messages)))
    });
}

fn log_report(report: &RecordingReport) {
    let s = &report.summary;
    for (name, ty, count) in &s.topics {
        tracing::info!("{name} ({ty}): {count}");
    }
    if report.topics.is_empty() {
        tracing::warn!("no publisher of the requested topics was discovered");
    }
    tracing::info!(
        "recorded {} messages ({:.1} MB) to {}",
        s.message_count,
        s.file_bytes as f64 / 1e6,
        s.dir.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/nodes.md lists every parameter this node declares.
    #[test]
    fn the_node_reference_lists_every_parameter() {
        let reference = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/nodes.md")).unwrap();
        let mut decls = declarations();
        decls.extend(DiagnosticsOptions::new("none").parameters());
        let missing = gap_ros::testing::unlisted_parameters(&reference, "recorder_node", &decls);
        assert!(missing.is_empty(), "docs/nodes.md lacks {missing:?} of recorder_node");
    }
}
