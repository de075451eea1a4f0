//! One action goal at a time, robust to what DDS does on a loaded machine: an action client
//! that waits for its server, resends a goal whose response was lost, asks for the result so
//! that a lost request is repeated (and a late answer to the first request still counts), and
//! cancels the goal when the caller is cancelled, times out or goes away.
//!
//! Why not `ActionClient::async_request_result`: it awaits the answer to *its* request id and
//! drops others, so a repeated request would discard the answer to the first one. Here every
//! request id sent is remembered and any answer to one of them is taken.

use std::time::Duration;

use gap_core::CancellationToken;
use gap_ros::node::{GapNode, Wire};
use ros2_client::action::{GetResultResponse, GoalId, GoalStatusEnum};
use ros2_client::{ActionClient, RmwRequestId};
use tokio::time::Instant;

/// How often the result is polled.
const POLL: Duration = Duration::from_millis(10);
/// A result request unanswered this long after the expected end is repeated.
const RESULT_RESEND: Duration = Duration::from_secs(2);
/// How long a cancelled goal may take to report its end.
const CANCEL_WAIT: Duration = Duration::from_secs(3);
/// A new client waits this long before its first request, so the server has discovered it.
const SETTLE: Duration = Duration::from_millis(300);

/// Why a goal did not end with a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActionError {
    /// The server was not discovered.
    #[error(
        "no action server {action} appeared within {secs:.1} s (is the driver running on ROS_DOMAIN_ID={domain} with the same service mapping?)"
    )]
    NoServer {
        /// Resolved action name.
        action: String,
        /// How long we waited.
        secs: f64,
        /// The DDS domain.
        domain: u16,
    },
    /// No goal response to any of the attempts.
    #[error("{action} did not answer the goal request ({attempts} attempts, {secs:.1} s each)")]
    NoGoalResponse {
        /// Resolved action name.
        action: String,
        /// Attempts made.
        attempts: usize,
        /// Seconds per attempt.
        secs: f64,
    },
    /// The server rejected the goal.
    #[error("{action} rejected the goal ({hint})")]
    Rejected {
        /// Resolved action name.
        action: String,
        /// What usually causes it.
        hint: String,
    },
    /// The caller's token fired; the goal was cancelled.
    #[error("cancelled")]
    Cancelled,
    /// No result before the deadline; the goal was cancelled.
    #[error("{action}: no result within {secs:.1} s; the goal was cancelled")]
    Timeout {
        /// Resolved action name.
        action: String,
        /// Seconds waited.
        secs: f64,
    },
    /// DDS failed to send.
    #[error("{action}: {detail}")]
    Dds {
        /// Resolved action name.
        action: String,
        /// The DDS error.
        detail: String,
    },
}

/// A finished goal: its terminal status and result.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome<R> {
    /// `Succeeded`, `Aborted` or `Canceled`.
    pub status: GoalStatusEnum,
    /// The result message.
    pub result: R,
}

/// How waiting for a goal ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ended<R> {
    /// The server reported the end.
    Finished(Outcome<R>),
    /// The caller's `settled` check fired first; the goal is still active on the server.
    Settled,
}

/// An action client of `A` plus its resolved name.
pub struct Action<G, R, F>
where
    G: gap_msgs::Message,
    R: gap_msgs::Message,
    F: gap_msgs::Message,
{
    client: ActionClient<Wire<G>, Wire<R>, Wire<F>>,
    node: GapNode,
    /// Fully qualified, remapped action name.
    pub name: String,
    created: std::time::Instant,
    rejection_hint: &'static str,
}

/// Sends a cancel request for `goal` when dropped unless disarmed: a motion whose caller went
/// away must not keep running.
struct CancelOnDrop<'a, G: gap_msgs::Message, R: gap_msgs::Message, F: gap_msgs::Message> {
    client: &'a ActionClient<Wire<G>, Wire<R>, Wire<F>>,
    goal: GoalId,
    armed: bool,
}

impl<G: gap_msgs::Message, R: gap_msgs::Message, F: gap_msgs::Message> Drop for CancelOnDrop<'_, G, R, F> {
    fn drop(&mut self) {
        if self.armed {
            tracing::warn!("a goal's caller went away; cancelling the goal");
            let _ = self.client.cancel_goal(self.goal);
        }
    }
}

