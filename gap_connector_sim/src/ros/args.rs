//! A minimal ros2cli-style command line: `--ros-args -r __ns:=/x -r __node:=name -r from:=to
//! -p name:=value --params-file f.yaml`, and the name resolution rules (relative names join the namespace, remap
//! rules match fully qualified names).
//!
//! Just enough for `sim_node` (and what `ros2 launch` passes: `--params-file`); the full parser
//! (node-targeted rules `node:from:=to`, `--log-level`, parameter types) lives in `gap_ros`.

use super::DriverError;

/// What `--ros-args` said.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __ns:=/x` (normalised to start with `/`, no trailing `/`).
    pub namespace: Option<String>,
    /// `-r __node:=name`.
    pub node_name: Option<String>,
    /// `-r from:=to` rules, in order (the first match wins, as in rcl).
    pub remaps: Vec<(String, String)>,
    /// `-p name:=value` assignments, value as written.
    pub params: Vec<(String, String)>,
    /// `--params-file f.yaml` paths, in order (read with [`RosArgs::file_params`]).
    pub params_files: Vec<String>,
}

impl RosArgs {
    /// Splits `args` (without the program name) into the node's own arguments and the ROS ones.
    /// ROS arguments run from `--ros-args` up to a lone `--` or the end; several `--ros-args`
    /// sections are allowed.
    pub fn split(args: &[String]) -> Result<(Vec<String>, RosArgs), DriverError> {
        let mut own = Vec::new();
        let mut ros = RosArgs::default();
        let mut in_ros = false;
        let mut it = args.iter();
        while let Some(a) = it.next() {
            if a == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                own.push(a.clone());
                continue;
            }
            match a.as_str() {
                "--" => in_ros = false,
                "-r" | "--remap" => {
                    let rule = it.next().ok_or_else(|| bad("-r needs a `from:=to` rule"))?;
                    ros.add_remap(rule)?;
                }
                "-p" | "--param" => {
                    let p = it.next().ok_or_else(|| bad("-p needs a `name:=value` assignment"))?;
                    let (k, v) = p.split_once(":=").ok_or_else(|| bad(&format!("-p `{p}`: expected name:=value")))?;
                    if k.is_empty() {
                        return Err(bad(&format!("-p `{p}`: empty parameter name")));
                    }
                    ros.params.push((k.to_string(), v.to_string()));
                }
                "--params-file" => {
                    let f = it.next().ok_or_else(|| bad("--params-file needs a path"))?;
                    ros.params_files.push(f.clone());
                }
                other => {
                    return Err(bad(&format!(
                        "unsupported ROS argument `{other}` (this node knows -r, -p and --params-file)"
                    )));
                }
            }
        }
        Ok((own, ros))
    }

    /// The parameters of `--params-file` files for node `node` (fully qualified `/ns/name`):
    /// entries under `/**`, the node's base name or its full name, `ros__parameters`, in file
    /// order, values as `-p` text. `-p` values given on the command line should be applied after
    /// these (they win, as in rcl).
    pub fn file_params(&self, node: &str) -> Result<Vec<(String, String)>, DriverError> {
        let base = node.rsplit('/').next().unwrap_or(node);
        let mut out = Vec::new();
        for path in &self.params_files {
            let text = std::fs::read_to_string(path).map_err(|e| bad(&format!("--params-file {path}: {e}")))?;
            let doc: serde_yaml_ng::Value =
                serde_yaml_ng::from_str(&text).map_err(|e| bad(&format!("--params-file {path}: {e}")))?;
            let Some(map) = doc.as_mapping() else { continue };
            for (key, section) in map {
                let key = key.as_str().unwrap_or_default();
                let k = key.trim_start_matches('/');
                if !(key == "/**" || k == base || format!("/{k}") == node) {
                    continue;
                }
                let Some(params) = section.get("ros__parameters").and_then(|p| p.as_mapping()) else { continue };
                for (name, value) in params {
                    let Some(name) = name.as_str() else { continue };
                    out.push((name.to_string(), yaml_text(value)));
                }
            }
        }
        Ok(out)
    }

    fn add_remap(&mut self, rule: &str) -> Result<(), DriverError> {
        let (from, to) = rule.split_once(":=").ok_or_else(|| bad(&format!("-r `{rule}`: expected from:=to")))?;
        if from.is_empty() || to.is_empty() {
            return Err(bad(&format!("-r `{rule}`: empty side")));
        }
        match from {
            "__ns" => {
                let ns = format!("/{}", to.trim_matches('/'));
                check_name(&ns)?;
                self.namespace = Some(if ns == "/" { ns } else { ns.trim_end_matches('/').to_string() });
            }
            "__node" | "__name" => {
                if !valid_token(to) {
                    return Err(bad(&format!("-r __node:={to}: not a valid node name")));
                }
                self.node_name = Some(to.to_string());
            }
            _ => self.remaps.push((from.to_string(), to.to_string())),
        }
        Ok(())
    }
}

