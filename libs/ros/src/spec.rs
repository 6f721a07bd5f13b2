//! The declarative parameter spec of a node: declared once, it drives declaration (defaults,
//! file and command-line overrides), validation of every change (types, ranges, choices,
//! read-only, cross-field rules, the whole set or nothing), `describe_parameters`, the README
//! table and the example YAML file.
//!
//! ```
//! use limbact_ros::spec::{ParamSpec, ParamSpecSet};
//! let spec = ParamSpecSet::new()
//!     .param(ParamSpec::double("kp_v_per_nm", 0.05).unit("V/(N·m)").range(0.0, 10.0).live()
//!         .describe("proportional gain of the torque loop"))
//!     .param(ParamSpec::double("u_clamp_min_v", -10.0).unit("V").live().describe("lowest valve command"))
//!     .param(ParamSpec::double("u_clamp_max_v", 10.0).unit("V").live().describe("highest valve command"))
//!     .param(ParamSpec::string("mode", "pi").choices(&["pi", "pid"]).describe("control law"))
//!     .rule("u_clamp_min_v < u_clamp_max_v", |v| {
//!         let (lo, hi) = (v.f64("u_clamp_min_v")?, v.f64("u_clamp_max_v")?);
//!         if lo < hi { Ok(()) } else { Err(format!("u_clamp_min_v ({lo}) must be below u_clamp_max_v ({hi})")) }
//!     });
//! let values = spec.defaults().unwrap();
//! assert_eq!(values.f64("kp_v_per_nm").unwrap(), 0.05);
//! ```

use limbact_msgs::rcl_interfaces::{
    parameter_type, FloatingPointRange, IntegerRange, ParameterDescriptor,
};
pub use limbact_params::ParamValue;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::Arc;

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
    /// double), then checks type, length and constraint. `Err` is the reason, without the name.
    pub fn check(&self, value: ParamValue) -> Result<ParamValue, String> {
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
            return Err(format!(
                "is of type {}, cannot be set to a {} ({value})",
                self.ty.name(),
                ParamType::of(&value).name()
            ));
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
                return Err(format!("must have {n} elements, got {len}"));
            }
        }
        match (&self.constraint, &value) {
            (Constraint::FloatRange { min, max }, ParamValue::Double(x)) => {
                check_float(*x, *min, *max, &self.unit)?
            }
            (Constraint::FloatRange { min, max }, ParamValue::DoubleArray(v)) => {
                for (i, x) in v.iter().enumerate() {
                    check_float(*x, *min, *max, &self.unit)
                        .map_err(|e| format!("element {i}: {e}"))?;
                }
            }
            (Constraint::IntRange { min, max }, ParamValue::Integer(x)) => {
                check_int(*x, *min, *max)?
            }
            (Constraint::IntRange { min, max }, ParamValue::IntegerArray(v)) => {
                for (i, x) in v.iter().enumerate() {
                    check_int(*x, *min, *max).map_err(|e| format!("element {i}: {e}"))?;
                }
            }
            (Constraint::Choices(c), ParamValue::String(s)) if !c.contains(s) => {
                return Err(format!("'{s}' is not one of: {}", c.join(", ")));
            }
            (_, ParamValue::Double(x)) if !x.is_finite() => {
                return Err(format!("{x} is not a finite number"))
            }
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

fn check_float(x: f64, min: f64, max: f64, unit: &str) -> Result<(), String> {
    if !x.is_finite() {
        return Err(format!("{x} is not a finite number"));
    }
    if x < min || x > max {
        let u = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        return Err(format!(
            "{} is outside [{}, {}]{u}",
            fmt_f(x),
            fmt_f(min),
            fmt_f(max)
        ));
    }
    Ok(())
}

fn check_int(x: i64, min: i64, max: i64) -> Result<(), String> {
    if x < min || x > max {
        return Err(format!("{x} is outside [{min}, {max}]"));
    }
    Ok(())
}

/// A rule over several parameters, checked on the candidate values of every change.
pub type RuleFn = dyn Fn(&ParamValues) -> Result<(), String> + Send + Sync;

#[derive(Clone)]
pub struct CrossRule {
    pub description: String,
    pub check: Arc<RuleFn>,
}

impl std::fmt::Debug for CrossRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CrossRule({})", self.description)
    }
}

