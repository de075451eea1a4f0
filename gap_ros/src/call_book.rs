//! The calls one `CallTool` service is running and the ones it has answered, so that a resent
//! request is answered from its original call instead of running the tool again.
//!
//! A request is identified by its client (the request writer's GID in [`RmwRequestId`], which
//! both service mappings fill in) and its `call_id`:
//! - **with a call id**, a request whose `(client, call_id)` is running joins that run, and one
//!   that was answered gets the kept response; the tool runs once per id. The same id with a
//!   different tool or arguments is a client bug and is refused (`BadRequest`) rather than
//!   silently answered with another call's result;
//! - **without** (`call_id` empty, as `ros2 service call` sends), only a request identical to one
//!   still running (same client, tool and arguments) joins it; once answered, an identical
//!   request runs again.
//!
//! **How long answers are kept** ([`Limits`]). The only duplicate a gap client sends is its one
//! resend, `retry_after` (500 ms) after the original, so it reaches the server within about a
//! second of the original's completion; DDS retransmission on a lossy or loaded link can add a
//! few seconds. Answers are kept 60 s by default, far past that, but at most 256 calls and
//! 32 MiB of responses per service (oldest dropped first): a service answering 1 MB
//! observations at 10 Hz then keeps about 3 s of them, which is still past any resend, and a
//! motion or action service (small responses) keeps its last 256 calls.

use std::collections::hash_map::DefaultHasher;
use std::collections::{HashMap, VecDeque};
use std::hash::{Hash, Hasher};
use std::time::{Duration, Instant};

use gap_msgs::gap::{CallToolRequest, CallToolResponse};
use ros2_client::{Gid, RmwRequestId};

/// How many answered calls a service keeps, and for how long.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Answers older than this are dropped (default 60 s).
    pub max_age: Duration,
    /// At most this many answers (default 256).
    pub max_calls: usize,
    /// At most this many bytes of responses (default 32 MiB; a kept answer counts its strings and
    /// payload plus a fixed overhead).
    pub max_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_age: Duration::from_secs(60), max_calls: 256, max_bytes: 32 << 20 }
    }
}

/// What identifies one call: its call id, or (without one) what it asks for.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum CallKey {
    /// `(client, call_id)`.
    Id(Gid, String),
    /// `(client, hash of tool and arguments)`: a request without a call id.
    Request(Gid, u64),
}

/// What to do with an arriving request.
#[derive(Debug, PartialEq)]
pub enum Admission {
    /// Run it; report the response with [`CallBook::finish`] under this key.
    Run(CallKey),
    /// The same call is running: its response will go to this request too.
    Joined,
    /// Answer with this response now without running anything (the kept answer of the same
    /// call, or a refusal of a reused call id).
    Answer(CallToolResponse),
}

struct Running {
    fingerprint: u64,
    waiting: Vec<RmwRequestId>,
}

struct Answered {
    fingerprint: u64,
    response: CallToolResponse,
    at: Instant,
    bytes: usize,
}

/// The running and answered calls of one service.
#[derive(Default)]
pub struct CallBook {
    limits: Limits,
    running: HashMap<CallKey, Running>,
    answered: HashMap<(Gid, String), Answered>,
    /// Answered keys, oldest first.
    order: VecDeque<(Gid, String)>,
    bytes: usize,
}

/// A hash of what a request asks for (tool and arguments, not its call id).
fn fingerprint(req: &CallToolRequest) -> u64 {
    let mut h = DefaultHasher::new();
    (&req.tool, &req.args_json, &req.args_msgpack.0).hash(&mut h);
    h.finish()
}

/// What a kept response costs: its strings and payload plus the entry's bookkeeping.
fn response_bytes(key: &(Gid, String), r: &CallToolResponse) -> usize {
    const OVERHEAD: usize = 128;
    OVERHEAD + key.1.len() + r.result_json.len() + r.result_msgpack.0.len() + r.error_type.len() + r.error_message.len()
}

fn reused_id(call_id: &str) -> CallToolResponse {
    CallToolResponse::failure(
        CallToolResponse::ERROR_BAD_REQUEST,
        format!(
            "call_id '{call_id}' was already used by this client for a different request (another tool or other arguments)"
        ),
    )
}

