//! `gap viz [DIR]`: a local web app over trace, sweep and benchmark directories.
//!
//! The server (axum, on 127.0.0.1) scans `DIR` on each request for trace directories (those
//! with `events.jsonl` or `dag_trace.json`), `gap sweep` outputs (`sweep_summary.json`) and
//! benchmark runs (`summary.json` with `cells`, tools-and-skills spec §7), and answers a small
//! JSON API that the page (plain HTML/JS/CSS compiled into the binary) draws from. A run's
//! graph is the `gap render` picture of its `workflow.json`, coloured by the statuses its
//! events give; the page polls the events while a run is in progress. Every path the API takes
//! is relative to `DIR` and cannot leave it. API: docs/viz.md.

mod api;
mod collection;
mod image;
mod overlay;

use std::net::SocketAddr;
use std::path::PathBuf;

/// Arguments of `gap viz`.
#[derive(Debug, Clone, clap::Args)]
pub struct VizArgs {
    /// A trace directory, or a directory holding traces, sweeps and benchmark runs.
    #[arg(default_value = "outputs")]
    pub dir: PathBuf,
    /// Port on 127.0.0.1 (0 picks a free one).
    #[arg(long, default_value_t = 9432)]
    pub port: u16,
}

/// Serves until Ctrl-C; returns the exit code.
pub async fn run(args: VizArgs) -> u8 {
    let root = match args.dir.canonicalize() {
        Ok(r) if r.is_dir() => r,
        _ => {
            eprintln!("error: {}: no such directory", args.dir.display());
            return 2;
        }
    };
    let addr = SocketAddr::from(([127, 0, 0, 1], args.port));
    let listener = match tokio::net::TcpListener::bind(addr).await {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: cannot listen on {addr}: {e} (pick another --port)");
            return 1;
        }
    };
    let local = listener.local_addr().unwrap_or(addr);
    let Some(signals) = crate::stop_signals() else { return 1 };
    // The first line of stdout is the address (tests and scripts read it).
    println!("gap viz: http://{local}/ serving {}", root.display());
    let app = api::router(root);
    match axum::serve(listener, app).with_graceful_shutdown(signals.stopped()).await {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: the server stopped: {e}");
            1
        }
    }
}
