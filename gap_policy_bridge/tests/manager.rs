//! The policy manager with real processes: the replay server booted from a recipe with `{port}`,
//! readiness within `startup_timeout`, all-or-nothing start, SIGTERM then SIGKILL, and no process
//! left in any server's process group afterwards (checked in /proc, grandchildren included).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use gap_core::{NdArray, Value};
use gap_policy_bridge::manager::{group_alive, parse_override};
use gap_policy_bridge::{
    ClientOptions, ManagerOptions, PolicyClient, PolicyError, PolicyManager, PolicySource, Recipe,
};

use crate::support::{demo_path, python, script};

/// Live (non-zombie) processes whose process group is `pgid`, from /proc.
pub fn group_members(pgid: i32) -> Vec<i32> {
    gap_policy_bridge::manager::group_members(pgid).unwrap_or_default()
}

/// Waits up to 3 s for a group to empty (the kernel reparents and reaps asynchronously). A
/// group still there is killed before the assertion fails, so that no test leaves processes.
pub fn assert_group_gone(pgid: i32) {
    let deadline = Instant::now() + Duration::from_secs(3);
    while !group_members(pgid).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let left = group_members(pgid);
    let _ = nix::sys::signal::killpg(nix::unistd::Pid::from_raw(pgid), nix::sys::signal::Signal::SIGKILL);
    assert!(left.is_empty(), "process group {pgid} still has {left:?}");
}

fn managed(command: Vec<String>) -> PolicySource {
    PolicySource::Managed(Recipe { command, env: BTreeMap::new(), bundle_dir: None, port: None })
}

/// `managed_server.py --port {port}` plus `extra`.
fn py_server(extra: &[&str]) -> PolicySource {
    let mut argv = vec![python().display().to_string(), script("managed_server.py").display().to_string()];
    argv.extend(["--port".to_string(), "{port}".to_string()]);
    argv.extend(extra.iter().map(|s| s.to_string()));
    managed(argv)
}

fn options(startup_s: f64, grace_s: f64) -> ManagerOptions {
    ManagerOptions {
        startup_timeout: Duration::from_secs_f64(startup_s),
        evict_grace: Duration::from_secs_f64(grace_s),
    }
}

