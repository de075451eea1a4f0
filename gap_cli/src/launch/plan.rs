//! A launch file evaluated, action by action in file order as `ros2 launch` does, into the
//! processes to start ([`Plan`]).
//!
//! Scoping follows `launch`: launch configurations (`arg`, `let`), the environment
//! (`set_env`, ...), the pushed ROS namespace and the global parameters and remaps live in a
//! [`Scope`]; a `group` (scoped by default) works on a copy, an `include` does **not** (what
//! the included file sets stays set, as in `ros2 launch`; wrap it in a `group` to contain
//! it). Command-line `name:=value` arguments are set before the first action, so they win
//! over `arg` defaults but not over an `include`'s `arg` list or a later `let`.
//!
//! A node's command line is built as `launch_ros` builds it:
//! `<program> <args> [--ros-args <ros_args>] --ros-args [-r __node:=NAME] [-r __ns:=NS]
//! <global params> <params> <global remaps> <remaps>`, except that `{name, value}`
//! parameters are passed as `-p name:=value` where `launch_ros` writes them to a temporary
//! parameters file (the node sees the same values).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use super::LaunchError;
use super::file::{self, Action, Condition, Entry, ExecutableAction, GroupAction, LaunchFile, NodeAction};
use super::file::{Param, ParamSource, ParamValue, ProcessAttrs};
use super::package::{Packages, find_on_path};
use super::substitute::{Resolve, Template, truth};

/// What a launch does, in order.
#[derive(Debug)]
pub struct Plan {
    pub steps: Vec<Step>,
}

#[derive(Debug)]
pub enum Step {
    /// A `log` action's message.
    Log(String),
    Process(ProcessSpec),
}

/// One process to run.
#[derive(Debug, Clone)]
pub struct ProcessSpec {
    /// The label of its output, `<name>-<n>` as in `ros2 launch` (`sim_node-1`).
    pub name: String,
    /// The command line; the program is a resolved path.
    pub cmd: Vec<String>,
    pub cwd: Option<PathBuf>,
    /// Its whole environment.
    pub env: BTreeMap<String, String>,
    pub respawn: bool,
    pub respawn_delay_secs: f64,
    /// `None`: respawn without limit.
    pub respawn_max_retries: Option<u64>,
    pub sigterm_timeout_secs: Option<f64>,
    pub sigkill_timeout_secs: Option<f64>,
    /// The launch ends when this process exits (`on_exit: shutdown`).
    pub shutdown_on_exit: bool,
    /// `file: key` of the action that made it.
    pub origin: String,
}

/// A `-p name:=value` or `--params-file path` argument.
#[derive(Clone, Debug)]
enum ParamArg {
    Value(String, String),
    File(PathBuf),
}

impl ParamArg {
    fn push_to(&self, cmd: &mut Vec<String>) {
        match self {
            ParamArg::Value(name, value) => cmd.extend(["-p".to_string(), format!("{name}:={value}")]),
            ParamArg::File(path) => cmd.extend(["--params-file".to_string(), path.display().to_string()]),
        }
    }
}

/// What the actions so far have set up.
#[derive(Clone, Debug, Default)]
struct Scope {
    configs: BTreeMap<String, String>,
    env: BTreeMap<String, String>,
    ros_namespace: Option<String>,
    global_params: Vec<ParamArg>,
    global_remaps: Vec<(String, String)>,
}

/// The scope seen from one launch file, for substitutions.
struct Here<'a> {
    scope: &'a mut Scope,
    file: &'a Path,
    packages: &'a Packages,
}

