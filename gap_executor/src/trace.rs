//! Run traces: the on-disk record of a run, and the event stream observers see.
//!
//! The layout is a stability guarantee (executor spec §12, pinned by a golden test):
//!
//! ```text
//! <trace>/workflow.json, scripts/, checkpoints/   copy-once snapshot of the workflow
//! <trace>/dag_trace.json                          {format_version, workflow, status, nodes, edges, events}
//! <trace>/events.jsonl                            every event, appended as it happens
//! <trace>/node_data/<node_id>/
//!     resolved_inputs.json, output.json           latest visit
//!     iters/<NNN>/{resolved_inputs,output}.json   every visit, from 000
//!     request.json, request.meta.json             tool nodes: {"tool": "<name>"}
//!     assets/                                     images (png), depth (npy), clouds (npz), arrays (npy)
//!     calls/<seq:03d>_<fn>/{request.json, request.meta.json, response.json, assets/}
//!     stream_reads/<seq:03d>_<stream>/{value.json, meta.json}
//! ```
//!
//! `node_data/` is written as each node finishes and `events.jsonl` line by line; `dag_trace.json`
//! is rewritten atomically at most every [`FLUSH_INTERVAL`] (or [`FLUSH_COST_FACTOR`] times as long
//! as the previous rewrite took, whichever is longer) and at the end, so a run that fails, is
//! cancelled or is killed leaves a readable trace.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use gap_core::{CallRecorder, DType, NdArray, ToolError, Value, ValueMap};
use indexmap::IndexMap;
use serde_json::{Value as J, json};

use crate::workflow::Workflow;

/// Version of the trace layout written by this crate.
pub const TRACE_FORMAT_VERSION: u32 = 1;
/// Shortest time between two periodic rewrites of `dag_trace.json`.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(250);
/// A periodic rewrite also waits this many times as long as the previous one took. Every rewrite
/// serialises all events so far, so with a fixed interval a long run would spend ever more of its
/// time (and, once one rewrite outlasts the interval, one rewrite per node) holding the trace lock.
pub const FLUSH_COST_FACTOR: u32 = 4;
/// Arrays with this many elements or more are summarised in JSON.
pub const SUMMARY_MIN_ELEMENTS: usize = 100;

/// One event of a run, as stored in `dag_trace.json` and sent to observers.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Event {
    pub seq: u64,
    pub event_type: String,
    pub timestamp: f64,
    pub node_id: Option<String>,
    pub node_name: Option<String>,
    pub status: Option<String>,
    pub detail: J,
}

/// Sees every event of a run (the console printer, `/gap/events`, tests).
pub trait RunObserver: Send + Sync {
    fn on_event(&self, event: &Event);
}

#[derive(Clone, Debug, serde::Serialize)]
struct NodeRecord {
    id: String,
    name: String,
    node_type: String,
    service: Option<String>,
    method: Option<String>,
    script: Option<String>,
    started_at: Option<f64>,
    finished_at: Option<f64>,
    duration_ms: Option<f64>,
    status: String,
    condition: Option<String>,
    condition_result: Option<J>,
    error_message: Option<String>,
    has_inputs: bool,
    has_output: bool,
    assets: Vec<String>,
    visits: u32,
    #[serde(skip)]
    started: Option<Instant>,
}

#[derive(Clone, Debug, serde::Serialize)]
struct EdgeRecord {
    from: String,
    to: String,
    from_id: Option<String>,
    to_id: Option<String>,
    from_name: String,
    to_name: String,
}

struct State {
    nodes: IndexMap<String, NodeRecord>,
    edges: Vec<EdgeRecord>,
    events: Vec<Event>,
    status: String,
    error: Option<String>,
    last_flush: Instant,
    /// How long the last `dag_trace.json` rewrite took.
    flush_cost: Duration,
    stream_seq: u64,
    events_file: Option<fs::File>,
}

