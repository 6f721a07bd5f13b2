//! What one parameter is: its type, unit, default, constraint, description and whether it may
//! change while the node runs, and the check of one candidate value against it.

use limbact_msgs::rcl_interfaces::parameter_type;
pub use limbact_params::ParamValue;
use std::fmt::Write as _;

/// The type of a parameter (`rcl_interfaces/msg/ParameterType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamType {
    Bool,
    Integer,
    Double,
    String,
    ByteArray,
    BoolArray,
    IntegerArray,
    DoubleArray,
    StringArray,
}

impl ParamType {
    pub fn of(value: &ParamValue) -> Self {
        match value {
            ParamValue::Bool(_) => ParamType::Bool,
            ParamValue::Integer(_) => ParamType::Integer,
            ParamValue::Double(_) => ParamType::Double,
            ParamValue::String(_) => ParamType::String,
            ParamValue::ByteArray(_) => ParamType::ByteArray,
            ParamValue::BoolArray(_) => ParamType::BoolArray,
            ParamValue::IntegerArray(_) => ParamType::IntegerArray,
            ParamValue::DoubleArray(_) => ParamType::DoubleArray,
            ParamValue::StringArray(_) => ParamType::StringArray,
        }
    }
    /// The `ParameterType` code on the wire.
    pub fn code(self) -> u8 {
        match self {
            ParamType::Bool => parameter_type::BOOL,
            ParamType::Integer => parameter_type::INTEGER,
            ParamType::Double => parameter_type::DOUBLE,
            ParamType::String => parameter_type::STRING,
            ParamType::ByteArray => parameter_type::BYTE_ARRAY,
            ParamType::BoolArray => parameter_type::BOOL_ARRAY,
            ParamType::IntegerArray => parameter_type::INTEGER_ARRAY,
            ParamType::DoubleArray => parameter_type::DOUBLE_ARRAY,
            ParamType::StringArray => parameter_type::STRING_ARRAY,
        }
    }
    pub fn name(self) -> &'static str {
        parameter_type::name(self.code())
    }
}

/// Whether a parameter may change while the node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mutability {
    /// Read once at start (defaults, `--params-file`, `-p`); `ros2 param set` is refused.
    ReadOnly,
    /// May be set at run time; the node is told of each change.
    Live,
}

/// Allowed values besides the type.
#[derive(Debug, Clone, PartialEq)]
pub enum Constraint {
    None,
    /// Inclusive bounds for a double (or each element of a double array).
    FloatRange {
        min: f64,
        max: f64,
    },
    /// Inclusive bounds for an integer (or each element of an integer array).
    IntRange {
        min: i64,
        max: i64,
    },
    /// The string must be one of these.
    Choices(Vec<String>),
}

/// One declared parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    pub name: String,
    pub ty: ParamType,
    /// SI unit (`Pa`, `m³/s`, `V/(N·m)`); empty for unit-less values.
    pub unit: String,
    pub default: ParamValue,
    pub constraint: Constraint,
    pub description: String,
    pub mutability: Mutability,
    /// Required length of an array value (e.g. 4 valve edges), if fixed.
    pub array_len: Option<usize>,
}

impl ParamSpec {
    /// A parameter of the type of its default; read-only until [`Self::live`] is called.
    pub fn new(name: impl Into<String>, default: ParamValue) -> Self {
        Self {
            name: name.into(),
            ty: ParamType::of(&default),
            unit: String::new(),
            default,
            constraint: Constraint::None,
            description: String::new(),
            mutability: Mutability::ReadOnly,
            array_len: None,
        }
    }
    pub fn double(name: impl Into<String>, default: f64) -> Self {
        Self::new(name, ParamValue::Double(default))
    }
    pub fn integer(name: impl Into<String>, default: i64) -> Self {
        Self::new(name, ParamValue::Integer(default))
    }
    pub fn bool(name: impl Into<String>, default: bool) -> Self {
        Self::new(name, ParamValue::Bool(default))
    }
    pub fn string(name: impl Into<String>, default: impl Into<String>) -> Self {
        Self::new(name, ParamValue::String(default.into()))
    }
    pub fn double_array(name: impl Into<String>, default: Vec<f64>) -> Self {
        Self::new(name, ParamValue::DoubleArray(default))
    }
    pub fn unit(mut self, unit: impl Into<String>) -> Self {
        self.unit = unit.into();
        self
    }
    pub fn describe(mut self, description: impl Into<String>) -> Self {
        self.description = description.into();
        self
    }
    pub fn live(mut self) -> Self {
        self.mutability = Mutability::Live;
        self
    }
    pub fn read_only(mut self) -> Self {
        self.mutability = Mutability::ReadOnly;
        self
    }
    /// Inclusive bounds; for an integer parameter they are taken as integers.
    pub fn range(mut self, min: f64, max: f64) -> Self {
        self.constraint = match self.ty {
            ParamType::Integer | ParamType::IntegerArray => Constraint::IntRange {
                min: min as i64,
                max: max as i64,
            },
            _ => Constraint::FloatRange { min, max },
        };
        self
    }
    /// Inclusive integer bounds (for integer parameters, without going through `f64`).
    pub fn int_range(mut self, min: i64, max: i64) -> Self {
        self.constraint = Constraint::IntRange { min, max };
        self
    }
    pub fn choices(mut self, choices: &[&str]) -> Self {
        self.constraint = Constraint::Choices(choices.iter().map(|s| s.to_string()).collect());
        self
    }
    pub fn array_len(mut self, len: usize) -> Self {
        self.array_len = Some(len);
        self
    }

