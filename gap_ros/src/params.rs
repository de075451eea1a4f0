//! ROS 2 parameters: what a node declares ([`ParamDecl`]), the rules a change must pass, and the
//! `rcl_interfaces` message forms — everything [`crate::node::GapNode`] needs to serve the six
//! standard parameter services, as pure functions.
//!
//! Every gap node serves `~/list_parameters`, `~/get_parameters`, `~/get_parameter_types`,
//! `~/describe_parameters`, `~/set_parameters` and `~/set_parameters_atomically`, so `ros2 param
//! list/get/set/describe/dump` work on it. The rules, as rclcpp applies them to a node that does
//! not allow undeclared parameters:
//!
//! - only declared parameters can be set ([`SetRefusal::Undeclared`]); the command line declares
//!   the parameters it names that the node did not;
//! - a parameter keeps the type it was declared with ([`SetRefusal::WrongType`]); a parameter
//!   declared without a value ([`ParameterValue::NotSet`]) takes any type;
//! - a read-only parameter is set once, from its default or the command line, and refuses every
//!   later set ([`SetRefusal::ReadOnly`]);
//! - a parameter cannot be unset ([`SetRefusal::Unset`]);
//! - `use_sim_time` (a bool, default `false`) is declared on every node.
//!
//! Values from the command line (`-p`, `--params-file`) are checked against the declared type
//! when the node starts ([`initial_value`]), a little more leniently than a remote set: an
//! integer is taken for a double (`-p rate:=30`), an empty list for any list type, and the words
//! rcl reads as booleans (`yes`, `on`, `y`, …) for a bool.
//!
//! A `get_parameters` or `describe_parameters` request that names an undeclared parameter gets an
//! empty answer (as rclcpp and rclpy give; `ros2 param get` then prints "Parameter not set");
//! `get_parameter_types` answers `PARAMETER_NOT_SET` for it.

use gap_msgs::Bytes;
use gap_msgs::rcl_interfaces as msg;
use gap_msgs::rcl_interfaces::ParameterType as T;
use ros2_client::parameters::ParameterValue;

/// The built-in parameter of every node.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// One parameter a node declares: its name, default value (which also fixes its type),
/// documentation and whether it may change after start.
///
/// ```
/// use gap_ros::params::ParamDecl;
/// use ros2_client::parameters::ParameterValue;
///
/// let rate = ParamDecl::new("camera_rate", ParameterValue::Double(10.0))
///     .description("Camera frames per second")
///     .constraints("> 0")
///     .read_only();
/// assert!(rate.read_only);
/// // A (name, value) pair is a declaration without a description.
/// let plain: ParamDecl = ("label".to_string(), ParameterValue::String("a".into())).into();
/// assert_eq!(plain.description, "");
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct ParamDecl {
    /// The parameter's name (`camera.rate` for nested YAML keys).
    pub name: String,
    /// The value before the command line is applied; its type is the parameter's type
    /// (`NotSet`: any type).
    pub default: ParameterValue,
    /// What the parameter does (`ros2 param describe`).
    pub description: String,
    /// Constraints in plain words (`"> 0"`, `"one of: half_width, width"`).
    pub additional_constraints: String,
    /// Set at start only (default or command line); every later set is refused.
    pub read_only: bool,
}

impl ParamDecl {
    /// A writable parameter with no description.
    pub fn new(name: impl Into<String>, default: ParameterValue) -> Self {
        ParamDecl {
            name: name.into(),
            default,
            description: String::new(),
            additional_constraints: String::new(),
            read_only: false,
        }
    }

    pub fn description(mut self, text: impl Into<String>) -> Self {
        self.description = text.into();
        self
    }

    pub fn constraints(mut self, text: impl Into<String>) -> Self {
        self.additional_constraints = text.into();
        self
    }

    /// Makes the parameter read-only.
    pub fn read_only(mut self) -> Self {
        self.read_only = true;
        self
    }

    /// The declaration of `use_sim_time` every node has.
    pub fn use_sim_time() -> Self {
        ParamDecl::new(USE_SIM_TIME, ParameterValue::Boolean(false))
            .description("Take the time from the /clock topic instead of the system clock")
    }