/// Records a run: events to observers, and (when a directory is set) the trace on disk.
pub struct Trace {
    dir: Option<PathBuf>,
    header: J,
    state: Mutex<State>,
    observers: Vec<Arc<dyn RunObserver>>,
    stream_sample_n: u64,
}

pub fn epoch_secs() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

impl Trace {
    /// A trace that only feeds observers.
    pub fn in_memory(observers: Vec<Arc<dyn RunObserver>>) -> Self {
        Self::build(None, J::Null, observers)
    }

    /// A trace written under `dir`; copies the workflow snapshot in (never overwriting).
    pub fn create(dir: &Path, workflow: &Workflow, observers: Vec<Arc<dyn RunObserver>>) -> std::io::Result<Self> {
        fs::create_dir_all(dir.join("node_data"))?;
        let wf_file = dir.join("workflow.json");
        if !wf_file.exists() {
            fs::write(&wf_file, serde_json::to_vec_pretty(&workflow.source)?)?;
        }
        copy_sources(&workflow.dir, dir)?;
        // Subgraphs inlined from `skill:<name>` keep their scripts in the bundle.
        for (name, sg) in &workflow.subgraphs {
            if let Some(bundle_dir) = &sg.dir {
                copy_sources(bundle_dir, &dir.join("skills").join(name))?;
            }
        }
        let header = json!({
            "name": workflow.meta.get("name").cloned().unwrap_or(J::Null),
            "source_dir": workflow.dir.display().to_string(),
        });
        let trace = Self::build(Some(dir.to_path_buf()), header, observers);
        let events = fs::OpenOptions::new().create(true).append(true).open(dir.join("events.jsonl"))?;
        trace.lock().events_file = Some(events);
        Ok(trace)
    }

    fn build(dir: Option<PathBuf>, header: J, observers: Vec<Arc<dyn RunObserver>>) -> Self {
        let stream_sample_n = std::env::var("GAP_TRACE_STREAM_SAMPLE_N").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
        Trace {
            dir,
            header,
            state: Mutex::new(State {
                nodes: IndexMap::new(),
                edges: Vec::new(),
                events: Vec::new(),
                status: "running".into(),
                error: None,
                last_flush: Instant::now(),
                flush_cost: Duration::ZERO,
                stream_seq: 0,
                events_file: None,
            }),
            observers,
            stream_sample_n,
        }
    }

    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn node_dir(&self, name: &str) -> Option<PathBuf> {
        self.dir.as_ref().map(|d| d.join("node_data").join(name))
    }

    fn emit(&self, state: &mut State, event_type: &str, name: Option<&str>, status: Option<&str>, detail: J) {
        let node_id = name.and_then(|n| state.nodes.get(n)).map(|r| r.id.clone());
        let event = Event {
            seq: state.events.len() as u64,
            event_type: event_type.to_string(),
            timestamp: epoch_secs(),
            node_id,
            node_name: name.map(str::to_string),
            status: status.map(str::to_string),
            detail,
        };
        if let Some(f) = state.events_file.as_mut()
            && let Ok(line) = serde_json::to_string(&event)
        {
            let _ = writeln!(f, "{line}");
        }
        for o in &self.observers {
            o.on_event(&event);
        }
        state.events.push(event);
    }

    /// Registers a node (at start, and for each Send copy as it appears). Idempotent.
    pub fn register_node(&self, name: &str, node_type: &str, tool: Option<&str>, script: Option<&str>) {
        let mut s = self.lock();
        if s.nodes.contains_key(name) {
            return;
        }
        let (service, method) = match tool.and_then(|t| t.rsplit_once('.')) {
            Some((a, b)) => (Some(a.to_string()), Some(b.to_string())),
            None => (None, None),
        };
        let record = NodeRecord {
            id: format!("n_{:04}", s.nodes.len()),
            name: name.to_string(),
            node_type: node_type.to_string(),
            service,
            method,
            script: script.map(str::to_string),
            started_at: None,
            finished_at: None,
            duration_ms: None,
            status: "pending".into(),
            condition: None,
            condition_result: None,
            error_message: None,
            has_inputs: false,
            has_output: false,
            assets: Vec::new(),
            visits: 0,
            started: None,
        };
        s.nodes.insert(name.to_string(), record);
        self.emit(&mut s, "node_registered", Some(name), Some("pending"), json!({"node_type": node_type}));
    }