    /// Converts `value` to this parameter's type where that loses nothing (an integer for a
    /// double), then checks type, length and constraint. `Err` says why, without the name.
    pub fn check(&self, value: ParamValue) -> Result<ParamValue, CheckError> {
        let value = match (self.ty, value) {
            (ParamType::Double, ParamValue::Integer(i)) if i.unsigned_abs() <= (1 << 53) => {
                ParamValue::Double(i as f64)
            }
            (ParamType::DoubleArray, ParamValue::IntegerArray(v))
                if v.iter().all(|i| i.unsigned_abs() <= (1 << 53)) =>
            {
                ParamValue::DoubleArray(v.into_iter().map(|i| i as f64).collect())
            }
            // an empty YAML list has no element type; take it as this array type
            (ParamType::DoubleArray, ParamValue::StringArray(v)) if v.is_empty() => {
                ParamValue::DoubleArray(Vec::new())
            }
            (ParamType::IntegerArray, ParamValue::StringArray(v)) if v.is_empty() => {
                ParamValue::IntegerArray(Vec::new())
            }
            (ParamType::BoolArray, ParamValue::StringArray(v)) if v.is_empty() => {
                ParamValue::BoolArray(Vec::new())
            }
            (_, v) => v,
        };
        if ParamType::of(&value) != self.ty {
            return Err(CheckError::WrongType {
                want: self.ty.name(),
                got: ParamType::of(&value).name(),
                value: value.to_string(),
            });
        }
        if let Some(n) = self.array_len {
            let len = match &value {
                ParamValue::ByteArray(v) => v.len(),
                ParamValue::BoolArray(v) => v.len(),
                ParamValue::IntegerArray(v) => v.len(),
                ParamValue::DoubleArray(v) => v.len(),
                ParamValue::StringArray(v) => v.len(),
                _ => n,
            };
            if len != n {
                return Err(CheckError::Length { want: n, got: len });
            }
        }
        match (&self.constraint, &value) {
            (Constraint::FloatRange { min, max }, ParamValue::Double(x)) => {
                check_float(*x, *min, *max, &self.unit)?
            }
            (Constraint::FloatRange { min, max }, ParamValue::DoubleArray(v)) => {
                for (i, x) in v.iter().enumerate() {
                    check_float(*x, *min, *max, &self.unit).map_err(|e| CheckError::Element {
                        index: i,
                        source: Box::new(e),
                    })?;
                }
            }
            (Constraint::IntRange { min, max }, ParamValue::Integer(x)) => {
                check_int(*x, *min, *max)?
            }
            (Constraint::IntRange { min, max }, ParamValue::IntegerArray(v)) => {
                for (i, x) in v.iter().enumerate() {
                    check_int(*x, *min, *max).map_err(|e| CheckError::Element {
                        index: i,
                        source: Box::new(e),
                    })?;
                }
            }
            (Constraint::Choices(c), ParamValue::String(s)) if !c.contains(s) => {
                return Err(CheckError::NotAChoice {
                    value: s.clone(),
                    choices: c.clone(),
                });
            }
            (_, ParamValue::Double(x)) if !x.is_finite() => return Err(CheckError::NotFinite(*x)),
            _ => {}
        }
        Ok(value)
    }

    /// Text of the constraint, as shown in `ros2 param describe` and the README.
    pub fn constraint_text(&self) -> String {
        let u = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let mut t = match &self.constraint {
            Constraint::None => String::new(),
            Constraint::FloatRange { min, max } => {
                format!("{} ≤ value ≤ {}{u}", fmt_f(*min), fmt_f(*max))
            }
            Constraint::IntRange { min, max } => format!("{min} ≤ value ≤ {max}{u}"),
            Constraint::Choices(c) => format!("one of: {}", c.join(", ")),
        };
        if let Some(n) = self.array_len {
            if !t.is_empty() {
                t.push_str("; ");
            }
            let _ = write!(t, "{n} elements");
        }
        t
    }
}

fn fmt_f(x: f64) -> String {
    ParamValue::Double(x).to_yaml_text()
}

fn check_float(x: f64, min: f64, max: f64, unit: &str) -> Result<(), CheckError> {
    if !x.is_finite() {
        return Err(CheckError::NotFinite(x));
    }
    if x < min || x > max {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        return Err(CheckError::OutOfRange {
            value: fmt_f(x),
            min: fmt_f(min),
            max: fmt_f(max),
            unit,
        });
    }
    Ok(())
}

fn check_int(x: i64, min: i64, max: i64) -> Result<(), CheckError> {
    if x < min || x > max {
        return Err(CheckError::OutOfRange {
            value: x.to_string(),
            min: min.to_string(),
            max: max.to_string(),
            unit: String::new(),
        });
    }
    Ok(())
}

/// Why a value does not fit its parameter's spec (the text follows the parameter's name in a
/// refusal: "parameter 'kp' -1.0 is outside [0.0, 10.0] V/(N·m)").
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckError {
    #[error("is of type {want}, cannot be set to a {got} ({value})")]
    WrongType {
        want: &'static str,
        got: &'static str,
        value: String,
    },
    #[error("must have {want} elements, got {got}")]
    Length { want: usize, got: usize },
    #[error("element {index}: {source}")]
    Element {
        index: usize,
        source: Box<CheckError>,
    },
    #[error("{value} is outside [{min}, {max}]{unit}")]
    OutOfRange {
        value: String,
        min: String,
        max: String,
        /// empty, or the unit with a leading space
        unit: String,
    },
    #[error("'{value}' is not one of: {}", choices.join(", "))]
    NotAChoice { value: String, choices: Vec<String> },
    #[error("{0} is not a finite number")]
    NotFinite(f64),
}
