//! Out-of-process tool bundles over stdio-msgpack, so tools can be written in any language.
//!
//! A bundle is a directory with a `SKILL.md` whose YAML frontmatter has
//! `gap.serving: {protocol: stdio-msgpack, command: [argv...], env: {..}}`. The engine starts the
//! command in the bundle directory and speaks this public wire contract on its stdin/stdout:
//!
//! - every message is a 4-byte big-endian length, then one msgpack map; n-d arrays use the
//!   openpi ndarray map (bin keys `__ndarray__`, `data`, `dtype`, `shape`);
//! - engine → bundle `{"op": "list"}`; reply `{"tools": [{"name", "description", "input_schema", "tags"}]}`;
//! - engine → bundle `{"op": "call", "id": N, "tool": "...", "args": {...}}`; reply
//!   `{"id": N, "ok": true, "result": ...}` or `{"id": N, "ok": false, "error": {"type", "message"}}`;
//!   calls may be in flight concurrently and replies are matched by id;
//! - `{"op": "shutdown"}` or a closed stdin ends the bundle; the engine kills it after 2 s. A
//!   bundle that dies mid-call fails that call with a clear error; the run never hangs on it.
//!
//! Tools register as `<bundle>.<func>` (a bare `func` from `list` gets the prefix).
//!
//! A tool bundle **without** `gap.serving` runs in process: its tools are Rust functions linked
//! into gap (crate `gap_tools`), found by the bundle's name. [`register_in_process`] registers
//! them for every such bundle a skill registry holds.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::future::BoxFuture;
use gap_core::{
    FailureKind, Provider, Tool, ToolContext, ToolDescriptor, ToolError, ToolRegistry, Value, ValueMap, msgpack,
};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::process::{Child, ChildStdin, ChildStdout, Command};
use tokio::sync::{mpsc, oneshot};

/// Largest frame accepted from a bundle (256 MiB).
const MAX_FRAME_BYTES: usize = 256 << 20;
/// How long a bundle gets to answer `list`.
const LIST_TIMEOUT: Duration = Duration::from_secs(30);
/// How long a bundle gets to exit after `shutdown`.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);

/// Why a bundle could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BundleError {
    #[error("{file}: {message}")]
    Manifest { file: PathBuf, message: String },
    #[error("bundle '{bundle}': could not start {command:?}: {source}")]
    Spawn { bundle: String, command: Vec<String>, source: std::io::Error },
    #[error("bundle '{bundle}': {message}")]
    Protocol { bundle: String, message: String },
    #[error("bundle '{bundle}': {source}")]
    Registry { bundle: String, source: gap_core::RegistryError },
}

/// The parts of a bundle's `SKILL.md` this module needs.
#[derive(Clone, Debug)]
pub struct BundleManifest {
    pub name: String,
    pub dir: PathBuf,
    pub description: String,
    pub command: Vec<String>,
    pub env: Vec<(String, String)>,
    pub protocol: String,
}

/// Splits `SKILL.md` into its YAML frontmatter and body.
pub fn split_frontmatter(text: &str) -> Result<(&str, &str), String> {
    let rest = text.strip_prefix("---").ok_or("the first line must be '---' (YAML frontmatter)")?;
    let rest =
        rest.strip_prefix('\n').or_else(|| rest.strip_prefix("\r\n")).ok_or("the first line must be exactly '---'")?;
    let end = rest.find("\n---").ok_or("the frontmatter is not closed by a '---' line")?;
    let body = rest[end + 4..].trim_start_matches(['\r', '\n']);
    Ok((&rest[..end], body))
}