    pub fn register_edge(&self, from: &str, to: &str) {
        let mut s = self.lock();
        let from_id = s.nodes.get(from).map(|r| r.id.clone());
        let to_id = s.nodes.get(to).map(|r| r.id.clone());
        s.edges.push(EdgeRecord {
            from: from_id.clone().unwrap_or_else(|| from.to_string()),
            to: to_id.clone().unwrap_or_else(|| to.to_string()),
            from_id,
            to_id: to_id.clone(),
            from_name: from.to_string(),
            to_name: to.to_string(),
        });
        self.emit(&mut s, "edge_registered", None, None, json!({"from_name": from, "to_name": to, "to_id": to_id}));
    }

    /// Marks a visit as started; returns its 0-based visit index.
    pub fn node_started(&self, name: &str) -> u32 {
        let mut s = self.lock();
        let visit = match s.nodes.get_mut(name) {
            Some(r) => {
                r.started_at = Some(epoch_secs());
                r.started = Some(Instant::now());
                r.finished_at = None;
                r.status = "running".into();
                r.error_message = None;
                r.visits += 1;
                r.visits - 1
            }
            None => 0,
        };
        self.emit(&mut s, "node_started", Some(name), Some("running"), json!({}));
        drop(s);
        if let Some(calls) = self.node_dir(name).map(|d| d.join("calls"))
            && calls.exists()
        {
            let _ = fs::remove_dir_all(calls);
        }
        visit
    }

    pub fn inputs_recorded(&self, name: &str, visit: u32, inputs: &ValueMap) {
        let (count, keys) = match self.node_dir(name) {
            Some(dir) => {
                let value = Value::Map(inputs.clone());
                let assets = write_value_files(&dir, visit, "resolved_inputs.json", "input", &value);
                (assets.len(), assets)
            }
            None => (0, vec![]),
        };
        let mut s = self.lock();
        if let Some(r) = s.nodes.get_mut(name) {
            r.has_inputs = true;
            r.assets.extend(keys.iter().cloned());
            r.assets.dedup();
        }
        let key_names: Vec<&String> = inputs.keys().collect();
        self.emit(&mut s, "inputs_recorded", Some(name), None, json!({"asset_count": count, "keys": key_names}));
    }

    pub fn request_recorded(&self, name: &str, tool: &str) {
        if let Some(dir) = self.node_dir(name) {
            let _ = write_json(&dir.join("request.meta.json"), &json!({"tool": tool}));
            if let Ok(text) = fs::read(dir.join("resolved_inputs.json")) {
                let _ = fs::write(dir.join("request.json"), text);
            }
        }
        let mut s = self.lock();
        self.emit(&mut s, "request_recorded", Some(name), None, json!({"tool": tool}));
    }

    pub fn output_recorded(&self, name: &str, visit: u32, output: &Value) {
        let assets = match self.node_dir(name) {
            Some(dir) => write_value_files(&dir, visit, "output.json", "output", output),
            None => vec![],
        };
        let mut s = self.lock();
        if let Some(r) = s.nodes.get_mut(name) {
            r.has_output = true;
            for a in &assets {
                if !r.assets.contains(a) {
                    r.assets.push(a.clone());
                }
            }
        }
        self.emit(&mut s, "output_recorded", Some(name), None, json!({"asset_count": assets.len()}));
    }

