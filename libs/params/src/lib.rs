//! ROS 2 parameter files (the `rcl_yaml_param_parser` format) without any DDS.
//!
//! A file maps node names to `ros__parameters` mappings:
//!
//! ```yaml
//! /**:                      # every node
//!   ros__parameters: { use_sim_time: true }
//! /elbow/plant_sim:         # one node, fully qualified
//!   ros__parameters:
//!     supply_pressure_pa: 7.0e6
//!     valve: { underlap_m: [5.0e-6, 5.0e-6, 5.0e-6, 5.0e-6] }
//! ```
//!
//! Nested mappings are parameter groups: `valve: {underlap_m: …}` is the parameter `valve.underlap_m`.
//! A key without a leading `/` is taken relative to the root namespace (`plant_sim` = `/plant_sim`),
//! as rcl does; `*` matches one name token and `**` any number of them.
//!
//! This crate only extracts and merges the sections that apply to one node; typing and validation
//! belong to the code that owns the parameters (it deserializes the merged mapping with serde).

use serde::de::DeserializeOwned;
use serde_norway::{Mapping, Value};
use std::path::{Path, PathBuf};

mod typed;
pub use typed::{flatten, ParamValue, ParamValueError};

/// The key under a node name that holds its parameters.
pub const ROS_PARAMETERS_KEY: &str = "ros__parameters";

#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    #[error("{path}: cannot read parameter file: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not valid YAML: {source}")]
    Yaml {
        path: PathBuf,
        source: serde_norway::Error,
    },
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
    #[error("{path}: parameters of node '{node}': {source}")]
    Invalid {
        path: PathBuf,
        node: String,
        source: DeserializeError,
    },
}

/// A merged parameter mapping that does not make the struct: the dotted parameter that was wrong
/// (empty when the mapping as a whole was) and serde's reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeserializeError {
    pub parameter: String,
    pub reason: String,
}

impl std::fmt::Display for DeserializeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.parameter.is_empty() {
            f.write_str(&self.reason)
        } else {
            write!(f, "{}: {}", self.parameter, self.reason)
        }
    }
}

impl std::error::Error for DeserializeError {}

/// One parsed parameter file.
#[derive(Debug, Clone)]
pub struct ParamsFile {
    path: PathBuf,
    /// (node pattern, its `ros__parameters` mapping), in file order.
    sections: Vec<(String, Mapping)>,
}

