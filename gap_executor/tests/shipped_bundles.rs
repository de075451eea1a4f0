//! The shipped tool bundles of `skills/tools/`, run as a graph would run them: `vlm` (Python over
//! stdio-msgpack) against a fake OpenAI-compatible chat-completions server on loopback — the
//! real hosted models cannot be reached here — and `geometry` (in process) registered from the
//! shipped registry.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use gap_core::{CancellationToken, NdArray, ToolContext, ToolError, ToolRegistry, Value, ValueMap};
use gap_executor::bundle::{StdioBundle, read_manifest, register_in_process};
use gap_executor::skills::{Layer, RegistryRoot, SkillRegistry};
use serde_json::{Value as J, json};

use crate::support::repo_root;

/// One request the fake server received.
#[derive(Clone, Debug)]
struct Request {
    method: String,
    path: String,
    authorization: Option<String>,
    body: J,
}

/// A fake OpenAI-compatible server on a thread: answers every request with the next
/// `(status, body)` of its script and records the requests.
struct FakeOpenAi {
    base_url: String,
    addr: SocketAddr,
    requests: Arc<Mutex<Vec<Request>>>,
    stop: Arc<AtomicBool>,
}

impl FakeOpenAi {
    fn start(replies: Vec<(u16, J)>) -> FakeOpenAi {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let requests = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let replies = Arc::new(Mutex::new(std::collections::VecDeque::from(replies)));
        let (seen, stopped) = (requests.clone(), stop.clone());
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                if stopped.load(Ordering::SeqCst) {
                    return;
                }
                let Ok(mut stream) = stream else { continue };
                let Some(request) = read_request(&mut stream) else { continue };
                seen.lock().unwrap().push(request);
                let (status, body) =
                    replies.lock().unwrap().pop_front().unwrap_or((500, json!({"error": "no scripted reply"})));
                let text = body.to_string();
                let head = format!(
                    "HTTP/1.1 {status} FAKE\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
                    text.len()
                );
                let _ = stream.write_all(head.as_bytes()).and_then(|()| stream.write_all(text.as_bytes()));
            }
        });
        FakeOpenAi { base_url: format!("http://{addr}/v1"), addr, requests, stop }
    }

    fn requests(&self) -> Vec<Request> {
        self.requests.lock().unwrap().clone()
    }
}

impl Drop for FakeOpenAi {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wakes the accept loop so the thread sees the flag and ends.
        let _ = TcpStream::connect(self.addr);
    }
}

fn read_request(stream: &mut TcpStream) -> Option<Request> {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    let header_end = loop {
        let n = stream.read(&mut chunk).ok()?;
        if n == 0 {
            return None;
        }
        buf.extend_from_slice(&chunk[..n]);
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
    };
    let head = String::from_utf8_lossy(&buf[..header_end]).to_string();
    let mut first = head.lines().next()?.split_whitespace();
    let (method, path) = (first.next()?.to_string(), first.next()?.to_string());
    let header = |name: &str| {
        head.lines().find_map(|l| {
            let (k, v) = l.split_once(':')?;
            k.trim().eq_ignore_ascii_case(name).then(|| v.trim().to_string())
        })
    };
    let length: usize = header("content-length").and_then(|v| v.parse().ok()).unwrap_or(0);
    while buf.len() < header_end + length {
        let n = stream.read(&mut chunk).ok()?;
        if n == 0 {
            break;
        }
        buf.extend_from_slice(&chunk[..n]);
    }
    let body = serde_json::from_slice(&buf[header_end..]).unwrap_or(J::Null);
    Some(Request { method, path, authorization: header("authorization"), body })
}