    pub fn node_finished(&self, name: &str, error: Option<&str>) {
        let mut s = self.lock();
        let mut duration_ms = 0.0;
        if let Some(r) = s.nodes.get_mut(name) {
            r.finished_at = Some(epoch_secs());
            duration_ms = r.started.map(|t| (t.elapsed().as_secs_f64() * 1e5).round() / 100.0).unwrap_or(0.0);
            r.duration_ms = Some(duration_ms);
            r.status = if error.is_some() { "error".into() } else { "ok".into() };
            r.error_message = error.map(str::to_string);
        }
        if let Some(e) = error {
            self.emit(&mut s, "error_recorded", Some(name), Some("error"), json!({"error": e}));
        }
        let status = if error.is_some() { "error" } else { "ok" };
        self.emit(
            &mut s,
            "node_finished",
            Some(name),
            Some(status),
            json!({"success": error.is_none(), "duration_ms": duration_ms}),
        );
        self.maybe_flush(&mut s);
    }

    pub fn node_skipped(&self, name: &str, reason: &str) {
        let mut s = self.lock();
        if let Some(r) = s.nodes.get_mut(name) {
            r.status = "skipped".into();
        }
        self.emit(&mut s, "node_skipped", Some(name), Some("skipped"), json!({"reason": reason}));
    }

    /// Records a checkpoint (or other condition) result on a node.
    pub fn condition_evaluated(&self, name: &str, condition: &str, actual: J, expected: J, met: bool) {
        let mut s = self.lock();
        if let Some(r) = s.nodes.get_mut(name) {
            r.condition = Some(condition.to_string());
            r.condition_result = Some(json!({"actual": actual, "expected": expected, "met": met}));
        }
        self.emit(&mut s, "condition_evaluated", Some(name), None, json!({"condition": condition, "met": met}));
    }

    /// A generic run-level event (`run_started`, `checkpoint`, `recovery_call` ...).
    pub fn run_event(&self, event_type: &str, node: Option<&str>, detail: J) {
        let mut s = self.lock();
        self.emit(&mut s, event_type, node, None, detail);
    }

    /// Records a stream read by a node (sampled by `GAP_TRACE_STREAM_SAMPLE_N`).
    pub fn stream_read(&self, node: &str, stream: &str, value: &Value, sampled_at: f64) {
        let mut s = self.lock();
        let seq = s.stream_seq;
        s.stream_seq += 1;
        if self.stream_sample_n == 0 || !seq.is_multiple_of(self.stream_sample_n) {
            return;
        }
        if let Some(dir) = self.node_dir(node) {
            let dir = dir.join("stream_reads").join(format!("{seq:03}_{stream}"));
            let _ = fs::create_dir_all(&dir);
            let _ = write_json(&dir.join("value.json"), &summarize(value));
            let _ = write_json(&dir.join("meta.json"), &json!({"stream": stream, "sampled_at": sampled_at}));
        }
        self.emit(
            &mut s,
            "stream_read",
            Some(node),
            None,
            json!({"seq": seq, "stream": stream, "sampled_at": sampled_at}),
        );
    }

    /// Sets the final status and writes `dag_trace.json`.
    pub fn finish(&self, status: &str, error: Option<&str>) {
        let mut s = self.lock();
        s.status = status.to_string();
        s.error = error.map(str::to_string);
        self.emit(&mut s, "run_finished", None, Some(status), json!({"error": error}));
        self.flush_locked(&mut s);
    }

    /// Writes `dag_trace.json` now.
    pub fn flush(&self) {
        let mut s = self.lock();
        self.flush_locked(&mut s);
    }

    fn maybe_flush(&self, s: &mut State) {
        if s.last_flush.elapsed() >= FLUSH_INTERVAL.max(s.flush_cost * FLUSH_COST_FACTOR) {
            self.flush_locked(s);
        }
    }

    fn flush_locked(&self, s: &mut State) {
        let started = Instant::now();
        s.last_flush = started;
        let Some(dir) = &self.dir else { return };
        // Serialised straight from the state (building a `json!` tree first would copy every event).
        let doc = DagTrace {
            format_version: TRACE_FORMAT_VERSION,
            workflow: &self.header,
            status: &s.status,
            error: &s.error,
            nodes: s.nodes.values().collect(),
            edges: &s.edges,
            events: &s.events,
        };
        if let Err(e) = write_json(&dir.join("dag_trace.json"), &doc) {
            tracing::warn!("could not write dag_trace.json: {e}");
        }
        if let Some(f) = s.events_file.as_mut() {
            let _ = f.flush();
        }
        s.flush_cost = started.elapsed();
    }