/// Where an initial value came from, for error messages.
#[derive(Debug, Clone, PartialEq)]
pub enum ValueSource {
    Default,
    File(std::path::PathBuf),
    CommandLine,
    Service,
}

impl std::fmt::Display for ValueSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ValueSource::Default => f.write_str("default"),
            ValueSource::File(p) => write!(f, "{}", p.display()),
            ValueSource::CommandLine => f.write_str("command line (-p)"),
            ValueSource::Service => f.write_str("set request"),
        }
    }
}

/// A refused parameter change: which parameter and why. Nothing was changed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_}: parameter '{name}' {reason}")]
pub struct Refused {
    pub name: String,
    pub reason: String,
    pub source_: ValueSource,
}

/// The set of declared parameters and the rules between them.
#[derive(Debug, Clone, Default)]
pub struct ParamSpecSet {
    specs: Vec<ParamSpec>,
    rules: Vec<CrossRule>,
}

impl ParamSpecSet {
    pub fn new() -> Self {
        Self::default()
    }
    /// Adds a parameter. A second declaration of the same name replaces the first.
    pub fn param(mut self, spec: ParamSpec) -> Self {
        self.specs.retain(|s| s.name != spec.name);
        self.specs.push(spec);
        self
    }
    /// Adds a cross-field rule: `check` sees the candidate values and says why they are refused.
    pub fn rule(
        mut self,
        description: impl Into<String>,
        check: impl Fn(&ParamValues) -> Result<(), String> + Send + Sync + 'static,
    ) -> Self {
        self.rules.push(CrossRule {
            description: description.into(),
            check: Arc::new(check),
        });
        self
    }
    /// The common rule `lower < upper` between two double parameters (e.g. clamp limits).
    pub fn rule_less_than(self, lower: &str, upper: &str) -> Self {
        let (lo, hi) = (lower.to_string(), upper.to_string());
        self.rule(format!("{lower} < {upper}"), move |v| {
            let (a, b) = (v.f64(&lo)?, v.f64(&hi)?);
            if a < b {
                Ok(())
            } else {
                Err(format!("{lo} ({a}) must be below {hi} ({b})"))
            }
        })
    }
    pub fn specs(&self) -> &[ParamSpec] {
        &self.specs
    }
    pub fn rules(&self) -> &[CrossRule] {
        &self.rules
    }
    pub fn get(&self, name: &str) -> Option<&ParamSpec> {
        self.specs.iter().find(|s| s.name == name)
    }

    /// The defaults, checked (a default that breaks its own spec is a programming error, reported).
    pub fn defaults(&self) -> Result<ParamValues, Refused> {
        let mut values = BTreeMap::new();
        for s in &self.specs {
            crate::names::validate_parameter_name(&s.name).map_err(|reason| Refused {
                name: s.name.clone(),
                reason,
                source_: ValueSource::Default,
            })?;
            let v = s.check(s.default.clone()).map_err(|reason| Refused {
                name: s.name.clone(),
                reason,
                source_: ValueSource::Default,
            })?;
            values.insert(s.name.clone(), v);
        }
        let values = ParamValues(values);
        self.check_rules(&values, ValueSource::Default)?;
        Ok(values)
    }

    /// Applies `changes` to `current` and returns the new values and the names whose value
    /// changed, or refuses the whole set. `initial` allows read-only parameters to be set
    /// (start-up overrides); unknown names are always refused.
    pub fn apply(
        &self,
        current: &ParamValues,
        changes: &[(String, ParamValue)],
        source: ValueSource,
        initial: bool,
    ) -> Result<(ParamValues, Vec<String>), Refused> {
        let sourced: Vec<(String, ParamValue, ValueSource)> = changes
            .iter()
            .map(|(n, v)| (n.clone(), v.clone(), source.clone()))
            .collect();
        self.apply_sourced(current, &sourced, source, initial)
    }