impl<G, R, F> Action<G, R, F>
where
    G: gap_msgs::Message + 'static,
    R: gap_msgs::Message + 'static,
    F: gap_msgs::Message + 'static,
{
    /// A client of `A` at `name` (resolved and remapped by the node).
    pub fn new<A>(
        node: &GapNode,
        name: &str,
        mapping: ros2_client::ServiceMapping,
        rejection_hint: &'static str,
    ) -> Result<Self, gap_ros::node::NodeError>
    where
        A: gap_msgs::Action<Goal = G, Result = R, Feedback = F>,
    {
        let resolved = node.resolve(name)?;
        let client = node.action_client::<A>(name, mapping)?;
        Ok(Action { client, node: node.clone(), name: resolved, created: std::time::Instant::now(), rejection_hint })
    }

    fn dds(&self, detail: impl Into<String>) -> ActionError {
        ActionError::Dds { action: self.name.clone(), detail: detail.into() }
    }

    /// Whether the server's goal and result services are discovered.
    pub fn server_discovered(&self) -> bool {
        let base = self.name.trim_end_matches('/');
        self.node.service_discovered(&format!("{base}/_action/send_goal"))
            && self.node.service_discovered(&format!("{base}/_action/get_result"))
    }

    /// Waits until the server is discovered (and this client is old enough to be known).
    pub async fn wait_for_server(&self, timeout: Duration, cancel: &CancellationToken) -> Result<(), ActionError> {
        let deadline = Instant::now() + timeout;
        while !self.server_discovered() {
            if Instant::now() >= deadline {
                return Err(ActionError::NoServer {
                    action: self.name.clone(),
                    secs: timeout.as_secs_f64(),
                    domain: self.node.domain_id(),
                });
            }
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_millis(20)) => {}
                _ = cancel.cancelled() => return Err(ActionError::Cancelled),
            }
        }
        let ready = self.created + SETTLE;
        tokio::time::sleep_until(Instant::from_std(ready)).await;
        Ok(())
    }

    /// Sends `goal` (up to `attempts` times, `per_attempt` each) and returns its id once
    /// accepted.
    pub async fn send(
        &self,
        goal: G,
        per_attempt: Duration,
        attempts: usize,
        cancel: &CancellationToken,
    ) -> Result<GoalId, ActionError> {
        for attempt in 1..=attempts.max(1) {
            let sent = tokio::select! {
                r = tokio::time::timeout(per_attempt, self.client.async_send_goal(Wire(goal.clone()))) => r,
                _ = cancel.cancelled() => return Err(ActionError::Cancelled),
            };
            match sent {
                Ok(Ok((id, response))) if response.accepted => return Ok(id),
                Ok(Ok(_)) => {
                    return Err(ActionError::Rejected { action: self.name.clone(), hint: self.rejection_hint.into() });
                }
                Ok(Err(e)) => return Err(self.dds(format!("sending the goal failed: {e:?}"))),
                Err(_) => tracing::debug!("{}: no goal response (attempt {attempt}), resending", self.name),
            }
        }
        Err(ActionError::NoGoalResponse {
            action: self.name.clone(),
            attempts: attempts.max(1),
            secs: per_attempt.as_secs_f64(),
        })
    }

    /// Waits for the result of `goal`, expected after about `expected`; gives up (and cancels
    /// the goal) at `deadline` or when `cancel` fires. Dropping the future cancels the goal too.
    pub async fn result(
        &self,
        goal: GoalId,
        expected: Duration,
        deadline: Instant,
        cancel: &CancellationToken,
    ) -> Result<Outcome<R>, ActionError> {
        match self.result_or_settled(goal, expected, deadline, cancel, || false).await? {
            Ended::Finished(o) => Ok(o),
            Ended::Settled => Err(self.dds("the goal settled without a result")),
        }
    }

    /// [`Action::result`], but it also returns [`Ended::Settled`] — leaving the goal running
    /// on the server, neither cancelled nor awaited — as soon as `settled()` says the goal has
    /// done what it can (a gripper whose fingers stopped on an object, which some drivers
    /// never report as stalled).
    pub async fn result_or_settled(
        &self,
        goal: GoalId,
        expected: Duration,
        deadline: Instant,
        cancel: &CancellationToken,
        mut settled: impl FnMut() -> bool,
    ) -> Result<Ended<R>, ActionError> {
        let mut guard = CancelOnDrop { client: &self.client, goal, armed: true };
        let started = Instant::now();
        let mut asked: Vec<RmwRequestId> = Vec::new();
        let mut next_ask = started;
        let outcome = loop {
            if let Some(o) = self.take_result(&asked)? {
                break Ok(Ended::Finished(o));
            }
            if settled() {
                break Ok(Ended::Settled);
            }
            let now = Instant::now();
            if now >= next_ask {
                let id =
                    self.client.request_result(goal).map_err(|e| self.dds(format!("requesting the result: {e:?}")))?;
                asked.push(id);
                next_ask = if asked.len() == 1 { started + expected + RESULT_RESEND } else { now + RESULT_RESEND };
            }
            if now >= deadline {
                break Err(ActionError::Timeout {
                    action: self.name.clone(),
                    secs: (deadline - started).as_secs_f64(),
                });
            }
            tokio::select! {
                _ = tokio::time::sleep(POLL) => {}
                _ = cancel.cancelled() => break Err(ActionError::Cancelled),
            }
        };
        if outcome.is_err() {
            // Cancel, then give the server a moment to report the end (so the next goal does
            // not race this one).
            let _ = self.client.cancel_goal(goal);
            let until = Instant::now() + CANCEL_WAIT;
            while Instant::now() < until {
                if self.take_result(&asked).ok().flatten().is_some() {
                    break;
                }
                tokio::time::sleep(POLL).await;
            }
        }
        guard.armed = false;
        outcome
    }

    /// An answer to one of the `asked` result requests, if one has arrived.
    fn take_result(&self, asked: &[RmwRequestId]) -> Result<Option<Outcome<R>>, ActionError> {
        loop {
            match self.client.result_client().receive_response() {
                Ok(None) => return Ok(None),
                Ok(Some((id, GetResultResponse { status, result: Wire(result) }))) => {
                    if asked.contains(&id) {
                        return Ok(Some(Outcome { status, result }));
                    }
                }
                Err(e) => return Err(self.dds(format!("reading the result: {e:?}"))),
            }
        }
    }
}
