//! Parameter specs generated from the libraries' parameter structs: one definition (the struct
//! with its doc comments and `#[param(...)]` attributes, its serde defaults and its `validate()`)
//! drives the declared parameters, their types, units, ranges, allowed values and changeability,
//! the whole-set validation, `describe_parameters`, `docs/parameters.md` and the example YAML.
//!
//! Every leaf of the struct's serde form becomes a dotted parameter (`valve.underlap_m`); what it
//! is comes from [`limbact_param_doc::ParamDoc`] (derived on the struct). A leaf the derive does
//! not describe, or a described leaf the serde form lacks, is an error, so the two cannot drift. A
//! cross-field rule deserializes the candidate values into the struct and runs the library's own
//! validation, so a set that the library would refuse changes nothing.

pub use limbact_param_doc::FieldMeta;
use limbact_param_doc::{Leaf, ParamDoc};
use limbact_ros::spec::{ParamSpec, ParamSpecSet, ParamValues, RuleError};
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;

/// The unit a name's suffix implies (the project's names carry their unit), to check the declared
/// units against; `None` when the name says nothing.
pub fn unit_of_name(name: &str) -> Option<&'static str> {
    let leaf = name.rsplit('.').next().unwrap_or(name);
    const SUFFIXES: &[(&str, &str)] = &[
        ("_m3_per_s_pa", "m³/(s·Pa)"),
        ("_m3_per_rad", "m³/rad"),
        ("_nm_s_per_rad", "N·m·s/rad"),
        ("_nm_per_rad", "N·m/rad"),
        ("_m_per_v", "m/V"),
        ("_kg_m3", "kg/m³"),
        ("_kg_m2", "kg·m²"),
        ("_rad_s2", "rad/s²"),
        ("_rad_s3", "rad/s³"),
        ("_rad_s", "rad/s"),
        ("_pa_s", "Pa·s"),
        ("_m3", "m³"),
        ("_hz", "Hz"),
        ("_pa", "Pa"),
        ("_nm", "N·m"),
        ("_rad", "rad"),
        ("_m", "m"),
        ("_s", "s"),
        ("_v", "V"),
    ];
    SUFFIXES
        .iter()
        .find(|(s, _)| leaf.ends_with(s))
        .map(|(_, u)| *u)
}

fn leaves(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(&name, v, out);
            }
        }
        _ => out.push((prefix.to_string(), v.clone())),
    }
}

/// Why a node's spec cannot be built from its library struct, or its values not read back into it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    #[error("parameter defaults cannot be written as values: {0}")]
    Defaults(String),
    #[error("parameter '{name}' is not described (derive ParamDoc on its struct)")]
    Undescribed { name: String },
    #[error("parameter '{name}' is described but is not a leaf of the struct's serde form")]
    Stale { name: String },
    #[error("parameter '{name}' has no description")]
    NoDescription { name: String },
    #[error("parameter '{name}': {reason}")]
    Unsupported { name: String, reason: String },
    /// the values do not make the struct (file, name and reason as the parameter reader says)
    #[error(transparent)]
    Values(#[from] limbact_params::DeserializeError),
}

/// Dotted parameter names and defaults of a serde struct.
pub fn parameter_defaults<T: Serialize>(defaults: &T) -> Result<Vec<(String, Value)>, SpecError> {
    let v = serde_json::to_value(defaults).map_err(|e| SpecError::Defaults(e.to_string()))?;
    let mut out = Vec::new();
    leaves("", &v, &mut out);
    Ok(out)
}

/// The spec of a node whose library parameters are `T` (defaults `defaults`), plus node-level
/// parameters `extra` (which `T` does not know; they are left out when deserializing `T`).
/// Every parameter must have a description.
pub fn spec_for<T, F, E>(
    defaults: &T,
    extra: Vec<ParamSpec>,
    validate: F,
) -> Result<ParamSpecSet, SpecError>
where
    T: Serialize + DeserializeOwned + ParamDoc + 'static,
    F: Fn(&T) -> Result<(), E> + Send + Sync + 'static,
    E: std::error::Error + Send + Sync + 'static,
{
    let mut set = ParamSpecSet::new();
    let library = specs_of(defaults, &limbact_param_doc::leaves_of::<T>(), "")?;
    let library_names: Vec<String> = library.iter().map(|s| s.name.clone()).collect();
    for s in library.into_iter().chain(extra) {
        if s.description.trim().is_empty() {
            return Err(SpecError::NoDescription { name: s.name });
        }
        set = set.param(s);
    }
    Ok(set.rule(
        "the library's own validation of the whole set",
        move |values| {
            let parsed: T = library_values(values, &library_names).map_err(RuleError::refused)?;
            validate(&parsed).map_err(RuleError::refused)
        },
    ))
}

