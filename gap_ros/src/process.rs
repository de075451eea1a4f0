//! A node binary's process: its runtime, its stop signals and its exit code.
//!
//! Every gap node ends the same way: 0 when it was stopped (Ctrl-C, SIGTERM, a lifecycle
//! `shutdown`), 2 for a bad command line or parameter, 1 for anything else, with the reason as
//! one line `<binary>: <reason>` on stderr. [`main`] is that frame around a node's `run`.

use std::future::Future;
use std::process::ExitCode;
use std::time::Duration;

pub use gap_core::stop::StopSignals;

use crate::rosout::Rosout;

/// How long the runtime's remaining tasks get to finish once `run` has returned.
const RUNTIME_SHUTDOWN: Duration = Duration::from_secs(2);

/// Why a node stopped other than being asked to.
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// A bad command line, parameter or config (exit 2).
    #[error("{0}")]
    Usage(String),
    /// Anything else (exit 1).
    #[error("{0}")]
    Run(String),
}

impl Failure {
    /// The process exit code.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            Failure::Usage(_) => ExitCode::from(2),
            Failure::Run(_) => ExitCode::FAILURE,
        }
    }
}

/// Logging to stderr and `/rosout` ([`crate::rosout::init_logging_from_env`]), a multi-thread
/// runtime with two workers, `run` on it, and its result as the exit code. `teardown` runs once
/// the runtime is shut down (a simulator thread to join, server groups to kill).
pub fn main<E, Fut>(binary: &str, run: impl FnOnce(Rosout) -> Fut, teardown: impl FnOnce()) -> ExitCode
where
    E: Into<Failure>,
    Fut: Future<Output = Result<(), E>>,
{
    let rosout = crate::rosout::init_logging_from_env();
    let runtime = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("{binary}: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let result = runtime.block_on(run(rosout)).map_err(Into::into);
    runtime.shutdown_timeout(RUNTIME_SHUTDOWN);
    teardown();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{binary}: {e}");
            e.exit_code()
        }
    }
}

impl From<gap_core::stop::InstallError> for Failure {
    fn from(e: gap_core::stop::InstallError) -> Failure {
        Failure::Run(e.to_string())
    }
}
