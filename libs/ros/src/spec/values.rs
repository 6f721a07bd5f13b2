//! A complete, typed set of a node's parameter values: typed access by name and the regrouping of
//! dotted names into nested mappings, to deserialize a library's parameter struct.

pub use limbact_params::ParamValue;
use std::collections::BTreeMap;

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
        want: &'static str,
        f: impl Fn(&ParamValue) -> Option<T>,
    ) -> Result<T, ValueError> {
        let v = self.0.get(name).ok_or_else(|| ValueError::NotDeclared {
            name: name.to_string(),
        })?;
        f(v).ok_or_else(|| ValueError::WrongType {
            name: name.to_string(),
            is: v.type_name().to_string(),
            want,
        })
    }
    pub fn f64(&self, name: &str) -> Result<f64, ValueError> {
        self.typed(name, "double", |v| {
            if let ParamValue::Double(x) = v {
                Some(*x)
            } else {
                None
            }
        })
    }
    pub fn i64(&self, name: &str) -> Result<i64, ValueError> {
        self.typed(name, "integer", |v| {
            if let ParamValue::Integer(x) = v {
                Some(*x)
            } else {
                None
            }
        })
    }
    pub fn bool(&self, name: &str) -> Result<bool, ValueError> {
        self.typed(name, "boolean", |v| {
            if let ParamValue::Bool(x) = v {
                Some(*x)
            } else {
                None
            }
        })
    }
    pub fn str(&self, name: &str) -> Result<String, ValueError> {
        self.typed(name, "string", |v| {
            if let ParamValue::String(x) = v {
                Some(x.clone())
            } else {
                None
            }
        })
    }
    pub fn f64_array(&self, name: &str) -> Result<Vec<f64>, ValueError> {
        self.typed(name, "double array", |v| {
            if let ParamValue::DoubleArray(x) = v {
                Some(x.clone())
            } else {
                None
            }
        })
    }
    pub fn i64_array(&self, name: &str) -> Result<Vec<i64>, ValueError> {
        self.typed(name, "integer array", |v| {
            if let ParamValue::IntegerArray(x) = v {
                Some(x.clone())
            } else {
                None
            }
        })
    }
    pub fn string_array(&self, name: &str) -> Result<Vec<String>, ValueError> {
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
    ) -> Result<T, ValueError> {
        serde_norway::from_value(serde_norway::Value::Mapping(self.group_yaml(group))).map_err(
            |e| ValueError::Group {
                group: group.to_string(),
                reason: e.to_string(),
            },
        )
    }
}

/// A value asked for by a name the set does not hold, as another type, or a group that does not
/// make its struct.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValueError {
    #[error("parameter '{name}' is not declared")]
    NotDeclared { name: String },
    #[error("parameter '{name}' is a {is}, not a {want}")]
    WrongType {
        name: String,
        is: String,
        want: &'static str,
    },
    #[error("parameters '{group}': {reason}")]
    Group { group: String, reason: String },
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
mod tests {
    use super::super::tests::example_spec;
    use super::ValueError;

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
        assert_eq!(
            v.f64("mode").unwrap_err(),
            ValueError::WrongType {
                name: "mode".into(),
                is: "string".into(),
                want: "double"
            }
        );
        assert_eq!(
            v.f64("nope").unwrap_err().to_string(),
            "parameter 'nope' is not declared"
        );
    }
}
