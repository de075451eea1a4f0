//! DDS topic rates between two processes on loopback (ros2-client/rustdds on both sides).
//!
//! 1. `/joint_states` of a `sim_node` child at its configured rate (50 Hz), at 50 Hz without
//!    cameras (no rendering on the simulator thread), and at 500 Hz (its ceiling: one 2 ms
//!    physics step per tick): received rate, inter-arrival gaps, samples missing from the
//!    sim-time stamp sequence, and how fast sim time ran against the wall clock.
//! 2. A synthetic `sensor_msgs/JointState` publisher (a child process: this binary again) at a
//!    target of 1 kHz and 5 kHz: sent, received, lost, latency; with `sensor_data` (keep last
//!    5) on both sides, with a deeper reader, and with `qos::sensor_data_publisher` (100 ms of
//!    writer history).
//! 3. A synthetic 640×480 `rgb8` `sensor_msgs/Image` (921.6 kB) at 30 Hz with three QoS
//!    pairings (best effort → best effort, reliable → reliable, reliable → best effort), and
//!    best effort at 90 Hz for headroom: sent, received, lost, latency p50/p99/max.
//!
//! Latency is publish call → sample taken by the subscriber (both processes read the same
//! wall clock: the publisher puts `SystemTime::now()` in `header.stamp` and its sequence
//! number in `header.frame_id`). The `load` column is the 1-minute load average at the end of
//! the row: the figures mean little on a machine busy with other work.
//!
//! Run: `cargo bench -p gap_connector_sim --bench topics` (env `SECS`: seconds per row,
//! default 10; `ONLY=sim_node`, `joint_states` or `image`: one group of rows).

#![allow(clippy::unwrap_used)]

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use gap_msgs::builtin_interfaces::Time;
use gap_msgs::sensor_msgs::{Image, JointState};
use gap_msgs::std_msgs::Header;
use gap_ros::args::RosArgs;
use gap_ros::node::{GapNode, qos};
use ros2_client::QosProfile;
use ros2_client::qos::History;

/// Set in the child: what to publish (`<kind> <reliability> <depth> <rate_hz> <seconds>`).
const ROLE_VAR: &str = "GAP_TOPICS_BENCH_PUBLISH";

fn wall_now() -> Time {
    let d = SystemTime::now().duration_since(UNIX_EPOCH).unwrap();
    Time { sec: d.as_secs() as i32, nanosec: d.subsec_nanos() }
}

fn age(stamp: Time) -> Duration {
    let sent = Duration::new(stamp.sec as u64, stamp.nanosec);
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().saturating_sub(sent)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Reliability {
    BestEffort,
    Reliable,
}

impl Reliability {
    fn parse(s: &str) -> Self {
        if s == "reliable" { Reliability::Reliable } else { Reliability::BestEffort }
    }
    fn name(self) -> &'static str {
        match self {
            Reliability::BestEffort => "best_effort",
            Reliability::Reliable => "reliable",
        }
    }
    /// `sensor_data` (best effort, volatile) or the ROS 2 default (reliable, volatile), with
    /// history keep last `depth`.
    fn qos(self, depth: usize) -> QosProfile {
        let base = match self {
            Reliability::BestEffort => qos::sensor_data(),
            Reliability::Reliable => qos::reliable(),
        };
        base.history(History::KeepLast { depth })
    }
}

fn history(p: &QosProfile) -> String {
    match p.history {
        History::KeepLast { depth } => depth.to_string(),
        History::KeepAll => "all".into(),
    }
}

// ---------------------------------------------------------------------------------------------
// The publishing child.

fn joint_state(seq: u64) -> JointState {
    let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).chain(["f1".into(), "f2".into()]).collect();
    JointState {
        header: Header::new(wall_now(), seq.to_string()),
        name: names,
        position: vec![0.1; 9],
        velocity: vec![0.0; 9],
        effort: vec![0.0; 9],
    }
}

fn image(seq: u64, template: &[u8]) -> Image {
    Image {
        header: Header::new(wall_now(), seq.to_string()),
        height: 480,
        width: 640,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 640 * 3,
        data: template.to_vec().into(),
    }
}

