//! The ros2cli node command line: `--ros-args` sections, remapping, parameters and name
//! resolution, as `rcl` does them.
//!
//! Everything here is a pure function over `&[String]` (or over YAML text), so it is unit-tested
//! without DDS. The one function that touches the file system is
//! [`RosArgs::parameters_for`], which reads the `--params-file`s through a caller-given reader.
//!
//! What is understood inside a `--ros-args` section (ended by `--` or by the end of the
//! command line; a later `--ros-args` opens another section):
//!
//! | flag | meaning |
//! |---|---|
//! | `-r from:=to`, `--remap from:=to` | remap a topic/service/action name; `node:from:=to` applies to that node only |
//! | `-r __ns:=/ns` | the node's namespace (must be absolute) |
//! | `-r __node:=name` (or `__name`) | the node's name |
//! | `-p name:=value`, `--param name:=value` | a parameter; the value is YAML (`3` is an integer, `3.0` a double, `[1, 2]` an integer array, `true` a bool, anything else a string) |
//! | `--params-file f.yaml` | parameters in the standard `<node>: ros__parameters:` layout (`/**` and `/**/node` wildcards, fully qualified `/ns/node`) |
//! | `--log-level level`, `--log-level logger:=level` | log levels (`debug`, `info`, `warn`, `error`, `fatal`) |
//! | `--enable-rosout-logs`, `--disable-rosout-logs`, `--enable-stdout-logs`, `--disable-stdout-logs`, `--disable-external-lib-logs` | logging switches |
//! | `-e name`, `--enclave name` | the security enclave (recorded; security is not enabled) |
//!
//! Any other token inside a section is an [`ArgsError::UnknownRosArg`]. Parameters are applied
//! in the order they appear (files and `-p` alike), so a later one overrides an earlier one.
//!
//! Name resolution ([`resolve_name`]): `/abs` stays, `~` / `~/x` is the node's private
//! namespace (`/ns/node/x`), `rel` becomes `/ns/rel`; then the first remap rule whose `from` is
//! the name exactly as written, or whose resolved `from` equals the fully qualified name, maps it.

use std::path::{Path, PathBuf};

use ros2_client::parameters::ParameterValue;

/// Why the command line or a parameters file was rejected.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ArgsError {
    #[error(
        "unknown ROS argument '{0}' (known: -r/--remap, -p/--param, --params-file, --log-level, -e/--enclave, --enable-/--disable-rosout-logs, --enable-/--disable-stdout-logs, --disable-external-lib-logs; end the ROS section with --)"
    )]
    UnknownRosArg(String),
    #[error("'{flag}' needs a value")]
    MissingValue { flag: String },
    #[error("'{rule}' is not a remap rule: expected 'from:=to'")]
    BadRemap { rule: String },
    #[error("'{arg}' is not a parameter assignment: expected 'name:=value'")]
    BadParam { arg: String },
    #[error("parameter '{name}': {reason}")]
    BadParamValue { name: String, reason: String },
    #[error("invalid name '{name}': {reason}")]
    BadName { name: String, reason: String },
    #[error("parameters file {path}: {reason}")]
    ParamsFile { path: String, reason: String },
    #[error("'{0}' is not a log level (debug, info, warn, error, fatal)")]
    BadLogLevel(String),
}

/// One `-r from:=to` rule.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Remap {
    /// `Some(node)` for a `node:from:=to` rule that applies to one node only.
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// One parameter source, in command-line order.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamSource {
    /// `-p name:=value`
    Value(String, ParameterValue),
    /// `--params-file path`
    File(PathBuf),
}

