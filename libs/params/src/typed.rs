//! Typed parameter values (ROS 2 parameter types) and dotted-name flattening.

use crate::{node_pattern_matches, ParamsError, ParamsFile};
use serde_norway::{Mapping, Value};

/// A YAML value (or command-line text) that is no ROS 2 parameter value, with the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamValueError {
    #[error("empty value (null) has no parameter type")]
    Null,
    #[error("a mapping is a parameter group, not a value")]
    Mapping,
    #[error("{0} is not a number")]
    NotANumber(String),
    #[error("{0} does not fit a 64-bit signed integer")]
    IntegerRange(String),
    #[error("in a sequence: {0}")]
    InSequence(Box<ParamValueError>),
    #[error("sequence mixes types ({0} and others); arrays must have one element type")]
    MixedSequence(&'static str),
    #[error("nested sequences are not parameter values")]
    NestedSequence,
    /// `-p name:=TEXT` with TEXT that YAML cannot read.
    #[error("'{text}' is not a YAML value: {reason}")]
    NotYaml { text: String, reason: String },
    /// `-p name:=TEXT` with a YAML value that has no parameter type.
    #[error("'{text}': {source}")]
    CommandLine {
        text: String,
        source: Box<ParamValueError>,
    },
}

/// A typed parameter value, as ROS 2 types parameters (`rcl_interfaces/msg/ParameterType`).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    ByteArray(Vec<u8>),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS type name of the value (`double`, `integer array`, …), as `ros2 param` prints it.
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "boolean",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::ByteArray(_) => "byte array",
            ParamValue::BoolArray(_) => "boolean array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
        }
    }

    /// Types a YAML value as rcl does: `true` → bool, `1` → integer, `1.0`/`1e3` → double, text →
    /// string, and homogeneous sequences → arrays (an empty sequence is a string array). A
    /// mapping or a mixed sequence is refused with the reason.
    pub fn from_yaml(value: &Value) -> Result<Self, ParamValueError> {
        match value {
            Value::Bool(b) => Ok(ParamValue::Bool(*b)),
            Value::Number(n) => number(n),
            Value::String(s) => Ok(ParamValue::String(s.clone())),
            Value::Sequence(items) => sequence(items),
            Value::Null => Err(ParamValueError::Null),
            Value::Mapping(_) => Err(ParamValueError::Mapping),
            Value::Tagged(t) => ParamValue::from_yaml(&t.value),
        }
    }

    /// Parses a command-line value (`-p name:=VALUE`) as a YAML scalar or flow sequence.
    pub fn parse_cli(text: &str) -> Result<Self, ParamValueError> {
        let value: Value = serde_norway::from_str(text).map_err(|e| ParamValueError::NotYaml {
            text: text.to_string(),
            reason: e.to_string(),
        })?;
        match value {
            // rcl treats an empty value as an empty string
            Value::Null if text.trim().is_empty() => Ok(ParamValue::String(String::new())),
            other => ParamValue::from_yaml(&other).map_err(|e| ParamValueError::CommandLine {
                text: text.to_string(),
                source: Box::new(e),
            }),
        }
    }

    /// The value as YAML text (for example files and messages).
    pub fn to_yaml_text(&self) -> String {
        fn f(x: f64) -> String {
            if x.is_nan() {
                ".nan".into()
            } else if x.is_infinite() {
                if x > 0.0 {
                    ".inf".into()
                } else {
                    "-.inf".into()
                }
            } else if x == x.trunc() && x.abs() < 1e15 {
                format!("{x:.1}") // keep the '.0': without it YAML reads an integer
            } else if x.abs() < 1e-3 || x.abs() >= 1e15 {
                format!("{x:e}")
            } else {
                format!("{x}")
            }
        }
        fn s(x: &str) -> String {
            // quote whatever YAML would read as something other than this string
            match serde_norway::from_str::<Value>(x) {
                Ok(Value::String(ref back))
                    if back == x && !x.contains(['#', ':', ',', '[', ']', '{', '}']) =>
                {
                    x.to_string()
                }
                _ => format!("{x:?}"),
            }
        }
        fn list<T>(v: &[T], g: impl Fn(&T) -> String) -> String {
            format!("[{}]", v.iter().map(g).collect::<Vec<_>>().join(", "))
        }
        match self {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Integer(i) => i.to_string(),
            ParamValue::Double(x) => f(*x),
            ParamValue::String(x) => s(x),
            ParamValue::ByteArray(v) => list(v, |b| b.to_string()),
            ParamValue::BoolArray(v) => list(v, |b| b.to_string()),
            ParamValue::IntegerArray(v) => list(v, |i| i.to_string()),
            ParamValue::DoubleArray(v) => list(v, |x| f(*x)),
            ParamValue::StringArray(v) => list(v, |x| s(x)),
        }
    }
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, fm: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        fm.write_str(&self.to_yaml_text())
    }
}