/// The `(pid, pgid)` lines a server wrote to its pidfile.
fn read_pids(path: &Path) -> Vec<(i32, i32)> {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Ok(text) = std::fs::read_to_string(path) {
            return text
                .lines()
                .map(|l| {
                    let (a, b) = l.split_once(' ').unwrap();
                    (a.parse().unwrap(), b.parse().unwrap())
                })
                .collect();
        }
        assert!(Instant::now() < deadline, "{} never appeared", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn tmp_file(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recipe_boots_on_a_free_port_and_serves_the_replay() {
    let argv =
        [env!("CARGO_BIN_EXE_gap_policy_replay"), "--demo", &demo_path().display().to_string(), "--port", "{port}"]
            .map(str::to_string)
            .to_vec();
    let manager = PolicyManager::start(vec![("replay-demo".into(), managed(argv))], options(30.0, 5.0)).await.unwrap();
    let server = &manager.servers()[0];
    assert_eq!(server.url, format!("ws://127.0.0.1:{}", server.port));
    assert_eq!(manager.url("replay-demo"), Some(server.url.as_str()));
    let mut members = group_members(server.pid);
    members.sort();
    assert_eq!(members, vec![server.pid, server.guard_pid().unwrap()], "the server leads its group, with its guard");
    let mut client = PolicyClient::connect(&server.url, &ClientOptions::default()).await.unwrap();
    assert_eq!(client.metadata().get("policy").and_then(Value::as_str), Some("replay"));
    let state = NdArray::from_f64(vec![8], &[0.0; 8]).unwrap();
    let reply = client.infer(&Value::map([("observation/state", Value::Array(state))])).await.unwrap();
    assert_eq!(reply.get("actions").and_then(Value::as_array).unwrap().shape(), &[10, 7]);
    client.close().await;
    let pgid = server.pid;
    manager.shutdown().await;
    assert_group_gone(pgid);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn readiness_waits_for_a_slow_server_within_the_startup_timeout() {
    let started = Instant::now();
    let manager =
        PolicyManager::start(vec![("slow".into(), py_server(&["--delay", "1.0"]))], options(20.0, 5.0)).await.unwrap();
    let waited = started.elapsed();
    assert!(waited >= Duration::from_secs(1), "ready after {waited:?}, before the server listened");
    let port = manager.servers()[0].port;
    assert!(std::net::TcpStream::connect(("127.0.0.1", port)).is_ok());
    let pgid = manager.servers()[0].pid;
    manager.shutdown().await;
    assert_group_gone(pgid);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_server_that_never_listens_fails_after_the_startup_timeout_and_is_killed() {
    let dir = tempfile::tempdir().unwrap();
    let pidfile = tmp_file(&dir, "pids");
    let source = py_server(&["--never-listen", "--child", "--pidfile", pidfile.to_str().unwrap()]);
    let started = Instant::now();
    let e = PolicyManager::start(vec![("mute".into(), source)], options(1.5, 1.0)).await.unwrap_err();
    let took = started.elapsed();
    assert!(matches!(e, PolicyError::Startup { .. }), "{e:?}");
    let text = e.to_string();
    assert!(text.contains("'mute'") && text.contains("startup_timeout_s") && text.contains("1.5 s"), "{text}");
    assert!(took >= Duration::from_millis(1500) && took < Duration::from_secs(10), "{took:?}");
    let pids = read_pids(&pidfile);
    assert_eq!(pids.len(), 2);
    assert_group_gone(pids[0].1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn start_is_all_or_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let pidfile = tmp_file(&dir, "good");
    let good = py_server(&["--child", "--pidfile", pidfile.to_str().unwrap(), "--delay", "0.3"]);
    let bad = py_server(&["--exit-code", "3"]);
    let e =
        PolicyManager::start(vec![("good".into(), good), ("bad".into(), bad)], options(20.0, 2.0)).await.unwrap_err();
    let text = e.to_string();
    assert!(text.contains("'bad'") && text.contains("exited") && text.contains("exit status: 3"), "{text}");
    let pids = read_pids(&pidfile);
    assert!(pids.iter().all(|(_, g)| *g == pids[0].0), "child in the server's group: {pids:?}");
    assert_group_gone(pids[0].1);

    // A program that does not exist: the error names it, and nothing started stays up.
    let pidfile = tmp_file(&dir, "good2");
    let good = py_server(&["--pidfile", pidfile.to_str().unwrap()]);
    let missing = managed(vec!["/nonexistent/policy-server".into(), "{port}".into()]);
    let e = PolicyManager::start(vec![("good".into(), good), ("missing".into(), missing)], options(20.0, 2.0))
        .await
        .unwrap_err();
    assert!(e.to_string().contains("cannot run '/nonexistent/policy-server"), "{e}");
    // The good server may not have written its pidfile before it was killed.
    if let Ok(text) = std::fs::read_to_string(&pidfile) {
        let pgid: i32 = text.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert_group_gone(pgid);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn teardown_sends_sigterm_then_sigkill_after_the_grace() {
    let dir = tempfile::tempdir().unwrap();
    let (log, pidfile) = (tmp_file(&dir, "log"), tmp_file(&dir, "pids"));
    let stubborn = py_server(&[
        "--ignore-term",
        "--child",
        "--log",
        log.to_str().unwrap(),
        "--pidfile",
        pidfile.to_str().unwrap(),
    ]);
    let manager = PolicyManager::start(vec![("stubborn".into(), stubborn)], options(20.0, 0.8)).await.unwrap();
    let pgid = manager.servers()[0].pid;
    assert_eq!(group_members(pgid).len(), 3, "server, its child and the owner guard");
    let started = Instant::now();
    manager.shutdown().await;
    let took = started.elapsed();
    assert!(took >= Duration::from_millis(800) && took < Duration::from_secs(5), "{took:?}");
    assert_eq!(std::fs::read_to_string(&log).unwrap(), "TERM\n", "SIGTERM came first");
    assert_group_gone(pgid);
    assert!(!group_alive(pgid));

    // A polite server stops on SIGTERM without waiting out the grace; its child goes too.
    let (log, pidfile) = (tmp_file(&dir, "log2"), tmp_file(&dir, "pids2"));
    let polite = py_server(&["--child", "--log", log.to_str().unwrap(), "--pidfile", pidfile.to_str().unwrap()]);
    let manager = PolicyManager::start(vec![("polite".into(), polite)], options(20.0, 8.0)).await.unwrap();
    let pgid = manager.servers()[0].pid;
    read_pids(&pidfile);
    let started = Instant::now();
    manager.shutdown().await;
    assert!(started.elapsed() < Duration::from_secs(4), "{:?}", started.elapsed());
    assert_eq!(std::fs::read_to_string(&log).unwrap(), "TERM\n");
    assert_group_gone(pgid);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dropping_the_manager_kills_every_group_even_if_sigterm_is_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let pidfile = tmp_file(&dir, "pids");
    let source = py_server(&["--ignore-term", "--child", "--pidfile", pidfile.to_str().unwrap()]);
    let manager = PolicyManager::start(vec![("a".into(), source)], options(20.0, 10.0)).await.unwrap();
    let pgid = manager.servers()[0].pid;
    read_pids(&pidfile);
    drop(manager);
    assert_group_gone(pgid);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn overrides_run_managed_commands_with_env_and_bundle_dir_and_leave_urls_alone() {
    let dir = tempfile::tempdir().unwrap();
    let env_file = tmp_file(&dir, "env");
    let bundle = dir.path().join("bundle");
    std::fs::create_dir(&bundle).unwrap();
    let entry = serde_json::json!({
        "command": [python(), script("managed_server.py"), "--port", "{port}", "--env-file", env_file, "--env-var", "GAP_POLICY_TEST"],
        "env": {"GAP_POLICY_TEST": "from-the-override"},
        "bundle_dir": bundle,
    });
    let managed = parse_override("mine", &entry).unwrap();
    let external = parse_override("remote", &serde_json::json!({"url": "gpu-box:8000"})).unwrap();
    let manager = PolicyManager::start(vec![("mine".into(), managed), ("remote".into(), external)], options(20.0, 2.0))
        .await
        .unwrap();
    assert_eq!(manager.url("remote"), Some("ws://gpu-box:8000"), "external servers are only recorded");
    assert_eq!(manager.servers().len(), 1, "only the managed entry is started");
    let text = std::fs::read_to_string(&env_file).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "from-the-override", "env merged over the parent's");
    assert_eq!(Path::new(lines[1]).canonicalize().unwrap(), bundle.canonicalize().unwrap(), "cwd = bundle_dir");
    let pgid = manager.servers()[0].pid;
    manager.shutdown().await;
    assert_group_gone(pgid);
}

#[test]
fn override_entries_are_validated_as_the_spec_says() {
    let cases = [
        (
            serde_json::json!({"url": "h:1", "command": ["srv"]}),
            "either 'url' (external) or 'command' (managed), not both",
        ),
        (serde_json::json!({}), "needs 'url' (external server) or 'command' (managed server)"),
        (serde_json::json!({"env": {"A": "1"}}), "needs 'url'"),
        (serde_json::json!({"url": "gpu-box"}), "the port is mandatory"),
        (serde_json::json!({"url": "http://gpu-box:8000"}), "scheme 'http' is not ws or wss"),
        (serde_json::json!({"url": 8000}), "'url' must be a string"),
        (serde_json::json!({"command": "python serve.py --port {port}"}), "an argv, not a shell string"),
        (serde_json::json!({"command": []}), "non-empty list"),
        (serde_json::json!({"command": ["srv", 1]}), "non-empty list of strings"),
        (serde_json::json!({"command": ["srv"], "env": ["A=1"]}), "'env' must be a map"),
        (serde_json::json!({"command": ["srv"], "env": {"A": 1}}), "'env' values must be strings"),
        (serde_json::json!({"command": ["srv"], "bundle_dir": 3}), "'bundle_dir' must be a path"),
        (serde_json::json!({"url": "h:1", "bundle_dir": "b"}), "only apply to a managed 'command'"),
        (serde_json::json!({"start_cmd": "python x.py"}), "unknown key 'start_cmd'"),
        (serde_json::json!({"preset": "pi05"}), "unknown key 'preset'"),
        (serde_json::json!("ws://h:1"), "must be a map"),
    ];
    for (entry, want) in cases {
        let e = parse_override("pi05-libero", &entry).unwrap_err();
        assert!(matches!(e, PolicyError::Config { .. }), "{entry}: {e:?}");
        let text = e.to_string();
        assert!(text.starts_with("policy config 'pi05-libero': ") && text.contains(want), "{entry}: {text}");
    }
    for ok in ["ws://h:1", "wss://h:443/path", "h:8000", "127.0.0.1:9"] {
        assert!(
            matches!(parse_override("p", &serde_json::json!({"url": ok})), Ok(PolicySource::External { .. })),
            "{ok}"
        );
    }
}

const OWNER_PIDFILE: &str = "GAP_TEST_OWNER_PIDFILE";

/// Not a test of its own: the owner process of the test below, which runs this test binary
/// again with only this (ignored) test and `GAP_TEST_OWNER_PIDFILE` set.
#[tokio::test]
#[ignore = "the owner process of a_sigkilled_owner_takes_its_servers_with_it"]
async fn owner_process() {
    let Some(pidfile) = std::env::var_os(OWNER_PIDFILE) else { return };
    let source =
        py_server(&["--child", "--pidfile", &PathBuf::from(&pidfile).with_extension("server").display().to_string()]);
    let manager = PolicyManager::start(vec![("orphan".into(), source)], options(20.0, 2.0)).await.unwrap();
    std::fs::write(&pidfile, manager.servers()[0].pid.to_string()).unwrap();
    tokio::time::sleep(Duration::from_secs(120)).await;
}

/// SIGKILL leaves no destructor to run: the owner guard in each server's group sees its pipe
/// from the owner close and kills the group, the server's own child included.
#[test]
fn a_sigkilled_owner_takes_its_servers_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let pidfile = tmp_file(&dir, "owner");
    let mut owner = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["manager::owner_process", "--exact", "--ignored", "--nocapture"])
        .env(OWNER_PIDFILE, &pidfile)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let pgid: i32 = loop {
        if let Some(pid) = std::fs::read_to_string(&pidfile).ok().and_then(|t| t.trim().parse().ok()) {
            break pid;
        }
        assert!(Instant::now() < deadline && owner.try_wait().unwrap().is_none(), "the owner never started its server");
        std::thread::sleep(Duration::from_millis(50));
    };
    let server_pids = read_pids(&pidfile.with_extension("server"));
    assert!(server_pids.iter().all(|(_, g)| *g == pgid), "{server_pids:?}");
    assert_eq!(group_members(pgid).len(), 3, "server, its child and the owner guard");
    owner.kill().unwrap();
    owner.wait().unwrap();
    assert_group_gone(pgid);
}