/// The parsed command line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// Arguments outside `--ros-args` sections, in order (for the node's own parser, e.g. clap).
    pub user_args: Vec<String>,
    /// Name remaps, in order (the first matching rule wins).
    pub remaps: Vec<Remap>,
    /// `__ns:=` (already checked to be absolute).
    pub namespace: Option<String>,
    /// `__node:=` / `__name:=`.
    pub node_name: Option<String>,
    /// `-p` values and `--params-file`s, in order.
    pub params: Vec<ParamSource>,
    /// `--log-level`: `(None, level)` for the default level, `(Some(logger), level)` per logger.
    pub log_levels: Vec<(Option<String>, String)>,
    /// `--enable-rosout-logs` / `--disable-rosout-logs`; `None` when not given.
    pub rosout_logs: Option<bool>,
    pub stdout_logs: Option<bool>,
    pub external_lib_logs: Option<bool>,
    pub enclave: Option<String>,
}

const LOG_LEVELS: [&str; 6] = ["debug", "info", "warn", "warning", "error", "fatal"];

/// Parses a command line (without the program name, e.g. `std::env::args().skip(1)`).
pub fn parse(args: &[String]) -> Result<RosArgs, ArgsError> {
    let mut out = RosArgs::default();
    let mut in_ros = false;
    let mut i = 0;
    while i < args.len() {
        let arg = args[i].as_str();
        i += 1;
        if arg == "--ros-args" {
            in_ros = true;
            continue;
        }
        if !in_ros {
            out.user_args.push(arg.to_string());
            continue;
        }
        let mut value = |flag: &str| -> Result<String, ArgsError> {
            let v = args.get(i).cloned().ok_or_else(|| ArgsError::MissingValue { flag: flag.to_string() })?;
            i += 1;
            Ok(v)
        };
        match arg {
            "--" => in_ros = false,
            "-r" | "--remap" => {
                let rule = value(arg)?;
                out.add_remap(&rule)?;
            }
            "-p" | "--param" => {
                let assignment = value(arg)?;
                let (name, text) =
                    assignment.split_once(":=").ok_or_else(|| ArgsError::BadParam { arg: assignment.clone() })?;
                if name.is_empty() {
                    return Err(ArgsError::BadParam { arg: assignment });
                }
                let v = parse_param_value(name, text)?;
                out.params.push(ParamSource::Value(name.to_string(), v));
            }
            "--params-file" => out.params.push(ParamSource::File(PathBuf::from(value(arg)?))),
            "--log-level" => {
                let v = value(arg)?;
                let (logger, level) = match v.split_once(":=") {
                    Some((logger, level)) => (Some(logger.to_string()), level),
                    None => (None, v.as_str()),
                };
                let level = level.to_ascii_lowercase();
                if !LOG_LEVELS.contains(&level.as_str()) {
                    return Err(ArgsError::BadLogLevel(level));
                }
                out.log_levels.push((logger, level));
            }
            "-e" | "--enclave" => out.enclave = Some(value(arg)?),
            "--enable-rosout-logs" => out.rosout_logs = Some(true),
            "--disable-rosout-logs" => out.rosout_logs = Some(false),
            "--enable-stdout-logs" => out.stdout_logs = Some(true),
            "--disable-stdout-logs" => out.stdout_logs = Some(false),
            "--enable-external-lib-logs" => out.external_lib_logs = Some(true),
            "--disable-external-lib-logs" => out.external_lib_logs = Some(false),
            other => return Err(ArgsError::UnknownRosArg(other.to_string())),
        }
    }
    Ok(out)
}

impl RosArgs {
    fn add_remap(&mut self, rule: &str) -> Result<(), ArgsError> {
        let bad = || ArgsError::BadRemap { rule: rule.to_string() };
        let (lhs, to) = rule.split_once(":=").ok_or_else(bad)?;
        // `node:from` — a node-specific rule. A `:` can only appear there (names have none).
        let (node, from) = match lhs.split_once(':') {
            Some((node, from)) => (Some(node.to_string()), from),
            None => (None, lhs),
        };
        if from.is_empty() || to.is_empty() {
            return Err(bad());
        }
        match from {
            "__ns" => {
                if !to.starts_with('/') {
                    return Err(ArgsError::BadName {
                        name: to.to_string(),
                        reason: "__ns must be an absolute namespace (start with '/')".into(),
                    });
                }
                check_name(to, true)?;
                self.namespace = Some(normalize_ns(to));
            }
            "__node" | "__name" => {
                check_base_name(to)?;
                self.node_name = Some(to.to_string());
            }
            _ => {
                check_name(from, false)?;
                check_name(to, false)?;
                self.remaps.push(Remap { node, from: from.to_string(), to: to.to_string() });
            }
        }
        Ok(())
    }