impl Resolve for Here<'_> {
    fn var(&self, name: &str) -> Option<String> {
        self.scope.configs.get(name).cloned()
    }
    fn env(&self, name: &str) -> Option<String> {
        self.scope.env.get(name).cloned()
    }
    fn this_file(&self) -> &Path {
        self.file
    }
    fn package_share(&self, pkg: &str) -> Result<PathBuf, String> {
        self.packages.share(pkg)
    }
    fn package_prefix(&self, pkg: &str) -> Result<PathBuf, String> {
        self.packages.prefix(pkg)
    }
    fn executable_in_package(&self, exec: &str, pkg: &str) -> Result<PathBuf, String> {
        self.packages.executable(pkg, exec, self.scope.env.get("PATH").map(String::as_str))
    }
    fn find_executable(&self, name: &str) -> Result<PathBuf, String> {
        find_on_path(name, self.scope.env.get("PATH").map(String::as_str))
    }
    fn anon(&mut self, name: &str) -> String {
        let key = format!("anon{name}");
        let fresh = || {
            let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.subsec_nanos());
            format!("{name}_{}_{}", std::process::id(), nanos.unwrap_or_default())
        };
        self.scope.configs.entry(key).or_insert_with(fresh).clone()
    }
}

/// Evaluates launch files into a [`Plan`].
pub struct Planner<'a> {
    packages: &'a Packages,
    cwd: PathBuf,
    /// The environment of `gap launch` itself: every process starts from it.
    base_env: BTreeMap<String, String>,
    steps: Vec<Step>,
    process_count: usize,
    declared: BTreeSet<String>,
    /// The include chain, to reject cycles.
    open_files: Vec<PathBuf>,
}