async fn publish_child(role: &str) {
    let parts: Vec<&str> = role.split_whitespace().collect();
    let (kind, rate_hz, secs) = (parts[0], parts[3].parse::<f64>().unwrap(), parts[4].parse::<f64>().unwrap());
    let qos = Reliability::parse(parts[1]).qos(parts[2].parse().unwrap());
    let node = GapNode::from_env("bench_publisher", "/", RosArgs::default()).unwrap();
    let template: Vec<u8> = (0..640 * 480 * 3).map(|i| (i % 251) as u8).collect();
    let (js_pub, img_pub) = match kind {
        "joint_states" => (Some(node.publisher::<JointState>("/bench/joint_states", qos.clone()).unwrap()), None),
        _ => (None, Some(node.publisher::<Image>("/bench/image_raw", qos).unwrap())),
    };
    // Wait for the subscriber, then a little longer so that it has matched us too.
    let matched = |n: &GapNode| match (&js_pub, &img_pub) {
        (Some(p), _) => p.get_subscription_count(&n.lock()),
        (_, Some(p)) => p.get_subscription_count(&n.lock()),
        _ => 0,
    };
    let t = Instant::now();
    while matched(&node) == 0 && t.elapsed() < Duration::from_secs(20) {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let n = (rate_hz * secs).round() as u64;
    let start = tokio::time::Instant::now();
    let (mut sent, mut failed) = (0u64, 0u64);
    let mut publish_max = Duration::ZERO;
    for seq in 0..n {
        tokio::time::sleep_until(start + period.mul_f64(seq as f64)).await;
        let t = Instant::now();
        let ok = match (&js_pub, &img_pub) {
            (Some(p), _) => p.async_publish(joint_state(seq)).await.is_ok(),
            (_, Some(p)) => p.async_publish(image(seq, &template)).await.is_ok(),
            _ => false,
        };
        publish_max = publish_max.max(t.elapsed());
        if ok { sent += 1 } else { failed += 1 }
    }
    let took = start.elapsed().as_secs_f64();
    // Let a reliable writer finish its repairs before the process goes away.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    println!("{sent} {failed} {took} {}", publish_max.as_secs_f64());
}

// ---------------------------------------------------------------------------------------------
// The measuring parent.

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn ms(d: Duration) -> String {
    format!("{:.2}", d.as_secs_f64() * 1e3)
}

struct Row {
    what: String,
    qos: String,
    target_hz: f64,
    sent: Option<u64>,
    received: u64,
    missing: u64,
    rate_hz: f64,
    lat: Option<(Duration, Duration, Duration)>,
    /// 1-minute load average at the end of the row (the machine is shared).
    load: f64,
    note: String,
}

fn load_average() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|l| l.parse().ok()))
        .unwrap_or(f64::NAN)
}

/// CPU seconds (user + system) a process has used so far, from `/proc/<pid>/stat`.
fn cpu_secs(pid: u32) -> f64 {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { return f64::NAN };
    // Fields after the `(comm)`: state is field 3, utime 14, stime 15 (1-based).
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest.split_whitespace().map(|x| x.parse().unwrap_or(0.0)).collect();
    (f.get(11).unwrap_or(&0.0) + f.get(12).unwrap_or(&0.0)) / 100.0
}

fn print_rows(rows: &[Row]) {
    println!(
        "\n{:<36} {:<38} {:>6} {:>6} {:>8} {:>6} {:>8} {:>7} {:>7} {:>7} {:>5}  note",
        "stream",
        "QoS (pub -> sub)",
        "target",
        "sent",
        "received",
        "lost",
        "rate Hz",
        "p50 ms",
        "p99 ms",
        "max ms",
        "load"
    );
    for r in rows {
        let (p50, p99, max) = match r.lat {
            Some((a, b, c)) => (ms(a), ms(b), ms(c)),
            None => ("-".into(), "-".into(), "-".into()),
        };
        println!(
            "{:<36} {:<38} {:>6.0} {:>6} {:>8} {:>6} {:>8.1} {:>7} {:>7} {:>7} {:>5.1}  {}",
            r.what,
            r.qos,
            r.target_hz,
            r.sent.map_or("-".into(), |s| s.to_string()),
            r.received,
            r.missing,
            r.rate_hz,
            p50,
            p99,
            max,
            r.load,
            r.note
        );
    }
}

fn spawn_self(domain: u16, role: String) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .env(ROLE_VAR, role)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