    /// The current status of a node (`pending`, `running`, `ok`, `error`, `skipped`).
    pub fn node_status(&self, name: &str) -> Option<String> {
        self.lock().nodes.get(name).map(|r| r.status.clone())
    }

    /// A copy of all events so far.
    pub fn events(&self) -> Vec<Event> {
        self.lock().events.clone()
    }
}

impl CallRecorder for Trace {
    fn record_call(&self, node_id: &str, seq: u32, tool: &str, args: &ValueMap, result: &Result<Value, ToolError>) {
        if let Some(dir) = self.node_dir(node_id) {
            let suffix = tool.rsplit('.').next().unwrap_or(tool);
            let call_dir = dir.join("calls").join(format!("{seq:03}_{suffix}"));
            let _ = fs::create_dir_all(&call_dir);
            let assets = call_dir.join("assets");
            let request = Value::Map(args.clone());
            let _ = write_json(&call_dir.join("request.json"), &summarize(&request));
            let _ = write_json(&call_dir.join("request.meta.json"), &json!({"tool": tool}));
            save_assets(&assets, "input", &request);
            let response = match result {
                Ok(v) => {
                    save_assets(&assets, "output", v);
                    json!({"ok": true, "result": summarize(v)})
                }
                Err(e) => json!({"ok": false, "error": {"type": e.type_name(), "message": e.to_string()}}),
            };
            let _ = write_json(&call_dir.join("response.json"), &response);
        }
        let mut s = self.lock();
        self.emit(
            &mut s,
            "subcall_recorded",
            Some(node_id),
            None,
            json!({"seq": seq, "tool": tool, "ok": result.is_ok()}),
        );
    }
}

/// The document of `dag_trace.json` (keys in this order).
#[derive(serde::Serialize)]
struct DagTrace<'a> {
    format_version: u32,
    workflow: &'a J,
    status: &'a str,
    error: &'a Option<String>,
    nodes: Vec<&'a NodeRecord>,
    edges: &'a [EdgeRecord],
    events: &'a [Event],
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> std::io::Result<()> {
    write_atomic(path, &serde_json::to_vec_pretty(value)?)
}

/// Writes through a temporary file and a rename, so a reader never sees half a file.
fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("json.tmp");
    fs::write(&tmp, bytes)?;
    fs::rename(tmp, path)
}

/// Writes `<file>` and `iters/<visit>/<file>`, plus assets; returns asset paths relative to `dir`.
/// The per-visit copy is written once and never replaced, so it needs no rename.
fn write_value_files(dir: &Path, visit: u32, file: &str, prefix: &str, value: &Value) -> Vec<String> {
    let iter_dir = dir.join("iters").join(format!("{visit:03}"));
    let _ = fs::create_dir_all(&iter_dir);
    if let Ok(bytes) = serde_json::to_vec_pretty(&summarize(value)) {
        let _ = fs::write(iter_dir.join(file), &bytes);
        let _ = write_atomic(&dir.join(file), &bytes);
    }
    save_assets(&dir.join("assets"), prefix, value).into_iter().map(|p| format!("assets/{p}")).collect()
}

/// Copies `scripts/` and `checkpoints/` of `from` into `to`, once (never overwriting).
fn copy_sources(from: &Path, to: &Path) -> std::io::Result<()> {
    for sub in ["scripts", "checkpoints"] {
        let src = from.join(sub);
        if src.is_dir() && !to.join(sub).exists() {
            copy_dir(&src, &to.join(sub))?;
        }
    }
    Ok(())
}