    /// The node's name: `__node` if given, else `default`.
    pub fn node_name_or<'a>(&'a self, default: &'a str) -> &'a str {
        self.node_name.as_deref().unwrap_or(default)
    }

    /// The node's namespace: `__ns` if given, else `default` (normalised: absolute, no
    /// trailing `/`, `/` for the root).
    pub fn namespace_or(&self, default: &str) -> String {
        self.namespace.clone().unwrap_or_else(|| normalize_ns(default))
    }

    /// The fully qualified, remapped name for `name` as seen by the node `node_name` in
    /// `namespace` (see [`resolve_name`]).
    pub fn resolve(&self, namespace: &str, node_name: &str, name: &str) -> Result<String, ArgsError> {
        resolve_name(namespace, node_name, name, &self.remaps)
    }

    /// The parameters that apply to the node `/ns/node`, in application order (later entries
    /// override earlier ones): each `--params-file` (read through `read`) and each `-p`, as
    /// they appear on the command line. Duplicate names are collapsed to their last value.
    pub fn parameters_for(
        &self,
        namespace: &str,
        node_name: &str,
        read: impl Fn(&Path) -> std::io::Result<String>,
    ) -> Result<Vec<(String, ParameterValue)>, ArgsError> {
        let mut out: Vec<(String, ParameterValue)> = Vec::new();
        let mut set = |name: String, value: ParameterValue| {
            out.retain(|(n, _)| *n != name);
            out.push((name, value));
        };
        for source in &self.params {
            match source {
                ParamSource::Value(name, value) => set(name.clone(), value.clone()),
                ParamSource::File(path) => {
                    let text = read(path).map_err(|e| ArgsError::ParamsFile {
                        path: path.display().to_string(),
                        reason: e.to_string(),
                    })?;
                    let params = params_from_yaml(&text, namespace, node_name)
                        .map_err(|reason| ArgsError::ParamsFile { path: path.display().to_string(), reason })?;
                    for (name, value) in params {
                        set(name, value);
                    }
                }
            }
        }
        Ok(out)
    }

    /// The default log level (`--log-level level` without a logger), if given.
    pub fn log_level(&self) -> Option<&str> {
        self.log_levels.iter().rev().find(|(logger, _)| logger.is_none()).map(|(_, l)| l.as_str())
    }
}

/// `/a/b/` → `/a/b`, `` → `/`, `a` → `/a`.
fn normalize_ns(ns: &str) -> String {
    let trimmed = ns.trim_matches('/');
    if trimmed.is_empty() { "/".to_string() } else { format!("/{trimmed}") }
}

fn check_base_name(name: &str) -> Result<(), ArgsError> {
    let bad = |reason: &str| ArgsError::BadName { name: name.to_string(), reason: reason.to_string() };
    let mut chars = name.chars();
    match chars.next() {
        None => return Err(bad("empty")),
        Some(c) if !(c.is_ascii_alphabetic() || c == '_') => {
            return Err(bad("must start with a letter or '_'"));
        }
        _ => {}
    }
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(bad("only letters, digits and '_' are allowed"));
    }
    Ok(())
}

