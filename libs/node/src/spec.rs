//! Parameter specs generated from the libraries' parameter structs: one definition (the struct, its
//! serde defaults and its `validate()`) drives the declared parameters, their types, the
//! whole-set validation, `describe_parameters`, the README table and the example YAML.
//!
//! Every leaf of the struct's serde form becomes a dotted parameter (`valve.underlap_m`); its unit is
//! read off the name's suffix (`_pa` → Pa), its description and changeability come from a small
//! table in the node. A cross-field rule deserializes the candidate values into the struct and runs
//! the library's own validation, so a set that the library would refuse changes nothing.

use limbact_ros::spec::{ParamSpec, ParamSpecSet, ParamValues};
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;

/// How a parameter may change while the node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// takes effect at the next sample
    Live,
    /// only at start-up
    ReadOnly,
}

/// Description and changeability of one parameter (or of every parameter under a group prefix
/// ending in `.`); the first matching entry wins.
pub struct Doc {
    pub name: &'static str,
    pub description: &'static str,
    pub change: Change,
}

pub const fn doc(name: &'static str, description: &'static str, change: Change) -> Doc {
    Doc {
        name,
        description,
        change,
    }
}

/// Unit from the name's suffix (the project names carry their unit).
pub fn unit_of(name: &str) -> &'static str {
    let leaf = name.rsplit('.').next().unwrap_or(name);
    const SUFFIXES: &[(&str, &str)] = &[
        ("_m3_per_s_pa", "m³/(s·Pa)"),
        ("_m3_per_rad", "m³/rad"),
        ("_nm_s_per_rad", "N·m·s/rad"),
        ("_nm_per_rad", "N·m/rad"),
        ("_m_per_v", "m/V"),
        ("_kg_m3", "kg/m³"),
        ("_kg_m2", "kg·m²"),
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
        .map_or("", |(_, u)| u)
}