    /// Whether the parameter takes values of any type (declared without a value).
    pub fn dynamic_typing(&self) -> bool {
        matches!(self.default, ParameterValue::NotSet)
    }
}

impl From<(String, ParameterValue)> for ParamDecl {
    fn from((name, default): (String, ParameterValue)) -> Self {
        ParamDecl::new(name, default)
    }
}

impl From<(&str, ParameterValue)> for ParamDecl {
    fn from((name, default): (&str, ParameterValue)) -> Self {
        ParamDecl::new(name, default)
    }
}

/// Why a set was refused. The `Display` text is the `reason` of the `SetParametersResult`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SetRefusal {
    #[error("parameter '{name}' cannot be set because it was not declared")]
    Undeclared { name: String },
    #[error("parameter '{name}' cannot be set because it is read-only")]
    ReadOnly { name: String },
    #[error("parameter '{name}' is of type {declared}; setting it to a value of type {given} is not allowed")]
    WrongType { name: String, declared: &'static str, given: &'static str },
    #[error("parameter '{name}' cannot be unset (set to PARAMETER_NOT_SET): it is statically typed")]
    Unset { name: String },
    #[error("parameter '{name}': unknown parameter type code {code}")]
    UnknownType { name: String, code: u8 },
    #[error("parameter '{name}' is not set: {reason}")]
    Rejected { name: String, reason: String },
}

/// The name of a value's type as `ros2 param` prints it (`bool`, `integer`, `double`,
/// `string`, `byte array`, `bool array`, `integer array`, `double array`, `string array`,
/// `not set`).
pub fn type_name(value: &ParameterValue) -> &'static str {
    match value {
        ParameterValue::NotSet => "not set",
        ParameterValue::Boolean(_) => "bool",
        ParameterValue::Integer(_) => "integer",
        ParameterValue::Double(_) => "double",
        ParameterValue::String(_) => "string",
        ParameterValue::ByteArray(_) => "byte array",
        ParameterValue::BooleanArray(_) => "bool array",
        ParameterValue::IntegerArray(_) => "integer array",
        ParameterValue::DoubleArray(_) => "double array",
        ParameterValue::StringArray(_) => "string array",
    }
}

fn same_type(a: &ParameterValue, b: &ParameterValue) -> bool {
    std::mem::discriminant(a) == std::mem::discriminant(b)
}

/// Checks a set of `name` to `value`, given its declaration (`None`: undeclared).
pub fn check_set(name: &str, decl: Option<&ParamDecl>, value: &ParameterValue) -> Result<(), SetRefusal> {
    let Some(decl) = decl else {
        return Err(SetRefusal::Undeclared { name: name.to_string() });
    };
    if decl.read_only {
        return Err(SetRefusal::ReadOnly { name: name.to_string() });
    }
    if matches!(value, ParameterValue::NotSet) {
        return Err(SetRefusal::Unset { name: name.to_string() });
    }
    if !decl.dynamic_typing() && !same_type(&decl.default, value) {
        return Err(SetRefusal::WrongType {
            name: name.to_string(),
            declared: type_name(&decl.default),
            given: type_name(value),
        });
    }
    Ok(())
}

/// The words rcl's YAML reader takes for booleans.
fn rcl_bool(word: &str) -> Option<bool> {
    match word {
        "y" | "Y" | "yes" | "Yes" | "YES" | "true" | "True" | "TRUE" | "on" | "On" | "ON" => Some(true),
        "n" | "N" | "no" | "No" | "NO" | "false" | "False" | "FALSE" | "off" | "Off" | "OFF" => Some(false),
        _ => None,
    }
}

fn is_empty_array(v: &ParameterValue) -> bool {
    match v {
        ParameterValue::ByteArray(a) => a.is_empty(),
        ParameterValue::BooleanArray(a) => a.is_empty(),
        ParameterValue::IntegerArray(a) => a.is_empty(),
        ParameterValue::DoubleArray(a) => a.is_empty(),
        ParameterValue::StringArray(a) => a.is_empty(),
        _ => false,
    }
}