/// The parameters of `defaults` with what `leaves` says about each: every leaf of the serde form
/// must be described and every described leaf must exist.
fn specs_of<T: Serialize>(
    defaults: &T,
    leaves: &[Leaf],
    group: &str,
) -> Result<Vec<ParamSpec>, SpecError> {
    let values = parameter_defaults(defaults)?;
    let mut out = Vec::new();
    for (name, value) in &values {
        let name = limbact_param_doc::join(group, name);
        let leaf = leaves
            .iter()
            .find(|l| l.name == name)
            .ok_or_else(|| SpecError::Undescribed { name: name.clone() })?;
        out.push(leaf_spec(leaf, value)?);
    }
    if let Some(stale) = leaves
        .iter()
        .find(|l| !out.iter().any(|s| s.name == l.name))
    {
        return Err(SpecError::Stale {
            name: stale.name.clone(),
        });
    }
    Ok(out)
}

/// One parameter from a leaf of a struct's serde form and its description.
fn leaf_spec(leaf: &Leaf, value: &Value) -> Result<ParamSpec, SpecError> {
    let name = leaf.name.clone();
    let unsupported = |reason: String| SpecError::Unsupported {
        name: leaf.name.clone(),
        reason,
    };
    let spec = match value {
        Value::Bool(b) => ParamSpec::bool(name.clone(), *b),
        Value::Number(n) if n.is_i64() || n.is_u64() => ParamSpec::integer(
            name.clone(),
            n.as_i64()
                .ok_or_else(|| unsupported(format!("default {n} is out of the integer range")))?,
        ),
        Value::Number(n) => ParamSpec::double(name.clone(), n.as_f64().unwrap_or(f64::NAN)),
        Value::String(s) => ParamSpec::string(name.clone(), s.clone()),
        Value::Array(items) => {
            let numbers: Option<Vec<f64>> = items.iter().map(Value::as_f64).collect();
            let numbers = numbers
                .ok_or_else(|| unsupported("only arrays of numbers are supported".into()))?;
            ParamSpec::double_array(name.clone(), numbers.clone()).array_len(numbers.len())
        }
        Value::Null => {
            return Err(unsupported(
                "a default of null (infinite or NaN?) cannot be a parameter".into(),
            ))
        }
        Value::Object(_) => return Err(unsupported("not a leaf".into())),
    };
    let mut spec = spec
        .unit(leaf.unit.clone())
        .describe(leaf.description.clone());
    if !leaf.choices.is_empty() {
        let choices: Vec<&str> = leaf.choices.iter().map(String::as_str).collect();
        spec = spec.choices(&choices);
    }
    if let Some((min, max)) = leaf.range {
        spec = spec.range(min, max);
    }
    Ok(if leaf.live {
        spec.live()
    } else {
        spec.read_only()
    })
}

/// The parameters of a struct nested under `group` (e.g. `safety.command_timeout_s`), for a node
/// that adds a second library struct to its spec; `meta` says what the group's leaves mean in
/// this node (e.g. the unit of the gate's `rearm_window`). Read them back with
/// `values.deserialize_group(group)`.
pub fn group_specs<T: Serialize + ParamDoc>(
    group: &str,
    defaults: &T,
    meta: &FieldMeta,
) -> Result<Vec<ParamSpec>, SpecError> {
    specs_of(
        defaults,
        &limbact_param_doc::leaves_under::<T>(group, meta),
        group,
    )
}

/// The parameter spec of a controller node: the controller library's struct `defaults` (with its
/// `validate`), `time_mode`, `thread_priority`, the read-only `joint_prefix` and the reference
/// gate's `safety.*` group (`gate` its defaults, `rearm_unit` the unit of the reference it
/// watches), with the rule that the safety group is consistent. `torque_controller`,
/// `position_controller` and `diagnostic_controller` are this with their own struct.
pub fn controller_spec<T, E>(
    defaults: &T,
    gate: &limbact_safety::GateParams,
    rearm_unit: &'static str,
    validate: impl Fn(&T) -> Result<(), E> + Send + Sync + 'static,
) -> Result<ParamSpecSet, SpecError>
where
    T: Serialize + DeserializeOwned + ParamDoc + 'static,
    E: std::error::Error + Send + Sync + 'static,
{
    let extra = vec![
        crate::time_mode_spec(),
        crate::realtime::thread_priority_spec(),
        ParamSpec::string("joint_prefix", "elbow_")
            .read_only()
            .describe("expected joint names: <prefix>actuator, <prefix>load"),
        ParamSpec::bool("autostart", true).read_only().describe(
            "configure and activate at start; false: wait for `ros2 lifecycle set … configure`, then `activate` (an ordered bring-up)",
        ),
    ]
    .into_iter()
    .chain(
        group_specs(
            "safety",
            gate,
            &FieldMeta::default().leaf("rearm_window", FieldMeta::default().with_unit(rearm_unit)),
        )?,
    )
    .collect();
    let set = spec_for(defaults, extra, validate)?;
    Ok(set.rule("safety parameters consistent", |v| {
        v.deserialize_group::<limbact_safety::GateParams>("safety")?
            .validate()
            .map_err(RuleError::refused)
    }))
}

