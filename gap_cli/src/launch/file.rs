//! A YAML launch file read into typed actions ([`LaunchFile`]), strictly: an unknown action or
//! key, a wrong type or a bad substitution is an error naming the file and the key
//! (`launch[2].node.param[0].value`). Nothing is evaluated here; see `plan.rs`.
//!
//! String attributes must be YAML strings, as `ros2 launch` requires (`default: "50.0"`, not
//! `default: 50.0`); parameter values may be any YAML scalar or a list of scalars.

use std::path::{Path, PathBuf};

use serde_yaml_ng::{Mapping, Value};

use super::LaunchError;
use super::substitute::Template;

/// A parsed launch file.
#[derive(Debug)]
pub struct LaunchFile {
    /// The file, absolute.
    pub path: PathBuf,
    pub actions: Vec<Entry>,
}

/// One action with where it is and its condition.
#[derive(Debug)]
pub struct Entry {
    /// The key path, e.g. `launch[2].node`.
    pub key: String,
    pub condition: Option<Condition>,
    pub action: Action,
}

/// `if:` / `unless:`.
#[derive(Debug)]
pub enum Condition {
    If(Template),
    Unless(Template),
}

#[derive(Debug)]
pub enum Action {
    Arg {
        name: String,
        default: Option<Template>,
        choices: Vec<String>,
    },
    Let {
        name: Template,
        value: Template,
    },
    Node(Box<NodeAction>),
    Executable(Box<ExecutableAction>),
    Include {
        file: Template,
        args: Vec<(Template, Template)>,
    },
    Group(GroupAction),
    SetEnv {
        name: Template,
        value: Template,
    },
    UnsetEnv {
        name: Template,
    },
    AppendEnv {
        name: Template,
        value: Template,
        prepend: Option<Template>,
        separator: Option<Template>,
    },
    PushRosNamespace {
        namespace: Template,
    },
    /// `set_parameter` (and `set_use_sim_time`): a parameter for every later node in scope.
    SetParameter(Param),
    /// `set_parameters_from_file`.
    SetParametersFile {
        file: Template,
    },
    SetRemap {
        from: Template,
        to: Template,
    },
    Log {
        message: Template,
    },
}

#[derive(Debug)]
pub struct GroupAction {
    pub scoped: bool,
    pub forwarding: bool,
    pub keep: Vec<(Template, Template)>,
    pub actions: Vec<Entry>,
}

/// What `node` and `executable` share: how the process runs.
#[derive(Debug, Default)]
pub struct ProcessAttrs {
    /// The process label (`name` of `executable`, `exec_name` of `node`).
    pub label: Option<Template>,
    /// The key the label came from.
    pub label_key: &'static str,
    pub cwd: Option<Template>,
    pub env: Vec<(Template, Template)>,
    pub launch_prefix: Option<Template>,
    pub respawn: Option<Template>,
    pub respawn_delay_secs: Option<f64>,
    pub respawn_max_retries: Option<i64>,
    pub sigterm_timeout_secs: Option<f64>,
    pub sigkill_timeout_secs: Option<f64>,
    /// `on_exit: shutdown`: the launch ends when this process does.
    pub shutdown_on_exit: bool,
}

#[derive(Debug)]
pub struct NodeAction {
    pub pkg: Option<Template>,
    pub exec: Template,
    pub name: Option<Template>,
    pub namespace: Option<Template>,
    pub args: Option<Template>,
    pub ros_args: Option<Template>,
    pub params: Vec<ParamSource>,
    pub remaps: Vec<(Template, Template)>,
    pub process: ProcessAttrs,
}

#[derive(Debug)]
pub struct ExecutableAction {
    pub cmd: Template,
    pub shell: bool,
    pub process: ProcessAttrs,
}

/// One `param` entry of a node.
#[derive(Debug)]
pub enum ParamSource {
    /// `{from: file.yaml}`
    File(Template),
    /// `{name: n, value: v}` or `{name: n, param: [...]}`
    Value(Param),
}

#[derive(Debug)]
pub struct Param {
    pub name: Template,
    pub value: ParamValue,
}

/// A parameter value as written.
#[derive(Debug)]
pub enum ParamValue {
    Bool(bool),
    Int(i64),
    Float(f64),
    Text(Template),
    List(Vec<ParamValue>),
    /// Nested `param` entries: `name.sub`.
    Nested(Vec<Param>),
}

const ACTIONS: &str = "arg, let, node, executable, include, group, set_env, unset_env, append_env, \
                       push-ros-namespace, set_parameter, set_parameters_from_file, set_use_sim_time, set_remap, log";