fn empty_like(v: &ParameterValue) -> Option<ParameterValue> {
    Some(match v {
        ParameterValue::ByteArray(_) => ParameterValue::ByteArray(Vec::new()),
        ParameterValue::BooleanArray(_) => ParameterValue::BooleanArray(Vec::new()),
        ParameterValue::IntegerArray(_) => ParameterValue::IntegerArray(Vec::new()),
        ParameterValue::DoubleArray(_) => ParameterValue::DoubleArray(Vec::new()),
        ParameterValue::StringArray(_) => ParameterValue::StringArray(Vec::new()),
        _ => return None,
    })
}

/// The start value of a declared parameter given `from_command_line` (see the module docs for
/// the conversions); `Err` names the declared and the given type.
pub fn initial_value(decl: &ParamDecl, from_command_line: ParameterValue) -> Result<ParameterValue, String> {
    use ParameterValue as P;
    if decl.dynamic_typing() || same_type(&decl.default, &from_command_line) {
        return Ok(from_command_line);
    }
    let converted = match (&decl.default, &from_command_line) {
        (P::Double(_), P::Integer(i)) => Some(P::Double(*i as f64)),
        (P::DoubleArray(_), P::IntegerArray(items)) => Some(P::DoubleArray(items.iter().map(|i| *i as f64).collect())),
        (P::Boolean(_), P::String(s)) => rcl_bool(s.trim()).map(P::Boolean),
        (declared, given) if is_empty_array(given) => empty_like(declared),
        _ => None,
    };
    converted.ok_or_else(|| {
        format!(
            "declared as {}, but the command line gives a {} ({from_command_line:?})",
            type_name(&decl.default),
            type_name(&from_command_line)
        )
    })
}