fn yaml_text(v: &serde_yaml_ng::Value) -> String {
    use serde_yaml_ng::Value as Y;
    match v {
        Y::Sequence(items) => format!("[{}]", items.iter().map(yaml_text).collect::<Vec<_>>().join(", ")),
        Y::String(s) => s.clone(),
        Y::Bool(b) => b.to_string(),
        Y::Number(n) => n.to_string(),
        other => serde_yaml_ng::to_string(other).unwrap_or_default().trim().to_string(),
    }
}

fn bad(detail: &str) -> DriverError {
    DriverError::Args(detail.to_string())
}

fn valid_token(t: &str) -> bool {
    !t.is_empty()
        && !t.starts_with(|c: char| c.is_ascii_digit())
        && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !t.contains("__")
}

fn check_name(full: &str) -> Result<(), DriverError> {
    if full == "/" {
        return Ok(());
    }
    if !full.starts_with('/') || full.ends_with('/') || full.split('/').skip(1).any(|t| !valid_token(t)) {
        return Err(bad(&format!("`{full}` is not a valid ROS name")));
    }
    Ok(())
}

/// Resolves `name` against `namespace` and the node name: `/abs` stays, `~/x` is
/// `<ns>/<node>/x`, `rel` is `<ns>/rel`.
pub fn expand(name: &str, namespace: &str, node: &str) -> String {
    let ns = namespace.trim_end_matches('/');
    if let Some(rest) = name.strip_prefix("~/") {
        format!("{ns}/{node}/{rest}")
    } else if name == "~" {
        format!("{ns}/{node}")
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{ns}/{name}")
    }
}

/// The fully qualified name of topic/service/action `name` after remapping: the first rule whose
/// expanded `from` equals the expanded name gives the (expanded) `to`. Validates the result.
pub fn resolve(name: &str, namespace: &str, node: &str, remaps: &[(String, String)]) -> Result<String, DriverError> {
    let full = expand(name, namespace, node);
    let out = remaps
        .iter()
        .find(|(from, _)| expand(from, namespace, node) == full)
        .map(|(_, to)| expand(to, namespace, node))
        .unwrap_or(full);
    check_name(&out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn splits_and_parses_ros_args() {
        let (own, ros) = RosArgs::split(&s(&[
            "--sim",
            "tabletop/posvar/1:2",
            "--ros-args",
            "-r",
            "__ns:=/robot1/",
            "-r",
            "__node:=driver",
            "-r",
            "joint_states:=/js",
            "-p",
            "joint_state_rate:=100.0",
        ]))
        .unwrap();
        assert_eq!(own, s(&["--sim", "tabletop/posvar/1:2"]));
        assert_eq!(ros.namespace.as_deref(), Some("/robot1"));
        assert_eq!(ros.node_name.as_deref(), Some("driver"));
        assert_eq!(ros.remaps, vec![("joint_states".to_string(), "/js".to_string())]);
        assert_eq!(ros.params, vec![("joint_state_rate".to_string(), "100.0".to_string())]);
        assert!(RosArgs::split(&s(&["--ros-args", "-r"])).is_err());
        assert!(RosArgs::split(&s(&["--ros-args", "-r", "nope"])).is_err());
        assert!(RosArgs::split(&s(&["--ros-args", "--enclave", "x"])).is_err());
        assert!(RosArgs::split(&s(&["--ros-args", "-r", "__node:=9bad"])).is_err());
    }

    #[test]
    fn reads_params_files_for_this_node() {
        let dir = tempfile_dir();
        let f = dir.join("p.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    camera_rate: 5.0\nsim_node:\n  ros__parameters:\n    cameras: [agentview]\n    publish_depth: false\nother:\n  ros__parameters:\n    camera_rate: 1.0\n",
        )
        .unwrap();
        let (_, ros) = RosArgs::split(&s(&["--ros-args", "--params-file", f.to_str().unwrap()])).unwrap();
        let p = ros.file_params("/sim_node").unwrap();
        assert_eq!(
            p,
            vec![
                ("camera_rate".to_string(), "5.0".to_string()),
                ("cameras".to_string(), "[agentview]".to_string()),
                ("publish_depth".to_string(), "false".to_string()),
            ]
        );
        let missing = RosArgs { params_files: vec!["/nonexistent.yaml".into()], ..RosArgs::default() };
        assert!(missing.file_params("/sim_node").is_err());
    }

    fn tempfile_dir() -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("gap_sim_args_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn resolves_relative_absolute_private_and_remapped_names() {
        let r = vec![("joint_states".to_string(), "arm/joint_states".to_string())];
        assert_eq!(resolve("joint_states", "/x", "n", &r).unwrap(), "/x/arm/joint_states");
        assert_eq!(resolve("/tf", "/x", "n", &r).unwrap(), "/tf");
        assert_eq!(resolve("~/status", "/", "n", &r).unwrap(), "/n/status");
        assert_eq!(resolve("agentview/image_raw", "/", "n", &[]).unwrap(), "/agentview/image_raw");
        let abs = vec![("/x/joint_states".to_string(), "/js".to_string())];
        assert_eq!(resolve("joint_states", "/x", "n", &abs).unwrap(), "/js");
        assert!(resolve("joint_states", "/", "n", &[("joint_states".into(), "bad name".into())]).is_err());
    }
}