impl<'a> Planner<'a> {
    pub fn new(packages: &'a Packages, cwd: &Path, base_env: BTreeMap<String, String>) -> Planner<'a> {
        Planner {
            packages,
            cwd: cwd.to_path_buf(),
            base_env,
            steps: Vec::new(),
            process_count: 0,
            declared: BTreeSet::new(),
            open_files: Vec::new(),
        }
    }

    /// Evaluates `root` with the command-line arguments `args` (`name`, `value`); an argument
    /// that no `arg` of the file or its includes declares is an error.
    pub fn plan(mut self, root: &LaunchFile, args: &[(String, String)]) -> Result<Plan, LaunchError> {
        let mut scope = Scope { env: self.base_env.clone(), ..Scope::default() };
        for (name, value) in args {
            scope.configs.insert(name.clone(), value.clone());
        }
        self.file(root, &mut scope)?;
        for (name, value) in args {
            if !self.declared.contains(name) {
                let declared: Vec<&str> = self.declared.iter().map(String::as_str).collect();
                let declared = if declared.is_empty() { "none".to_string() } else { declared.join(", ") };
                return Err(LaunchError::new(
                    &root.path,
                    None,
                    format!(
                        "argument '{name}' ({name}:={value} on the command line) is not declared by this file or the files it includes (declared: {declared})"
                    ),
                ));
            }
        }
        Ok(Plan { steps: self.steps })
    }

    fn file(&mut self, file: &LaunchFile, scope: &mut Scope) -> Result<(), LaunchError> {
        self.open_files.push(file.path.clone());
        let result = self.actions(file, &file.actions, scope);
        self.open_files.pop();
        result
    }

    fn actions(&mut self, file: &LaunchFile, entries: &[Entry], scope: &mut Scope) -> Result<(), LaunchError> {
        for entry in entries {
            if self.active(file, entry, scope)? {
                self.action(file, entry, scope)?;
            }
        }
        Ok(())
    }

    /// Evaluates the template at `key` of `file`.
    fn eval(&self, file: &LaunchFile, key: &str, t: &Template, scope: &mut Scope) -> Result<String, LaunchError> {
        let mut here = Here { scope, file: &file.path, packages: self.packages };
        t.eval(&mut here).map_err(|e| LaunchError::new(&file.path, Some(key.to_string()), e))
    }

    /// Evaluates the template at `key` of `file` into command-line words.
    fn words(&self, file: &LaunchFile, key: &str, t: &Template, scope: &mut Scope) -> Result<Vec<String>, LaunchError> {
        let mut here = Here { scope, file: &file.path, packages: self.packages };
        t.words(&mut here).map_err(|e| LaunchError::new(&file.path, Some(key.to_string()), e))
    }

    fn active(&self, file: &LaunchFile, entry: &Entry, scope: &mut Scope) -> Result<bool, LaunchError> {
        let (t, attr, wanted) = match &entry.condition {
            None => return Ok(true),
            Some(Condition::If(t)) => (t, "if", true),
            Some(Condition::Unless(t)) => (t, "unless", false),
        };
        let key = format!("{}.{attr}", entry.key);
        let value = self.eval(file, &key, t, scope)?;
        match truth(&value) {
            Some(b) => Ok(b == wanted),
            None => Err(LaunchError::new(
                &file.path,
                Some(key),
                format!("'{value}' (from '{}') is not a condition: expected true, false, 1 or 0", t.source()),
            )),
        }
    }

    fn action(&mut self, file: &LaunchFile, entry: &Entry, scope: &mut Scope) -> Result<(), LaunchError> {
        let key = |attr: &str| format!("{}.{attr}", entry.key);
        match &entry.action {
            Action::Arg { name, default, choices } => {
                self.arg(file, &entry.key, name, default.as_ref(), choices, scope)?
            }
            Action::Let { name, value } => {
                let name = self.eval(file, &key("name"), name, scope)?;
                let value = self.eval(file, &key("value"), value, scope)?;
                scope.configs.insert(name, value);
            }
            Action::Node(node) => self.node(file, &entry.key, node, scope)?,
            Action::Executable(exe) => self.executable(file, &entry.key, exe, scope)?,
            Action::Include { file: path, args } => self.include(file, &entry.key, path, args, scope)?,
            Action::Group(group) => self.group(file, &entry.key, group, scope)?,
            Action::SetEnv { name, value } => {
                let name = self.eval(file, &key("name"), name, scope)?;
                let value = self.eval(file, &key("value"), value, scope)?;
                scope.env.insert(name, value);
            }
            Action::UnsetEnv { name } => {
                let name = self.eval(file, &key("name"), name, scope)?;
                scope.env.remove(&name);
            }
            Action::AppendEnv { name, value, prepend, separator } => {
                self.append_env(file, &entry.key, [name, value], prepend.as_ref(), separator.as_ref(), scope)?
            }
            Action::PushRosNamespace { namespace } => {
                let pushed = self.eval(file, &key("namespace"), namespace, scope)?;
                let ns = absolute_namespace(prefix_namespace(scope.ros_namespace.as_deref(), Some(&pushed)));
                if let Some(ns) = &ns {
                    check_namespace(ns).map_err(|e| LaunchError::new(&file.path, Some(key("namespace")), e))?;
                }
                scope.ros_namespace = ns;
            }
            Action::SetParameter(param) => {
                for (name, value) in self.param(file, &entry.key, param, scope)? {
                    scope.global_params.push(ParamArg::Value(name, value));
                }
            }
            Action::SetParametersFile { file: path } => {
                let path = self.params_file(file, &key("filename"), path, scope)?;
                scope.global_params.push(ParamArg::File(path));
            }
            Action::SetRemap { from, to } => {
                let from = self.eval(file, &key("from"), from, scope)?;
                let to = self.eval(file, &key("to"), to, scope)?;
                scope.global_remaps.push((from, to));
            }
            Action::Log { message } => {
                let message = self.eval(file, &key("message"), message, scope)?;
                self.steps.push(Step::Log(message));
            }
        }
        Ok(())
    }

    /// `append_env`: `value` after (or before) the variable's value, `:`-separated by default.
    fn append_env(
        &self,
        file: &LaunchFile,
        key: &str,
        [name, value]: [&Template; 2],
        prepend: Option<&Template>,
        separator: Option<&Template>,
        scope: &mut Scope,
    ) -> Result<(), LaunchError> {
        let at = |attr: &str| format!("{key}.{attr}");
        let name = self.eval(file, &at("name"), name, scope)?;
        let value = self.eval(file, &at("value"), value, scope)?;
        let separator = match separator {
            Some(s) => self.eval(file, &at("separator"), s, scope)?,
            None => ":".to_string(),
        };
        let prepend = match prepend {
            Some(p) => self.flag(file, &at("prepend"), p, scope)?,
            None => false,
        };
        let joined = match scope.env.get(&name) {
            Some(old) if !old.is_empty() && prepend => format!("{value}{separator}{old}"),
            Some(old) if !old.is_empty() => format!("{old}{separator}{value}"),
            _ => value,
        };
        scope.env.insert(name, joined);
        Ok(())
    }

    fn flag(&self, file: &LaunchFile, key: &str, t: &Template, scope: &mut Scope) -> Result<bool, LaunchError> {
        let value = self.eval(file, key, t, scope)?;
        truth(&value).ok_or_else(|| {
            LaunchError::new(&file.path, Some(key.to_string()), format!("'{value}' is not a boolean (true or false)"))
        })
    }

    fn arg(
        &mut self,
        file: &LaunchFile,
        key: &str,
        name: &str,
        default: Option<&Template>,
        choices: &[String],
        scope: &mut Scope,
    ) -> Result<(), LaunchError> {
        self.declared.insert(name.to_string());
        if !scope.configs.contains_key(name) {
            let Some(default) = default else {
                return Err(LaunchError::new(
                    &file.path,
                    Some(key.to_string()),
                    format!(
                        "required argument '{name}' (it has no default) is not given: pass {name}:=VALUE on the command line or in the including file's 'arg' list"
                    ),
                ));
            };
            let value = self.eval(file, &format!("{key}.default"), default, scope)?;
            scope.configs.insert(name.to_string(), value);
        }
        let value = scope.configs.get(name).cloned().unwrap_or_default();
        if !choices.is_empty() && !choices.contains(&value) {
            return Err(LaunchError::new(
                &file.path,
                Some(key.to_string()),
                format!("argument '{name}' is '{value}', not one of its choices: {}", choices.join(", ")),
            ));
        }
        Ok(())
    }

    fn include(
        &mut self,
        file: &LaunchFile,
        key: &str,
        path: &Template,
        args: &[(Template, Template)],
        scope: &mut Scope,
    ) -> Result<(), LaunchError> {
        let target = self.eval(file, &format!("{key}.file"), path, scope)?;
        let target = file::normalize(&self.cwd.join(target));
        if self.open_files.contains(&target) {
            return Err(LaunchError::new(
                &file.path,
                Some(format!("{key}.file")),
                format!("{} includes itself (through {} file(s))", target.display(), self.open_files.len()),
            ));
        }
        // Like launch: every argument is evaluated, then set, in the including scope.
        let mut values = Vec::new();
        for (i, (name, value)) in args.iter().enumerate() {
            let name = self.eval(file, &format!("{key}.arg[{i}].name"), name, scope)?;
            values.push((name, self.eval(file, &format!("{key}.arg[{i}].value"), value, scope)?));
        }
        scope.configs.extend(values);
        let included = file::load(&target, &self.cwd)?;
        self.file(&included, scope)
    }

    fn group(
        &mut self,
        file: &LaunchFile,
        key: &str,
        group: &GroupAction,
        scope: &mut Scope,
    ) -> Result<(), LaunchError> {
        let mut kept = Vec::new();
        for (i, (name, value)) in group.keep.iter().enumerate() {
            let name = self.eval(file, &format!("{key}.keep[{i}].name"), name, scope)?;
            kept.push((name, self.eval(file, &format!("{key}.keep[{i}].value"), value, scope)?));
        }
        if !group.scoped {
            scope.configs.extend(kept);
            return self.actions(file, &group.actions, scope);
        }
        let mut inner =
            if group.forwarding { scope.clone() } else { Scope { env: self.base_env.clone(), ..Scope::default() } };
        inner.configs.extend(kept);
        self.actions(file, &group.actions, &mut inner)
    }

    /// A parameter flattened to `(name, value text)` pairs (`a.b` for nested ones).
    fn param(
        &self,
        file: &LaunchFile,
        key: &str,
        param: &Param,
        scope: &mut Scope,
    ) -> Result<Vec<(String, String)>, LaunchError> {
        let name = self.eval(file, &format!("{key}.name"), &param.name, scope)?;
        if let ParamValue::Nested(nested) = &param.value {
            let mut out = Vec::new();
            for (i, p) in nested.iter().enumerate() {
                for (sub, value) in self.param(file, &format!("{key}.param[{i}]"), p, scope)? {
                    out.push((format!("{name}.{sub}"), value));
                }
            }
            return Ok(out);
        }
        let value_key = format!("{key}.value");
        let value = self.param_text(file, &value_key, &param.value, scope)?;
        Ok(vec![(name, value)])
    }

    /// A parameter value as `-p` text, which the node reads as YAML (as `launch_ros` reads
    /// substituted strings): `50.0`, `true`, `[1, 2]`, `['a', 'b']`, or the text itself.
    fn param_text(
        &self,
        file: &LaunchFile,
        key: &str,
        value: &ParamValue,
        scope: &mut Scope,
    ) -> Result<String, LaunchError> {
        Ok(match value {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Int(i) => i.to_string(),
            ParamValue::Float(f) => yaml_float(*f),
            ParamValue::Text(t) => self.eval(file, key, t, scope)?,
            ParamValue::List(items) => {
                // As in launch_ros: literal strings stay strings, unless an item has a
                // substitution; then every item is typed as YAML. The types must agree.
                let typed = items.iter().any(|i| matches!(i, ParamValue::Text(t) if !t.is_literal()));
                let mut parts = Vec::new();
                for item in items {
                    parts.push(match item {
                        ParamValue::Text(t) if typed => yaml_item(&self.eval(file, key, t, scope)?),
                        ParamValue::Text(t) => yaml_string(&self.eval(file, key, t, scope)?),
                        other => (item_kind_of(other), self.param_text(file, key, other, scope)?),
                    });
                }
                if parts.iter().any(|(kind, _)| *kind != parts[0].0) {
                    let shown: Vec<&str> = parts.iter().map(|(_, t)| t.as_str()).collect();
                    return Err(LaunchError::new(
                        &file.path,
                        Some(key.to_string()),
                        format!(
                            "[{}]: the items of a list parameter must all be booleans, all numbers or all strings",
                            shown.join(", ")
                        ),
                    ));
                }
                let parts: Vec<String> = parts.into_iter().map(|(_, t)| t).collect();
                format!("[{}]", parts.join(", "))
            }
            ParamValue::Nested(_) => {
                return Err(LaunchError::new(&file.path, Some(key.to_string()), "nested parameters in a list".into()));
            }
        })
    }

    fn params_file(
        &self,
        file: &LaunchFile,
        key: &str,
        t: &Template,
        scope: &mut Scope,
    ) -> Result<PathBuf, LaunchError> {
        let path = file::normalize(&self.cwd.join(self.eval(file, key, t, scope)?));
        if !path.is_file() {
            return Err(LaunchError::new(
                &file.path,
                Some(key.to_string()),
                format!("no parameters file {}", path.display()),
            ));
        }
        Ok(path)
    }

    fn node(&mut self, file: &LaunchFile, key: &str, node: &NodeAction, scope: &mut Scope) -> Result<(), LaunchError> {
        let at = |attr: &str| format!("{key}.{attr}");
        let exec = self.eval(file, &at("exec"), &node.exec, scope)?;
        let program = match &node.pkg {
            Some(pkg) => {
                let pkg = self.eval(file, &at("pkg"), pkg, scope)?;
                self.packages.executable(&pkg, &exec, scope.env.get("PATH").map(String::as_str))
            }
            None => self.program(&exec, None, scope),
        };
        let program = program.map_err(|e| LaunchError::new(&file.path, Some(at("exec")), e))?;
        let mut cmd = vec![program.display().to_string()];
        if let Some(args) = &node.args {
            cmd.extend(self.words(file, &at("args"), args, scope)?);
        }
        if let Some(ros_args) = &node.ros_args {
            cmd.push("--ros-args".into());
            cmd.extend(self.words(file, &at("ros_args"), ros_args, scope)?);
        }
        cmd.push("--ros-args".into());
        cmd.extend(self.ros_args(file, key, node, scope)?);
        self.process(file, key, &node.process, cmd, scope)
    }

    /// What `launch_ros` adds after `--ros-args`: name, namespace, parameters, remaps.
    fn ros_args(
        &self,
        file: &LaunchFile,
        key: &str,
        node: &NodeAction,
        scope: &mut Scope,
    ) -> Result<Vec<String>, LaunchError> {
        let at = |attr: &str| format!("{key}.{attr}");
        let fail = |attr: &str, message: String| LaunchError::new(&file.path, Some(at(attr)), message);
        let mut cmd: Vec<String> = Vec::new();
        if let Some(name) = &node.name {
            let name = self.eval(file, &at("name"), name, scope)?;
            check_base_name(&name).map_err(|e| fail("name", format!("invalid node name '{name}': {e}")))?;
            cmd.extend(["-r".into(), format!("__node:={name}")]);
        }
        let own_ns = match &node.namespace {
            Some(ns) => Some(self.eval(file, &at("namespace"), ns, scope)?),
            None => None,
        };
        if let Some(ns) = absolute_namespace(prefix_namespace(scope.ros_namespace.as_deref(), own_ns.as_deref())) {
            check_namespace(&ns).map_err(|e| fail("namespace", e))?;
            cmd.extend(["-r".into(), format!("__ns:={ns}")]);
        }
        for p in &scope.global_params {
            p.push_to(&mut cmd);
        }
        for (i, source) in node.params.iter().enumerate() {
            let pkey = at(&format!("param[{i}]"));
            match source {
                ParamSource::File(t) => {
                    ParamArg::File(self.params_file(file, &format!("{pkey}.from"), t, scope)?).push_to(&mut cmd)
                }
                ParamSource::Value(param) => {
                    for (name, value) in self.param(file, &pkey, param, scope)? {
                        ParamArg::Value(name, value).push_to(&mut cmd);
                    }
                }
            }
        }
        let mut remaps = scope.global_remaps.clone();
        for (i, (from, to)) in node.remaps.iter().enumerate() {
            let from = self.eval(file, &at(&format!("remap[{i}].from")), from, scope)?;
            remaps.push((from, self.eval(file, &at(&format!("remap[{i}].to")), to, scope)?));
        }
        for (from, to) in remaps {
            cmd.extend(["-r".into(), format!("{from}:={to}")]);
        }
        Ok(cmd)
    }

    fn executable(
        &mut self,
        file: &LaunchFile,
        key: &str,
        exe: &ExecutableAction,
        scope: &mut Scope,
    ) -> Result<(), LaunchError> {
        let cmd_key = format!("{key}.cmd");
        let mut cmd = self.words(file, &cmd_key, &exe.cmd, scope)?;
        if cmd.is_empty() {
            return Err(LaunchError::new(&file.path, Some(cmd_key), "the command is empty".into()));
        }
        if exe.shell {
            cmd = vec!["/bin/sh".into(), "-c".into(), cmd.join(" ")];
        } else {
            let cwd = self.cwd_of(file, key, &exe.process, scope)?;
            let program = self
                .program(&cmd[0], cwd.as_deref(), scope)
                .map_err(|e| LaunchError::new(&file.path, Some(cmd_key), e))?;
            cmd[0] = program.display().to_string();
        }
        self.process(file, key, &exe.process, cmd, scope)
    }

    /// A program named in `cmd`/`exec`: a path (relative to the process's working directory)
    /// or a name on the `PATH` the process will have.
    fn program(&self, name: &str, cwd: Option<&Path>, scope: &Scope) -> Result<PathBuf, String> {
        if name.contains('/') {
            let path = file::normalize(&cwd.unwrap_or(&self.cwd).join(name));
            return find_on_path(&path.display().to_string(), None);
        }
        find_on_path(name, scope.env.get("PATH").map(String::as_str))
    }

    fn cwd_of(
        &self,
        file: &LaunchFile,
        key: &str,
        attrs: &ProcessAttrs,
        scope: &mut Scope,
    ) -> Result<Option<PathBuf>, LaunchError> {
        match &attrs.cwd {
            Some(t) => {
                let dir = file::normalize(&self.cwd.join(self.eval(file, &format!("{key}.cwd"), t, scope)?));
                if !dir.is_dir() {
                    return Err(LaunchError::new(
                        &file.path,
                        Some(format!("{key}.cwd")),
                        format!("no directory {}", dir.display()),
                    ));
                }
                Ok(Some(dir))
            }
            None => Ok(None),
        }
    }

    /// The process of a `node` or `executable` whose command line is `cmd`.
    fn process(
        &mut self,
        file: &LaunchFile,
        key: &str,
        attrs: &ProcessAttrs,
        mut cmd: Vec<String>,
        scope: &mut Scope,
    ) -> Result<(), LaunchError> {
        let at = |attr: &str| format!("{key}.{attr}");
        let cwd = self.cwd_of(file, key, attrs, scope)?;
        if let Some(prefix) = &attrs.launch_prefix {
            let mut words = self.words(file, &at("launch-prefix"), prefix, scope)?;
            if let Some(first) = words.first_mut() {
                let program = self
                    .program(first, cwd.as_deref(), scope)
                    .map_err(|e| LaunchError::new(&file.path, Some(at("launch-prefix")), e))?;
                *first = program.display().to_string();
            }
            words.append(&mut cmd);
            cmd = words;
        }
        let mut env = scope.env.clone();
        for (i, (name, value)) in attrs.env.iter().enumerate() {
            let name = self.eval(file, &at(&format!("env[{i}].name")), name, scope)?;
            env.insert(name, self.eval(file, &at(&format!("env[{i}].value")), value, scope)?);
        }
        let respawn = match &attrs.respawn {
            Some(t) => self.flag(file, &at("respawn"), t, scope)?,
            None => false,
        };
        let label = match &attrs.label {
            Some(t) => self.eval(file, &at(attrs.label_key), t, scope)?,
            None => {
                let first = cmd.first().map(String::as_str).unwrap_or_default();
                Path::new(first).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
            }
        };
        self.process_count += 1;
        self.steps.push(Step::Process(ProcessSpec {
            name: format!("{label}-{}", self.process_count),
            cmd,
            cwd,
            env,
            respawn,
            respawn_delay_secs: attrs.respawn_delay_secs.unwrap_or(0.0),
            respawn_max_retries: attrs.respawn_max_retries.and_then(|r| u64::try_from(r).ok()),
            sigterm_timeout_secs: attrs.sigterm_timeout_secs,
            sigkill_timeout_secs: attrs.sigkill_timeout_secs,
            shutdown_on_exit: attrs.shutdown_on_exit,
            origin: format!("{}: {key}", file.path.display()),
        }));
        Ok(())
    }
}

/// `launch_ros`'s `prefix_namespace`: `ns` under `base` unless `ns` is absolute.
fn prefix_namespace(base: Option<&str>, ns: Option<&str>) -> Option<String> {
    let combined = match (base, ns) {
        (None, None) => return None,
        (Some(b), None) => b.to_string(),
        (None, Some(n)) => n.to_string(),
        (Some(b), Some(n)) if b.is_empty() || n.starts_with('/') => n.to_string(),
        (Some(b), Some(n)) => format!("{}/{n}", if b == "/" { "" } else { b }),
    };
    Some(if combined == "/" { combined } else { combined.trim_end_matches('/').to_string() })
}

fn absolute_namespace(ns: Option<String>) -> Option<String> {
    ns.map(|ns| if ns.starts_with('/') { ns } else { format!("/{ns}") })
}

fn check_base_name(name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    match chars.next() {
        None => Err("empty".into()),
        Some(c) if !(c.is_ascii_alphabetic() || c == '_') => Err("must start with a letter or '_'".into()),
        _ if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => {
            Err("only letters, digits and '_' are allowed".into())
        }
        _ => Ok(()),
    }
}

fn check_namespace(ns: &str) -> Result<(), String> {
    if ns == "/" {
        return Ok(());
    }
    for token in ns.trim_start_matches('/').split('/') {
        check_base_name(token).map_err(|e| format!("invalid namespace '{ns}': token '{token}': {e}"))?;
    }
    Ok(())
}

/// An `f64` as a YAML float that both YAML 1.1 and 1.2 readers take as a float.
fn yaml_float(f: f64) -> String {
    if f.is_nan() {
        return ".nan".into();
    }
    if f.is_infinite() {
        return if f > 0.0 { ".inf" } else { "-.inf" }.into();
    }
    let text = format!("{f:?}");
    match text.split_once('e') {
        Some((mantissa, exp)) => {
            let mantissa = if mantissa.contains('.') { mantissa.to_string() } else { format!("{mantissa}.0") };
            let exp = if exp.starts_with('-') { exp.to_string() } else { format!("+{exp}") };
            format!("{mantissa}e{exp}")
        }
        None => text,
    }
}

/// What a list item is, for the check that a list is uniform.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ItemKind {
    Bool,
    Number,
    Text,
}