/// Reads `<dir>/SKILL.md` and its `gap.serving` block.
pub fn read_manifest(dir: &Path) -> Result<BundleManifest, BundleError> {
    let file = dir.join("SKILL.md");
    let err = |message: String| BundleError::Manifest { file: file.clone(), message };
    let text = std::fs::read_to_string(&file).map_err(|e| err(format!("cannot read: {e}")))?;
    let (front, _) = split_frontmatter(&text).map_err(|m| err(m.to_string()))?;
    let yaml: serde_json::Value =
        serde_yaml_ng::from_str(front).map_err(|e| err(format!("invalid YAML frontmatter: {e}")))?;
    let name = yaml.get("name").and_then(|v| v.as_str()).ok_or_else(|| err("missing key 'name'".into()))?.to_string();
    let dir_name = dir.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    if name != dir_name {
        return Err(err(format!("key 'name': '{name}' must equal the directory name '{dir_name}'")));
    }
    if gap_core::registry::check_name(&format!("{name}.x"), &Provider::Bundle(name.clone())).is_err() || name.len() > 64
    {
        return Err(err(format!(
            "key 'name': '{name}' must be lowercase letters, digits and single hyphens, at most 64 characters"
        )));
    }
    let description = yaml.get("description").and_then(|v| v.as_str()).unwrap_or_default().to_string();
    let serving = yaml
        .pointer("/gap/serving")
        .ok_or_else(|| err("missing key 'gap.serving' (an out-of-process bundle declares how to start it)".into()))?;
    let serving = serving.as_object().ok_or_else(|| err("key 'gap.serving' must be a map".into()))?;
    for key in serving.keys() {
        if !["command", "protocol", "env", "requires_gpu", "weights_uri"].contains(&key.as_str()) {
            return Err(err(format!(
                "key 'gap.serving.{key}' is not allowed (command, protocol, env, requires_gpu, weights_uri)"
            )));
        }
    }
    let command: Vec<String> = match serving.get("command") {
        Some(serde_json::Value::Array(a)) if !a.is_empty() && a.iter().all(|v| v.is_string()) => {
            a.iter().filter_map(|v| v.as_str().map(str::to_string)).collect()
        }
        _ => {
            return Err(err(
                "key 'gap.serving.command' must be a non-empty list of strings (an argv, not a shell string)".into(),
            ));
        }
    };
    let protocol = serving.get("protocol").and_then(|p| p.as_str()).unwrap_or("in-process").to_string();
    let env = match serving.get("env") {
        None => vec![],
        Some(serde_json::Value::Object(m)) => m
            .iter()
            .map(|(k, v)| (k.clone(), v.as_str().map(str::to_string).unwrap_or_else(|| v.to_string())))
            .collect(),
        Some(_) => return Err(err("key 'gap.serving.env' must be a map of strings".into())),
    };
    Ok(BundleManifest { name, dir: dir.to_path_buf(), description, command, env, protocol })
}

/// Registers the in-process tools of every tool bundle of `skills` that declares no
/// `gap.serving` and whose name has an implementation linked into this build
/// ([`gap_tools::IN_PROCESS`]). A bundle whose tools are already registered (the same name
/// loaded with `--tools`, say) is skipped. Returns the names of the bundles registered.
pub fn register_in_process(
    registry: &mut ToolRegistry,
    skills: &crate::skills::SkillRegistry,
) -> Result<Vec<String>, BundleError> {
    let mut done = Vec::new();
    for b in skills.bundles().filter(|b| b.kind == crate::skills::BundleKind::Tool && b.gap.serving.is_none()) {
        let Some(implementation) = gap_tools::in_process(&b.name) else { continue };
        if implementation.tools.iter().any(|t| registry.contains(t)) {
            tracing::debug!("in-process bundle '{}' skipped: its tools are already registered", b.name);
            continue;
        }
        (implementation.register)(registry)
            .map_err(|source| BundleError::Registry { bundle: b.name.clone(), source })?;
        done.push(b.name.clone());
    }
    Ok(done)
}

type Pending = Arc<Mutex<HashMap<u64, oneshot::Sender<Result<Value, ToolError>>>>>;

/// A running stdio-msgpack bundle process.
pub struct StdioBundle {
    name: String,
    outgoing: mpsc::Sender<Vec<u8>>,
    pending: Pending,
    next_id: Mutex<u64>,
    child: Mutex<Option<Child>>,
    dead: Arc<Mutex<Option<String>>>,
    tools: Vec<ToolDescriptor>,
}

async fn write_frame(stdin: &mut ChildStdin, payload: &[u8]) -> std::io::Result<()> {
    let len = u32::try_from(payload.len()).map_err(|_| std::io::Error::other("frame too large"))?;
    stdin.write_all(&len.to_be_bytes()).await?;
    stdin.write_all(payload).await?;
    stdin.flush().await
}

async fn read_frame(stdout: &mut ChildStdout) -> std::io::Result<Vec<u8>> {
    let mut len = [0u8; 4];
    stdout.read_exact(&mut len).await?;
    let len = u32::from_be_bytes(len) as usize;
    if len > MAX_FRAME_BYTES {
        return Err(std::io::Error::other(format!("frame of {len} bytes exceeds the {MAX_FRAME_BYTES}-byte limit")));
    }
    let mut buf = vec![0u8; len];
    stdout.read_exact(&mut buf).await?;
    Ok(buf)
}

