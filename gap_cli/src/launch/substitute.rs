//! Substitutions: the `$(name arg ...)` expressions inside launch file strings, parsed once
//! when the file is read ([`Template::parse`]) and evaluated against a [`Resolve`] when the
//! action runs.
//!
//! The syntax is the one of `launch`'s frontend grammar: arguments are separated by spaces,
//! may be quoted (`'...'` or `"..."`) and may contain nested substitutions; a backslash
//! escapes the next character (`\$(` is a literal `$(`).
//!
//! | substitution | value |
//! |---|---|
//! | `$(var NAME [DEFAULT])` | a launch argument or `let` variable |
//! | `$(env NAME [DEFAULT])` | an environment variable (an error when unset and no default) |
//! | `$(find-pkg-share PKG)`, `$(find-pkg-prefix PKG)` | a package's share directory or install prefix (see `package.rs`) |
//! | `$(exec-in-pkg EXEC PKG)`, `$(find-exec NAME)` | a package's executable, an executable on `PATH` |
//! | `$(dirname)`, `$(filename)` | the directory and path of the launch file the text is in |
//! | `$(anon NAME)` | `NAME` made unique to this launch (the same for every use) |
//! | `$(not X)`, `$(and X Y)`, `$(or X Y)`, `$(all X...)`, `$(any X...)` | booleans (`true`/`false`; `1`/`0` are read too) |
//! | `$(equals X Y)`, `$(not-equals X Y)` | comparisons (booleans and numbers compare by value) |
//! | `$(if COND THEN [ELSE])` | a choice |
//! | `$(file-content PATH)` | a file's text |
//!
//! `$(eval ...)`, `$(command ...)`, `$(param ...)`, `$(log_dir)`, `$(launch_log_dir)` and
//! `$(test ...)` are not supported: they are rejected, with their name, when the file is read.

use std::path::{Path, PathBuf};

/// Where a substitution gets its values from: the current scope of the launch.
pub trait Resolve {
    /// A launch configuration (`arg` or `let`).
    fn var(&self, name: &str) -> Option<String>;
    /// An environment variable, as the launched processes will see it.
    fn env(&self, name: &str) -> Option<String>;
    /// The launch file whose text is being evaluated.
    fn this_file(&self) -> &Path;
    fn package_share(&self, pkg: &str) -> Result<PathBuf, String>;
    fn package_prefix(&self, pkg: &str) -> Result<PathBuf, String>;
    fn executable_in_package(&self, exec: &str, pkg: &str) -> Result<PathBuf, String>;
    fn find_executable(&self, name: &str) -> Result<PathBuf, String>;
    /// A name unique to this launch, the same for every use of `name`.
    fn anon(&mut self, name: &str) -> String;
}

/// A string attribute: text with substitutions.
#[derive(Clone, Debug, PartialEq)]
pub struct Template {
    /// The text as written (for messages).
    source: String,
    fragments: Vec<Fragment>,
}

#[derive(Clone, Debug, PartialEq)]
enum Fragment {
    Text(String),
    Sub(Substitution),
}

#[derive(Clone, Debug, PartialEq)]
struct Substitution {
    kind: Kind,
    args: Vec<Template>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Var,
    Env,
    FindPkgShare,
    FindPkgPrefix,
    ExecInPkg,
    FindExec,
    Dirname,
    Filename,
    Anon,
    Not,
    And,
    Or,
    All,
    Any,
    Equals,
    NotEquals,
    If,
    FileContent,
}

const SUPPORTED: &str = "var, env, find-pkg-share, find-pkg-prefix, exec-in-pkg, find-exec, dirname, filename, anon, \
                         not, and, or, all, any, equals, not-equals, if, file-content";