const PROCESS_KEYS: [&str; 11] = [
    "cwd",
    "env",
    "output",
    "emulate_tty",
    "launch-prefix",
    "respawn",
    "respawn_delay",
    "respawn_max_retries",
    "sigterm_timeout",
    "sigkill_timeout",
    "on_exit",
];

/// Reads and parses the launch file at `path` (made absolute against `cwd`).
pub fn load(path: &Path, cwd: &Path) -> Result<LaunchFile, LaunchError> {
    let path = if path.is_absolute() { path.to_path_buf() } else { cwd.join(path) };
    let file = normalize(&path);
    let fail = |message: String| LaunchError::new(&file, None, message);
    let ext_ok = file.extension().is_some_and(|e| e == "yaml" || e == "yml");
    if !ext_ok {
        return Err(fail("only YAML launch files (.yaml, .yml) are supported by gap launch".into()));
    }
    let text = std::fs::read_to_string(&file).map_err(|e| fail(format!("cannot read: {e}")))?;
    parse(&file, &text)
}

/// Parses launch file text; `file` is used for messages and `$(dirname)`.
pub fn parse(file: &Path, text: &str) -> Result<LaunchFile, LaunchError> {
    let doc: Value =
        serde_yaml_ng::from_str(text).map_err(|e| LaunchError::new(file, None, format!("not valid YAML: {e}")))?;
    let reader = Reader { file };
    let Value::Mapping(root) = &doc else {
        return Err(reader.error("", "expected a mapping with one key, 'launch'"));
    };
    if root.len() != 1 || root.get("launch").is_none() {
        let keys: Vec<String> = root.keys().map(key_text).collect();
        return Err(
            reader.error("", &format!("expected exactly one top-level key 'launch', found: {}", keys.join(", ")))
        );
    }
    let actions = match root.get("launch") {
        Some(v) => reader.actions(v, "launch")?,
        None => Vec::new(),
    };
    Ok(LaunchFile { path: file.to_path_buf(), actions })
}

/// `a/./b/../c` → `a/c`, without touching the file system.
pub fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for part in path.components() {
        match part {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir if out.file_name().is_some() => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

fn key_text(k: &Value) -> String {
    match k {
        Value::String(s) => s.clone(),
        other => serde_yaml_ng::to_string(other).unwrap_or_default().trim().to_string(),
    }
}

struct Reader<'a> {
    file: &'a Path,
}

/// The attributes of one entity, with the keys it may have.
struct Attrs<'r> {
    reader: &'r Reader<'r>,
    map: &'r Mapping,
    key: String,
}

impl Reader<'_> {
    fn error(&self, key: &str, message: &str) -> LaunchError {
        LaunchError::new(self.file, (!key.is_empty()).then(|| key.to_string()), message.to_string())
    }

    fn actions(&self, value: &Value, key: &str) -> Result<Vec<Entry>, LaunchError> {
        let Value::Sequence(items) = value else {
            return Err(self.error(key, "expected a list of actions (- arg: ..., - node: ...)"));
        };
        items.iter().enumerate().map(|(i, item)| self.entry(item, &format!("{key}[{i}]"))).collect()
    }

    fn entry(&self, item: &Value, key: &str) -> Result<Entry, LaunchError> {
        let single = match item {
            Value::Mapping(m) if m.len() == 1 => m.iter().next(),
            _ => None,
        };
        let Some((kind, body)) = single else {
            return Err(
                self.error(key, "expected an action: a mapping with one key, the action's type (arg, node, ...)")
            );
        };
        let kind = key_text(kind);
        let key = format!("{key}.{kind}");
        if kind == "group" {
            return self.group(body, key);
        }
        let Value::Mapping(map) = body else {
            return Err(self.error(&key, &format!("expected the attributes of '{kind}' as a mapping")));
        };
        let attrs = Attrs { reader: self, map, key: key.clone() };
        let condition = attrs.condition()?;
        let action = attrs.action(&kind)?;
        Ok(Entry { key, condition, action })
    }

    /// `group:` is a list of actions, or a mapping with `children` (and `scoped`, ...).
    fn group(&self, body: &Value, key: String) -> Result<Entry, LaunchError> {
        if let Value::Sequence(_) = body {
            let actions = self.actions(body, &key)?;
            let group = GroupAction { scoped: true, forwarding: true, keep: Vec::new(), actions };
            return Ok(Entry { key, condition: None, action: Action::Group(group) });
        }
        let Value::Mapping(map) = body else {
            return Err(self.error(&key, "expected a list of actions or a mapping with 'children'"));
        };
        let attrs = Attrs { reader: self, map, key: key.clone() };
        attrs.allow(&["scoped", "forwarding", "keep", "children", "if", "unless"])?;
        let condition = attrs.condition()?;
        let children =
            map.get("children").ok_or_else(|| self.error(&key, "a group needs 'children': a list of actions"))?;
        let actions = self.actions(children, &format!("{key}.children"))?;
        let group = GroupAction {
            scoped: attrs.bool("scoped")?.unwrap_or(true),
            forwarding: attrs.bool("forwarding")?.unwrap_or(true),
            keep: attrs.pairs("keep", "name", "value")?,
            actions,
        };
        Ok(Entry { key, condition, action: Action::Group(group) })
    }
}