/// Runs a publishing child and takes what it sends; returns (samples sent, publishing wall
/// secs, slowest publish call, (seq, latency) of every sample received).
async fn measure_child<M>(
    domain: u16,
    role: String,
    sub: &ros2_client::Subscription<M>,
    header: impl Fn(&M) -> &Header,
) -> (u64, f64, Duration, Vec<(u64, Duration)>)
where
    M: gap_msgs::Message,
{
    let mut child = spawn_self(domain, role);
    let mut got = Vec::new();
    let mut stdout = child.stdout.take().unwrap();
    let waiter = tokio::task::spawn_blocking(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).unwrap();
        let _ = child.wait();
        s
    });
    tokio::pin!(waiter);
    let report = loop {
        tokio::select! {
            r = sub.async_take() => {
                let (m, _) = r.unwrap();
                let h = header(&m);
                got.push((h.frame_id.parse::<u64>().unwrap_or(u64::MAX), age(h.stamp)));
            }
            out = &mut waiter => break out.unwrap(),
        }
    };
    while let Ok(Some((m, _))) = sub.take() {
        let h = header(&m);
        got.push((h.frame_id.parse::<u64>().unwrap_or(u64::MAX), age(h.stamp)));
    }
    let f: Vec<&str> = report.split_whitespace().collect();
    let sent: u64 = f[0].parse().unwrap();
    let took: f64 = f[2].parse().unwrap();
    let publish_max = Duration::from_secs_f64(f[3].parse().unwrap());
    (sent, took, publish_max, got)
}

fn latency_of(got: &[(u64, Duration)]) -> (Duration, Duration, Duration) {
    let mut l: Vec<Duration> = got.iter().map(|g| g.1).collect();
    l.sort();
    (percentile(&l, 0.5), percentile(&l, 0.99), l.last().copied().unwrap_or_default())
}

/// A synthetic stream from a child process; `publisher` and `subscriber` are (reliability,
/// history depth).
async fn synthetic(
    domain: u16,
    kind: &str,
    publisher: (Reliability, usize),
    subscriber: (Reliability, usize),
    hz: f64,
    secs: f64,
) -> Row {
    let node = GapNode::new("bench_subscriber", "/", RosArgs::default(), domain).unwrap();
    let role = format!("{kind} {} {} {hz} {secs}", publisher.0.name(), publisher.1);
    let sub_qos = subscriber.0.qos(subscriber.1);
    let qos_text = format!("{}/{} -> {}/{}", publisher.0.name(), publisher.1, subscriber.0.name(), history(&sub_qos));
    let (sent, took, publish_max, got) = if kind == "joint_states" {
        let sub = node.subscription::<JointState>("/bench/joint_states", sub_qos).unwrap();
        measure_child(domain, role, &sub, |m| &m.header).await
    } else {
        let sub = node.subscription::<Image>("/bench/image_raw", sub_qos).unwrap();
        measure_child(domain, role, &sub, |m| &m.header).await
    };
    let mut seqs: Vec<u64> = got.iter().map(|g| g.0).collect();
    seqs.sort_unstable();
    seqs.dedup();
    let received = seqs.len() as u64;
    Row {
        what: if kind == "joint_states" {
            "JointState (synthetic)".into()
        } else {
            "Image 640x480 rgb8 (921.6 kB)".into()
        },
        qos: qos_text,
        target_hz: hz,
        sent: Some(sent),
        received,
        missing: sent.saturating_sub(received),
        rate_hz: received as f64 / took.max(1e-9),
        lat: Some(latency_of(&got)),
        load: load_average(),
        note: format!(
            "sent at {:.1} Hz; slowest publish call {} ms; lost before the first received: {}",
            sent as f64 / took,
            ms(publish_max),
            seqs.first().copied().unwrap_or(sent)
        ),
    }
}