    /// Like [`Self::apply`], each change with its own source (for start-up values from several
    /// files and the command line); a broken rule is reported against `rules_source`.
    pub fn apply_sourced(
        &self,
        current: &ParamValues,
        changes: &[(String, ParamValue, ValueSource)],
        rules_source: ValueSource,
        initial: bool,
    ) -> Result<(ParamValues, Vec<String>), Refused> {
        let mut next = current.clone();
        let mut changed = Vec::new();
        for (name, value, source) in changes {
            let refuse = |reason: String| Refused {
                name: name.clone(),
                reason,
                source_: source.clone(),
            };
            let spec = self.get(name).ok_or_else(|| {
                refuse(format!(
                    "is not declared (declared: {})",
                    self.names().join(", ")
                ))
            })?;
            if !initial && spec.mutability == Mutability::ReadOnly {
                return Err(refuse("is read-only: it is read at start only; set it with --params-file or -p and restart the node".into()));
            }
            let v = spec.check(value.clone()).map_err(refuse)?;
            if current.0.get(name) != Some(&v) && !changed.contains(name) {
                changed.push(name.clone());
            }
            next.0.insert(name.clone(), v);
        }
        changed.retain(|n| current.0.get(n) != next.0.get(n));
        self.check_rules(&next, rules_source)?;
        Ok((next, changed))
    }

    fn check_rules(&self, values: &ParamValues, source: ValueSource) -> Result<(), Refused> {
        for r in &self.rules {
            (r.check)(values).map_err(|reason| Refused {
                name: r.description.clone(),
                reason: format!("rule broken: {reason}"),
                source_: source.clone(),
            })?;
        }
        Ok(())
    }

    pub fn names(&self) -> Vec<String> {
        self.specs.iter().map(|s| s.name.clone()).collect()
    }

    /// The `describe_parameters` answer for one name (`None` if it is not declared).
    pub fn descriptor(&self, name: &str) -> Option<ParameterDescriptor> {
        let s = self.get(name)?;
        let mut description = s.description.clone();
        if !s.unit.is_empty() {
            let _ = write!(description, " [{}]", s.unit);
        }
        let mut constraints = s.constraint_text();
        for r in self
            .rules
            .iter()
            .filter(|r| rule_mentions(&r.description, name))
        {
            if !constraints.is_empty() {
                constraints.push_str("; ");
            }
            constraints.push_str(&r.description);
        }
        let (fr, ir) = match (&s.constraint, s.ty) {
            (Constraint::FloatRange { min, max }, ParamType::Double) => (
                vec![FloatingPointRange {
                    from_value: *min,
                    to_value: *max,
                    step: 0.0,
                }],
                vec![],
            ),
            (Constraint::IntRange { min, max }, ParamType::Integer) => (
                vec![],
                vec![IntegerRange {
                    from_value: *min,
                    to_value: *max,
                    step: 0,
                }],
            ),
            _ => (vec![], vec![]),
        };
        Some(ParameterDescriptor {
            name: s.name.clone(),
            type_: s.ty.code(),
            description,
            additional_constraints: constraints,
            read_only: s.mutability == Mutability::ReadOnly,
            dynamic_typing: false,
            floating_point_range: fr,
            integer_range: ir,
        })
    }

    /// A Markdown table of the parameters, for a node's README.
    pub fn markdown_table(&self) -> String {
        let mut t = String::from("| parameter | type | unit | default | allowed | changeable | description |\n| --- | --- | --- | --- | --- | --- | --- |\n");
        for s in &self.specs {
            let _ = writeln!(
                t,
                "| `{}` | {} | {} | `{}` | {} | {} | {} |",
                s.name,
                s.ty.name(),
                if s.unit.is_empty() {
                    "–".to_string()
                } else {
                    s.unit.clone()
                },
                s.default,
                if s.constraint_text().is_empty() {
                    "–".to_string()
                } else {
                    s.constraint_text()
                },
                if s.mutability == Mutability::Live {
                    "live"
                } else {
                    "at start"
                },
                s.description.replace('|', "\\|"),
            );
        }
        if !self.rules.is_empty() {
            t.push_str("\nRules between parameters: ");
            t.push_str(
                &self
                    .rules
                    .iter()
                    .map(|r| format!("`{}`", r.description))
                    .collect::<Vec<_>>()
                    .join(", "),
            );
            t.push('\n');
        }
        t
    }