fn copy_dir(src: &Path, dst: &Path) -> std::io::Result<()> {
    fs::create_dir_all(dst)?;
    for entry in fs::read_dir(src)? {
        let entry = entry?;
        let target = dst.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &target)?;
        } else {
            fs::copy(entry.path(), target)?;
        }
    }
    Ok(())
}

/// The JSON form of a value for traces: arrays of ≥ 100 elements become
/// `"<ndarray shape=(480, 640, 3) dtype=uint8>"`, bytes `"<bytes len=N>"`.
pub fn summarize(v: &Value) -> J {
    match v {
        Value::Array(a) if a.len() >= SUMMARY_MIN_ELEMENTS => J::String(format!("{a:?}")),
        Value::Array(a) => a.to_json(),
        Value::Bytes(b) => J::String(format!("<bytes len={}>", b.len())),
        Value::List(l) => J::Array(l.iter().map(summarize).collect()),
        Value::Map(m) => J::Object(m.iter().map(|(k, v)| (k.clone(), summarize(v))).collect()),
        other => other.to_json(),
    }
}

/// Saves images, masks, depth maps, point clouds and large arrays found in `value`.
/// Returns file names relative to `assets_dir`.
pub fn save_assets(assets_dir: &Path, prefix: &str, value: &Value) -> Vec<String> {
    let mut found = Vec::new();
    collect_assets(prefix, value, &mut found);
    let mut saved = Vec::new();
    if found.is_empty() {
        return saved;
    }
    let _ = fs::create_dir_all(assets_dir);
    for (name, asset) in found {
        let result = match &asset {
            Asset::Rgb(a) => write_png(&assets_dir.join(&name), a, png::ColorType::Rgb),
            Asset::Mask(a) => write_png(&assets_dir.join(&name), a, png::ColorType::Grayscale),
            Asset::Npy(a) => fs::write(assets_dir.join(&name), npy_bytes(a)),
            Asset::Cloud { points, colors } => write_cloud_npz(&assets_dir.join(&name), points, colors.as_ref()),
        };
        match result {
            Ok(()) => saved.push(name),
            Err(e) => tracing::warn!("could not save trace asset {name}: {e}"),
        }
    }
    saved
}

enum Asset {
    Rgb(NdArray),
    Mask(NdArray),
    Npy(NdArray),
    Cloud { points: NdArray, colors: Option<NdArray> },
}

fn collect_assets(prefix: &str, value: &Value, out: &mut Vec<(String, Asset)>) {
    match value {
        Value::Array(a) if a.is_empty() => {}
        Value::Array(a) => {
            let shape = a.shape();
            match (a.dtype(), shape) {
                (DType::U8, [_, _, 3]) => out.push((asset_name(prefix, "rgb", "png"), Asset::Rgb(a.clone()))),
                (DType::U8 | DType::Bool, [_, _]) => {
                    out.push((asset_name(prefix, "mask", "png"), Asset::Mask(a.clone())))
                }
                (DType::F32, [_, _]) => out.push((asset_name(prefix, "depth", "npy"), Asset::Npy(a.clone()))),
                _ if a.len() >= SUMMARY_MIN_ELEMENTS => out.push((format!("{prefix}.npy"), Asset::Npy(a.clone()))),
                _ => {}
            }
        }
        Value::Map(m) => {
            if let Some(Value::Array(points)) = m.get("points")
                && matches!(points.shape(), [_, 3])
                && !points.is_empty()
            {
                let colors = m.get("colors").and_then(Value::as_array).cloned();
                out.push((asset_name(prefix, "cloud", "npz"), Asset::Cloud { points: points.clone(), colors }));
                return;
            }
            for (k, v) in m {
                collect_assets(&format!("{prefix}_{k}"), v, out);
            }
        }
        Value::List(items) => {
            for (i, item) in items.iter().enumerate() {
                let label =
                    item.get("name").and_then(Value::as_str).map(str::to_string).unwrap_or_else(|| i.to_string());
                collect_assets(&format!("{prefix}_{label}"), item, out);
            }
        }
        _ => {}
    }
}

