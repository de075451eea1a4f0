//! Validation issues: one rule code, the path of the offending field, a message.
//!
//! Every loader and validator finding is an [`Issue`]. They print one per line as
//! `CODE path.to.field: message`, so an author (or an LLM repair loop) can fix them all at once.
//! The codes are listed in `docs/validation.md`.

use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
}

/// One finding of the loader or the validator.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Issue {
    pub code: &'static str,
    pub severity: Severity,
    /// Dotted path of the field (`subgraphs.grab_sg.nodes.reach.inputs.pose`); empty for the file.
    pub path: String,
    pub message: String,
}

impl Issue {
    pub fn error(code: &'static str, path: impl Into<String>, message: impl Into<String>) -> Self {
        Issue { code, severity: Severity::Error, path: path.into(), message: message.into() }
    }

    pub fn warning(code: &'static str, path: impl Into<String>, message: impl Into<String>) -> Self {
        Issue { code, severity: Severity::Warning, path: path.into(), message: message.into() }
    }

    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let tag = if self.is_error() { "" } else { " (warning)" };
        let path = if self.path.is_empty() { "<workflow>" } else { &self.path };
        write!(f, "{}{tag} {path}: {}", self.code, self.message)
    }
}

/// A list of issues; `Display` prints one per line.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Issues(pub Vec<Issue>);

impl Issues {
    pub fn one(issue: Issue) -> Self {
        Issues(vec![issue])
    }

    pub fn errors(&self) -> impl Iterator<Item = &Issue> {
        self.0.iter().filter(|i| i.is_error())
    }

    pub fn warnings(&self) -> impl Iterator<Item = &Issue> {
        self.0.iter().filter(|i| !i.is_error())
    }

    pub fn has_errors(&self) -> bool {
        self.0.iter().any(Issue::is_error)
    }

    pub fn codes(&self) -> Vec<&'static str> {
        self.0.iter().map(|i| i.code).collect()
    }
}

impl fmt::Display for Issues {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, issue) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{issue}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Issues {}