/// `/joint_states` of a `sim_node` child at `rate_hz` (with more `-p` parameters `extra`), for
/// `secs`. The reader keeps 100 samples, so that what is lost is lost by the publisher.
async fn sim_node_joint_states(domain: u16, label: &str, rate_hz: f64, extra: &[&str], secs: f64) -> Row {
    let node = GapNode::new("bench_js_subscriber", "/", RosArgs::default(), domain).unwrap();
    let sub = node.subscription::<JointState>("/joint_states", Reliability::BestEffort.qos(100)).unwrap();
    let rate_param = format!("joint_state_rate:={rate_hz:.1}");
    let mut args = vec!["--ros-args", "-p", rate_param.as_str()];
    for e in extra {
        args.extend(["-p", e]);
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_sim_node"))
        .args(&args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Warm up: the first samples, then 1 s more.
    tokio::time::timeout(Duration::from_secs(60), sub.async_take()).await.expect("no /joint_states").unwrap();
    let warm = Instant::now();
    while warm.elapsed() < Duration::from_secs(1) {
        let _ = tokio::time::timeout(Duration::from_millis(100), sub.async_take()).await;
    }
    while let Ok(Some(_)) = sub.take() {}
    let cpu0 = cpu_secs(child.id());
    let start = Instant::now();
    let (mut stamps, mut arrivals) = (Vec::new(), Vec::new());
    while start.elapsed() < Duration::from_secs_f64(secs) {
        if let Ok(r) = tokio::time::timeout(Duration::from_millis(100), sub.async_take()).await {
            arrivals.push(Instant::now());
            stamps.push(r.unwrap().0.header.stamp.as_secs_f64());
        }
    }
    let span = start.elapsed().as_secs_f64();
    let cpu = (cpu_secs(child.id()) - cpu0) / span;
    let _ = child.kill();
    let _ = child.wait();
    // Samples missing from the stamp sequence: a gap of k periods is k - 1 missing samples.
    let period = 1.0 / rate_hz;
    let missing: u64 =
        stamps.windows(2).map(|w| (((w[1] - w[0]) / period).round() as i64 - 1).max(0) as u64).sum::<u64>();
    let mut gaps: Vec<Duration> = arrivals.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort();
    let sim_span = stamps.last().unwrap_or(&0.0) - stamps.first().unwrap_or(&0.0);
    Row {
        what: format!("sim_node /joint_states{label}"),
        qos: "best_effort/1.1 s -> best_effort/100".into(),
        target_hz: rate_hz,
        sent: None,
        received: stamps.len() as u64,
        missing,
        rate_hz: stamps.len() as f64 / span,
        lat: Some((percentile(&gaps, 0.5), percentile(&gaps, 0.99), gaps.last().copied().unwrap_or_default())),
        load: load_average(),
        note: format!(
            "ms = inter-arrival gaps; lost = gaps in the stamps; sim time ran {:.2}x wall; sim_node used {:.0}% of a core",
            sim_span / span.max(1e-9),
            cpu * 100.0
        ),
    }
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    if let Ok(role) = std::env::var(ROLE_VAR) {
        publish_child(&role).await;
        return;
    }
    let secs: f64 = std::env::var("SECS").ok().and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let base = 100 + (std::process::id() % 10) as u16 * 12;
    let mut rows = Vec::new();
    let mut done = |row: Row| {
        print_rows(std::slice::from_ref(&row));
        rows.push(row);
    };
    use Reliability::{BestEffort, Reliable};
    // `ONLY=sim_node|joint_states|image` runs one group of rows.
    let only = std::env::var("ONLY").unwrap_or_default();
    let run = |group: &str| only.is_empty() || only == group;
    let mut domains = base..;
    let mut domain = || domains.next().unwrap();
    if run("sim_node") {
        done(sim_node_joint_states(domain(), "", 50.0, &[], secs).await);
        done(sim_node_joint_states(domain(), " (no cameras)", 50.0, &["cameras:=[]"], secs).await);
        done(sim_node_joint_states(domain(), "", 500.0, &[], secs).await);
    }
    if run("joint_states") {
        // `sensor_data` (keep last 5) on both sides, a deeper reader, then the publisher profile
        // gap_ros gives high-rate streams (`qos::sensor_data_publisher`: 100 ms of history).
        let deep = |hz: f64| match qos::sensor_data_publisher(hz, 0.1).history {
            History::KeepLast { depth } => depth,
            History::KeepAll => usize::MAX,
        };
        for (hz, publisher, subscriber) in [
            (1000.0, (BestEffort, 5), (BestEffort, 5)),
            (1000.0, (BestEffort, 5), (BestEffort, 100)),
            (1000.0, (BestEffort, deep(1000.0)), (BestEffort, 5)),
            (5000.0, (BestEffort, deep(5000.0)), (BestEffort, 5)),
        ] {
            done(synthetic(domain(), "joint_states", publisher, subscriber, hz, secs).await);
        }
    }
    if run("image") {
        for (hz, publisher, subscriber) in [
            (30.0, (BestEffort, 5), (BestEffort, 5)),
            (30.0, (Reliable, 10), (Reliable, 10)),
            (30.0, (Reliable, 10), (BestEffort, 5)),
            // Headroom: the same stream at 3x the rate.
            (90.0, (BestEffort, 5), (BestEffort, 5)),
        ] {
            done(synthetic(domain(), "image", publisher, subscriber, hz, secs).await);
        }
    }
    println!(
        "\nDDS topics between two processes on loopback, {secs:.0} s per row (ros2-client 0.12.1 / rustdds 0.15.1)"
    );
    print_rows(&rows);
}