fn number(n: &serde_norway::Number) -> Result<ParamValue, ParamValueError> {
    if let Some(i) = n.as_i64() {
        Ok(ParamValue::Integer(i))
    } else if n.is_f64() {
        n.as_f64()
            .map(ParamValue::Double)
            .ok_or_else(|| ParamValueError::NotANumber(n.to_string()))
    } else {
        Err(ParamValueError::IntegerRange(n.to_string()))
    }
}

fn sequence(items: &[Value]) -> Result<ParamValue, ParamValueError> {
    let typed: Vec<ParamValue> = items
        .iter()
        .map(ParamValue::from_yaml)
        .collect::<Result<_, _>>()
        .map_err(|e| ParamValueError::InSequence(Box::new(e)))?;
    let Some(first) = typed.first() else {
        return Ok(ParamValue::StringArray(Vec::new()));
    };
    macro_rules! all {
        ($variant:ident) => {
            typed
                .iter()
                .map(|v| {
                    if let ParamValue::$variant(x) = v {
                        Some(x.clone())
                    } else {
                        None
                    }
                })
                .collect::<Option<Vec<_>>>()
        };
    }
    let mixed = || ParamValueError::MixedSequence(first.type_name());
    match first {
        ParamValue::Bool(_) => all!(Bool).map(ParamValue::BoolArray).ok_or_else(mixed),
        ParamValue::String(_) => all!(String).map(ParamValue::StringArray).ok_or_else(mixed),
        // integers and doubles mixed → doubles, as a list of numbers is meant
        ParamValue::Integer(_) | ParamValue::Double(_) => {
            if let Some(ints) = all!(Integer) {
                return Ok(ParamValue::IntegerArray(ints));
            }
            typed
                .iter()
                .map(|v| match v {
                    ParamValue::Integer(i) => Some(*i as f64),
                    ParamValue::Double(x) => Some(*x),
                    _ => None,
                })
                .collect::<Option<Vec<_>>>()
                .map(ParamValue::DoubleArray)
                .ok_or_else(mixed)
        }
        _ => Err(ParamValueError::NestedSequence),
    }
}

/// Flattens a `ros__parameters` mapping into dotted names (`valve: {underlap_m: …}` →
/// `valve.underlap_m`) with typed values. A key that is not a string, or a value that has no
/// parameter type, is refused with its dotted name.
pub fn flatten(
    params: &Mapping,
) -> Result<std::collections::BTreeMap<String, ParamValue>, (String, String)> {
    fn rec(
        prefix: &str,
        m: &Mapping,
        out: &mut std::collections::BTreeMap<String, ParamValue>,
    ) -> Result<(), (String, String)> {
        for (k, v) in m {
            let key = match k {
                Value::String(s) => s.clone(),
                Value::Number(n) => n.to_string(),
                Value::Bool(b) => b.to_string(),
                other => return Err((prefix.to_string(), format!("key {other:?} is not a name"))),
            };
            let name = if prefix.is_empty() {
                key
            } else {
                format!("{prefix}.{key}")
            };
            match v {
                Value::Mapping(inner) => rec(&name, inner, out)?,
                other => {
                    let value =
                        ParamValue::from_yaml(other).map_err(|e| (name.clone(), e.to_string()))?;
                    out.insert(name, value);
                }
            }
        }
        Ok(())
    }
    let mut out = std::collections::BTreeMap::new();
    rec("", params, &mut out)?;
    Ok(out)
}

