//! `gap registry`: the user registry file, seen by every run's discovery.

use std::path::Path;
use std::process::{Command, Output};

fn gap(config_home: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gap"))
        .args(args)
        .env("XDG_CONFIG_HOME", config_home)
        .env_remove("GAP_SKILLS_PATH")
        .output()
        .unwrap()
}

#[test]
fn init_add_list_remove() {
    let t = tempfile::tempdir().unwrap();
    let cfg = t.path().join("cfg");
    let reg = t.path().join("lab-skills");
    let reg_arg = reg.to_str().unwrap();

    let out = gap(&cfg, &["registry", "init", reg_arg, "--add"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(reg.join("skills").is_dir() && reg.join("tools").is_dir() && reg.join("policies").is_dir());
    let file = std::fs::read_to_string(cfg.join("gap/registries.toml")).unwrap();
    assert!(file.contains("name = \"lab-skills\""), "{file}");

    assert_eq!(gap(&cfg, &["registry", "init", reg_arg]).status.code(), Some(1), "already a registry");
    assert_eq!(gap(&cfg, &["registry", "add", reg_arg]).status.code(), Some(1), "duplicate name");
    assert_eq!(gap(&cfg, &["registry", "add", reg_arg, "--name", "Not_Valid"]).status.code(), Some(2));
    assert_eq!(gap(&cfg, &["registry", "add", "/nonexistent/dir", "--name", "x"]).status.code(), Some(2));

    let out = gap(&cfg, &["registry", "list"]);
    assert_eq!(out.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("lab-skills"), "{stdout}");

    assert_eq!(gap(&cfg, &["registry", "remove", "lab-skills"]).status.code(), Some(0));
    assert_eq!(gap(&cfg, &["registry", "remove", "lab-skills"]).status.code(), Some(1), "unknown name");
    let out = gap(&cfg, &["registry", "list"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("no registries configured"));
}