fn describe(name: &str, docs: &[Doc]) -> (String, Change) {
    for d in docs {
        let matches = if let Some(prefix) = d.name.strip_suffix('.') {
            name.starts_with(&format!("{prefix}."))
        } else {
            d.name == name
        };
        if matches {
            let leaf = name.rsplit('.').next().unwrap_or(name).replace('_', " ");
            let text = if d.name.ends_with('.') {
                format!("{}: {leaf}", d.description)
            } else {
                d.description.to_string()
            };
            return (text, d.change);
        }
    }
    (name.replace(['_', '.'], " "), Change::ReadOnly)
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

/// Dotted parameter names and defaults of a serde struct.
pub fn parameter_defaults<T: Serialize>(defaults: &T) -> Result<Vec<(String, Value)>, String> {
    let v = serde_json::to_value(defaults).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    leaves("", &v, &mut out);
    Ok(out)
}

/// The spec of a node whose library parameters are `T` (defaults `defaults`), plus node-level
/// parameters `extra` (which `T` does not know; they are left out when deserializing `T`).
/// `choices` lists the allowed strings of enum-valued parameters.
pub fn spec_for<T, F>(
    defaults: &T,
    docs: &[Doc],
    choices: &[(&str, &[&str])],
    extra: Vec<ParamSpec>,
    validate: F,
) -> Result<ParamSpecSet, String>
where
    T: Serialize + DeserializeOwned + 'static,
    F: Fn(&T) -> Result<(), String> + Send + Sync + 'static,
{
    let mut set = ParamSpecSet::new();
    let mut library_names = Vec::new();
    for (name, value) in parameter_defaults(defaults)? {
        set = set.param(leaf_spec(&name, &value, docs, choices)?);
        library_names.push(name);
    }
    for s in extra {
        set = set.param(s);
    }
    let rule_names = library_names.clone();
    Ok(set.rule(
        "the library's own validation of the whole set",
        move |values| {
            let parsed: T = library_values(values, &rule_names)?;
            validate(&parsed)
        },
    ))
}

/// One parameter from a leaf of a struct's serde form.
fn leaf_spec(
    name: &str,
    value: &Value,
    docs: &[Doc],
    choices: &[(&str, &[&str])],
) -> Result<ParamSpec, String> {
    let name = name.to_string();
    let (description, change) = describe(&name, docs);
    let spec = match value {
        Value::Bool(b) => ParamSpec::bool(name.clone(), *b),
        Value::Number(n) if n.is_i64() || n.is_u64() => ParamSpec::integer(
            name.clone(),
            n.as_i64()
                .ok_or_else(|| format!("{name}: default {n} out of range"))?,
        ),
        Value::Number(n) => ParamSpec::double(name.clone(), n.as_f64().unwrap_or(f64::NAN)),
        Value::String(s) => {
            let spec = ParamSpec::string(name.clone(), s.clone());
            match choices.iter().find(|(n, _)| *n == name) {
                Some((_, c)) => spec.choices(c),
                None => spec,
            }
        }
        Value::Array(items) => {
            let numbers: Option<Vec<f64>> = items.iter().map(Value::as_f64).collect();
            let numbers =
                numbers.ok_or_else(|| format!("{name}: only arrays of numbers are supported"))?;
            ParamSpec::double_array(name.clone(), numbers.clone()).array_len(numbers.len())
        }
        Value::Null => {
            return Err(format!(
                "{name}: a default of null (infinite or NaN?) cannot be a parameter"
            ))
        }
        Value::Object(_) => return Err(format!("{name}: not a leaf")),
    };
    let spec = spec.unit(unit_of(&name)).describe(description);
    Ok(match change {
        Change::Live => spec.live(),
        Change::ReadOnly => spec.read_only(),
    })
}

/// The parameters of a struct nested under `group` (e.g. `safety.command_timeout_s`), for a node
/// that adds a second library struct to its spec; read them back with
/// `values.deserialize_group(group)`.
pub fn group_specs<T: Serialize>(
    group: &str,
    defaults: &T,
    docs: &[Doc],
) -> Result<Vec<ParamSpec>, String> {
    parameter_defaults(defaults)?
        .into_iter()
        .map(|(name, value)| leaf_spec(&format!("{group}.{name}"), &value, docs, &[]))
        .collect()
}

/// Deserializes the library struct from the node's values (only the names that belong to it).
pub fn library_values<T: DeserializeOwned>(
    values: &ParamValues,
    names: &[String],
) -> Result<T, String> {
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
    limbact_params::deserialize_mapping(keep)
}

/// Same as [`library_values`], with the names taken from `T`'s defaults.
pub fn values_as<T: Serialize + DeserializeOwned>(
    values: &ParamValues,
    defaults: &T,
) -> Result<T, String> {
    let names: Vec<String> = parameter_defaults(defaults)?
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    library_values(values, &names)
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbact_hydraulics::PlantParams;

    #[test]
    fn units_come_from_the_names() {
        assert_eq!(unit_of("valve.underlap_m"), "m");
        assert_eq!(unit_of("supply_pressure_pa"), "Pa");
        assert_eq!(unit_of("actuator.leakage_m3_per_s_pa"), "m³/(s·Pa)");
        assert_eq!(unit_of("fluid.viscosity_pa_s"), "Pa·s");
        assert_eq!(unit_of("hose.segments"), "");
    }

    #[test]
    fn the_plant_struct_becomes_a_spec_that_validates_with_the_library() {
        let docs = [
            doc("valve.", "valve", Change::ReadOnly),
            doc("mechanics", "seha or rigid", Change::Live),
        ];
        let spec = spec_for(
            &PlantParams::default(),
            &docs,
            &[
                ("mechanics", &["seha", "rigid"]),
                ("load", &["free", "blocked"]),
            ],
            vec![],
            |p: &PlantParams| p.validate().map_err(|e| e.to_string()),
        )
        .unwrap();
        let s = spec.get("valve.underlap_m").unwrap();
        assert_eq!(s.unit, "m");
        assert!(spec.get("hose.segments").is_some());
        let defaults = spec.defaults().unwrap();
        let back: PlantParams = values_as(&defaults, &PlantParams::default()).unwrap();
        assert_eq!(back, PlantParams::default());
        let table = spec.markdown_table();
        assert!(
            table.contains("`valve.underlap_m`") && table.contains("seha or rigid"),
            "{table}"
        );
    }
}