    /// An example parameter file holding every default, nested by the dotted names, each with
    /// its description, unit and allowed values as a comment. It loads back to the defaults.
    pub fn example_yaml(&self, node_key: &str) -> String {
        let mut out = format!("{node_key}:\n  ros__parameters:\n");
        let mut open: Vec<String> = Vec::new();
        let mut specs: Vec<&ParamSpec> = self.specs.iter().collect();
        specs.sort_by(|a, b| a.name.cmp(&b.name));
        for s in specs {
            let parts: Vec<&str> = s.name.split('.').collect();
            let (groups, leaf) = parts.split_at(parts.len() - 1);
            let common = open
                .iter()
                .zip(groups)
                .take_while(|(a, b)| a.as_str() == **b)
                .count();
            open.truncate(common);
            for g in &groups[common..] {
                let _ = writeln!(out, "{}{g}:", "  ".repeat(2 + open.len()));
                open.push(g.to_string());
            }
            let mut comment = s.description.clone();
            if !s.unit.is_empty() {
                let _ = write!(comment, " [{}]", s.unit);
            }
            if !s.constraint_text().is_empty() {
                let _ = write!(comment, " ({})", s.constraint_text());
            }
            if s.mutability == Mutability::Live {
                comment.push_str(" (live)");
            }
            let _ = writeln!(
                out,
                "{}{}: {}  # {}",
                "  ".repeat(2 + open.len()),
                leaf[0],
                s.default,
                comment.trim()
            );
        }
        out
    }
}

/// True when a rule's description names the parameter as a whole word.
fn rule_mentions(description: &str, name: &str) -> bool {
    description
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '.'))
        .any(|w| w == name)
}

/// A typed, complete set of parameter values.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamValues(pub(crate) BTreeMap<String, ParamValue>);

impl ParamValues {
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.0.get(name)
    }
    pub fn iter(&self) -> impl Iterator<Item = (&String, &ParamValue)> {
        self.0.iter()
    }
    fn typed<T>(
        &self,
        name: &str,
        want: &str,
        f: impl Fn(&ParamValue) -> Option<T>,
    ) -> Result<T, String> {
        let v = self
            .0
            .get(name)
            .ok_or_else(|| format!("parameter '{name}' is not declared"))?;
        f(v).ok_or_else(|| format!("parameter '{name}' is a {}, not a {want}", v.type_name()))
    }
    pub fn f64(&self, name: &str) -> Result<f64, String> {
        self.typed(name, "double", |v| {
            if let ParamValue::Double(x) = v {
                Some(*x)
            } else {
                None
            }
        })
    }
    pub fn i64(&self, name: &str) -> Result<i64, String> {
        self.typed(name, "integer", |v| {
            if let ParamValue::Integer(x) = v {
                Some(*x)
            } else {
                None
            }
        })
    }
    pub fn bool(&self, name: &str) -> Result<bool, String> {
        self.typed(name, "boolean", |v| {
            if let ParamValue::Bool(x) = v {
                Some(*x)
            } else {
                None
            }
        })
    }
    pub fn str(&self, name: &str) -> Result<String, String> {
        self.typed(name, "string", |v| {
            if let ParamValue::String(x) = v {
                Some(x.clone())
            } else {
                None
            }
        })
    }
    pub fn f64_array(&self, name: &str) -> Result<Vec<f64>, String> {
        self.typed(name, "double array", |v| {
            if let ParamValue::DoubleArray(x) = v {
                Some(x.clone())
            } else {
                None
            }
        })
    }
    pub fn i64_array(&self, name: &str) -> Result<Vec<i64>, String> {
        self.typed(name, "integer array", |v| {
            if let ParamValue::IntegerArray(x) = v {
                Some(x.clone())
            } else {
                None
            }
        })
    }
    pub fn string_array(&self, name: &str) -> Result<Vec<String>, String> {
        self.typed(name, "string array", |v| {
            if let ParamValue::StringArray(x) = v {
                Some(x.clone())
            } else {
                None
            }
        })
    }
    /// The values under a group as a YAML mapping with the group prefix removed
    /// (`valve.underlap_m` → `underlap_m` for group `valve`), for deserializing into a struct.
    pub fn group_yaml(&self, group: &str) -> serde_norway::Mapping {
        let mut root = serde_norway::Mapping::new();
        let prefix = if group.is_empty() {
            String::new()
        } else {
            format!("{group}.")
        };
        for (name, v) in &self.0 {
            let Some(rest) = name.strip_prefix(&prefix) else {
                continue;
            };
            let parts: Vec<&str> = rest.split('.').collect();
            let mut m = &mut root;
            for p in &parts[..parts.len() - 1] {
                let key = serde_norway::Value::String(p.to_string());
                if !matches!(m.get(&key), Some(serde_norway::Value::Mapping(_))) {
                    m.insert(
                        key.clone(),
                        serde_norway::Value::Mapping(Default::default()),
                    );
                }
                match m.get_mut(&key) {
                    Some(serde_norway::Value::Mapping(inner)) => m = inner,
                    _ => unreachable!("inserted above"),
                }
            }
            m.insert(
                serde_norway::Value::String(parts[parts.len() - 1].to_string()),
                to_yaml(v),
            );
        }
        root
    }
    /// Deserializes the parameters under `group` (or all with `""`) into a struct.
    pub fn deserialize_group<T: serde::de::DeserializeOwned>(
        &self,
        group: &str,
    ) -> Result<T, String> {
        serde_norway::from_value(serde_norway::Value::Mapping(self.group_yaml(group)))
            .map_err(|e| format!("parameters '{group}': {e}"))
    }
}

