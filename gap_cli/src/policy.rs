//! `gap policy`: the policy bundles of the registries and their servers (docs/policies.md).
//!
//! - `gap policy list` — every policy bundle: serving command, GPU, weights, whether it can run
//!   here and why not (always exit 0);
//! - `gap policy serve NAME [--port N] [--startup-timeout S]` — boots the bundle's server from its
//!   `gap.serving` recipe with `gap_policy_bridge`'s manager (process group, readiness wait),
//!   prints its url and serves until Ctrl-C or SIGTERM, then SIGTERM → SIGKILL. Exit 0 after
//!   Ctrl-C, 1 when the server fails to start or dies, 2 for an unknown policy;
//! - `gap policy replay --demo FILE [--port N]` — the replay reference server itself (the
//!   serving command of `skills/policies/replay-demo`).

use std::path::PathBuf;
use std::time::Duration;

use gap_executor::policies::bundle_recipe;
use gap_executor::skills::{BundleKind, Probe, SkillRegistry, readiness};
use gap_policy_bridge::replay::serve_demo_until;
use gap_policy_bridge::{ManagerOptions, PolicyManager, PolicySource};

use crate::check::gpu_present;
use crate::skills::{RegistryArgs, load_registry};
use crate::table;

#[derive(Debug, clap::Subcommand)]
pub enum PolicyCommand {
    /// Lists the policy bundles: serving command, GPU, weights, ready here or why not.
    List(RegistryArgs),
    /// Starts a policy bundle's server from its serving recipe and serves until Ctrl-C.
    Serve(ServeArgs),
    /// Serves a recorded demo episode as an openpi websocket policy (the replay-demo server).
    Replay(ReplayArgs),
}

#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// The policy bundle (see `gap policy list`).
    pub name: String,
    /// The port substituted for `{port}` (default or 0: a free one).
    #[arg(long)]
    pub port: Option<u16>,
    /// Seconds the server may take to listen (loading weights can take minutes).
    #[arg(long = "startup-timeout", value_name = "SECONDS", default_value_t = 120.0)]
    pub startup_timeout: f64,
    /// Seconds between SIGTERM and SIGKILL when stopping.
    #[arg(long = "evict-grace", value_name = "SECONDS", default_value_t = 10.0)]
    pub evict_grace: f64,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The demo file (gap-policy-demo/1 JSON).
    #[arg(long)]
    pub demo: PathBuf,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// 0 picks a free port.
    #[arg(long, default_value_t = 8000)]
    pub port: u16,
    /// Require `Authorization: Api-Key <key>`.
    #[arg(long = "api-key")]
    pub api_key: Option<String>,
}

/// Runs a `gap policy` subcommand; returns the exit code.
pub async fn run(command: PolicyCommand) -> u8 {
    match command {
        PolicyCommand::List(args) => {
            if let Some(reg) = load_registry(&args) {
                print!("{}", list(&reg, gpu_present()));
            }
            0
        }
        PolicyCommand::Serve(args) => serve(args).await,
        PolicyCommand::Replay(args) => {
            let addr = format!("{}:{}", args.host, args.port);
            let Some(signals) = crate::stop_signals() else { return 1 };
            match serve_demo_until(&args.demo, &addr, args.api_key, signals.stopped()).await {
                Ok(()) => 0,
                Err(e) => {
                    eprintln!("error: {e}");
                    1
                }
            }
        }
    }
}

/// The `gap policy list` table.
pub fn list(reg: &SkillRegistry, gpu: bool) -> String {
    let env = |k: &str| std::env::var(k).ok();
    let probe = Probe { gpu, env: &env };
    let mut rows = vec![["POLICY", "COMMAND", "GPU", "WEIGHTS", "READY", "WHY"].map(String::from).to_vec()];
    for b in reg.bundles().filter(|b| b.kind == BundleKind::Policy) {
        let serving = b.gap.serving.as_ref();
        let r = readiness(b, &probe);
        rows.push(vec![
            b.name.clone(),
            serving.map_or_else(|| "(no gap.serving)".into(), |s| s.command.join(" ")),
            if serving.is_some_and(|s| s.requires_gpu) { "yes" } else { "no" }.into(),
            serving.and_then(|s| s.weights_uri.clone()).unwrap_or_else(|| "-".into()),
            if r.ready { "yes" } else { "no" }.into(),
            r.reasons.join("; "),
        ]);
    }
    if rows.len() == 1 {
        return format!("no policy bundles in {}\n", reg.describe_roots());
    }
    table::format(&rows)
}

fn positive_secs(value: f64, flag: &str) -> Result<Duration, String> {
    if value.is_finite() && value > 0.0 {
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(format!("{flag} must be a positive number of seconds, got {value}"))
    }
}

async fn serve(args: ServeArgs) -> u8 {
    let options = match (
        positive_secs(args.startup_timeout, "--startup-timeout"),
        positive_secs(args.evict_grace, "--evict-grace"),
    ) {
        (Ok(startup_timeout), Ok(evict_grace)) => ManagerOptions { startup_timeout, evict_grace },
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let Some(reg) = load_registry(&args.registry) else { return 2 };
    let Some(bundle) = reg.get(&args.name).filter(|b| b.kind == BundleKind::Policy) else {
        let names: Vec<&str> =
            reg.bundles().filter(|b| b.kind == BundleKind::Policy).map(|b| b.name.as_str()).collect();
        eprintln!("error: unknown policy '{}' (policy bundles: {})", args.name, names.join(", "));
        return 2;
    };
    let mut recipe = match bundle_recipe(bundle) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    recipe.port = args.port.filter(|p| *p != 0);
    let starting = PolicyManager::start(vec![(args.name.clone(), PolicySource::Managed(recipe))], options);
    // One listener for the whole command: a Ctrl-C between two listeners would be lost (tokio
    // has replaced the default action by then).
    let Some(signals) = crate::stop_signals() else { return 1 };
    let stop = signals.stopped();
    tokio::pin!(stop);
    let mut manager = tokio::select! {
        started = starting => match started {
            Ok(m) => m,
            Err(e) => {
                eprintln!("error: {e}");
                return 1;
            }
        },
        // Ctrl-C while the server loads: the dropped start kills its process group.
        _ = &mut stop => {
            eprintln!("interrupted while '{}' was starting", args.name);
            return 0;
        }
    };
    for s in manager.servers() {
        eprintln!("policy '{}': serving on {} (pid {}); Ctrl-C stops it", s.name, s.url, s.pid);
        println!("{}", s.url);
    }
    let code = tokio::select! {
        _ = &mut stop => 0,
        exited = manager.wait_any_exit() => {
            let (name, status) = exited.unwrap_or_default();
            eprintln!("error: policy server '{name}' exited ({status})");
            1
        }
    };
    manager.shutdown().await;
    code
}
