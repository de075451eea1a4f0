//! The signals that ask a gap process to stop: Ctrl-C (SIGINT) and SIGTERM.
//!
//! Every gap binary stops the same way on both: a run is cancelled (its recovery runs and its
//! trace is finished), a node shuts down, a server closes. [`StopSignals::install`] replaces the
//! default action at once, not when something first awaits it: a signal that comes before
//! anything awaits [`StopSignals::recv`] is kept, instead of killing the process with its trace
//! unfinished. (`tokio::signal::ctrl_c()` installs at its first poll, which a `select!` whose
//! other branch is ready at once never does.)

use tokio::signal::unix::{Signal, SignalKind, signal};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;

/// A stop-signal handler could not be installed (no tokio runtime with signals enabled, or the
/// OS refused).
#[derive(Debug, thiserror::Error)]
#[error("installing the {signal} handler: {source}")]
pub struct InstallError {
    signal: &'static str,
    source: std::io::Error,
}

/// The handlers of SIGINT and SIGTERM; every signal after [`StopSignals::install`] is delivered
/// to the next [`StopSignals::recv`].
pub struct StopSignals {
    interrupt: Signal,
    terminate: Signal,
}

impl StopSignals {
    /// Installs both handlers now. Call it inside a tokio runtime, before the process says it is
    /// ready (prints its address, reports ready, starts the run).
    pub fn install() -> Result<StopSignals, InstallError> {
        let install =
            |kind: SignalKind, name: &'static str| signal(kind).map_err(|source| InstallError { signal: name, source });
        Ok(StopSignals {
            interrupt: install(SignalKind::interrupt(), "SIGINT")?,
            terminate: install(SignalKind::terminate(), "SIGTERM")?,
        })
    }

    /// Resolves at the next Ctrl-C or SIGTERM.
    pub async fn recv(&mut self) {
        tokio::select! {
            _ = self.interrupt.recv() => {}
            _ = self.terminate.recv() => {}
        }
    }

    /// Resolves at the next Ctrl-C or SIGTERM, owning the handlers (for a server's graceful
    /// shutdown, or one branch of a `select!`).
    pub async fn stopped(mut self) {
        self.recv().await
    }

    /// Cancels `cancel` at the next Ctrl-C or SIGTERM, after saying `why` on stderr when given.
    /// Abort the returned task once the work it guards is done.
    pub fn cancel_on_stop(self, cancel: CancellationToken, why: Option<&'static str>) -> JoinHandle<()> {
        tokio::spawn(async move {
            self.stopped().await;
            if let Some(why) = why {
                eprintln!("{why}");
            }
            cancel.cancel();
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use std::time::Duration;

    fn raise(sig: i32) {
        let status = std::process::Command::new("kill")
            .args([format!("-{sig}"), std::process::id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
    }

    // One test raises both signals in turn: the handlers are process-wide, and a second test
    // raising SIGINT while this one awaits would be caught by it.
    #[tokio::test]
    async fn a_signal_before_anyone_awaits_is_kept_for_the_next_recv() {
        let mut signals = StopSignals::install().unwrap();
        for sig in [2, 15] {
            raise(sig);
            // Nothing awaits while the signal arrives; the default action would have killed us.
            tokio::time::sleep(Duration::from_millis(100)).await;
            tokio::time::timeout(Duration::from_secs(10), signals.recv()).await.unwrap();
        }
        let cancel = CancellationToken::new();
        let task = signals.cancel_on_stop(cancel.clone(), None);
        raise(2);
        tokio::time::timeout(Duration::from_secs(10), cancel.cancelled()).await.unwrap();
        task.await.unwrap();
    }
}