fn to_yaml(v: &ParamValue) -> serde_norway::Value {
    use serde_norway::Value as Y;
    match v {
        ParamValue::Bool(b) => Y::Bool(*b),
        ParamValue::Integer(i) => Y::Number((*i).into()),
        ParamValue::Double(x) => Y::Number((*x).into()),
        ParamValue::String(s) => Y::String(s.clone()),
        ParamValue::ByteArray(v) => {
            Y::Sequence(v.iter().map(|b| Y::Number((*b as i64).into())).collect())
        }
        ParamValue::BoolArray(v) => Y::Sequence(v.iter().map(|b| Y::Bool(*b)).collect()),
        ParamValue::IntegerArray(v) => {
            Y::Sequence(v.iter().map(|i| Y::Number((*i).into())).collect())
        }
        ParamValue::DoubleArray(v) => {
            Y::Sequence(v.iter().map(|x| Y::Number((*x).into())).collect())
        }
        ParamValue::StringArray(v) => Y::Sequence(v.iter().map(|s| Y::String(s.clone())).collect()),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn example_spec() -> ParamSpecSet {
        ParamSpecSet::new()
            .param(
                ParamSpec::double("kp", 0.5)
                    .unit("V/(N·m)")
                    .range(0.0, 10.0)
                    .live()
                    .describe("proportional gain"),
            )
            .param(
                ParamSpec::double("limits.u_min_v", -10.0)
                    .unit("V")
                    .live()
                    .describe("lowest valve command"),
            )
            .param(
                ParamSpec::double("limits.u_max_v", 10.0)
                    .unit("V")
                    .live()
                    .describe("highest valve command"),
            )
            .param(
                ParamSpec::integer("rate_hz", 1000)
                    .unit("Hz")
                    .range(1.0, 10000.0)
                    .describe("loop rate"),
            )
            .param(
                ParamSpec::string("mode", "pi")
                    .choices(&["pi", "pid"])
                    .live()
                    .describe("control law"),
            )
            .param(
                ParamSpec::double_array("valve.underlap_m", vec![5e-6; 4])
                    .unit("m")
                    .array_len(4)
                    .range(0.0, 1e-3)
                    .describe("underlap per edge"),
            )
            .rule("limits.u_min_v < limits.u_max_v", |v| {
                let (lo, hi) = (v.f64("limits.u_min_v")?, v.f64("limits.u_max_v")?);
                if lo < hi {
                    Ok(())
                } else {
                    Err(format!(
                        "limits.u_min_v ({lo}) must be below limits.u_max_v ({hi})"
                    ))
                }
            })
    }

    fn set(name: &str, v: ParamValue) -> (String, ParamValue) {
        (name.to_string(), v)
    }

    #[test]
    fn a_set_is_validated_whole() {
        let spec = example_spec();
        let cur = spec.defaults().unwrap();
        let (next, changed) = spec
            .apply(
                &cur,
                &[
                    set("kp", ParamValue::Double(1.0)),
                    set("mode", ParamValue::String("pid".into())),
                ],
                ValueSource::Service,
                false,
            )
            .unwrap();
        assert_eq!(next.f64("kp").unwrap(), 1.0);
        assert_eq!(changed, vec!["kp", "mode"]);
        // one bad value: nothing changes and the reason names it
        let e = spec
            .apply(
                &cur,
                &[
                    set("kp", ParamValue::Double(2.0)),
                    set("mode", ParamValue::String("bang".into())),
                ],
                ValueSource::Service,
                false,
            )
            .unwrap_err();
        assert_eq!(e.name, "mode");
        assert!(e.reason.contains("not one of: pi, pid"), "{e}");
        let e = spec
            .apply(
                &cur,
                &[set("kp", ParamValue::Double(-1.0))],
                ValueSource::Service,
                false,
            )
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("'kp' -1.0 is outside [0.0, 10.0] V/(N·m)"),
            "{e}"
        );
        let e = spec
            .apply(
                &cur,
                &[set("kp", ParamValue::String("x".into()))],
                ValueSource::Service,
                false,
            )
            .unwrap_err();
        assert!(
            e.reason
                .contains("is of type double, cannot be set to a string"),
            "{e}"
        );
        let e = spec
            .apply(
                &cur,
                &[set("rate_hz", ParamValue::Integer(500))],
                ValueSource::Service,
                false,
            )
            .unwrap_err();
        assert!(e.reason.contains("read-only"), "{e}");
        let e = spec
            .apply(
                &cur,
                &[set("nope", ParamValue::Integer(1))],
                ValueSource::Service,
                false,
            )
            .unwrap_err();
        assert!(e.reason.contains("not declared"), "{e}");
        // read-only may be set at start
        let (next, _) = spec
            .apply(
                &cur,
                &[set("rate_hz", ParamValue::Integer(500))],
                ValueSource::CommandLine,
                true,
            )
            .unwrap();
        assert_eq!(next.i64("rate_hz").unwrap(), 500);
    }

    #[test]
    fn cross_field_rules_see_the_candidate_set() {
        let spec = example_spec();
        let cur = spec.defaults().unwrap();
        let e = spec
            .apply(
                &cur,
                &[set("limits.u_min_v", ParamValue::Double(20.0))],
                ValueSource::Service,
                false,
            )
            .unwrap_err();
        assert_eq!(e.name, "limits.u_min_v < limits.u_max_v");
        assert!(e.reason.contains("must be below"), "{e}");
        // moving both at once is fine even though either alone would break the rule
        let ok = spec.apply(
            &cur,
            &[
                set("limits.u_max_v", ParamValue::Double(30.0)),
                set("limits.u_min_v", ParamValue::Double(20.0)),
            ],
            ValueSource::Service,
            false,
        );
        assert!(ok.is_ok());
    }

    #[test]
    fn integers_are_accepted_for_doubles_and_array_lengths_are_checked() {
        let spec = example_spec();
        let cur = spec.defaults().unwrap();
        let (next, _) = spec
            .apply(
                &cur,
                &[set("kp", ParamValue::Integer(2))],
                ValueSource::Service,
                false,
            )
            .unwrap();
        assert_eq!(next.get("kp"), Some(&ParamValue::Double(2.0)));
        let e = spec
            .apply(
                &cur,
                &[set(
                    "valve.underlap_m",
                    ParamValue::DoubleArray(vec![0.0; 3]),
                )],
                ValueSource::File("p.yaml".into()),
                true,
            )
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("p.yaml: parameter 'valve.underlap_m' must have 4 elements"),
            "{e}"
        );
        let e = spec
            .apply(
                &cur,
                &[set(
                    "valve.underlap_m",
                    ParamValue::DoubleArray(vec![0.0, 0.0, 0.0, 1.0]),
                )],
                ValueSource::Service,
                true,
            )
            .unwrap_err();
        assert!(e.reason.contains("element 3"), "{e}");
    }

    #[test]
    fn descriptors_carry_description_unit_ranges_and_rules() {
        let spec = example_spec();
        let d = spec.descriptor("kp").unwrap();
        assert_eq!(d.type_, parameter_type::DOUBLE);
        assert_eq!(d.description, "proportional gain [V/(N·m)]");
        assert_eq!(
            d.floating_point_range,
            vec![FloatingPointRange {
                from_value: 0.0,
                to_value: 10.0,
                step: 0.0
            }]
        );
        assert!(!d.read_only);
        let d = spec.descriptor("rate_hz").unwrap();
        assert!(d.read_only);
        assert_eq!(
            d.integer_range,
            vec![IntegerRange {
                from_value: 1,
                to_value: 10000,
                step: 0
            }]
        );
        let d = spec.descriptor("limits.u_min_v").unwrap();
        assert!(
            d.additional_constraints
                .contains("limits.u_min_v < limits.u_max_v"),
            "{d:?}"
        );
        assert!(spec.descriptor("nope").is_none());
    }

    #[test]
    fn example_yaml_loads_back_to_the_defaults() {
        let spec = example_spec();
        let yaml = spec.example_yaml("/**");
        let file = limbact_params::ParamsFile::parse(&yaml, "example.yaml").unwrap();
        let typed = file.typed_for_node("/any").unwrap();
        let changes: Vec<_> = typed.into_iter().collect();
        let (values, _) = spec
            .apply(
                &spec.defaults().unwrap(),
                &changes,
                ValueSource::Default,
                true,
            )
            .unwrap();
        assert_eq!(values, spec.defaults().unwrap());
        assert_eq!(changes.len(), spec.specs().len(), "{yaml}");
        assert!(
            yaml.contains("    limits:\n      u_max_v: 10.0  # highest valve command [V] (live)"),
            "{yaml}"
        );
    }

    #[test]
    fn readme_table_lists_every_parameter() {
        let t = example_spec().markdown_table();
        assert!(t.contains("| `kp` | double | V/(N·m) | `0.5` | 0.0 ≤ value ≤ 10.0 V/(N·m) | live | proportional gain |"), "{t}");
        assert!(
            t.contains("| `rate_hz` | integer | Hz | `1000` | 1 ≤ value ≤ 10000 Hz | at start |"),
            "{t}"
        );
        assert!(
            t.contains("Rules between parameters: `limits.u_min_v < limits.u_max_v`"),
            "{t}"
        );
    }

    #[test]
    fn less_than_rule_and_integer_ranges() {
        let spec = ParamSpecSet::new()
            .param(ParamSpec::double("u_clamp_min", -10.0).live())
            .param(ParamSpec::double("u_clamp_max", 10.0).live())
            .param(ParamSpec::integer("n", 3).int_range(i64::MIN, 5).live())
            .rule_less_than("u_clamp_min", "u_clamp_max");
        let cur = spec.defaults().unwrap();
        let e = spec
            .apply(
                &cur,
                &[set("u_clamp_max", ParamValue::Double(-20.0))],
                ValueSource::Service,
                false,
            )
            .unwrap_err();
        assert_eq!(e.name, "u_clamp_min < u_clamp_max");
        assert_eq!(
            e.reason,
            "rule broken: u_clamp_min (-10) must be below u_clamp_max (-20)"
        );
        assert!(spec
            .apply(
                &cur,
                &[set("n", ParamValue::Integer(6))],
                ValueSource::Service,
                false
            )
            .is_err());
        assert!(spec
            .apply(
                &cur,
                &[set("n", ParamValue::Integer(i64::MIN))],
                ValueSource::Service,
                false
            )
            .is_ok());
        assert!(spec
            .descriptor("u_clamp_max")
            .unwrap()
            .additional_constraints
            .contains("u_clamp_min < u_clamp_max"));
    }

    #[test]
    fn groups_deserialize_into_structs() {
        #[derive(serde::Deserialize)]
        struct Limits {
            u_min_v: f64,
            u_max_v: f64,
        }
        let v = example_spec().defaults().unwrap();
        let l: Limits = v.deserialize_group("limits").unwrap();
        assert_eq!((l.u_min_v, l.u_max_v), (-10.0, 10.0));
        assert!(v
            .f64("mode")
            .unwrap_err()
            .contains("is a string, not a double"));
    }
}
