//! `gap_policy_replay --demo FILE [--host H] [--port N] [--api-key K]`: serves a recorded demo
//! over the openpi websocket protocol (the reference policy of `skills/policies/replay-demo`;
//! `gap policy replay` is the same server). Runs until SIGTERM or Ctrl-C.
//! Exit codes: 0 stopped, 1 failed to start, 2 usage.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use gap_core::stop::StopSignals;
use gap_policy_bridge::replay::serve_demo_until;

#[derive(Parser)]
#[command(about = "Serves a recorded demo episode as an openpi websocket policy")]
struct Args {
    /// The demo file (gap-policy-demo/1 JSON).
    #[arg(long)]
    demo: PathBuf,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// 0 picks a free port (printed).
    #[arg(long, default_value_t = 8000)]
    port: u16,
    /// Require `Authorization: Api-Key <key>`.
    #[arg(long)]
    api_key: Option<String>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let runtime = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return ExitCode::from(1);
        }
    };
    let addr = format!("{}:{}", args.host, args.port);
    let served = runtime.block_on(async {
        let stop = StopSignals::install().map_err(|e| e.to_string())?;
        serve_demo_until(&args.demo, &addr, args.api_key, stop.stopped()).await.map_err(|e| e.to_string())
    });
    match served {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