/// `<prefix>_<kind>.<ext>`, without repeating a kind the prefix already ends with
/// (`output_rgb` → `output_rgb.png`, not `output_rgb_rgb.png`).
fn asset_name(prefix: &str, kind: &str, ext: &str) -> String {
    if prefix.ends_with(&format!("_{kind}")) { format!("{prefix}.{ext}") } else { format!("{prefix}_{kind}.{ext}") }
}

fn write_png(path: &Path, a: &NdArray, color: png::ColorType) -> std::io::Result<()> {
    let (h, w) = (a.shape()[0] as u32, a.shape()[1] as u32);
    let data: Vec<u8> = match a.dtype() {
        DType::Bool => a.bytes().iter().map(|b| if *b != 0 { 255 } else { 0 }).collect(),
        _ => a.bytes().to_vec(),
    };
    let file = fs::File::create(path)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut writer = enc.write_header().map_err(std::io::Error::other)?;
    writer.write_image_data(&data).map_err(std::io::Error::other)
}

/// The `.npy` (format 1.0) encoding of an array.
pub fn npy_bytes(a: &NdArray) -> Vec<u8> {
    let shape = match a.shape() {
        [n] => format!("({n},)"),
        dims => format!("({})", dims.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '{}', 'fortran_order': False, 'shape': {shape}, }}", a.dtype().numpy_str());
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + a.bytes().len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(a.bytes());
    out
}

fn write_cloud_npz(path: &Path, points: &NdArray, colors: Option<&NdArray>) -> std::io::Result<()> {
    let positions = NdArray::from_f32(points.shape().to_vec(), &points.to_f32_vec().map_err(std::io::Error::other)?)
        .map_err(std::io::Error::other)?;
    let file = fs::File::create(path)?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("positions.npy", options).map_err(std::io::Error::other)?;
    zip.write_all(&npy_bytes(&positions))?;
    if let Some(c) = colors {
        let scaled: Vec<u8> = c
            .to_f64_vec()
            .map_err(std::io::Error::other)?
            .iter()
            .map(|x| (x * 255.0).round().clamp(0.0, 255.0) as u8)
            .collect();
        let colors = NdArray::from_u8(c.shape().to_vec(), scaled).map_err(std::io::Error::other)?;
        zip.start_file("colors.npy", options).map_err(std::io::Error::other)?;
        zip.write_all(&npy_bytes(&colors))?;
    }
    zip.finish().map_err(std::io::Error::other)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summarize_large_arrays_only() {
        let small = NdArray::from_f32(vec![3], &[1.0, 2.0, 3.0]).unwrap();
        let big = NdArray::from_u8(vec![10, 10, 3], vec![0; 300]).unwrap();
        let v = Value::map([("small", Value::Array(small)), ("big", Value::Array(big))]);
        assert_eq!(summarize(&v), json!({"small": [1.0, 2.0, 3.0], "big": "<ndarray shape=(10, 10, 3) dtype=uint8>"}));
    }

    #[test]
    fn npy_header_is_aligned() {
        let a = NdArray::from_f32(vec![2, 3], &[0.0; 6]).unwrap();
        let b = npy_bytes(&a);
        assert_eq!(&b[..6], b"\x93NUMPY");
        let header_len = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        assert_eq!(b.len(), 10 + header_len + 24);
    }

    #[test]
    fn assets_follow_naming() {
        let rgb = NdArray::from_u8(vec![4, 4, 3], vec![0; 48]).unwrap();
        let depth = NdArray::from_f32(vec![4, 4], &[0.5; 16]).unwrap();
        let cam =
            Value::map([("name", "agentview".into()), ("rgb", Value::Array(rgb)), ("depth", Value::Array(depth))]);
        let obs = Value::map([("cameras", Value::List(vec![cam]))]);
        let mut found = Vec::new();
        collect_assets("output", &obs, &mut found);
        let names: Vec<&str> = found.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["output_cameras_agentview_rgb.png", "output_cameras_agentview_depth.npy"]);
    }
}