impl Kind {
    /// The substitution called `name` and how many arguments it takes.
    fn from_name(name: &str) -> Result<(Kind, usize, usize), String> {
        let many = usize::MAX;
        Ok(match name {
            "var" => (Kind::Var, 1, 2),
            "env" => (Kind::Env, 1, 2),
            "find-pkg-share" => (Kind::FindPkgShare, 1, 1),
            "find-pkg-prefix" => (Kind::FindPkgPrefix, 1, 1),
            "exec-in-pkg" => (Kind::ExecInPkg, 2, 2),
            "find-exec" => (Kind::FindExec, 1, 1),
            "dirname" => (Kind::Dirname, 0, 0),
            "filename" => (Kind::Filename, 0, 0),
            "anon" => (Kind::Anon, 1, 1),
            "not" => (Kind::Not, 1, 1),
            "and" => (Kind::And, 2, 2),
            "or" => (Kind::Or, 2, 2),
            "all" => (Kind::All, 0, many),
            "any" => (Kind::Any, 0, many),
            "equals" => (Kind::Equals, 2, 2),
            "not-equals" => (Kind::NotEquals, 2, 2),
            "if" => (Kind::If, 2, 3),
            "file-content" => (Kind::FileContent, 1, 1),
            "eval" => {
                return Err("$(eval ...) (a Python expression) is not supported by gap launch: use $(equals A B), \
                            $(not-equals A B), $(not X), $(and X Y), $(or X Y) or $(if COND THEN ELSE)"
                    .into());
            }
            "command" | "param" | "log_dir" | "launch_log_dir" | "test" => {
                return Err(format!("$({name} ...) is not supported by gap launch (supported: {SUPPORTED})"));
            }
            other => return Err(format!("unknown substitution $({other} ...) (supported: {SUPPORTED})")),
        })
    }
}

