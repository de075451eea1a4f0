//! `gap check`: what can run on this machine. Probes every bundle's `gap.requires` (GPU present,
//! env vars set, weights present) and prints a table (bundle, kind, tags, requirements) with the
//! reason for every "no" (the vlm bundle without an endpoint or key, say).

use std::path::Path;

use gap_executor::skills::{Probe, SkillRegistry, readiness};

use crate::skills::{RegistryArgs, load_registry, requires_text};
use crate::table;

/// Whether an NVIDIA GPU driver is visible (`/proc/driver/nvidia/version` or `/dev/nvidia0`).
pub fn gpu_present() -> bool {
    Path::new("/proc/driver/nvidia/version").exists() || Path::new("/dev/nvidia0").exists()
}

/// The table of `reg` against `probe`; the returned flag says whether every bundle is ready.
pub fn report(reg: &SkillRegistry, probe: &Probe<'_>) -> (String, bool) {
    let mut rows =
        vec![vec!["BUNDLE".to_string(), "KIND".into(), "TAGS".into(), "REQUIRES".into(), "READY".into(), "WHY".into()]];
    let mut all_ready = true;
    for b in reg.bundles() {
        let r = readiness(b, probe);
        all_ready &= r.ready;
        let why = if r.ready { String::new() } else { r.reasons.join("; ") };
        rows.push(vec![
            b.name.clone(),
            b.kind.as_str().into(),
            b.tags.join(","),
            requires_text(b),
            if r.ready { "yes" } else { "no" }.into(),
            why,
        ]);
    }
    for f in &reg.failures {
        all_ready = false;
        rows.push(vec![
            f.name.clone(),
            f.kind.as_str().into(),
            String::new(),
            "?".into(),
            "no".into(),
            "broken: see gap skills check".into(),
        ]);
    }
    (table::format(&rows), all_ready)
}

/// Runs `gap check`: exit 0 (even when some bundles cannot run here), 1 when no registry loads.
pub fn run(args: &RegistryArgs) -> u8 {
    let Some(reg) = load_registry(args) else { return 1 };
    if reg.is_empty() {
        eprintln!("error: no bundles found in {}", reg.describe_roots());
        return 1;
    }
    let env = |k: &str| std::env::var(k).ok();
    let gpu = gpu_present();
    let (text, _) = report(&reg, &Probe { gpu, env: &env });
    println!("GPU: {}", if gpu { "present" } else { "none found" });
    print!("{text}");
    0
}
