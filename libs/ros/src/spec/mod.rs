//! The declarative parameter spec of a node: declared once, it drives declaration (defaults,
//! file and command-line overrides), validation of every change (types, ranges, choices,
//! read-only, cross-field rules, the whole set or nothing), `describe_parameters`, the README
//! table and the example YAML file.
//!
//! ```
//! use limbact_ros::spec::{ParamSpec, ParamSpecSet, RuleError};
//! let spec = ParamSpecSet::new()
//!     .param(ParamSpec::double("kp_v_per_nm", 0.05).unit("V/(N·m)").range(0.0, 10.0).live()
//!         .describe("proportional gain of the torque loop"))
//!     .param(ParamSpec::double("u_clamp_min_v", -10.0).unit("V").live().describe("lowest valve command"))
//!     .param(ParamSpec::double("u_clamp_max_v", 10.0).unit("V").live().describe("highest valve command"))
//!     .param(ParamSpec::string("mode", "pi").choices(&["pi", "pid"]).describe("control law"))
//!     .rule("a P gain needs a clamp", |v| {
//!         let (kp, hi) = (v.f64("kp_v_per_nm")?, v.f64("u_clamp_max_v")?);
//!         let e = RuleError::NotBelow { lower: "0".into(), lower_value: 0.0, upper: "u_clamp_max_v".into(), upper_value: hi };
//!         if kp == 0.0 || hi > 0.0 { Ok(()) } else { Err(e) }
//!     })
//!     .rule_less_than("u_clamp_min_v", "u_clamp_max_v");
//! let values = spec.defaults().unwrap();
//! assert_eq!(values.f64("kp_v_per_nm").unwrap(), 0.05);
//! ```
//!
//! The parts: [`model`] (what one parameter is: type, unit, constraint, changeability, and the
//! check of one value), [`set`] (the declared set with its cross-field rules, and applying a set of
//! changes whole or not at all), [`values`] (a complete set of typed values and their regrouping
//! into structs), [`docs`] (what a node tells about its parameters: `describe_parameters`
//! descriptors, the Markdown table, the example YAML, `--print-params`).

pub mod docs;
pub mod model;
pub mod set;
pub mod values;

pub use docs::PrintFormat;
pub use limbact_params::ParamValue;
pub use model::{CheckError, Constraint, Mutability, ParamSpec, ParamType};
pub use set::{CrossRule, ParamSpecSet, Refused, RuleError, RuleFn, ValueSource};
pub use values::{ParamValues, ValueError};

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
            .rule_less_than("limits.u_min_v", "limits.u_max_v")
    }

    pub(crate) fn set(name: &str, v: ParamValue) -> (String, ParamValue) {
        (name.to_string(), v)
    }
}