/// The `rcl_interfaces/msg/ParameterValue` of a value.
pub fn to_msg(value: &ParameterValue) -> msg::ParameterValue {
    use ParameterValue as P;
    let mut m = msg::ParameterValue::default();
    match value {
        P::NotSet => m.r#type = T::PARAMETER_NOT_SET,
        P::Boolean(b) => (m.r#type, m.bool_value) = (T::PARAMETER_BOOL, *b),
        P::Integer(i) => (m.r#type, m.integer_value) = (T::PARAMETER_INTEGER, *i),
        P::Double(d) => (m.r#type, m.double_value) = (T::PARAMETER_DOUBLE, *d),
        P::String(s) => (m.r#type, m.string_value) = (T::PARAMETER_STRING, s.clone()),
        P::ByteArray(a) => (m.r#type, m.byte_array_value) = (T::PARAMETER_BYTE_ARRAY, Bytes(a.clone())),
        P::BooleanArray(a) => (m.r#type, m.bool_array_value) = (T::PARAMETER_BOOL_ARRAY, a.clone()),
        P::IntegerArray(a) => (m.r#type, m.integer_array_value) = (T::PARAMETER_INTEGER_ARRAY, a.clone()),
        P::DoubleArray(a) => (m.r#type, m.double_array_value) = (T::PARAMETER_DOUBLE_ARRAY, a.clone()),
        P::StringArray(a) => (m.r#type, m.string_array_value) = (T::PARAMETER_STRING_ARRAY, a.clone()),
    }
    m
}

/// The value an `rcl_interfaces/msg/ParameterValue` holds; `Err(code)` for an unknown type code.
pub fn from_msg(m: &msg::ParameterValue) -> Result<ParameterValue, u8> {
    use ParameterValue as P;
    Ok(match m.r#type {
        T::PARAMETER_NOT_SET => P::NotSet,
        T::PARAMETER_BOOL => P::Boolean(m.bool_value),
        T::PARAMETER_INTEGER => P::Integer(m.integer_value),
        T::PARAMETER_DOUBLE => P::Double(m.double_value),
        T::PARAMETER_STRING => P::String(m.string_value.clone()),
        T::PARAMETER_BYTE_ARRAY => P::ByteArray(m.byte_array_value.0.clone()),
        T::PARAMETER_BOOL_ARRAY => P::BooleanArray(m.bool_array_value.clone()),
        T::PARAMETER_INTEGER_ARRAY => P::IntegerArray(m.integer_array_value.clone()),
        T::PARAMETER_DOUBLE_ARRAY => P::DoubleArray(m.double_array_value.clone()),
        T::PARAMETER_STRING_ARRAY => P::StringArray(m.string_array_value.clone()),
        code => return Err(code),
    })
}

/// The `ParameterType` code of a value.
pub fn type_code(value: &ParameterValue) -> u8 {
    to_msg(&match value {
        // Only the type matters: avoid copying arrays.
        ParameterValue::String(_) => ParameterValue::String(String::new()),
        ParameterValue::ByteArray(_) => ParameterValue::ByteArray(Vec::new()),
        ParameterValue::BooleanArray(_) => ParameterValue::BooleanArray(Vec::new()),
        ParameterValue::IntegerArray(_) => ParameterValue::IntegerArray(Vec::new()),
        ParameterValue::DoubleArray(_) => ParameterValue::DoubleArray(Vec::new()),
        ParameterValue::StringArray(_) => ParameterValue::StringArray(Vec::new()),
        other => other.clone(),
    })
    .r#type
}

/// The descriptor `describe_parameters` gives for a declared parameter with its current value.
pub fn descriptor(decl: &ParamDecl, current: &ParameterValue) -> msg::ParameterDescriptor {
    msg::ParameterDescriptor {
        name: decl.name.clone(),
        r#type: type_code(current),
        description: decl.description.clone(),
        additional_constraints: decl.additional_constraints.clone(),
        read_only: decl.read_only,
        dynamic_typing: decl.dynamic_typing(),
        floating_point_range: Vec::new(),
        integer_range: Vec::new(),
    }
}

/// A `ListParameters` answer over `names` (sorted), as rclcpp gives it: with no `prefixes`, the
/// names with fewer than `depth` `.` separators (`depth` 0: all); else the names equal to a
/// prefix or under `prefix.` within `depth` further levels. `prefixes` of the result are the
/// distinct parts before the last `.` of the names listed.
pub fn list<'a>(
    names: impl IntoIterator<Item = &'a str>,
    prefixes: &[String],
    depth: u64,
) -> msg::ListParametersResult {
    let within =
        |s: &str| depth == msg::ListParametersRequest::DEPTH_RECURSIVE || (s.matches('.').count() as u64) < depth;
    let mut out = msg::ListParametersResult::default();
    for name in names {
        let all = prefixes.is_empty() && within(name);
        let under = prefixes.iter().any(|p| {
            name == p || name.strip_prefix(p.as_str()).is_some_and(|rest| rest.starts_with('.') && within(rest))
        });
        if all || under {
            out.names.push(name.to_string());
            if let Some((ns, _)) = name.rsplit_once('.')
                && !out.prefixes.iter().any(|p| p == ns)
            {
                out.prefixes.push(ns.to_string());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ParameterValue as P;

    fn decl(v: P) -> ParamDecl {
        ParamDecl::new("p", v)
    }

    #[test]
    fn set_rules() {
        let d = decl(P::Double(1.0));
        assert_eq!(check_set("p", Some(&d), &P::Double(2.0)), Ok(()));
        let e = check_set("p", Some(&d), &P::Integer(2)).unwrap_err();
        assert_eq!(e, SetRefusal::WrongType { name: "p".into(), declared: "double", given: "integer" });
        assert_eq!(
            e.to_string(),
            "parameter 'p' is of type double; setting it to a value of type integer is not allowed"
        );
        let e = check_set("q", None, &P::Integer(1)).unwrap_err();
        assert_eq!(e.to_string(), "parameter 'q' cannot be set because it was not declared");
        let ro = decl(P::Integer(1)).read_only();
        let e = check_set("p", Some(&ro), &P::Integer(1)).unwrap_err();
        assert_eq!(e.to_string(), "parameter 'p' cannot be set because it is read-only");
        assert!(matches!(check_set("p", Some(&d), &P::NotSet), Err(SetRefusal::Unset { .. })));
        // Declared without a value: any type.
        let any = decl(P::NotSet);
        assert_eq!(check_set("p", Some(&any), &P::String("x".into())), Ok(()));
    }

    #[test]
    fn command_line_values_are_converted_to_the_declared_type() {
        assert_eq!(initial_value(&decl(P::Double(1.0)), P::Integer(30)), Ok(P::Double(30.0)));
        assert_eq!(initial_value(&decl(P::Boolean(false)), P::String("yes".into())), Ok(P::Boolean(true)));
        assert_eq!(initial_value(&decl(P::Boolean(true)), P::String("off".into())), Ok(P::Boolean(false)));
        assert_eq!(initial_value(&decl(P::IntegerArray(vec![1])), P::StringArray(vec![])), Ok(P::IntegerArray(vec![])));
        assert_eq!(
            initial_value(&decl(P::DoubleArray(vec![])), P::IntegerArray(vec![1])),
            Ok(P::DoubleArray(vec![1.0]))
        );
        assert_eq!(initial_value(&decl(P::NotSet), P::Integer(1)), Ok(P::Integer(1)));
        let e = initial_value(&decl(P::Integer(1)), P::String("fast".into())).unwrap_err();
        assert!(e.contains("declared as integer, but the command line gives a string"), "{e}");
        assert!(initial_value(&decl(P::Boolean(true)), P::String("maybe".into())).is_err());
    }

    #[test]
    fn message_round_trip() {
        let values = [
            P::NotSet,
            P::Boolean(true),
            P::Integer(-3),
            P::Double(0.5),
            P::String("s".into()),
            P::ByteArray(vec![1, 2]),
            P::BooleanArray(vec![false]),
            P::IntegerArray(vec![1, 2]),
            P::DoubleArray(vec![1.5]),
            P::StringArray(vec!["a".into()]),
        ];
        for (code, v) in values.iter().enumerate() {
            let m = to_msg(v);
            assert_eq!(m.r#type as usize, code, "{v:?}");
            assert_eq!(type_code(v) as usize, code);
            assert_eq!(from_msg(&m).as_ref(), Ok(v));
        }
        let bad = msg::ParameterValue { r#type: 42, ..Default::default() };
        assert_eq!(from_msg(&bad), Err(42));
    }

    #[test]
    fn descriptors_carry_the_declaration() {
        let d = ParamDecl::new("rate", P::Double(1.0)).description("Hz").constraints("> 0").read_only();
        let m = descriptor(&d, &P::Double(2.0));
        assert_eq!((m.name.as_str(), m.r#type, m.description.as_str()), ("rate", T::PARAMETER_DOUBLE, "Hz"));
        assert_eq!((m.additional_constraints.as_str(), m.read_only, m.dynamic_typing), ("> 0", true, false));
        assert!(descriptor(&decl(P::NotSet), &P::Integer(1)).dynamic_typing);
    }

    #[test]
    fn list_matches_rclcpp() {
        let names = ["a", "a.b", "a.b.c", "ab", "use_sim_time", "x.y"];
        let l = |prefixes: &[&str], depth| {
            let prefixes: Vec<String> = prefixes.iter().map(|p| p.to_string()).collect();
            list(names, &prefixes, depth)
        };
        let all = l(&[], 0);
        assert_eq!(all.names, names);
        assert_eq!(all.prefixes, ["a", "a.b", "x"]);
        assert_eq!(l(&[], 1).names, ["a", "ab", "use_sim_time"]);
        assert_eq!(l(&[], 2).names, ["a", "a.b", "ab", "use_sim_time", "x.y"]);
        assert_eq!(l(&["a"], 0).names, ["a", "a.b", "a.b.c"]);
        assert_eq!(l(&["a"], 1).names, ["a"]);
        assert_eq!(l(&["a"], 2).names, ["a", "a.b"]);
        assert_eq!(l(&["x", "ab"], 0).names, ["ab", "x.y"]);
    }
}
