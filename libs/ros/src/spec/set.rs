//! The declared set of a node's parameters with the rules between them, and applying changes:
//! every change is checked whole (types, constraints, read-only, rules) and refused whole.

use super::model::{Mutability, ParamSpec};
use super::values::{ParamValues, ValueError};
use limbact_params::ParamValue;
use std::collections::BTreeMap;
use std::sync::Arc;

/// A rule over several parameters, checked on the candidate values of every change.
pub type RuleFn = dyn Fn(&ParamValues) -> Result<(), RuleError> + Send + Sync;

/// Why a cross-field rule refuses a set of candidate values.
#[derive(Debug, thiserror::Error)]
pub enum RuleError {
    /// a value the rule reads is not declared or not of the type it reads
    #[error(transparent)]
    Value(#[from] ValueError),
    /// the two values of [`ParamSpecSet::rule_less_than`] out of order
    #[error("{lower} ({lower_value}) must be below {upper} ({upper_value})")]
    NotBelow {
        lower: String,
        lower_value: f64,
        upper: String,
        upper_value: f64,
    },
    /// the rule's own check refused the values (typically a library's `validate()` error)
    #[error("{0}")]
    Refused(Box<dyn std::error::Error + Send + Sync>),
}

impl RuleError {
    /// A library's typed refusal as the rule's (`.map_err(RuleError::refused)`).
    pub fn refused(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self::Refused(Box::new(e))
    }
}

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
        check: impl Fn(&ParamValues) -> Result<(), RuleError> + Send + Sync + 'static,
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
                Err(RuleError::NotBelow {
                    lower: lo.clone(),
                    lower_value: a,
                    upper: hi.clone(),
                    upper_value: b,
                })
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

    /// The defaults, checked (a default that breaks its own spec, or a parameter without a
    /// description, is a programming error, reported).
    pub fn defaults(&self) -> Result<ParamValues, Refused> {
        let mut values = BTreeMap::new();
        for s in &self.specs {
            if s.description.trim().is_empty() {
                return Err(Refused {
                    name: s.name.clone(),
                    reason: "has no description (every parameter says what it is)".into(),
                    source_: ValueSource::Default,
                });
            }
            crate::names::validate_parameter_name(&s.name).map_err(|reason| Refused {
                name: s.name.clone(),
                reason: reason.to_string(),
                source_: ValueSource::Default,
            })?;
            let v = s.check(s.default.clone()).map_err(|reason| Refused {
                name: s.name.clone(),
                reason: reason.to_string(),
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
            let v = spec
                .check(value.clone())
                .map_err(|e| refuse(e.to_string()))?;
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
}

#[cfg(test)]
mod tests {
    use super::super::tests::{example_spec, set};
    use super::super::*;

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
    fn a_parameter_without_a_description_is_refused() {
        let spec = example_spec().param(ParamSpec::double("gain", 1.0).live());
        let e = spec.defaults().unwrap_err();
        assert_eq!(
            e.to_string(),
            "default: parameter 'gain' has no description (every parameter says what it is)"
        );
    }

    #[test]
    fn less_than_rule_and_integer_ranges() {
        let spec = ParamSpecSet::new()
            .param(
                ParamSpec::double("u_clamp_min", -10.0)
                    .live()
                    .describe("lower clamp"),
            )
            .param(
                ParamSpec::double("u_clamp_max", 10.0)
                    .live()
                    .describe("upper clamp"),
            )
            .param(
                ParamSpec::integer("n", 3)
                    .int_range(i64::MIN, 5)
                    .live()
                    .describe("a count"),
            )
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
}