/// Deserializes the library struct from the node's values (only the names that belong to it).
pub fn library_values<T: DeserializeOwned>(
    values: &ParamValues,
    names: &[String],
) -> Result<T, SpecError> {
    let all = values.group_yaml("");
    let mut keep = serde_norway::Mapping::new();
    let tops: std::collections::BTreeSet<&str> = names
        .iter()
        .map(|n| n.split('.').next().unwrap_or(n))
        .collect();
    for (k, v) in all {
        if k.as_str().is_some_and(|k| tops.contains(k)) {
            keep.insert(k, v);
        }
    }
    limbact_params::deserialize_mapping(keep).map_err(SpecError::Values)
}

/// Same as [`library_values`], with the names taken from `T`'s defaults.
pub fn values_as<T: Serialize + DeserializeOwned>(
    values: &ParamValues,
    defaults: &T,
) -> Result<T, SpecError> {
    let names: Vec<String> = parameter_defaults(defaults)?
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    library_values(values, &names)
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbact_control::{PositionControllerParams, TorqueControllerParams};
    use limbact_hydraulics::PlantParams;
    use limbact_safety::{GateParams, GuardParams};
    use std::convert::Infallible;

    fn all_specs() -> Vec<ParamSpec> {
        let mut all = Vec::new();
        for set in [
            spec_for(&PlantParams::default(), vec![], |_: &PlantParams| {
                Ok::<(), Infallible>(())
            })
            .unwrap(),
            spec_for(
                &TorqueControllerParams::default(),
                vec![],
                |_: &TorqueControllerParams| Ok::<(), Infallible>(()),
            )
            .unwrap(),
            spec_for(
                &PositionControllerParams::default(),
                vec![],
                |_: &PositionControllerParams| Ok::<(), Infallible>(()),
            )
            .unwrap(),
        ] {
            all.extend(set.specs().iter().cloned());
        }
        all.extend(group_specs("safety", &GuardParams::default(), &FieldMeta::default()).unwrap());
        all.extend(group_specs("safety", &GateParams::default(), &FieldMeta::default()).unwrap());
        all
    }

    #[test]
    fn declared_units_agree_with_the_names() {
        for s in all_specs() {
            if let Some(u) = unit_of_name(&s.name) {
                assert_eq!(
                    s.unit, u,
                    "parameter '{}': declared unit against its name",
                    s.name
                );
            }
        }
        assert_eq!(
            unit_of_name("actuator.leakage_m3_per_s_pa"),
            Some("m³/(s·Pa)")
        );
        assert_eq!(unit_of_name("hose.segments"), None);
    }

    #[test]
    fn every_parameter_has_a_description_and_gains_a_unit_and_range() {
        for s in all_specs() {
            assert!(
                s.description.len() > 8,
                "parameter '{}': description '{}'",
                s.name,
                s.description
            );
        }
        let t = spec_for(
            &TorqueControllerParams::default(),
            vec![],
            |_: &TorqueControllerParams| Ok::<(), Infallible>(()),
        )
        .unwrap();
        let p = t.get("seha_pi.p").unwrap();
        assert_eq!(
            (p.unit.as_str(), p.description.as_str()),
            ("V/(N·m)", "proportional gain")
        );
        assert_eq!(
            p.constraint,
            limbact_ros::spec::Constraint::FloatRange {
                min: 0.0,
                max: 10.0
            }
        );
        assert_eq!(p.mutability, limbact_ros::spec::Mutability::Live);
        assert_eq!(
            t.get("period_s").unwrap().mutability,
            limbact_ros::spec::Mutability::ReadOnly
        );
        assert_eq!(t.get("mb.pressure_pi.i").unwrap().unit, "1/s²");
        let mode = t.get("mode").unwrap();
        assert_eq!(
            mode.constraint,
            limbact_ros::spec::Constraint::Choices(vec![
                "seha_pi".into(),
                "mb".into(),
                "mb_feedforward".into()
            ])
        );
        let aw = t.get("mb.pressure_pi.antiwindup_strategy").unwrap();
        assert!(
            matches!(&aw.constraint, limbact_ros::spec::Constraint::Choices(c) if c.len() == 3)
        );
    }

    /// Every value of the shipped `params/*.yaml` lies in the range or choices its field declares,
    /// and nonsense gains and clamps are refused by the same ranges.
    #[test]
    fn the_shipped_parameter_files_fit_the_declared_ranges_and_nonsense_does_not() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params");
        let specs = [
            (
                "plant_sim",
                spec_for(&PlantParams::default(), vec![], |p: &PlantParams| {
                    p.validate()
                })
                .unwrap(),
            ),
            (
                "torque_controller",
                spec_for(
                    &TorqueControllerParams::default(),
                    vec![],
                    |p: &TorqueControllerParams| p.validate(),
                )
                .unwrap(),
            ),
            (
                "position_controller",
                spec_for(
                    &PositionControllerParams::default(),
                    vec![],
                    |p: &PositionControllerParams| p.validate(),
                )
                .unwrap(),
            ),
        ];
        let mut checked = 0;
        for (node, spec) in &specs {
            let file = limbact_params::ParamsFile::load(dir.join(format!("{node}.yaml"))).unwrap();
            let values = file.typed_for_node(&format!("/elbow/{node}")).unwrap();
            assert!(values.len() > 10, "{node}: {values:?}");
            for (name, value) in values {
                // node-level parameters (safety.*, period_s, …) are declared by the node itself
                let Some(s) = spec.get(&name) else { continue };
                s.check(value.clone()).unwrap_or_else(|e| {
                    panic!("params/{node}.yaml: {name} = {value} is refused: {e}")
                });
                checked += 1;
            }
        }
        assert!(checked > 100, "only {checked} shipped values checked");
        let torque = &specs[1].1;
        for (name, nonsense) in [
            ("seha_pi.p", 1.0e3),
            ("seha_pi.p", -0.5),
            ("seha_pi.u_clamp_max", 1.0e4),
            ("mb.pressure_pi.p", 1.0e6),
            ("mb.pressure_pi.u_clamp_min", -1.0e15),
        ] {
            let s = torque.get(name).unwrap();
            assert!(
                s.check(limbact_params::ParamValue::Double(nonsense))
                    .is_err(),
                "torque_controller {name} = {nonsense} accepted"
            );
        }
        let position = &specs[2].1;
        for (name, nonsense) in [
            ("mb_cascade.p", 1.0e7),
            ("mb_cascade.u_clamp_max", 1.0e6),
            ("seha_pi.u_clamp_min", -1.0e3),
        ] {
            let s = position.get(name).unwrap();
            assert!(
                s.check(limbact_params::ParamValue::Double(nonsense))
                    .is_err(),
                "position_controller {name} = {nonsense} accepted"
            );
        }
    }

    #[test]
    fn the_plant_struct_becomes_a_spec_that_validates_with_the_library() {
        let spec = spec_for(&PlantParams::default(), vec![], |p: &PlantParams| {
            p.validate()
        })
        .unwrap();
        let s = spec.get("valve.underlap_m").unwrap();
        assert_eq!(s.unit, "m");
        assert!(spec.get("hose.segments").is_some());
        assert_eq!(
            spec.get("mechanics").unwrap().mutability,
            limbact_ros::spec::Mutability::Live
        );
        let defaults = spec.defaults().unwrap();
        let back: PlantParams = values_as(&defaults, &PlantParams::default()).unwrap();
        assert_eq!(back, PlantParams::default());
        let table = spec.markdown_table();
        assert!(
            table.contains("`valve.underlap_m`") && table.contains("β_eff, oil bulk modulus"),
            "{table}"
        );
    }

    #[test]
    fn a_group_says_its_unit_where_it_is_used() {
        let meta = FieldMeta::default().leaf("rearm_window", FieldMeta::default().with_unit("N·m"));
        let specs = group_specs("safety", &GateParams::default(), &meta).unwrap();
        let w = specs
            .iter()
            .find(|s| s.name == "safety.rearm_window")
            .unwrap();
        assert_eq!(w.unit, "N·m");
        assert_eq!(w.mutability, limbact_ros::spec::Mutability::Live);
    }

    #[test]
    fn an_undescribed_extra_parameter_is_refused() {
        let e = spec_for(
            &GateParams::default(),
            vec![ParamSpec::double("gain", 1.0)],
            |_: &GateParams| Ok::<(), Infallible>(()),
        )
        .unwrap_err();
        assert_eq!(
            e,
            SpecError::NoDescription {
                name: "gain".into()
            }
        );
        assert_eq!(e.to_string(), "parameter 'gain' has no description");
    }
}