/// Reads launch-file booleans: `true`/`false` and `1`/`0`, any case, surrounding spaces ignored.
pub fn truth(text: &str) -> Option<bool> {
    match text.trim().to_ascii_lowercase().as_str() {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

fn bool_text(b: bool) -> String {
    if b { "true" } else { "false" }.to_string()
}

impl Template {
    /// Text without substitutions.
    pub fn literal(text: &str) -> Template {
        Template { source: text.to_string(), fragments: vec![Fragment::Text(text.to_string())] }
    }

    /// Parses `text`; an unknown or unsupported substitution, a wrong argument count or an
    /// unclosed `$(` or quote is an error.
    pub fn parse(text: &str) -> Result<Template, String> {
        let chars: Vec<char> = text.chars().collect();
        let mut cursor = Cursor { chars: &chars, pos: 0 };
        let fragments = cursor.top_level()?;
        Ok(Template { source: text.to_string(), fragments })
    }

    /// Whether there is no substitution in it.
    pub fn is_literal(&self) -> bool {
        self.fragments.iter().all(|f| matches!(f, Fragment::Text(_)))
    }

    /// The text as written.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The value: every substitution performed.
    pub fn eval(&self, scope: &mut dyn Resolve) -> Result<String, String> {
        let mut out = String::new();
        for fragment in &self.fragments {
            match fragment {
                Fragment::Text(t) => out.push_str(t),
                Fragment::Sub(s) => out.push_str(&s.eval(scope)?),
            }
        }
        Ok(out)
    }

    /// The value as command-line words, as `launch` splits `cmd` and `args`: the text is split
    /// shell-like (whitespace separates words, quotes group them), and each substitution's
    /// value stays inside the word it appears in, whatever it contains.
    pub fn words(&self, scope: &mut dyn Resolve) -> Result<Vec<String>, String> {
        let mut splitter = WordSplitter::default();
        for fragment in &self.fragments {
            match fragment {
                Fragment::Text(t) => splitter.text(t),
                Fragment::Sub(s) => splitter.atom(&s.eval(scope)?),
            }
        }
        splitter.finish().map_err(|e| format!("{e} in '{}'", self.source))
    }
}

impl Substitution {
    fn arg(&self, i: usize, scope: &mut dyn Resolve) -> Result<String, String> {
        match self.args.get(i) {
            Some(t) => t.eval(scope),
            None => Ok(String::new()),
        }
    }

    fn bool_arg(&self, i: usize, scope: &mut dyn Resolve) -> Result<bool, String> {
        let text = self.arg(i, scope)?;
        truth(&text).ok_or_else(|| format!("'{text}' is not a boolean (true, false, 1 or 0)"))
    }

    fn eval(&self, scope: &mut dyn Resolve) -> Result<String, String> {
        let path = |p: PathBuf| p.display().to_string();
        Ok(match self.kind {
            Kind::Var => {
                let name = self.arg(0, scope)?;
                match scope.var(&name) {
                    Some(v) => v,
                    None if self.args.len() == 2 => self.arg(1, scope)?,
                    None => {
                        return Err(format!(
                            "$(var {name}): no launch argument or variable '{name}' is set here \
                             (declare it with 'arg' or 'let' before this point)"
                        ));
                    }
                }
            }
            Kind::Env => {
                let name = self.arg(0, scope)?;
                match scope.env(&name) {
                    Some(v) => v,
                    None if self.args.len() == 2 => self.arg(1, scope)?,
                    None => {
                        return Err(format!(
                            "$(env {name}): environment variable '{name}' is not set (give a default: $(env {name} VALUE))"
                        ));
                    }
                }
            }
            Kind::FindPkgShare => {
                let pkg = self.arg(0, scope)?;
                path(scope.package_share(&pkg)?)
            }
            Kind::FindPkgPrefix => {
                let pkg = self.arg(0, scope)?;
                path(scope.package_prefix(&pkg)?)
            }
            Kind::ExecInPkg => {
                let exec = self.arg(0, scope)?;
                let pkg = self.arg(1, scope)?;
                path(scope.executable_in_package(&exec, &pkg)?)
            }
            Kind::FindExec => {
                let name = self.arg(0, scope)?;
                path(scope.find_executable(&name)?)
            }
            Kind::Dirname => scope.this_file().parent().map(Path::to_path_buf).map(path).unwrap_or_default(),
            Kind::Filename => path(scope.this_file().to_path_buf()),
            Kind::Anon => {
                let name = self.arg(0, scope)?;
                scope.anon(&name)
            }
            Kind::Not => bool_text(!self.bool_arg(0, scope)?),
            Kind::And => bool_text(self.bool_arg(0, scope)? && self.bool_arg(1, scope)?),
            Kind::Or => bool_text(self.bool_arg(0, scope)? || self.bool_arg(1, scope)?),
            Kind::All | Kind::Any => {
                let mut values = Vec::new();
                for i in 0..self.args.len() {
                    values.push(self.bool_arg(i, scope)?);
                }
                let all = self.kind == Kind::All;
                bool_text(if all { values.iter().all(|b| *b) } else { values.iter().any(|b| *b) })
            }
            Kind::Equals => bool_text(equal(&self.arg(0, scope)?, &self.arg(1, scope)?)),
            Kind::NotEquals => bool_text(!equal(&self.arg(0, scope)?, &self.arg(1, scope)?)),
            Kind::If => {
                let branch = if self.bool_arg(0, scope)? { 1 } else { 2 };
                self.arg(branch, scope)?
            }
            Kind::FileContent => {
                let file = self.arg(0, scope)?;
                std::fs::read_to_string(&file).map_err(|e| format!("$(file-content {file}): {e}"))?
            }
        })
    }
}

/// `$(equals)`: booleans by truth, numbers by value (within 1e-9 relative), else the text.
fn equal(left: &str, right: &str) -> bool {
    if let (Some(a), Some(b)) = (truth(left), truth(right)) {
        return a == b;
    }
    if let (Ok(a), Ok(b)) = (left.trim().parse::<f64>(), right.trim().parse::<f64>()) {
        return (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0);
    }
    left == right
}

/// A character cursor over the text being parsed.
struct Cursor<'a> {
    chars: &'a [char],
    pos: usize,
}

impl Cursor<'_> {
    fn peek(&self) -> Option<char> {
        self.chars.get(self.pos).copied()
    }

    fn at_substitution(&self) -> bool {
        self.peek() == Some('$') && self.chars.get(self.pos + 1) == Some(&'(')
    }

    /// The whole string: text and substitutions.
    fn top_level(&mut self) -> Result<Vec<Fragment>, String> {
        let mut out = Fragments::default();
        while let Some(c) = self.peek() {
            if self.at_substitution() {
                out.sub(self.substitution()?);
                continue;
            }
            self.pos += 1;
            if c == '\\'
                && let Some(next) = self.peek()
            {
                self.pos += 1;
                out.char(next);
                continue;
            }
            out.char(c);
        }
        Ok(out.0)
    }

    /// `$(name args...)`, the cursor at the `$`.
    fn substitution(&mut self) -> Result<Substitution, String> {
        self.pos += 2;
        let start = self.pos;
        while let Some(c) = self.peek() {
            let ok =
                if self.pos == start { c.is_ascii_alphabetic() } else { c.is_ascii_alphanumeric() || "_-".contains(c) };
            if !ok {
                break;
            }
            self.pos += 1;
        }
        let name: String = self.chars[start..self.pos].iter().collect();
        if name.is_empty() {
            return Err("expected a substitution name after '$('".into());
        }
        let (kind, min, max) = Kind::from_name(&name)?;
        let mut args = Vec::new();
        loop {
            match self.peek() {
                None => return Err(format!("unclosed '$({name}': a ')' is missing")),
                Some(')') => {
                    self.pos += 1;
                    break;
                }
                Some(c) if c.is_whitespace() => self.pos += 1,
                Some(_) => args.push(self.argument()?),
            }
        }
        if args.len() < min || args.len() > max {
            let expected = match (min, max) {
                (a, b) if a == b => format!("{a}"),
                (a, usize::MAX) => format!("at least {a}"),
                (a, b) => format!("{a} to {b}"),
            };
            return Err(format!("$({name} ...) takes {expected} argument(s), got {}", args.len()));
        }
        Ok(Substitution { kind, args })
    }

    /// One argument of a substitution: ends at unquoted whitespace or `)`.
    fn argument(&mut self) -> Result<Template, String> {
        let start = self.pos;
        let mut out = Fragments::default();
        while let Some(c) = self.peek() {
            if self.at_substitution() {
                out.sub(self.substitution()?);
                continue;
            }
            if c.is_whitespace() || c == ')' {
                break;
            }
            self.pos += 1;
            match c {
                '\'' | '"' => self.quoted(c, &mut out)?,
                '\\' => {
                    if let Some(next) = self.peek() {
                        self.pos += 1;
                        out.char(next);
                    }
                }
                _ => out.char(c),
            }
        }
        let source: String = self.chars[start..self.pos].iter().collect();
        Ok(Template { source, fragments: out.0 })
    }

    /// The inside of a quoted argument, the cursor after the opening quote.
    fn quoted(&mut self, quote: char, out: &mut Fragments) -> Result<(), String> {
        loop {
            if self.at_substitution() {
                out.sub(self.substitution()?);
                continue;
            }
            let Some(c) = self.peek() else {
                return Err(format!("unclosed {quote} in a substitution argument"));
            };
            self.pos += 1;
            match c {
                c if c == quote => return Ok(()),
                '\\' => {
                    if let Some(next) = self.peek() {
                        self.pos += 1;
                        out.char(next);
                    }
                }
                c => out.char(c),
            }
        }
    }
}