fn item_kind_of(value: &ParamValue) -> ItemKind {
    match value {
        ParamValue::Bool(_) => ItemKind::Bool,
        ParamValue::Int(_) | ParamValue::Float(_) => ItemKind::Number,
        _ => ItemKind::Text,
    }
}

fn yaml_string(text: &str) -> (ItemKind, String) {
    (ItemKind::Text, format!("'{}'", text.replace('\'', "''")))
}

/// One substituted list item, typed by YAML as `launch_ros` types it, written back as YAML
/// flow text (strings single-quoted).
fn yaml_item(text: &str) -> (ItemKind, String) {
    match serde_yaml_ng::from_str::<serde_yaml_ng::Value>(text) {
        Ok(serde_yaml_ng::Value::Bool(b)) => (ItemKind::Bool, b.to_string()),
        Ok(serde_yaml_ng::Value::Number(n)) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => (ItemKind::Number, i.to_string()),
            (None, Some(f)) => (ItemKind::Number, yaml_float(f)),
            (None, None) => yaml_string(text),
        },
        _ => yaml_string(text),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn namespaces_combine_like_launch_ros() {
        assert_eq!(prefix_namespace(None, None), None);
        assert_eq!(prefix_namespace(Some("/robot1"), None).as_deref(), Some("/robot1"));
        assert_eq!(prefix_namespace(Some("/robot1"), Some("arm")).as_deref(), Some("/robot1/arm"));
        assert_eq!(prefix_namespace(Some("/"), Some("arm")).as_deref(), Some("/arm"));
        assert_eq!(prefix_namespace(Some("/robot1"), Some("/abs/")).as_deref(), Some("/abs"));
        assert_eq!(absolute_namespace(prefix_namespace(None, Some("rel"))).as_deref(), Some("/rel"));
        assert!(check_namespace("/a/b_2").is_ok());
        assert!(check_namespace("/a/2b").is_err());
    }

    #[test]
    fn floats_stay_floats_in_yaml() {
        assert_eq!(yaml_float(100.0), "100.0");
        assert_eq!(yaml_float(0.02), "0.02");
        assert_eq!(yaml_float(1e20), "1.0e+20");
        assert_eq!(yaml_float(-2.5e-7), "-2.5e-7");
        assert_eq!(yaml_item("wrist"), (ItemKind::Text, "'wrist'".to_string()));
        assert_eq!(yaml_item("3"), (ItemKind::Number, "3".to_string()));
        assert_eq!(yaml_item("true"), (ItemKind::Bool, "true".to_string()));
        assert_eq!(yaml_string("it's").1, "'it''s'");
    }
}