/// Checks a topic/service name (`/a/b`, `a/b`, `~/a`, `~`) token by token.
fn check_name(name: &str, namespace: bool) -> Result<(), ArgsError> {
    let bad = |reason: &str| ArgsError::BadName { name: name.to_string(), reason: reason.to_string() };
    if name.is_empty() {
        return Err(bad("empty"));
    }
    if name == "/" && namespace {
        return Ok(());
    }
    if name.ends_with('/') && !namespace {
        return Err(bad("must not end with '/'"));
    }
    let body = name.strip_prefix('~').map(|rest| rest.strip_prefix('/').unwrap_or(rest)).unwrap_or(name);
    if name.starts_with('~') && !(name == "~" || name.starts_with("~/")) {
        return Err(bad("'~' must be followed by '/'"));
    }
    let body = body.strip_prefix('/').unwrap_or(body).trim_end_matches('/');
    if body.is_empty() {
        return if name == "~" { Ok(()) } else { Err(bad("empty")) };
    }
    for token in body.split('/') {
        if token.is_empty() {
            return Err(bad("repeated '/'"));
        }
        check_base_name(token)
            .map_err(|_| bad(&format!("token '{token}': only letters, digits and '_', not starting with a digit")))?;
    }
    Ok(())
}

/// Expands `name` to a fully qualified name (no remapping).
pub fn expand_name(namespace: &str, node_name: &str, name: &str) -> Result<String, ArgsError> {
    check_name(name, false)?;
    let ns = normalize_ns(namespace);
    let join = |a: &str, b: &str| if a == "/" { format!("/{b}") } else { format!("{a}/{b}") };
    Ok(if name.starts_with('/') {
        name.to_string()
    } else if name == "~" {
        join(&ns, node_name)
    } else if let Some(rest) = name.strip_prefix("~/") {
        join(&join(&ns, node_name), rest)
    } else {
        join(&ns, name)
    })
}

/// Resolves `name` for the node `node_name` in `namespace`, then applies the first matching
/// remap rule (its `to` side is expanded the same way).
pub fn resolve_name(namespace: &str, node_name: &str, name: &str, remaps: &[Remap]) -> Result<String, ArgsError> {
    let fq = expand_name(namespace, node_name, name)?;
    for rule in remaps {
        if rule.node.as_deref().is_some_and(|n| n != node_name) {
            continue;
        }
        let matches = rule.from == name || expand_name(namespace, node_name, &rule.from).is_ok_and(|f| f == fq);
        if matches {
            return expand_name(namespace, node_name, &rule.to);
        }
    }
    Ok(fq)
}

/// Parses a `-p` value as YAML into a typed parameter value.
pub fn parse_param_value(name: &str, text: &str) -> Result<ParameterValue, ArgsError> {
    let yaml: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(text).unwrap_or_else(|_| serde_yaml_ng::Value::String(text.to_string()));
    yaml_to_param(&yaml).map_err(|reason| ArgsError::BadParamValue { name: name.to_string(), reason })
}

fn yaml_to_param(v: &serde_yaml_ng::Value) -> Result<ParameterValue, String> {
    use serde_yaml_ng::Value as Y;
    Ok(match v {
        Y::Null => ParameterValue::NotSet,
        Y::Bool(b) => ParameterValue::Boolean(*b),
        Y::Number(n) => match n.as_i64() {
            Some(i) => ParameterValue::Integer(i),
            None => ParameterValue::Double(n.as_f64().ok_or("number out of range")?),
        },
        Y::String(s) => ParameterValue::String(s.clone()),
        Y::Sequence(items) => {
            if items.is_empty() {
                return Ok(ParameterValue::StringArray(Vec::new()));
            }
            if let Some(b) = items.iter().map(Y::as_bool).collect::<Option<Vec<_>>>() {
                ParameterValue::BooleanArray(b)
            } else if let Some(i) = items.iter().map(Y::as_i64).collect::<Option<Vec<_>>>() {
                ParameterValue::IntegerArray(i)
            } else if let Some(f) = items.iter().map(Y::as_f64).collect::<Option<Vec<_>>>() {
                ParameterValue::DoubleArray(f)
            } else if let Some(s) = items.iter().map(|x| x.as_str().map(str::to_string)).collect::<Option<Vec<_>>>() {
                ParameterValue::StringArray(s)
            } else {
                return Err("an array must hold only bools, only numbers or only strings".into());
            }
        }
        Y::Mapping(_) => return Err("a mapping is not a parameter value (nest it in a params file instead)".into()),
        Y::Tagged(t) => return yaml_to_param(&t.value),
    })
}