/// Fragments being collected; adjacent text is merged.
#[derive(Default)]
struct Fragments(Vec<Fragment>);

impl Fragments {
    fn char(&mut self, c: char) {
        match self.0.last_mut() {
            Some(Fragment::Text(t)) => t.push(c),
            _ => self.0.push(Fragment::Text(c.to_string())),
        }
    }

    fn sub(&mut self, s: Substitution) {
        self.0.push(Fragment::Sub(s));
    }
}

#[derive(Clone, Copy, Default, PartialEq)]
enum Quote {
    #[default]
    None,
    Single,
    Double,
}

/// Shell-like splitting of text, with substitution values as unsplittable atoms.
#[derive(Default)]
struct WordSplitter {
    words: Vec<String>,
    current: Option<String>,
    quote: Quote,
    escaped: bool,
}

impl WordSplitter {
    fn word(&mut self) -> &mut String {
        self.current.get_or_insert_with(String::new)
    }

    fn atom(&mut self, value: &str) {
        self.escaped = false;
        self.word().push_str(value);
    }

    fn text(&mut self, text: &str) {
        for c in text.chars() {
            self.char(c);
        }
    }

    fn char(&mut self, c: char) {
        if self.escaped {
            self.escaped = false;
            if self.quote == Quote::Double && !"\\\"$`".contains(c) {
                self.word().push('\\');
            }
            self.word().push(c);
            return;
        }
        match (self.quote, c) {
            (Quote::None, c) if c.is_whitespace() => {
                if let Some(w) = self.current.take() {
                    self.words.push(w);
                }
            }
            (Quote::None, '\'') => {
                self.word();
                self.quote = Quote::Single;
            }
            (Quote::None, '"') => {
                self.word();
                self.quote = Quote::Double;
            }
            (Quote::None | Quote::Double, '\\') => self.escaped = true,
            (Quote::Single, '\'') | (Quote::Double, '"') => self.quote = Quote::None,
            (_, c) => self.word().push(c),
        }
    }