impl StdioBundle {
    /// Starts the bundle and asks it for its tools.
    pub async fn start(manifest: &BundleManifest) -> Result<Arc<StdioBundle>, BundleError> {
        let bundle = manifest.name.clone();
        let protocol_err = |message: String| BundleError::Protocol { bundle: bundle.clone(), message };
        if manifest.protocol != "stdio-msgpack" {
            return Err(protocol_err(format!(
                "gap.serving.protocol is '{}'; only stdio-msgpack bundles can be loaded with --tools",
                manifest.protocol
            )));
        }
        let mut cmd = Command::new(&manifest.command[0]);
        cmd.args(&manifest.command[1..])
            .current_dir(&manifest.dir)
            .envs(manifest.env.iter().cloned())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .kill_on_drop(true);
        let mut child = cmd.spawn().map_err(|source| BundleError::Spawn {
            bundle: bundle.clone(),
            command: manifest.command.clone(),
            source,
        })?;
        let mut stdin = child.stdin.take().ok_or_else(|| protocol_err("no stdin".into()))?;
        let mut stdout = child.stdout.take().ok_or_else(|| protocol_err("no stdout".into()))?;

        let list = msgpack::encode(&Value::map([("op", Value::from("list"))]));
        write_frame(&mut stdin, &list).await.map_err(|e| protocol_err(format!("could not send 'list': {e}")))?;
        let reply = tokio::time::timeout(LIST_TIMEOUT, read_frame(&mut stdout))
            .await
            .map_err(|_| protocol_err(format!("no reply to 'list' within {} s", LIST_TIMEOUT.as_secs())))?
            .map_err(|e| protocol_err(format!("bundle exited before answering 'list' ({e})")))?;
        let reply = msgpack::decode(&reply).map_err(|e| protocol_err(e.to_string()))?;
        let tools = parse_tool_list(&bundle, &reply).map_err(protocol_err)?;

        let (tx, mut rx) = mpsc::channel::<Vec<u8>>(64);
        tokio::spawn(async move {
            while let Some(frame) = rx.recv().await {
                if write_frame(&mut stdin, &frame).await.is_err() {
                    break;
                }
            }
        });
        let pending: Pending = Arc::new(Mutex::new(HashMap::new()));
        let dead = Arc::new(Mutex::new(None));
        tokio::spawn(read_replies(bundle.clone(), stdout, pending.clone(), dead.clone()));
        Ok(Arc::new(StdioBundle {
            name: bundle,
            outgoing: tx,
            pending,
            next_id: Mutex::new(0),
            child: Mutex::new(Some(child)),
            dead,
            tools,
        }))
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn tools(&self) -> &[ToolDescriptor] {
        &self.tools
    }

    /// Registers every tool of the bundle into `registry`.
    pub fn register(self: &Arc<Self>, registry: &mut ToolRegistry) -> Result<(), BundleError> {
        for d in &self.tools {
            let tool = Arc::new(BundleTool { bundle: self.clone(), descriptor: d.clone() });
            registry
                .register(tool, Provider::Bundle(self.name.clone()))
                .map_err(|source| BundleError::Registry { bundle: self.name.clone(), source })?;
        }
        Ok(())
    }

    async fn call(&self, tool: &str, args: ValueMap, ctx: &ToolContext) -> Result<Value, ToolError> {
        if let Some(why) = self.dead.lock().unwrap_or_else(|p| p.into_inner()).clone() {
            return Err(ToolError::failed(tool, format!("bundle '{}' is not running: {why}", self.name)));
        }
        let id = {
            let mut n = self.next_id.lock().unwrap_or_else(|p| p.into_inner());
            *n += 1;
            *n
        };
        let function = tool.rsplit_once('.').map(|(_, f)| f).unwrap_or(tool);
        let request = Value::map([
            ("op", Value::from("call")),
            ("id", Value::Int(id as i64)),
            ("tool", Value::from(function)),
            ("args", Value::Map(args)),
        ]);
        let (tx, rx) = oneshot::channel();
        self.pending.lock().unwrap_or_else(|p| p.into_inner()).insert(id, tx);
        if self.outgoing.send(msgpack::encode(&request)).await.is_err() {
            self.pending.lock().unwrap_or_else(|p| p.into_inner()).remove(&id);
            return Err(ToolError::failed(tool, format!("bundle '{}' closed its input", self.name)));
        }
        tokio::select! {
            reply = rx => reply.unwrap_or_else(|_| Err(ToolError::failed(tool, format!("bundle '{}' exited during the call", self.name)))),
            _ = ctx.cancel_token().cancelled() => {
                self.pending.lock().unwrap_or_else(|p| p.into_inner()).remove(&id);
                Err(ToolError::Cancelled)
            }
        }
    }

    /// Sends `shutdown`, closes stdin and kills the process if it is still alive after 2 s.
    pub async fn shutdown(&self) {
        let _ = self.outgoing.send(msgpack::encode(&Value::map([("op", Value::from("shutdown"))]))).await;
        let child = self.child.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(mut child) = child
            && tokio::time::timeout(SHUTDOWN_GRACE, child.wait()).await.is_err()
        {
            tracing::warn!(
                "bundle '{}' did not exit within {} s of shutdown; killing it",
                self.name,
                SHUTDOWN_GRACE.as_secs()
            );
            let _ = child.kill().await;
        }
    }
}

async fn read_replies(bundle: String, mut stdout: ChildStdout, pending: Pending, dead: Arc<Mutex<Option<String>>>) {
    let why = loop {
        let frame = match read_frame(&mut stdout).await {
            Ok(f) => f,
            Err(e) => break format!("its output ended ({e})"),
        };
        let reply = match msgpack::decode(&frame) {
            Ok(r) => r,
            Err(e) => break format!("it sent malformed msgpack ({e})"),
        };
        let Some(id) = reply.get("id").and_then(Value::as_i64) else {
            tracing::warn!("bundle '{bundle}' sent a reply without an id; ignored");
            continue;
        };
        let Some(tx) = pending.lock().unwrap_or_else(|p| p.into_inner()).remove(&(id as u64)) else { continue };
        let _ = tx.send(reply_result(&bundle, reply));
    };
    tracing::debug!("bundle '{bundle}' stopped: {why}");
    *dead.lock().unwrap_or_else(|p| p.into_inner()) = Some(why.clone());
    for (_, tx) in pending.lock().unwrap_or_else(|p| p.into_inner()).drain() {
        let _ = tx.send(Err(ToolError::failed(bundle.clone(), format!("bundle died mid-call: {why}"))));
    }
}

fn reply_result(bundle: &str, reply: Value) -> Result<Value, ToolError> {
    let tool = bundle.to_string();
    if reply.get("ok").and_then(Value::as_bool) == Some(true) {
        return Ok(reply.get("result").cloned().unwrap_or_default());
    }
    let error = reply.get("error");
    let kind = error.and_then(|e| e.get("type")).and_then(Value::as_str).unwrap_or("ToolError");
    let message = error
        .and_then(|e| e.get("message"))
        .and_then(Value::as_str)
        .unwrap_or("the bundle reported an error without a message");
    Err(ToolError::of_kind(FailureKind::from_type_name(kind), tool, format!("{kind}: {message}")))
}

fn parse_tool_list(bundle: &str, reply: &Value) -> Result<Vec<ToolDescriptor>, String> {
    let tools = reply.get("tools").and_then(Value::as_list).ok_or("the reply to 'list' has no 'tools' list")?;
    tools
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let name = t.get("name").and_then(Value::as_str).ok_or(format!("tools[{i}] has no 'name'"))?;
            let full = if name.contains('.') { name.to_string() } else { format!("{bundle}.{name}") };
            let schema = t
                .get("input_schema")
                .map(Value::to_json)
                .unwrap_or_else(|| serde_json::json!({"type": "object", "additionalProperties": true}));
            let tags: Vec<String> = t
                .get("tags")
                .and_then(Value::as_list)
                .unwrap_or_default()
                .iter()
                .filter_map(|v| v.as_str().map(str::to_string))
                .collect();
            let description = t.get("description").and_then(Value::as_str).unwrap_or_default();
            Ok(ToolDescriptor::new(full, description).with_schema(schema).with_tags(tags))
        })
        .collect()
}

