//! What each parameter is, written once, next to its field: the doc comment is the description,
//! `#[param(...)]` gives the unit, an inclusive range and whether it may change while a node runs;
//! an enum's allowed values are its serde names. `#[derive(ParamDoc)]` turns that into a list of
//! [`Leaf`]s (dotted names as in a ROS 2 parameter file), from which the nodes build their ROS
//! parameter descriptors, validation, example YAML and `docs/parameters.md`. No DDS here.
//!
//! ```
//! use limbact_param_doc::{leaves_of, ParamDoc};
//! use serde::{Deserialize, Serialize};
//!
//! #[derive(Clone, Copy, Serialize, Deserialize, ParamDoc)]
//! #[serde(rename_all = "snake_case")]
//! pub enum Law { Pi, PiWithFeedforward }
//!
//! #[derive(Serialize, Deserialize, ParamDoc)]
//! #[param(live)] // every field may change at run time unless it says otherwise
//! pub struct Loop {
//!     /// control law
//!     pub law: Law,
//!     /// proportional gain
//!     #[param(unit = "V/(N·m)", min = 0.0, max = 10.0)]
//!     pub p: f64,
//!     /// controller period T
//!     #[param(unit = "s", read_only)]
//!     pub period_s: f64,
//! }
//!
//! let leaves = leaves_of::<Loop>();
//! assert_eq!(leaves[0].name, "law");
//! assert_eq!(leaves[0].choices, ["pi", "pi_with_feedforward"]);
//! assert_eq!((leaves[1].unit.as_str(), leaves[1].range), ("V/(N·m)", Some((0.0, 10.0))));
//! assert!(leaves[1].live && !leaves[2].live);
//! assert_eq!("pi_with_feedforward".parse::<Law>().ok().map(|l| l.to_string()).as_deref(), Some("pi_with_feedforward"));
//! ```
//!
//! Attributes on a field: `unit = "…"`, `min = …, max = …` (both or neither), `live` or
//! `read_only`, and, on a field whose type is itself a parameter struct, `leaf("name", unit = …,
//! min = …, max = …, description = …)` to say what a shared struct's leaf means where it is used
//! (a PID's `p` is in V/(N·m) in one loop and in N·m/rad in another). On the struct, `live` or
//! `read_only` sets the default of its fields; a nested struct inherits its field's setting;
//! without any, a parameter is read-only. A field without a doc comment does not compile:
//!
//! ```compile_fail
//! #[derive(serde::Serialize, limbact_param_doc::ParamDoc)]
//! pub struct Undocumented {
//!     pub gain: f64,
//! }
//! ```

pub use limbact_param_doc_derive::ParamDoc;

// the derive names this crate by its path, also in this crate's own tests
extern crate self as limbact_param_doc;

#[doc(hidden)]
pub mod __private {
    pub use serde_json;
}

/// What the code says about one field where it is used (built by the derive).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FieldMeta {
    pub description: String,
    pub unit: Option<String>,
    pub range: Option<(f64, f64)>,
    pub live: Option<bool>,
    /// What the field's own leaves mean here, by their path below it (`p`, `pressure_pi.p`).
    pub overrides: Vec<(String, FieldMeta)>,
}

impl FieldMeta {
    /// What a group of parameters means where a node uses it, e.g.
    /// `FieldMeta::default().leaf("rearm_window", FieldMeta::default().with_unit("N·m"))`.
    pub fn leaf(mut self, path: &str, meta: FieldMeta) -> Self {
        self.overrides.push((path.to_string(), meta));
        self
    }
    pub fn with_unit(mut self, unit: &str) -> Self {
        self.unit = Some(unit.to_string());
        self
    }
    pub fn with_description(mut self, description: &str) -> Self {
        self.description = description.to_string();
        self
    }
    pub fn with_range(mut self, min: f64, max: f64) -> Self {
        self.range = Some((min, max));
        self
    }

    /// Replaces what `other` says (unit, range, liveness, a non-empty description).
    pub fn merge(&mut self, other: &FieldMeta) {
        if !other.description.is_empty() {
            self.description = other.description.clone();
        }
        if other.unit.is_some() {
            self.unit = other.unit.clone();
        }
        if other.range.is_some() {
            self.range = other.range;
        }
        if other.live.is_some() {
            self.live = other.live;
        }
        self.overrides.extend(other.overrides.iter().cloned());
    }

    /// The meaning of child `name` as its struct declares it (`own`), with what this field's
    /// overrides say about it, and the overrides that reach further down.
    pub fn child(&self, name: &str, mut own: FieldMeta) -> FieldMeta {
        for (path, meta) in &self.overrides {
            if path == name {
                own.merge(meta);
            } else if let Some(rest) = path.strip_prefix(name).and_then(|r| r.strip_prefix('.')) {
                own.overrides.push((rest.to_string(), meta.clone()));
            }
        }
        own
    }
}

/// One parameter: a leaf of a parameter struct's serde form.
#[derive(Debug, Clone, PartialEq)]
pub struct Leaf {
    /// dotted name, as in a ROS 2 parameter file (`valve.underlap_m`)
    pub name: String,
    pub description: String,
    /// SI unit (`Pa`, `V/(N·m)`); empty for a pure number
    pub unit: String,
    /// inclusive bounds
    pub range: Option<(f64, f64)>,
    /// allowed values of an enum (its serde names); empty otherwise
    pub choices: Vec<String>,
    /// may change while the node runs
    pub live: bool,
}