impl CallBook {
    /// An empty book keeping answers within `limits`.
    pub fn new(limits: Limits) -> Self {
        CallBook { limits, ..Default::default() }
    }

    /// Decides what to do with request `id` arriving at `now`.
    pub fn admit(&mut self, id: RmwRequestId, req: &CallToolRequest, now: Instant) -> Admission {
        self.expire(now);
        let fingerprint = fingerprint(req);
        let key = if req.call_id.is_empty() {
            CallKey::Request(id.writer_gid, fingerprint)
        } else {
            let answered_key = (id.writer_gid, req.call_id.clone());
            if let Some(a) = self.answered.get(&answered_key) {
                return Admission::Answer(if a.fingerprint == fingerprint {
                    a.response.clone()
                } else {
                    reused_id(&req.call_id)
                });
            }
            CallKey::Id(id.writer_gid, req.call_id.clone())
        };
        match self.running.get_mut(&key) {
            Some(r) if r.fingerprint == fingerprint => {
                r.waiting.push(id);
                Admission::Joined
            }
            Some(_) => Admission::Answer(reused_id(&req.call_id)),
            None => {
                self.running.insert(key.clone(), Running { fingerprint, waiting: vec![id] });
                Admission::Run(key)
            }
        }
    }

    /// Records that the call under `key` was answered with `response` at `now` (kept when it has
    /// a call id); returns the requests to send it to.
    pub fn finish(&mut self, key: &CallKey, response: &CallToolResponse, now: Instant) -> Vec<RmwRequestId> {
        let Some(running) = self.running.remove(key) else { return Vec::new() };
        if let CallKey::Id(gid, call_id) = key {
            let answered_key = (*gid, call_id.clone());
            let bytes = response_bytes(&answered_key, response);
            let answer = Answered { fingerprint: running.fingerprint, response: response.clone(), at: now, bytes };
            if let Some(old) = self.answered.insert(answered_key.clone(), answer) {
                self.bytes -= old.bytes;
                self.order.retain(|k| *k != answered_key);
            }
            self.bytes += bytes;
            self.order.push_back(answered_key);
            self.expire(now);
        }
        running.waiting
    }

    /// How many answers are kept.
    pub fn answered_len(&self) -> usize {
        self.answered.len()
    }

    /// How many calls are running.
    pub fn running_len(&self) -> usize {
        self.running.len()
    }

