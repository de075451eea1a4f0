//! Success-rate sweep of a workflow over seeded episodes: for each seed `s` of the range it runs
//! task `s % 10` with seed `s` on a fresh connector, judges the trial with `sim.check_success`
//! (never the graph's exit status) and prints the success rate, the mean wall time per trial and
//! the failures grouped by the node or subgraph exit where they went wrong.
//!
//! ```text
//! cargo run --release -p gap_connector_sim --example sweep -- \
//!     [--family tabletop/pick_place] [--seeds 1..=50] [--workflow examples/pick_place] [--traces DIR]
//! ```
//! `--family` may be repeated. Traces go to a temporary directory unless `--traces` is given.

#[path = "../tests/graph_run.rs"]
mod graph_run;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use graph_run::{Trial, pick_place_dir, run_trial};

struct Args {
    families: Vec<String>,
    seeds: std::ops::RangeInclusive<u64>,
    workflow: PathBuf,
    traces: Option<PathBuf>,
}

fn parse_seeds(text: &str) -> Result<std::ops::RangeInclusive<u64>, String> {
    let bad = || format!("--seeds expects A..=B (e.g. 1..=50), got `{text}`");
    let (a, b) = text.split_once("..=").ok_or_else(bad)?;
    Ok(a.trim().parse().map_err(|_| bad())?..=b.trim().parse().map_err(|_| bad())?)
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args { families: Vec::new(), seeds: 1..=50, workflow: pick_place_dir(), traces: None };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--family" => args.families.push(value()?),
            "--seeds" => args.seeds = parse_seeds(&value()?)?,
            "--workflow" => args.workflow = PathBuf::from(value()?),
            "--traces" => args.traces = Some(PathBuf::from(value()?)),
            other => return Err(format!("unknown argument `{other}` (see the header of examples/sweep.rs)")),
        }
    }
    if args.families.is_empty() {
        args.families.push("tabletop/pick_place".into());
    }
    Ok(args)
}

fn summarize(family: &str, trials: &[Trial]) {
    let n = trials.len().max(1);
    let ok = trials.iter().filter(|t| t.success).count();
    let wall: Duration = trials.iter().map(|t| t.wall).sum();
    println!(
        "{family}: {ok}/{} succeeded ({:.0}%), mean wall time {:.2} s per trial",
        trials.len(),
        100.0 * ok as f64 / n as f64,
        wall.as_secs_f64() / n as f64
    );
    let mut by_node: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for t in trials.iter().filter(|t| !t.success) {
        by_node.entry(t.failed_at.as_deref().unwrap_or("?")).or_default().push(&t.spec);
    }
    for (node, specs) in by_node {
        println!("  failed at {node}: {} ({})", specs.len(), specs.join(", "));
    }
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let Ok(rt) = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() else {
        eprintln!("error: cannot start the async runtime");
        return ExitCode::from(1);
    };
    let tmp = tempfile::tempdir();
    let traces = match (&args.traces, &tmp) {
        (Some(dir), _) => dir.clone(),
        (None, Ok(t)) => t.path().to_path_buf(),
        (None, Err(e)) => {
            eprintln!("error: no temporary directory for traces: {e}");
            return ExitCode::from(1);
        }
    };
    for family in &args.families {
        let mut trials = Vec::new();
        for seed in args.seeds.clone() {
            let spec = format!("{family}/{}:{seed}", seed % 10);
            let dir = traces.join(family.replace('/', "_")).join(format!("seed_{seed:03}"));
            match run_trial(&rt, &spec, &args.workflow, &dir) {
                Ok(t) => {
                    println!(
                        "{spec}: {} in {:.2} s{}",
                        if t.success { "success" } else { "FAIL" },
                        t.wall.as_secs_f64(),
                        t.failed_at.as_ref().map(|f| format!(" (at {f})")).unwrap_or_default()
                    );
                    trials.push(t);
                }
                Err(e) => {
                    eprintln!("error: {spec}: {e}");
                    return ExitCode::from(1);
                }
            }
        }
        summarize(family, &trials);
    }
    ExitCode::SUCCESS
}