    fn finish(mut self) -> Result<Vec<String>, String> {
        if self.quote != Quote::None {
            return Err("unclosed quote".into());
        }
        if let Some(w) = self.current.take() {
            self.words.push(w);
        }
        Ok(self.words)
    }
}

/// Quotes `word` for a POSIX shell when it needs it.
pub fn shell_quote(word: &str) -> String {
    let plain = !word.is_empty() && word.chars().all(|c| c.is_ascii_alphanumeric() || "_-+=:,./@%^".contains(c));
    if plain { word.to_string() } else { format!("'{}'", word.replace('\'', "'\\''")) }
}

/// A command line as one shell-quoted string.
pub fn shell_join(words: &[String]) -> String {
    words.iter().map(|w| shell_quote(w)).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    struct Vars(BTreeMap<String, String>);

    impl Resolve for Vars {
        fn var(&self, name: &str) -> Option<String> {
            self.0.get(name).cloned()
        }
        fn env(&self, name: &str) -> Option<String> {
            (name == "HOME_X").then(|| "/home/x".to_string())
        }
        fn this_file(&self) -> &Path {
            Path::new("/repo/launch_yaml/a.launch.yaml")
        }
        fn package_share(&self, pkg: &str) -> Result<PathBuf, String> {
            Ok(PathBuf::from(format!("/share/{pkg}")))
        }
        fn package_prefix(&self, pkg: &str) -> Result<PathBuf, String> {
            Err(format!("no package {pkg}"))
        }
        fn executable_in_package(&self, exec: &str, pkg: &str) -> Result<PathBuf, String> {
            Ok(PathBuf::from(format!("/lib/{pkg}/{exec}")))
        }
        fn find_executable(&self, name: &str) -> Result<PathBuf, String> {
            Ok(PathBuf::from(format!("/bin/{name}")))
        }
        fn anon(&mut self, name: &str) -> String {
            format!("{name}_1")
        }
    }

    fn vars() -> Vars {
        Vars([("a", "A"), ("n", "3"), ("t", "true"), ("sp", "x y")].map(|(k, v)| (k.into(), v.into())).into())
    }

    fn eval(text: &str) -> Result<String, String> {
        Template::parse(text)?.eval(&mut vars())
    }

    fn words(text: &str) -> Vec<String> {
        Template::parse(text).unwrap().words(&mut vars()).unwrap()
    }

    #[test]
    fn substitutions_evaluate() {
        assert_eq!(eval("pre $(var a) post").unwrap(), "pre A post");
        assert_eq!(eval("$(var missing fallback)").unwrap(), "fallback");
        assert_eq!(eval("$(env HOME_X)/.ros").unwrap(), "/home/x/.ros");
        assert_eq!(eval("$(env NOPE 'a default')").unwrap(), "a default");
        assert_eq!(eval("$(dirname)/../x").unwrap(), "/repo/launch_yaml/../x");
        assert_eq!(eval("$(find-pkg-share $(var a))/cfg").unwrap(), "/share/A/cfg");
        assert_eq!(eval("$(exec-in-pkg node pkg)").unwrap(), "/lib/pkg/node");
        assert_eq!(eval("$(not $(var t))").unwrap(), "false");
        assert_eq!(eval("$(and true 1)").unwrap(), "true");
        assert_eq!(eval("$(or false 0)").unwrap(), "false");
        assert_eq!(eval("$(equals $(var n) 3.0)").unwrap(), "true");
        assert_eq!(eval("$(not-equals $(var a) A)").unwrap(), "false");
        assert_eq!(eval("$(if $(var t) yes no)").unwrap(), "yes");
        assert_eq!(eval("$(anon talker)").unwrap(), "talker_1");
        assert_eq!(eval(r"cost \$(var a)").unwrap(), "cost $(var a)");
        assert_eq!(eval("$(var \"a\")").unwrap(), "A");
    }

    #[test]
    fn bad_substitutions_are_named() {
        let err = |t: &str| Template::parse(t).unwrap_err();
        assert!(err("$(eval 1 + 1)").contains("$(eval ...)"), "{}", err("$(eval 1 + 1)"));
        assert!(err("$(command ls)").contains("$(command ...) is not supported"));
        assert!(err("$(bogus x)").contains("unknown substitution $(bogus ...)"));
        assert!(err("$(var a").contains("unclosed '$(var'"));
        assert!(err("$(var)").contains("takes 1 to 2 argument(s), got 0"));
        assert!(err("$(dirname x)").contains("takes 0 argument(s)"));
        let unset = eval("$(var zzz)").unwrap_err();
        assert!(unset.contains("'zzz'"), "{unset}");
        assert!(eval("$(env NOPE)").unwrap_err().contains("environment variable 'NOPE' is not set"));
        assert!(eval("$(not maybe)").unwrap_err().contains("'maybe' is not a boolean"));
        assert!(eval("$(find-pkg-prefix zz)").unwrap_err().contains("no package zz"));
    }

    #[test]
    fn words_split_like_launch() {
        assert_eq!(words("--sim $(var a) --x"), ["--sim", "A", "--x"]);
        assert_eq!(words("$(var sp) z"), ["x y", "z"], "a substitution's value is never split");
        assert_eq!(words("sh -c 'echo hi; sleep 1'"), ["sh", "-c", "echo hi; sleep 1"]);
        assert_eq!(words("pre$(var a)post  \"q q\" ''"), ["preApost", "q q", ""]);
        assert_eq!(words("  "), Vec::<String>::new());
        assert!(Template::parse("sh -c 'x").unwrap().words(&mut vars()).unwrap_err().contains("unclosed quote"));
    }

    #[test]
    fn shell_quoting_round_trips_plain_words() {
        assert_eq!(shell_quote("-p"), "-p");
        assert_eq!(shell_quote("rate:=50.0"), "rate:=50.0");
        assert_eq!(shell_quote("[1, 2]"), "'[1, 2]'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        assert_eq!(shell_quote(""), "''");
    }
}