/// Whether a params-file key (`/**`, `node`, `/ns/node`, `/**/node`, `/ns/*`) selects the node.
fn key_matches(key: &str, namespace: &str, node_name: &str) -> bool {
    let fq = expand_name(namespace, node_name, "~").unwrap_or_default();
    match key {
        "/**" | "**" => true,
        k if k == node_name || k == fq => true,
        k => {
            if let Some(base) = k.strip_prefix("/**/") {
                return base == node_name || base == "*";
            }
            // A glob where `*` is one token and `**` any number of tokens.
            glob_tokens(
                &k.trim_start_matches('/').split('/').collect::<Vec<_>>(),
                &fq.trim_start_matches('/').split('/').collect::<Vec<_>>(),
            )
        }
    }
}

fn glob_tokens(pattern: &[&str], name: &[&str]) -> bool {
    match (pattern.first(), name.first()) {
        (None, None) => true,
        (Some(&"**"), _) => glob_tokens(&pattern[1..], name) || (!name.is_empty() && glob_tokens(pattern, &name[1..])),
        (Some(p), Some(n)) => (*p == "*" || p == n) && glob_tokens(&pattern[1..], &name[1..]),
        _ => false,
    }
}

/// The parameters a params file gives the node `/ns/node`, in file order, nested mappings
/// flattened with `.` (`arm: {speed: 1}` → `arm.speed`).
pub fn params_from_yaml(text: &str, namespace: &str, node_name: &str) -> Result<Vec<(String, ParameterValue)>, String> {
    use serde_yaml_ng::Value as Y;
    let doc: Y = serde_yaml_ng::from_str(text).map_err(|e| e.to_string())?;
    let top = match doc {
        Y::Null => return Ok(Vec::new()),
        Y::Mapping(m) => m,
        _ => return Err("expected a mapping of node names at the top level".into()),
    };
    let mut out = Vec::new();
    for (key, body) in &top {
        let key = key.as_str().ok_or("node keys must be strings")?;
        let Y::Mapping(body) = body else {
            return Err(format!("'{key}': expected a mapping with 'ros__parameters'"));
        };
        // Namespaced layout: `ns: { node: { ros__parameters: ... } }` is also legal YAML for rcl.
        if let Some(params) = body.get("ros__parameters") {
            if key_matches(key, namespace, node_name) {
                flatten("", params, &mut out)?;
            }
        } else {
            for (sub, sub_body) in body {
                let sub = sub.as_str().ok_or("node keys must be strings")?;
                let joined = format!("{}/{}", key.trim_end_matches('/'), sub);
                if let (true, Some(params)) =
                    (key_matches(&joined, namespace, node_name), sub_body.get("ros__parameters"))
                {
                    flatten("", params, &mut out)?;
                }
            }
        }
    }
    Ok(out)
}