impl ParamsFile {
    /// The sections that apply to `fq_node`, in file order, with their (absolute) pattern.
    pub fn sections_for_node<'a>(
        &'a self,
        fq_node: &'a str,
    ) -> impl Iterator<Item = (&'a str, &'a Mapping)> + 'a {
        self.sections
            .iter()
            .filter(move |(p, _)| node_pattern_matches(p, fq_node))
            .map(|(p, m)| (p.as_str(), m))
    }

    /// The typed, flattened parameters of `fq_node` (all applying sections merged in file order).
    pub fn typed_for_node(
        &self,
        fq_node: &str,
    ) -> Result<std::collections::BTreeMap<String, ParamValue>, ParamsError> {
        flatten(&self.for_node(fq_node)).map_err(|(key, reason)| ParamsError::Invalid {
            path: self.path.clone(),
            node: fq_node.to_string(),
            source: crate::DeserializeError {
                parameter: format!("'{key}'"),
                reason,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ParamsFile;

    const TEXT: &str = r#"
/**:
  ros__parameters:
    use_sim_time: true
    valve: { gain_m_per_v: 1.0, u_max_v: 10.0 }
plant_sim:
  ros__parameters:
    valve: { gain_m_per_v: 2.0 }
"#;

    #[test]
    fn values_are_typed_as_rcl_types_them() {
        let v = |t: &str| ParamValue::parse_cli(t).unwrap();
        assert_eq!(v("1"), ParamValue::Integer(1));
        assert_eq!(v("1.0"), ParamValue::Double(1.0));
        assert_eq!(v("7.0e6"), ParamValue::Double(7.0e6));
        assert_eq!(v("true"), ParamValue::Bool(true));
        assert_eq!(v("[1, 2]"), ParamValue::IntegerArray(vec![1, 2]));
        assert_eq!(v("[1, 2.5]"), ParamValue::DoubleArray(vec![1.0, 2.5]));
        assert_eq!(
            v("[a, b]"),
            ParamValue::StringArray(vec!["a".into(), "b".into()])
        );
        assert_eq!(v("pi"), ParamValue::String("pi".into()));
        assert_eq!(v("'1'"), ParamValue::String("1".into()));
        assert_eq!(v(""), ParamValue::String(String::new()));
        assert!(ParamValue::parse_cli("[1, a]")
            .unwrap_err()
            .to_string()
            .contains("mixes types"));
        assert!(ParamValue::parse_cli("{a: 1}")
            .unwrap_err()
            .to_string()
            .contains("mapping"));
    }

    #[test]
    fn yaml_text_round_trips() {
        for v in [
            ParamValue::Double(2.0),
            ParamValue::Double(5.0e-6),
            ParamValue::Integer(-3),
            ParamValue::String("1".into()),
            ParamValue::String("pi".into()),
            ParamValue::String("a: b".into()),
            ParamValue::DoubleArray(vec![1.0, 0.25]),
            ParamValue::StringArray(vec!["x".into(), "true".into()]),
            ParamValue::BoolArray(vec![true]),
        ] {
            assert_eq!(
                ParamValue::parse_cli(&v.to_yaml_text()).unwrap(),
                v,
                "{}",
                v.to_yaml_text()
            );
        }
    }

    #[test]
    fn nested_mappings_flatten_to_dotted_names_with_types() {
        let f = ParamsFile::parse(TEXT, "t.yaml").unwrap();
        let typed = f.typed_for_node("/plant_sim").unwrap();
        assert_eq!(
            typed.get("valve.gain_m_per_v"),
            Some(&ParamValue::Double(2.0))
        );
        assert_eq!(typed.get("use_sim_time"), Some(&ParamValue::Bool(true)));
        let bad = ParamsFile::parse("n: {ros__parameters: {a: {b: [1, x]}}}", "bad.yaml").unwrap();
        let e = bad.typed_for_node("/n").unwrap_err().to_string();
        assert!(
            e.contains("bad.yaml") && e.contains("'a.b'") && e.contains("mixes types"),
            "{e}"
        );
        assert_eq!(f.sections_for_node("/plant_sim").count(), 2);
    }
}