impl Leaf {
    pub fn new(name: &str, meta: &FieldMeta) -> Self {
        Self {
            name: name.to_string(),
            description: meta.description.clone(),
            unit: meta.unit.clone().unwrap_or_default(),
            range: meta.range,
            choices: Vec::new(),
            live: meta.live.unwrap_or(false),
        }
    }
}

/// A parameter struct, enum or plain value that can say what its leaves are.
pub trait ParamDoc {
    /// Appends the leaves of a value of this type at `name`, used with `meta`.
    fn leaves(name: &str, meta: &FieldMeta, out: &mut Vec<Leaf>);
}

/// The leaves of a parameter struct at the top level.
pub fn leaves_of<T: ParamDoc>() -> Vec<Leaf> {
    let mut out = Vec::new();
    T::leaves("", &FieldMeta::default(), &mut out);
    out
}

/// The leaves of a parameter struct nested under `group` (e.g. `safety`), with what the group
/// means where it is used.
pub fn leaves_under<T: ParamDoc>(group: &str, meta: &FieldMeta) -> Vec<Leaf> {
    let mut out = Vec::new();
    T::leaves(group, meta, &mut out);
    out
}

/// `prefix.name`, or `name` at the top.
pub fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

macro_rules! plain_leaf {
    ($($t:ty),*) => {$(
        impl ParamDoc for $t {
            fn leaves(name: &str, meta: &FieldMeta, out: &mut Vec<Leaf>) {
                out.push(Leaf::new(name, meta));
            }
        }
    )*};
}
plain_leaf!(f64, f32, i64, i32, u64, u32, usize, bool, String);

impl<T: ParamDoc, const N: usize> ParamDoc for [T; N] {
    fn leaves(name: &str, meta: &FieldMeta, out: &mut Vec<Leaf>) {
        out.push(Leaf::new(name, meta));
    }
}
impl<T: ParamDoc> ParamDoc for Vec<T> {
    fn leaves(name: &str, meta: &FieldMeta, out: &mut Vec<Leaf>) {
        out.push(Leaf::new(name, meta));
    }
}

/// An enum parameter (derived for a fieldless enum): its variants, spelled as serde spells them.
pub trait ParamChoice: Sized + Clone + serde::Serialize + 'static {
    fn variants() -> &'static [Self];
    /// The serde name of this value (what a parameter file and `ros2 param set` use).
    fn serde_name(&self) -> String {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::String(s)) => s,
            other => panic!("a ParamChoice enum must serialize to a string, not {other:?}"),
        }
    }
    /// Every allowed spelling, in declaration order.
    fn choices() -> Vec<String> {
        Self::variants().iter().map(Self::serde_name).collect()
    }
    /// The variant spelled `s`.
    fn from_serde_name(s: &str) -> Result<Self, ChoiceError> {
        Self::variants()
            .iter()
            .find(|v| v.serde_name() == s)
            .cloned()
            .ok_or_else(|| ChoiceError {
                value: s.to_string(),
                choices: Self::choices(),
            })
    }
}

/// A string that names none of an enum's values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("'{value}' is not one of: {}", choices.join(", "))]
pub struct ChoiceError {
    pub value: String,
    pub choices: Vec<String>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ParamDoc)]
    #[serde(rename_all = "snake_case")]
    enum Strategy {
        None,
        BackCalculation,
    }

    #[derive(Serialize, Deserialize, ParamDoc)]
    struct Gains {
        /// proportional gain
        #[param(min = 0.0, max = 1.0e3)]
        p: f64,
        /// anti-windup
        strategy: Strategy,
        /// filter time constant
        #[param(unit = "s", read_only)]
        filter_s: f64,
    }

    #[derive(Serialize, Deserialize, ParamDoc)]
    #[param(live)]
    struct Controller {
        /// the torque loop
        #[param(leaf("p", unit = "V/(N·m)", max = 5.0, min = 0.0))]
        torque: Gains,
        /// the pressure loop
        #[param(read_only, leaf("p", unit = "1/s"))]
        pressure: Gains,
        /// edges
        #[param(unit = "m", min = -1, max = 1)]
        edges: [f64; 4],
        /// segments
        #[serde(rename = "n_seg")]
        #[param(min = 1, max = 64)]
        segments: usize,
        #[serde(skip)]
        #[allow(dead_code)]
        scratch: Vec<f64>,
    }

    #[test]
    fn leaves_carry_the_doc_comment_attributes_and_overrides() {
        let l = leaves_of::<Controller>();
        let names: Vec<&str> = l.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "torque.p",
                "torque.strategy",
                "torque.filter_s",
                "pressure.p",
                "pressure.strategy",
                "pressure.filter_s",
                "edges",
                "n_seg"
            ]
        );
        assert_eq!(l[0].description, "proportional gain");
        assert_eq!(l[0].unit, "V/(N·m)");
        assert_eq!(l[0].range, Some((0.0, 5.0)));
        assert!(l[0].live, "inherits the struct's live");
        assert!(!l[2].live, "its own read_only wins");
        assert_eq!(l[3].unit, "1/s");
        assert_eq!(l[3].range, Some((0.0, 1.0e3)), "the struct's own range");
        assert!(!l[3].live, "inherits its field's read_only");
        assert_eq!(l[1].choices, ["none", "back_calculation"]);
        assert_eq!(l[6].range, Some((-1.0, 1.0)));
        assert!(l[7].live);
    }

    #[test]
    fn enums_parse_and_print_their_serde_names() {
        assert_eq!(
            "back_calculation".parse::<Strategy>(),
            Ok(Strategy::BackCalculation)
        );
        assert_eq!(Strategy::None.to_string(), "none");
        let e = "bang".parse::<Strategy>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "'bang' is not one of: none, back_calculation"
        );
    }
}
