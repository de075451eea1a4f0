//! A small parser for ROS 2 interface text (`.msg`, `.srv`, `.action`).
//!
//! It understands what the interface files of this crate use: field lines `type name [default]`,
//! constant lines `type NAME=value` (spaces around `=` allowed), `#` comments, blank lines and
//! `---` section separators (`.srv`: request, response; `.action`: goal, result, feedback).
//! Types: primitives, `string`/`string<=N`, `pkg/Type` or `Type`, each optionally `[]`, `[N]` or
//! `[<=N]`. The tests use it to check each Rust type against its text; the MCAP recorder can use
//! it to find a type's dependencies.

use std::fmt;

/// How a field is repeated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Array {
    /// A single value.
    Scalar,
    /// `T[]`
    Unbounded,
    /// `T[<=N]`
    Bounded(usize),
    /// `T[N]`
    Fixed(usize),
}

/// One field line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    /// Element type as written, without the array suffix: `float64`, `string<=8`, `Point`,
    /// `geometry_msgs/Pose`.
    pub base: String,
    pub array: Array,
    pub name: String,
    /// Default value text, if given (`float64 w 1`).
    pub default: Option<String>,
}

impl Field {
    /// True for ROS primitive element types (including bounded strings).
    pub fn is_primitive(&self) -> bool {
        is_primitive(&self.base)
    }
}

/// One constant line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Constant {
    pub type_name: String,
    pub name: String,
    /// The value text; for `string` constants without surrounding quotes.
    pub value: String,
}

/// One `---`-separated part of an interface file (all of a `.msg`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Section {
    pub fields: Vec<Field>,
    pub constants: Vec<Constant>,
}

/// A line that does not parse.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// 1-based line number within the parsed text.
    pub line: usize,
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

impl std::error::Error for ParseError {}

/// The ROS 2 primitive type names.
pub const PRIMITIVES: [&str; 17] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string", "wstring", "time", "duration",
];

/// True for a primitive element type (`string<=N` counts as `string`).
pub fn is_primitive(base: &str) -> bool {
    let base = base.split("<=").next().unwrap_or(base);
    PRIMITIVES[..15].contains(&base)
}

/// Is this line a section separator (`---`)?
const fn is_separator(b: &[u8], start: usize, end: usize) -> bool {
    let mut s = start;
    let mut e = end;
    while s < e && (b[s] == b' ' || b[s] == b'\t') {
        s += 1;
    }
    while e > s && (b[e - 1] == b' ' || b[e - 1] == b'\t' || b[e - 1] == b'\r') {
        e -= 1;
    }
    e - s == 3 && b[s] == b'-' && b[s + 1] == b'-' && b[s + 2] == b'-'
}

const fn slice(text: &'static str, start: usize, end: usize) -> &'static str {
    let (head, _) = text.as_bytes().split_at(end);
    let (_, mid) = head.split_at(start);
    match std::str::from_utf8(mid) {
        Ok(s) => s,
        Err(_) => panic!("interface text section does not split on a character boundary"),
    }
}

/// The text of section `index` (0-based) of an interface file: for a `.srv` 0 is the request and
/// 1 the response, for an `.action` 0 goal, 1 result, 2 feedback. Usable in constants; panics
/// (at compile time there) when the text has fewer sections.
pub const fn section(text: &'static str, index: usize) -> &'static str {
    let b = text.as_bytes();
    let mut start = 0;
    let mut line_start = 0;
    let mut current = 0;
    let mut i = 0;
    while i <= b.len() {
        if i == b.len() || b[i] == b'\n' {
            if is_separator(b, line_start, i) {
                if current == index {
                    return slice(text, start, line_start);
                }
                current += 1;
                start = if i < b.len() { i + 1 } else { i };
            }
            line_start = i + 1;
        }
        i += 1;
    }
    if current == index {
        slice(text, start, b.len())
    } else {
        panic!("interface text has fewer sections than requested")
    }
}

/// Splits interface text at its `---` lines.
pub fn split_sections(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut start = 0;
    let mut pos = 0;
    for line in text.split_inclusive('\n') {
        if line.trim() == "---" {
            out.push(&text[start..pos]);
            start = pos + line.len();
        }
        pos += line.len();
    }
    out.push(&text[start..]);
    out
}

fn is_ident(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic()) && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn strip_comment(s: &str) -> &str {
    match s.find('#') {
        Some(i) => &s[..i],
        None => s,
    }
}

fn parse_type(t: &str) -> Result<(String, Array), String> {
    let Some(open) = t.find('[') else {
        return Ok((t.to_string(), Array::Scalar));
    };
    let base = t[..open].to_string();
    let inner = t[open..].strip_prefix('[').and_then(|r| r.strip_suffix(']')).ok_or(format!("bad array type '{t}'"))?;
    let array = if inner.is_empty() {
        Array::Unbounded
    } else if let Some(n) = inner.strip_prefix("<=") {
        Array::Bounded(n.parse().map_err(|_| format!("bad array bound in '{t}'"))?)
    } else {
        Array::Fixed(inner.parse().map_err(|_| format!("bad array size in '{t}'"))?)
    };
    Ok((base, array))
}

/// Parses one section (or a whole `.msg`).
pub fn parse_section(text: &str) -> Result<Section, ParseError> {
    parse_section_at(text, 0)
}

fn parse_section_at(text: &str, first_line: usize) -> Result<Section, ParseError> {
    let mut section = Section::default();
    for (i, raw) in text.lines().enumerate() {
        let line_no = first_line + i + 1;
        let err = |message: String| ParseError { line: line_no, message };
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (type_token, rest) = match line.split_once(|c: char| c.is_ascii_whitespace()) {
            Some((t, r)) => (t, r.trim_start()),
            None => return Err(err(format!("expected 'type name', got '{line}'"))),
        };
        let name_end = rest.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(rest.len());
        let name = &rest[..name_end];
        let after = rest[name_end..].trim_start();
        if !is_ident(name) {
            return Err(err(format!("bad field or constant name in '{line}'")));
        }
        if let Some(value) = after.strip_prefix('=') {
            // A constant. String constants keep everything after '=' ('#' included).
            let value = value.trim();
            let value = if type_token.starts_with("string") || type_token.starts_with("wstring") {
                let unquoted = value
                    .strip_prefix('"')
                    .and_then(|v| v.strip_suffix('"'))
                    .or_else(|| value.strip_prefix('\'').and_then(|v| v.strip_suffix('\'')));
                unquoted.unwrap_or(value).to_string()
            } else {
                strip_comment(value).trim().to_string()
            };
            section.constants.push(Constant { type_name: type_token.to_string(), name: name.to_string(), value });
        } else {
            let (base, array) = parse_type(type_token).map_err(err)?;
            let default = strip_comment(after).trim();
            section.fields.push(Field {
                base,
                array,
                name: name.to_string(),
                default: (!default.is_empty()).then(|| default.to_string()),
            });
        }
    }
    Ok(section)
}

/// Parses a whole interface file into its sections (1 for `.msg`, 2 for `.srv`, 3 for
/// `.action`). Line numbers in errors count from the start of `text`.
pub fn parse(text: &str) -> Result<Vec<Section>, ParseError> {
    let mut first_line = 0;
    let mut out = Vec::new();
    for part in split_sections(text) {
        out.push(parse_section_at(part, first_line)?);
        first_line += part.lines().count() + 1;
    }
    Ok(out)
}