impl ParamsFile {
    /// Reads and checks the overall shape of a parameter file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ParamsError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|source| ParamsError::Read {
            path: path.clone(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of a parameter file; `path` is only used in error messages.
    pub fn parse(text: &str, path: impl Into<PathBuf>) -> Result<Self, ParamsError> {
        let path = path.into();
        let root: Value = serde_norway::from_str(text).map_err(|source| ParamsError::Yaml {
            path: path.clone(),
            source,
        })?;
        let root = match root {
            Value::Mapping(m) => m,
            Value::Null => Mapping::new(),
            _ => {
                return Err(ParamsError::Format {
                    path,
                    what: "top level must be a mapping of node names".into(),
                })
            }
        };
        let mut sections = Vec::new();
        for (key, body) in root {
            let Value::String(node) = key else {
                return Err(ParamsError::Format {
                    path,
                    what: format!("node name {key:?} is not a string"),
                });
            };
            let Value::Mapping(body) = body else {
                return Err(ParamsError::Format {
                    path,
                    what: format!("'{node}' must be a mapping holding '{ROS_PARAMETERS_KEY}'"),
                });
            };
            let mut params = None;
            for (k, v) in body {
                match (k.as_str(), v) {
                    (Some(ROS_PARAMETERS_KEY), Value::Mapping(m)) => params = Some(m),
                    (Some(ROS_PARAMETERS_KEY), Value::Null) => params = Some(Mapping::new()),
                    (Some(ROS_PARAMETERS_KEY), _) => {
                        return Err(ParamsError::Format { path, what: format!("'{node}.{ROS_PARAMETERS_KEY}' must be a mapping") })
                    }
                    (other, _) => {
                        return Err(ParamsError::Format {
                            path,
                            what: format!("'{node}': unexpected key {:?}; only '{ROS_PARAMETERS_KEY}' may appear here", other.unwrap_or("<non-string>")),
                        })
                    }
                }
            }
            let params = params.ok_or_else(|| ParamsError::Format {
                path: path.clone(),
                what: format!("'{node}' has no '{ROS_PARAMETERS_KEY}'"),
            })?;
            sections.push((absolute_node_pattern(&node), params));
        }
        Ok(Self { path, sections })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The node patterns of the file, in file order (absolute, e.g. `/plant_sim`, `/**`).
    pub fn node_patterns(&self) -> impl Iterator<Item = &str> {
        self.sections.iter().map(|(n, _)| n.as_str())
    }

    /// All sections that apply to the fully qualified node name `fq_node` (e.g. `/elbow/plant_sim`),
    /// deep-merged in file order (a later section wins key by key). Empty when none applies.
    pub fn for_node(&self, fq_node: &str) -> Mapping {
        let mut merged = Mapping::new();
        for (pattern, params) in &self.sections {
            if node_pattern_matches(pattern, fq_node) {
                deep_merge(&mut merged, params);
            }
        }
        merged
    }

    /// True when at least one section of the file applies to `fq_node`.
    pub fn applies_to(&self, fq_node: &str) -> bool {
        self.sections
            .iter()
            .any(|(p, _)| node_pattern_matches(p, fq_node))
    }

    /// Deserializes the merged parameters of `fq_node` into `T` (missing keys take `T`'s serde defaults).
    pub fn deserialize_node<T: DeserializeOwned>(&self, fq_node: &str) -> Result<T, ParamsError> {
        deserialize_mapping(self.for_node(fq_node)).map_err(|source| ParamsError::Invalid {
            path: self.path.clone(),
            node: fq_node.to_string(),
            source,
        })
    }
}

/// Deserializes a merged parameter mapping; the error names the dotted parameter that was wrong.
pub fn deserialize_mapping<T: DeserializeOwned>(params: Mapping) -> Result<T, DeserializeError> {
    serde_path_to_error::deserialize(Value::Mapping(params)).map_err(|e| {
        let path = e.path().to_string();
        DeserializeError {
            parameter: if path == "." { String::new() } else { path },
            reason: e.into_inner().to_string(),
        }
    })
}

/// Adds the leading `/` that rcl assumes for a relative node key.
fn absolute_node_pattern(key: &str) -> String {
    if key.starts_with('/') {
        key.to_string()
    } else {
        format!("/{key}")
    }
}

/// rcl's node-name wildcards: `*` one token, `**` zero or more tokens.
pub fn node_pattern_matches(pattern: &str, fq_node: &str) -> bool {
    let p: Vec<&str> = pattern.split('/').filter(|s| !s.is_empty()).collect();
    let n: Vec<&str> = fq_node.split('/').filter(|s| !s.is_empty()).collect();
    fn rec(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => rec(&p[1..], n) || (!n.is_empty() && rec(p, &n[1..])),
            (Some(&"*"), Some(_)) => rec(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => rec(&p[1..], &n[1..]),
            _ => false,
        }
    }
    rec(&p, &n)
}

/// Merges `src` into `dst`: nested mappings merge key by key, anything else is replaced.
pub fn deep_merge(dst: &mut Mapping, src: &Mapping) {
    for (k, v) in src {
        match (dst.get_mut(k), v) {
            (Some(Value::Mapping(d)), Value::Mapping(s)) => deep_merge(d, s),
            _ => {
                dst.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Loads several files (as `--params-file a --params-file b`; a later file wins) and merges what
/// applies to `fq_node`.
pub fn merged_for_node(files: &[ParamsFile], fq_node: &str) -> Mapping {
    let mut merged = Mapping::new();
    for f in files {
        deep_merge(&mut merged, &f.for_node(fq_node));
    }
    merged
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"
/**:
  ros__parameters:
    use_sim_time: true
    valve: { gain_m_per_v: 1.0, u_max_v: 10.0 }
plant_sim:
  ros__parameters:
    valve: { gain_m_per_v: 2.0 }
/elbow/plant_sim:
  ros__parameters:
    supply_pressure_pa: 8.0e6
"#;

    #[test]
    fn sections_merge_in_file_order_and_deeply() {
        let f = ParamsFile::parse(TEXT, "t.yaml").unwrap();
        let root = f.for_node("/plant_sim");
        let valve = root.get("valve").unwrap().as_mapping().unwrap();
        assert_eq!(valve.get("gain_m_per_v").unwrap().as_f64(), Some(2.0));
        assert_eq!(valve.get("u_max_v").unwrap().as_f64(), Some(10.0));
        assert!(root.get("supply_pressure_pa").is_none());
        let ns = f.for_node("/elbow/plant_sim");
        assert_eq!(ns.get("supply_pressure_pa").unwrap().as_f64(), Some(8.0e6));
        // the relative key means /plant_sim, so it does not reach the namespaced node
        assert_eq!(
            ns.get("valve")
                .unwrap()
                .as_mapping()
                .unwrap()
                .get("gain_m_per_v")
                .unwrap()
                .as_f64(),
            Some(1.0)
        );
    }

    #[test]
    fn wildcards() {
        assert!(node_pattern_matches("/**", "/a/b/c"));
        assert!(node_pattern_matches("/**/c", "/a/b/c"));
        assert!(node_pattern_matches("/**/c", "/c"));
        assert!(node_pattern_matches("/*/c", "/a/c"));
        assert!(!node_pattern_matches("/*/c", "/c"));
        assert!(!node_pattern_matches("/a", "/b"));
    }

    #[test]
    fn malformed_files_are_refused_with_the_reason() {
        let e = ParamsFile::parse("plant_sim: {parameters: {}}", "bad.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.yaml") && e.contains("unexpected key") && e.contains("parameters"),
            "{e}"
        );
        let e = ParamsFile::parse("plant_sim: 3", "bad.yaml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("must be a mapping"), "{e}");
        let e = ParamsFile::parse("plant_sim: {ros__parameters: [1]}", "bad.yaml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("must be a mapping"), "{e}");
        let e = ParamsFile::parse("a: [", "bad.yaml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not valid YAML"), "{e}");
    }
}

#[cfg(test)]
mod dependency_tests {
    /// Issue 12: `serde_yaml` is deprecated and unmaintained; the workspace reads YAML with
    /// `serde_norway` (its maintained fork, same `Value`/`Mapping` API). Nothing may pull the old
    /// crate back in.
    #[test]
    fn the_deprecated_serde_yaml_is_not_in_the_lock_file() {
        let lock = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../Cargo.lock");
        let text = std::fs::read_to_string(&lock).expect("Cargo.lock");
        assert!(text.contains("name = \"serde_norway\""));
        assert!(
            !text.contains("name = \"serde_yaml\""),
            "serde_yaml is back in {}",
            lock.display()
        );
    }
}