fn completion(text: &str) -> (u16, J) {
    (
        200,
        json!({"id": "fake-1", "object": "chat.completion", "model": "fake-vlm",
                  "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}]}),
    )
}

/// Starts the shipped vlm bundle with `env` over the parent environment. The keys the bundle
/// reads are blanked first, so a key set on this machine never sends a request anywhere.
async fn vlm_bundle(env: &[(&str, &str)]) -> (Arc<ToolRegistry>, Arc<StdioBundle>) {
    let mut manifest = read_manifest(&repo_root().join("skills/tools/vlm")).unwrap();
    assert_eq!(manifest.protocol, "stdio-msgpack");
    for key in ["GAP_VLM_BASE_URL", "GAP_VLM_MODEL", "GAP_VLM_API_KEY", "OPENAI_API_KEY", "OPENROUTER_API_KEY"] {
        manifest.env.push((key.to_string(), String::new()));
    }
    manifest.env.extend(env.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    let bundle = StdioBundle::start(&manifest).await.unwrap();
    let mut reg = ToolRegistry::new();
    bundle.register(&mut reg).unwrap();
    (Arc::new(reg), bundle)
}

async fn call(reg: &Arc<ToolRegistry>, tool: &str, args: Vec<(&str, Value)>) -> Result<Value, ToolError> {
    let ctx = ToolContext::new("test", reg.clone(), CancellationToken::new());
    let args: ValueMap = args.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    reg.call(ctx, tool, args).await
}

/// A 3×2 RGB test image.
fn image() -> Value {
    let pixels: Vec<u8> = (0..18).map(|i| i * 10).collect();
    NdArray::from_u8(vec![2, 3, 3], pixels).unwrap().into()
}

/// The PNG inside a `data:image/png;base64,` URL: (width, height) from its IHDR chunk.
fn png_size(url: &str) -> (u32, u32) {
    let b64 = url.strip_prefix("data:image/png;base64,").unwrap_or_else(|| panic!("not a PNG data URL: {url}"));
    let png = decode_base64(b64);
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&png[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([png[i], png[i + 1], png[i + 2], png[i + 3]]);
    (be(16), be(20))
}

fn decode_base64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let digits: Vec<u8> = text.bytes().filter(|c| *c != b'=').map(value).collect();
    let mut out = Vec::new();
    for group in digits.chunks(4) {
        let n = group.iter().enumerate().fold(0u32, |acc, (i, d)| acc | (u32::from(*d) << (18 - 6 * i)));
        out.extend_from_slice(&n.to_be_bytes()[1..group.len()]);
    }
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vlm_query_sends_an_image_url_part_and_reads_the_reply() {
    let server = FakeOpenAi::start(vec![completion("  A red can stands on a wooden table.  ")]);
    let (reg, bundle) = vlm_bundle(&[
        ("GAP_VLM_BASE_URL", &server.base_url),
        ("GAP_VLM_MODEL", "fake-vlm"),
        ("GAP_VLM_API_KEY", "test-key"),
    ])
    .await;
    let names: Vec<&str> = reg.names().collect();
    assert_eq!(names, ["vlm.query", "vlm.query_yes_no"]);
    assert_eq!(reg.get("vlm.query").unwrap().descriptor().guard_category(), Some("perception"));

    let out =
        call(&reg, "vlm.query", vec![("image", image()), ("prompt", "What is on the table?".into())]).await.unwrap();
    assert_eq!(out.get("text"), Some(&Value::from("A red can stands on a wooden table.")));
    assert_eq!(out.get("model"), Some(&Value::from("fake-vlm")));

    let requests = server.requests();
    assert_eq!(requests.len(), 1);
    let r = &requests[0];
    assert_eq!((r.method.as_str(), r.path.as_str()), ("POST", "/v1/chat/completions"));
    assert_eq!(r.authorization.as_deref(), Some("Bearer test-key"));
    assert_eq!(r.body["model"], "fake-vlm");
    assert_eq!(r.body["max_tokens"], 512);
    assert_eq!(r.body["temperature"], 0.0);
    let messages = r.body["messages"].as_array().unwrap();
    assert_eq!(messages.len(), 1, "{messages:?}");
    assert_eq!(messages[0]["role"], "user");
    let parts = messages[0]["content"].as_array().unwrap();
    assert_eq!(parts[0], json!({"type": "text", "text": "What is on the table?"}));
    assert_eq!(parts[1]["type"], "image_url");
    assert_eq!(png_size(parts[1]["image_url"]["url"].as_str().unwrap()), (3, 2));
    bundle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vlm_query_yes_no_parses_yes_and_no_robustly() {
    let replies = ["Yes.", "no, the ketchup is still on the table", "**Yes**", "Nope", "The answer is no.", "Maybe?"];
    let server = FakeOpenAi::start(replies.iter().map(|t| completion(t)).collect());
    let (reg, bundle) = vlm_bundle(&[("GAP_VLM_BASE_URL", &server.base_url), ("GAP_VLM_MODEL", "fake-vlm")]).await;
    // A CameraFrame as the image: its rgb is sent.
    let frame = Value::map([("name", Value::from("agentview")), ("rgb", image())]);
    let ask =
        || call(&reg, "vlm.query_yes_no", vec![("image", frame.clone()), ("question", "Is it in the basket?".into())]);
    for (reply, expected) in replies.iter().zip([true, false, true, false, false]) {
        let out = ask().await.unwrap_or_else(|e| panic!("{reply}: {e}"));
        assert_eq!(out.get("answer"), Some(&Value::Bool(expected)), "{reply}");
        assert_eq!(out.get("verdict"), Some(&Value::from(if expected { "yes" } else { "no" })), "{reply}");
        assert_eq!(out.get("text"), Some(&Value::from(*reply)));
    }
    let e = ask().await.unwrap_err();
    assert_eq!(e.type_name(), "ValidationFailed", "{e}");
    assert!(e.to_string().contains("neither yes nor no") && e.to_string().contains("Maybe?"), "{e}");

    let requests = server.requests();
    assert_eq!(requests.len(), replies.len());
    let r = &requests[0];
    assert_eq!(r.authorization, None, "no key configured, none sent");
    let text = r.body["messages"][0]["content"][0]["text"].as_str().unwrap();
    assert!(text.starts_with("Is it in the basket?") && text.contains("yes or no"), "{text}");
    assert_eq!(r.body["max_tokens"], 16);
    bundle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vlm_without_an_endpoint_says_what_to_set() {
    let (reg, bundle) = vlm_bundle(&[]).await;
    let e = call(&reg, "vlm.query", vec![("image", image()), ("prompt", "What is this?".into())]).await.unwrap_err();
    let text = e.to_string();
    assert!(text.starts_with("vlm.query: "), "{text}");
    assert!(
        text.contains("no VLM endpoint is configured")
            && text.contains("GAP_VLM_BASE_URL")
            && text.contains("OPENAI_API_KEY")
            && text.contains("OPENROUTER_API_KEY"),
        "{text}"
    );
    // A custom endpoint needs a model name.
    bundle.shutdown().await;
    let (reg, bundle) = vlm_bundle(&[("GAP_VLM_BASE_URL", "http://127.0.0.1:9/v1")]).await;
    let e = call(&reg, "vlm.query", vec![("image", image()), ("prompt", "What is this?".into())]).await.unwrap_err();
    assert!(e.to_string().contains("GAP_VLM_MODEL is not set"), "{e}");
    bundle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vlm_reports_http_errors_and_bad_images() {
    let server = FakeOpenAi::start(vec![(401, json!({"error": {"message": "invalid api key"}}))]);
    let (reg, bundle) = vlm_bundle(&[("GAP_VLM_BASE_URL", &server.base_url), ("GAP_VLM_MODEL", "m")]).await;
    let e = call(&reg, "vlm.query", vec![("image", image()), ("prompt", "Hi".into())]).await.unwrap_err();
    assert!(e.to_string().contains("HTTP 401") && e.to_string().contains("invalid api key"), "{e}");
    let floats = NdArray::from_f32(vec![2, 2], &[0.0; 4]).unwrap();
    let e = call(&reg, "vlm.query", vec![("image", floats.into()), ("prompt", "Hi".into())]).await.unwrap_err();
    assert!(e.to_string().contains("must be uint8"), "{e}");
    assert_eq!(server.requests().len(), 1, "a bad image sends nothing");
    bundle.shutdown().await;
}

/// The PNG the bundle sends decodes, with the `png` crate, to exactly the image's pixels.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vlm_png_decodes_to_the_image() {
    let server = FakeOpenAi::start(vec![completion("ok")]);
    let (reg, bundle) = vlm_bundle(&[("GAP_VLM_BASE_URL", &server.base_url), ("GAP_VLM_MODEL", "m")]).await;
    call(&reg, "vlm.query", vec![("image", image()), ("prompt", "Hi".into())]).await.unwrap();
    let url = server.requests()[0].body["messages"][0]["content"][1]["image_url"]["url"].as_str().unwrap().to_string();
    let bytes = decode_base64(url.strip_prefix("data:image/png;base64,").unwrap());
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
    let mut pixels = vec![0u8; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).unwrap();
    assert_eq!((info.width, info.height, info.color_type), (3, 2, png::ColorType::Rgb));
    let expected: Vec<u8> = (0..18).map(|i| i * 10).collect();
    assert_eq!(&pixels[..info.buffer_size()], expected.as_slice());
    bundle.shutdown().await;
}

#[test]
fn the_shipped_registry_registers_geometry_in_process() {
    let root = RegistryRoot { name: "shipped".into(), path: repo_root().join("skills"), layer: Layer::Shipped };
    let skills = SkillRegistry::load(vec![root]);
    assert!(skills.failures.is_empty(), "{:?}", skills.failures);
    let mut reg = ToolRegistry::new();
    assert_eq!(register_in_process(&mut reg, &skills).unwrap(), ["geometry"]);
    let names: Vec<&str> = reg.names().collect();
    assert_eq!(names, ["geometry.mask_to_points", "geometry.points_to_obb", "geometry.grasp_candidates"]);
    assert_eq!(reg.provider("geometry.points_to_obb").map(ToString::to_string).as_deref(), Some("bundle 'geometry'"));
    // Already registered (a --tools bundle of the same name, say): skipped, no collision.
    assert!(register_in_process(&mut reg, &skills).unwrap().is_empty());
    // vlm is served over stdio, so nothing in process registers it.
    assert!(!reg.contains("vlm.query"));
}