impl Attrs<'_> {
    fn error(&self, sub: Option<&str>, message: &str) -> LaunchError {
        let key = match sub {
            Some(s) => format!("{}.{s}", self.key),
            None => self.key.clone(),
        };
        self.reader.error(&key, message)
    }

    /// Fails on a key not in `allowed` (`if` and `unless` are always allowed).
    fn allow(&self, allowed: &[&str]) -> Result<(), LaunchError> {
        for k in self.map.keys() {
            let k = key_text(k);
            if !(allowed.contains(&k.as_str()) || k == "if" || k == "unless") {
                let mut known: Vec<&str> = allowed.iter().copied().filter(|a| *a != "if").collect();
                known.extend(["if", "unless"]);
                return Err(self.error(Some(&k), &format!("unknown key (known: {})", known.join(", "))));
            }
        }
        Ok(())
    }

    fn condition(&self) -> Result<Option<Condition>, LaunchError> {
        match (self.template("if")?, self.template("unless")?) {
            (Some(_), Some(_)) => Err(self.error(None, "'if' and 'unless' cannot be used together")),
            (Some(t), None) => Ok(Some(Condition::If(t))),
            (None, Some(t)) => Ok(Some(Condition::Unless(t))),
            (None, None) => Ok(None),
        }
    }

    fn string(&self, key: &str) -> Result<Option<String>, LaunchError> {
        match self.map.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(other) => {
                let shown = serde_yaml_ng::to_string(other).unwrap_or_default();
                let shown = shown.trim();
                Err(self
                    .error(Some(key), &format!("expected a string; quote it (\"{shown}\"), as ros2 launch requires")))
            }
        }
    }

    fn template(&self, key: &str) -> Result<Option<Template>, LaunchError> {
        match self.string(key)? {
            None => Ok(None),
            Some(s) => Template::parse(&s).map(Some).map_err(|e| self.error(Some(key), &e)),
        }
    }

    fn required(&self, key: &str) -> Result<Template, LaunchError> {
        self.template(key)?.ok_or_else(|| self.error(None, &format!("'{key}' is required")))
    }

    fn bool(&self, key: &str) -> Result<Option<bool>, LaunchError> {
        match self.map.get(key) {
            None => Ok(None),
            Some(Value::Bool(b)) => Ok(Some(*b)),
            Some(Value::String(s)) => super::substitute::truth(s)
                .map(Some)
                .ok_or_else(|| self.error(Some(key), &format!("'{s}' is not a boolean (true or false)"))),
            Some(_) => Err(self.error(Some(key), "expected true or false")),
        }
    }

    fn number(&self, key: &str) -> Result<Option<f64>, LaunchError> {
        let bad = || self.error(Some(key), "expected a number");
        match self.map.get(key) {
            None => Ok(None),
            Some(Value::Number(n)) => n.as_f64().map(Some).ok_or_else(bad),
            Some(Value::String(s)) => s.trim().parse().map(Some).map_err(|_| bad()),
            Some(_) => Err(bad()),
        }
    }

    fn seconds(&self, key: &str) -> Result<Option<f64>, LaunchError> {
        match self.number(key)? {
            Some(s) if s < 0.0 || !s.is_finite() => {
                Err(self.error(Some(key), "expected a non-negative number of seconds"))
            }
            other => Ok(other),
        }
    }

    /// A list of mappings, each with its key path.
    fn list(&self, key: &str) -> Result<Vec<Attrs<'_>>, LaunchError> {
        let Some(value) = self.map.get(key) else {
            return Ok(Vec::new());
        };
        let Value::Sequence(items) = value else {
            return Err(self.error(Some(key), "expected a list of mappings"));
        };
        items
            .iter()
            .enumerate()
            .map(|(i, item)| match item {
                Value::Mapping(map) => Ok(Attrs { reader: self.reader, map, key: format!("{}.{key}[{i}]", self.key) }),
                _ => Err(self.error(Some(&format!("{key}[{i}]")), "expected a mapping")),
            })
            .collect()
    }

    /// A list of `{a: .., b: ..}` pairs (`{name, value}`, `{from, to}`).
    fn pairs(&self, key: &str, a: &str, b: &str) -> Result<Vec<(Template, Template)>, LaunchError> {
        let mut out = Vec::new();
        for item in self.list(key)? {
            item.allow(&[a, b])?;
            out.push((item.required(a)?, item.required(b)?));
        }
        Ok(out)
    }

    fn action(&self, kind: &str) -> Result<Action, LaunchError> {
        Ok(match kind {
            "arg" => {
                self.allow(&["name", "default", "description", "choice"])?;
                let name = self.string("name")?.ok_or_else(|| self.error(None, "'name' is required"))?;
                let _description = self.string("description")?;
                let mut choices = Vec::new();
                for c in self.list("choice")? {
                    c.allow(&["value"])?;
                    choices.push(c.string("value")?.ok_or_else(|| c.error(None, "'value' is required"))?);
                }
                Action::Arg { name, default: self.template("default")?, choices }
            }
            "let" => {
                self.allow(&["name", "value"])?;
                Action::Let { name: self.required("name")?, value: self.required("value")? }
            }
            "node" => Action::Node(Box::new(self.node()?)),
            "executable" => Action::Executable(Box::new(self.executable()?)),
            "include" => {
                self.allow(&["file", "arg"])?;
                Action::Include { file: self.required("file")?, args: self.pairs("arg", "name", "value")? }
            }
            "set_env" => {
                self.allow(&["name", "value"])?;
                Action::SetEnv { name: self.required("name")?, value: self.required("value")? }
            }
            "unset_env" => {
                self.allow(&["name"])?;
                Action::UnsetEnv { name: self.required("name")? }
            }
            "append_env" => {
                self.allow(&["name", "value", "prepend", "separator"])?;
                let prepend = match self.map.get("prepend") {
                    Some(Value::Bool(b)) => Some(Template::literal(if *b { "true" } else { "false" })),
                    _ => self.template("prepend")?,
                };
                Action::AppendEnv {
                    name: self.required("name")?,
                    value: self.required("value")?,
                    prepend,
                    separator: self.template("separator")?,
                }
            }
            "push-ros-namespace" | "push_ros_namespace" => {
                self.allow(&["namespace"])?;
                Action::PushRosNamespace { namespace: self.required("namespace")? }
            }
            "set_parameter" => {
                self.allow(&["name", "value"])?;
                Action::SetParameter(Param { name: self.required("name")?, value: self.param_value("value")? })
            }
            "set_use_sim_time" => {
                self.allow(&["value"])?;
                Action::SetParameter(Param {
                    name: Template::literal("use_sim_time"),
                    value: self.param_value("value")?,
                })
            }
            "set_parameters_from_file" => {
                self.allow(&["filename"])?;
                Action::SetParametersFile { file: self.required("filename")? }
            }
            "set_remap" => {
                self.allow(&["from", "to"])?;
                Action::SetRemap { from: self.required("from")?, to: self.required("to")? }
            }
            "log" => {
                self.allow(&["message"])?;
                Action::Log { message: self.required("message")? }
            }
            "timer"
            | "shutdown"
            | "reset"
            | "reset_env"
            | "node_container"
            | "load_composable_node"
            | "set_ros_log_dir"
            | "ros_timer" => {
                return Err(
                    self.error(None, &format!("action '{kind}' is not supported by gap launch (supported: {ACTIONS})"))
                );
            }
            other => return Err(self.error(None, &format!("unknown action '{other}' (supported: {ACTIONS})"))),
        })
    }

    fn process(&self, label_key: &'static str) -> Result<ProcessAttrs, LaunchError> {
        let shutdown_on_exit = match self.string("on_exit")?.as_deref() {
            None => false,
            Some("shutdown") => true,
            Some(other) => {
                return Err(self.error(Some("on_exit"), &format!("'{other}': only 'shutdown' is supported")));
            }
        };
        let _output = self.string("output")?;
        let _tty = self.bool("emulate_tty")?;
        let retries = self.number("respawn_max_retries")?;
        Ok(ProcessAttrs {
            label: self.template(label_key)?,
            label_key,
            cwd: self.template("cwd")?,
            env: self.pairs("env", "name", "value")?,
            launch_prefix: self.template("launch-prefix")?,
            respawn: match self.map.get("respawn") {
                Some(Value::Bool(b)) => Some(Template::literal(if *b { "true" } else { "false" })),
                _ => self.template("respawn")?,
            },
            respawn_delay_secs: self.seconds("respawn_delay")?,
            respawn_max_retries: retries.map(|r| r as i64),
            sigterm_timeout_secs: self.seconds("sigterm_timeout")?,
            sigkill_timeout_secs: self.seconds("sigkill_timeout")?,
            shutdown_on_exit,
        })
    }

    fn node(&self) -> Result<NodeAction, LaunchError> {
        let mut keys = vec!["pkg", "exec", "name", "namespace", "exec_name", "args", "ros_args", "param", "remap"];
        keys.extend(PROCESS_KEYS);
        self.allow(&keys)?;
        let mut params = Vec::new();
        for p in self.list("param")? {
            params.push(p.param_source()?);
        }
        Ok(NodeAction {
            pkg: self.template("pkg")?,
            exec: self.required("exec")?,
            name: self.template("name")?,
            namespace: self.template("namespace")?,
            args: self.template("args")?,
            ros_args: self.template("ros_args")?,
            params,
            remaps: self.pairs("remap", "from", "to")?,
            process: self.process("exec_name")?,
        })
    }

    fn executable(&self) -> Result<ExecutableAction, LaunchError> {
        if self.map.contains_key("args") {
            return Err(self.error(
                Some("args"),
                "'executable' has no 'args' in ros2 launch: put the arguments in 'cmd' (or use a 'node' with 'args')",
            ));
        }
        let mut keys = vec!["cmd", "name", "shell"];
        keys.extend(PROCESS_KEYS);
        self.allow(&keys)?;
        Ok(ExecutableAction {
            cmd: self.required("cmd")?,
            shell: self.bool("shell")?.unwrap_or(false),
            process: self.process("name")?,
        })
    }

    fn param_source(&self) -> Result<ParamSource, LaunchError> {
        self.allow(&["name", "value", "param", "from"])?;
        if let Some(file) = self.template("from")? {
            if self.map.contains_key("name") {
                return Err(self.error(None, "'from' and 'name' cannot be used together"));
            }
            return Ok(ParamSource::File(file));
        }
        Ok(ParamSource::Value(self.param()?))
    }

    /// `{name, value}` or `{name, param: [...]}`.
    fn param(&self) -> Result<Param, LaunchError> {
        self.allow(&["name", "value", "param"])?;
        let name = self.template("name")?.ok_or_else(|| self.error(None, "a param needs 'name' (or 'from')"))?;
        let value = match (self.map.contains_key("value"), self.map.contains_key("param")) {
            (true, true) => return Err(self.error(None, "'value' and nested 'param' cannot be used together")),
            (true, false) => self.param_value("value")?,
            (false, true) => {
                let mut nested = Vec::new();
                for p in self.list("param")? {
                    nested.push(p.param()?);
                }
                ParamValue::Nested(nested)
            }
            (false, false) => return Err(self.error(None, "a param needs 'value' or nested 'param'")),
        };
        Ok(Param { name, value })
    }

    fn param_value(&self, key: &str) -> Result<ParamValue, LaunchError> {
        let value = self.map.get(key).ok_or_else(|| self.error(None, &format!("'{key}' is required")))?;
        match value {
            Value::Sequence(items) => {
                let mut out = Vec::new();
                for (i, item) in items.iter().enumerate() {
                    out.push(self.scalar(item, &format!("{key}[{i}]"))?);
                }
                Ok(ParamValue::List(out))
            }
            other => self.scalar(other, key),
        }
    }

    fn scalar(&self, value: &Value, key: &str) -> Result<ParamValue, LaunchError> {
        Ok(match value {
            Value::Bool(b) => ParamValue::Bool(*b),
            Value::Number(n) => match n.as_i64() {
                Some(i) => ParamValue::Int(i),
                None => ParamValue::Float(n.as_f64().ok_or_else(|| self.error(Some(key), "number out of range"))?),
            },
            Value::String(s) => ParamValue::Text(Template::parse(s).map_err(|e| self.error(Some(key), &e))?),
            Value::Tagged(t) => self.scalar(&t.value, key)?,
            Value::Null => return Err(self.error(Some(key), "a parameter value cannot be empty")),
            Value::Sequence(_) => return Err(self.error(Some(key), "nested lists are not parameter values")),
            Value::Mapping(_) => {
                return Err(self.error(Some(key), "a mapping is not a parameter value: use a nested 'param' list"));
            }
        })
    }
}