    /// Drops answers past the age limit, then the oldest while over the count or byte limit.
    fn expire(&mut self, now: Instant) {
        while let Some(oldest) = self.order.front() {
            let Some(a) = self.answered.get(oldest) else {
                self.order.pop_front();
                continue;
            };
            let too_old = now.saturating_duration_since(a.at) > self.limits.max_age;
            let too_many = self.answered.len() > self.limits.max_calls || self.bytes > self.limits.max_bytes;
            if !(too_old || too_many) {
                break;
            }
            if let Some(k) = self.order.pop_front()
                && let Some(a) = self.answered.remove(&k)
            {
                self.bytes -= a.bytes;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn client(n: u8) -> Gid {
        Gid::from([n; 16])
    }

    fn id(client_n: u8, seq: i64) -> RmwRequestId {
        RmwRequestId { writer_gid: client(client_n), sequence_number: seq }
    }

    fn req(call_id: &str, args: &str) -> CallToolRequest {
        CallToolRequest {
            tool: "robot.go_to_pose".into(),
            args_json: args.into(),
            call_id: call_id.into(),
            ..Default::default()
        }
    }

    fn run_key(a: Admission) -> CallKey {
        match a {
            Admission::Run(k) => k,
            other => panic!("expected Run, got {other:?}"),
        }
    }

    #[test]
    fn a_repeat_of_an_answered_call_id_gets_the_kept_response() {
        let mut book = CallBook::default();
        let t = Instant::now();
        let key = run_key(book.admit(id(1, 1), &req("c1", "{}"), t));
        let resp = CallToolResponse::success(r#"{"run":1}"#);
        assert_eq!(book.finish(&key, &resp, t), vec![id(1, 1)]);
        assert_eq!(book.admit(id(1, 2), &req("c1", "{}"), t + Duration::from_secs(1)), Admission::Answer(resp));
        assert_eq!(book.running_len(), 0);
    }

    #[test]
    fn a_repeat_of_a_running_call_id_joins_it() {
        let mut book = CallBook::default();
        let t = Instant::now();
        let key = run_key(book.admit(id(1, 1), &req("c1", "{}"), t));
        assert_eq!(book.admit(id(1, 2), &req("c1", "{}"), t), Admission::Joined);
        assert_eq!(book.finish(&key, &CallToolResponse::success("{}"), t), vec![id(1, 1), id(1, 2)]);
    }

    #[test]
    fn distinct_ids_or_clients_are_distinct_calls() {
        let mut book = CallBook::default();
        let t = Instant::now();
        let a = run_key(book.admit(id(1, 1), &req("c1", "{}"), t));
        let b = run_key(book.admit(id(1, 2), &req("c2", "{}"), t));
        let c = run_key(book.admit(id(2, 1), &req("c1", "{}"), t));
        assert!(a != b && a != c && b != c);
    }

    #[test]
    fn without_a_call_id_only_a_running_identical_request_is_shared() {
        let mut book = CallBook::default();
        let t = Instant::now();
        let key = run_key(book.admit(id(1, 1), &req("", "{}"), t));
        assert_eq!(book.admit(id(1, 2), &req("", "{}"), t), Admission::Joined);
        let other_args = run_key(book.admit(id(1, 3), &req("", r#"{"x":1}"#), t));
        assert_ne!(key, other_args);
        book.finish(&key, &CallToolResponse::success("{}"), t);
        assert_eq!(book.answered_len(), 0, "answers without an id are not kept");
        assert!(matches!(book.admit(id(1, 4), &req("", "{}"), t), Admission::Run(_)));
    }

    #[test]
    fn a_reused_call_id_with_other_arguments_is_refused() {
        let mut book = CallBook::default();
        let t = Instant::now();
        let key = run_key(book.admit(id(1, 1), &req("c1", "{}"), t));
        let Admission::Answer(running) = book.admit(id(1, 2), &req("c1", r#"{"x":1}"#), t) else { panic!() };
        assert_eq!(running.error_type, "BadRequest");
        book.finish(&key, &CallToolResponse::success("{}"), t);
        let Admission::Answer(answered) = book.admit(id(1, 3), &req("c1", r#"{"x":1}"#), t) else { panic!() };
        assert!(answered.error_message.contains("call_id 'c1' was already used"), "{}", answered.error_message);
    }

    #[test]
    fn answers_expire_by_age_count_and_bytes() {
        let t = Instant::now();
        let limits = Limits { max_age: Duration::from_secs(60), max_calls: 3, max_bytes: 10_000 };
        let mut book = CallBook::new(limits);
        let answer = |book: &mut CallBook, call: &str, result: &str, at: Instant| {
            let key = run_key(book.admit(id(1, 0), &req(call, "{}"), at));
            book.finish(&key, &CallToolResponse::success(result), at);
        };
        answer(&mut book, "old", "{}", t);
        // Past the age limit: run again.
        assert!(matches!(book.admit(id(1, 9), &req("old", "{}"), t + Duration::from_secs(61)), Admission::Run(_)));

        let mut book = CallBook::new(limits);
        for c in ["a", "b", "c", "d"] {
            answer(&mut book, c, "{}", t);
        }
        assert_eq!(book.answered_len(), 3, "the count limit drops the oldest");
        assert!(matches!(book.admit(id(1, 9), &req("a", "{}"), t), Admission::Run(_)));
        assert!(matches!(book.admit(id(1, 9), &req("d", "{}"), t), Admission::Answer(_)));

        let mut book = CallBook::new(limits);
        let big = format!("\"{}\"", "x".repeat(6_000));
        answer(&mut book, "small", "{}", t);
        answer(&mut book, "big1", &big, t);
        answer(&mut book, "big2", &big, t);
        assert_eq!(book.answered_len(), 1, "the byte limit keeps only the newest big answer");
        assert!(matches!(book.admit(id(1, 9), &req("big2", "{}"), t), Admission::Answer(_)));
    }
}