struct BundleTool {
    bundle: Arc<StdioBundle>,
    descriptor: ToolDescriptor,
}

impl Tool for BundleTool {
    fn descriptor(&self) -> &ToolDescriptor {
        &self.descriptor
    }

    fn call(&self, ctx: ToolContext, args: ValueMap) -> BoxFuture<'static, Result<Value, ToolError>> {
        let bundle = self.bundle.clone();
        let name = self.descriptor.name.clone();
        Box::pin(async move {
            bundle.call(&name, args, &ctx).await.map_err(|e| match e {
                ToolError::Failed { kind, detail, .. } => ToolError::Failed { tool: name.clone(), kind, detail },
                other => other,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frontmatter_split() {
        let (front, body) = split_frontmatter("---\nname: x\n---\nbody text\n").unwrap();
        assert_eq!(front, "name: x");
        assert_eq!(body, "body text\n");
        assert!(split_frontmatter("name: x\n").is_err());
        assert!(split_frontmatter("---\nname: x\n").is_err());
    }

    #[test]
    fn manifest_errors_name_file_and_key() {
        let dir = tempfile::tempdir().unwrap();
        let b = dir.path().join("echo-tools");
        std::fs::create_dir(&b).unwrap();
        std::fs::write(b.join("SKILL.md"), "---\nname: echo-tools\ngap:\n  serving:\n    command: python3 x.py\n---\n")
            .unwrap();
        let err = read_manifest(&b).unwrap_err().to_string();
        assert!(err.contains("SKILL.md") && err.contains("gap.serving.command"), "{err}");
        std::fs::write(b.join("SKILL.md"), "---\nname: other\n---\n").unwrap();
        let err = read_manifest(&b).unwrap_err().to_string();
        assert!(err.contains("key 'name'"), "{err}");
    }
}