fn flatten(prefix: &str, v: &serde_yaml_ng::Value, out: &mut Vec<(String, ParameterValue)>) -> Result<(), String> {
    let serde_yaml_ng::Value::Mapping(m) = v else {
        return Err("'ros__parameters' must be a mapping".into());
    };
    for (k, v) in m {
        let k = match k {
            serde_yaml_ng::Value::String(s) => s.clone(),
            other => serde_yaml_ng::to_string(other).map_err(|e| e.to_string())?.trim().to_string(),
        };
        let name = if prefix.is_empty() { k } else { format!("{prefix}.{k}") };
        if matches!(v, serde_yaml_ng::Value::Mapping(_)) {
            flatten(&name, v, out)?;
        } else {
            let value = yaml_to_param(v).map_err(|r| format!("parameter '{name}': {r}"))?;
            out.push((name, value));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn argv(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn sections_split_user_and_ros_args() {
        let a = parse(&argv("--sim x --ros-args -r a:=b -p n:=3 -- tail --ros-args -r __ns:=/robot1")).unwrap();
        assert_eq!(a.user_args, ["--sim", "x", "tail"]);
        assert_eq!(a.remaps, [Remap { node: None, from: "a".into(), to: "b".into() }]);
        assert_eq!(a.params, [ParamSource::Value("n".into(), ParameterValue::Integer(3))]);
        assert_eq!(a.namespace.as_deref(), Some("/robot1"));
    }

    #[test]
    fn node_and_namespace_remaps() {
        let a = parse(&argv("--ros-args -r __node:=arm -r __ns:=/left/ --remap my:joint_states:=js")).unwrap();
        assert_eq!(a.node_name_or("sim_node"), "arm");
        assert_eq!(a.namespace_or("/"), "/left");
        assert_eq!(a.remaps[0].node.as_deref(), Some("my"));
        assert!(matches!(parse(&argv("--ros-args -r __ns:=rel")), Err(ArgsError::BadName { .. })));
        assert!(matches!(parse(&argv("--ros-args -r __node:=9x")), Err(ArgsError::BadName { .. })));
        assert_eq!(parse(&[]).unwrap().namespace_or(""), "/");
    }

    #[test]
    fn unknown_and_malformed_ros_args_are_clear_errors() {
        let e = parse(&argv("--ros-args --bogus")).unwrap_err();
        assert_eq!(e, ArgsError::UnknownRosArg("--bogus".into()));
        assert!(e.to_string().contains("unknown ROS argument '--bogus'"), "{e}");
        assert!(matches!(parse(&argv("--ros-args -r")), Err(ArgsError::MissingValue { .. })));
        assert!(matches!(parse(&argv("--ros-args -r ab")), Err(ArgsError::BadRemap { .. })));
        assert!(matches!(parse(&argv("--ros-args -p x")), Err(ArgsError::BadParam { .. })));
        assert!(matches!(parse(&argv("--ros-args -r a:=b//c")), Err(ArgsError::BadName { .. })));
        assert!(matches!(parse(&argv("--ros-args --log-level loud")), Err(ArgsError::BadLogLevel(_))));
        // Outside a section anything goes.
        assert_eq!(parse(&argv("--bogus")).unwrap().user_args, ["--bogus"]);
    }

    #[test]
    fn param_values_are_yaml_typed() {
        let p = |t: &str| parse_param_value("x", t).unwrap();
        assert_eq!(p("3"), ParameterValue::Integer(3));
        assert_eq!(p("3.5"), ParameterValue::Double(3.5));
        assert_eq!(p("true"), ParameterValue::Boolean(true));
        assert_eq!(p("hello"), ParameterValue::String("hello".into()));
        assert_eq!(p("'3'"), ParameterValue::String("3".into()));
        assert_eq!(p("[1, 2]"), ParameterValue::IntegerArray(vec![1, 2]));
        assert_eq!(p("[1.5, 2]"), ParameterValue::DoubleArray(vec![1.5, 2.0]));
        assert_eq!(p("[a, b]"), ParameterValue::StringArray(vec!["a".into(), "b".into()]));
        assert!(parse_param_value("x", "[1, a]").is_err());
        assert!(parse_param_value("x", "{a: 1}").is_err());
        let a = parse(&argv("--ros-args --param rate:=30.0 --log-level DEBUG --log-level rcl:=warn")).unwrap();
        assert_eq!(a.params[0], ParamSource::Value("rate".into(), ParameterValue::Double(30.0)));
        assert_eq!(a.log_level(), Some("debug"));
    }

    #[test]
    fn names_resolve_relative_absolute_private() {
        assert_eq!(expand_name("/", "n", "chatter").unwrap(), "/chatter");
        assert_eq!(expand_name("/ns", "n", "chatter").unwrap(), "/ns/chatter");
        assert_eq!(expand_name("/ns", "n", "/abs/x").unwrap(), "/abs/x");
        assert_eq!(expand_name("/ns", "n", "~/x").unwrap(), "/ns/n/x");
        assert_eq!(expand_name("/", "n", "~/x").unwrap(), "/n/x");
        assert_eq!(expand_name("/ns", "n", "~").unwrap(), "/ns/n");
        for bad in ["", "a//b", "a/", "~x", "1a", "a-b"] {
            assert!(expand_name("/", "n", bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn remaps_match_relative_and_fully_qualified() {
        let a = parse(&argv("--ros-args -r joint_states:=/arm/joint_states -r /ns/image:=cam/image -r other:x:=y"))
            .unwrap();
        assert_eq!(a.resolve("/ns", "n", "joint_states").unwrap(), "/arm/joint_states");
        assert_eq!(a.resolve("/ns", "n", "/ns/joint_states").unwrap(), "/arm/joint_states");
        assert_eq!(a.resolve("/ns", "n", "image").unwrap(), "/ns/cam/image");
        assert_eq!(a.resolve("/ns", "n", "x").unwrap(), "/ns/x", "rule for another node");
        assert_eq!(a.resolve("/ns", "other", "x").unwrap(), "/ns/y");
        assert_eq!(a.resolve("/", "n", "/gap/tool_catalog").unwrap(), "/gap/tool_catalog");
    }

    const FILE: &str = "
/**:
  ros__parameters:
    use_sim_time: true
    rate: 10
sim_node:
  ros__parameters:
    rate: 30
    camera:
      width: 640
      names: [wrist, front]
/robot1/sim_node:
  ros__parameters:
    rate: 60
other:
  ros__parameters:
    rate: 1
/robot1:
  arm:
    ros__parameters:
      speed: 0.5
";

    #[test]
    fn params_file_layout_and_wildcards() {
        let p = params_from_yaml(FILE, "/", "sim_node").unwrap();
        let get =
            |p: &[(String, ParameterValue)], n: &str| p.iter().rev().find(|(k, _)| k == n).map(|(_, v)| v.clone());
        assert_eq!(get(&p, "use_sim_time"), Some(ParameterValue::Boolean(true)));
        assert_eq!(get(&p, "rate"), Some(ParameterValue::Integer(30)));
        assert_eq!(get(&p, "camera.width"), Some(ParameterValue::Integer(640)));
        assert_eq!(get(&p, "camera.names"), Some(ParameterValue::StringArray(vec!["wrist".into(), "front".into()])));
        let p = params_from_yaml(FILE, "/robot1", "sim_node").unwrap();
        assert_eq!(get(&p, "rate"), Some(ParameterValue::Integer(60)));
        let p = params_from_yaml(FILE, "/robot1", "arm").unwrap();
        assert_eq!(get(&p, "speed"), Some(ParameterValue::Double(0.5)));
        assert_eq!(get(&p, "rate"), Some(ParameterValue::Integer(10)));
        assert!(params_from_yaml("[1]", "/", "n").is_err());
        assert!(params_from_yaml("n:\n  ros__parameters: 3\n", "/", "n").is_err());
        assert!(params_from_yaml(": :", "/", "n").is_err());
    }

    #[test]
    fn params_apply_in_command_line_order() {
        let a = parse(&argv("--ros-args -p rate:=5 --params-file f.yaml -p use_sim_time:=false")).unwrap();
        let p = a.parameters_for("/", "sim_node", |_| Ok(FILE.to_string())).unwrap();
        let get = |n: &str| p.iter().find(|(k, _)| k == n).map(|(_, v)| v.clone());
        assert_eq!(get("rate"), Some(ParameterValue::Integer(30)), "the file came after -p rate:=5");
        assert_eq!(get("use_sim_time"), Some(ParameterValue::Boolean(false)));
        let err = a.parameters_for("/", "n", |_| Err(std::io::Error::other("nope"))).unwrap_err();
        assert!(err.to_string().contains("parameters file f.yaml: nope"), "{err}");
    }
}
