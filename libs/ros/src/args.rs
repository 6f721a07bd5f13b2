//! `--ros-args` parsing with rcl's rules.
//!
//! ```text
//! node_exe [own args] --ros-args -p name:=value --params-file f.yaml -r from:=to \
//!          -r __ns:=/elbow -r __node:=plant --log-level debug -- [own args]
//! ```
//! Everything between `--ros-args` and `--` (or the end) is a ROS argument; `--ros-args` may appear
//! several times. Arguments outside are returned untouched for the program's own parser. A ROS
//! argument this parser does not know is an error, never silently ignored.

use crate::names::RemapRule;
use limbact_params::ParamValue;
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArgsError {
    #[error("--ros-args: '{flag}' needs a value")]
    MissingValue { flag: String },
    #[error("--ros-args: unknown ROS argument '{arg}' (known: -r/--remap, -p/--param, --params-file, --log-level, --log-config-file, -e/--enclave, --enable/disable-{{rosout,stdout,external-lib}}-logs; end ROS arguments with --)")]
    Unknown { arg: String },
    #[error("--ros-args: {flag} '{rule}': {reason}")]
    BadRule {
        flag: String,
        rule: String,
        reason: String,
    },
}

/// A `-p name:=value` override; `node` restricts it to one node name (`-p node:name:=value`).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamOverride {
    pub node: Option<String>,
    pub name: String,
    pub value: ParamValue,
}

/// Log severities as rcl names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    pub fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_lowercase().as_str() {
            "debug" => Some(LogLevel::Debug),
            "info" => Some(LogLevel::Info),
            "warn" | "warning" => Some(LogLevel::Warn),
            "error" => Some(LogLevel::Error),
            "fatal" => Some(LogLevel::Fatal),
            _ => None,
        }
    }
    /// The `rcl_interfaces/msg/Log` level code.
    pub fn code(self) -> u8 {
        match self {
            LogLevel::Debug => 10,
            LogLevel::Info => 20,
            LogLevel::Warn => 30,
            LogLevel::Error => 40,
            LogLevel::Fatal => 50,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            LogLevel::Debug => "DEBUG",
            LogLevel::Info => "INFO",
            LogLevel::Warn => "WARN",
            LogLevel::Error => "ERROR",
            LogLevel::Fatal => "FATAL",
        }
    }
}

/// Everything `--ros-args` said, in command-line order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-r` rules except `__ns` and `__node`.
    pub remaps: Vec<RemapRule>,
    /// `-r __ns:=/x` (the last one wins; node-specific ones are kept with their node).
    pub namespace: Vec<(Option<String>, String)>,
    /// `-r __node:=name` (alias `__name`).
    pub node_name: Vec<(Option<String>, String)>,
    pub params: Vec<ParamOverride>,
    /// `--params-file`, in order (a later file wins).
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL` (default level) …
    pub log_level: Option<LogLevel>,
    /// … and `--log-level logger:=LEVEL`.
    pub logger_levels: Vec<(String, LogLevel)>,
    pub log_config_file: Option<PathBuf>,
    pub enclave: Option<String>,
    /// `--enable/--disable-rosout-logs` (default: enabled).
    pub rosout_logs: Option<bool>,
    pub stdout_logs: Option<bool>,
    pub external_lib_logs: Option<bool>,
}

impl RosArgs {
    /// Splits `args` (without the program name) into the ROS arguments and the program's own.
    pub fn parse<I, S>(args: I) -> Result<(RosArgs, Vec<String>), ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut ros = RosArgs::default();
        let mut own = Vec::new();
        let mut in_ros = false;
        let mut it = args.into_iter().map(Into::into);
        while let Some(arg) = it.next() {
            if arg == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                own.push(arg);
                continue;
            }
            let mut value = |flag: &str| {
                it.next().ok_or_else(|| ArgsError::MissingValue {
                    flag: flag.to_string(),
                })
            };
            match arg.as_str() {
                "--" => in_ros = false,
                "-r" | "--remap" => {
                    let rule = value(&arg)?;
                    ros.add_remap(&arg, &rule)?;
                }
                "-p" | "--param" => {
                    let rule = value(&arg)?;
                    ros.params.push(parse_param_rule(&arg, &rule)?);
                }
                "--params-file" => ros.params_files.push(PathBuf::from(value(&arg)?)),
                "--log-level" => {
                    let v = value(&arg)?;
                    let bad = |reason: &str| ArgsError::BadRule {
                        flag: arg.clone(),
                        rule: v.clone(),
                        reason: reason.to_string(),
                    };
                    match v.split_once(":=") {
                        Some((logger, level)) => {
                            let level = LogLevel::parse(level).ok_or_else(|| {
                                bad("level must be debug, info, warn, error or fatal")
                            })?;
                            ros.logger_levels.push((logger.to_string(), level));
                        }
                        None => {
                            ros.log_level = Some(LogLevel::parse(&v).ok_or_else(|| {
                                bad("level must be debug, info, warn, error or fatal")
                            })?)
                        }
                    }
                }
                "--log-config-file" => ros.log_config_file = Some(PathBuf::from(value(&arg)?)),
                "-e" | "--enclave" => ros.enclave = Some(value(&arg)?),
                "--enable-rosout-logs" => ros.rosout_logs = Some(true),
                "--disable-rosout-logs" => ros.rosout_logs = Some(false),
                "--enable-stdout-logs" => ros.stdout_logs = Some(true),
                "--disable-stdout-logs" => ros.stdout_logs = Some(false),
                "--enable-external-lib-logs" => ros.external_lib_logs = Some(true),
                "--disable-external-lib-logs" => ros.external_lib_logs = Some(false),
                _ => return Err(ArgsError::Unknown { arg }),
            }
        }
        Ok((ros, own))
    }

    /// Parses `std::env::args()` (skipping the program name).
    pub fn from_env() -> Result<(RosArgs, Vec<String>), ArgsError> {
        Self::parse(std::env::args().skip(1))
    }

    fn add_remap(&mut self, flag: &str, rule: &str) -> Result<(), ArgsError> {
        let bad = |reason: &str| ArgsError::BadRule {
            flag: flag.to_string(),
            rule: rule.to_string(),
            reason: reason.to_string(),
        };
        let (lhs, to) = rule
            .split_once(":=")
            .ok_or_else(|| bad("expected from:=to"))?;
        let (node, from) = split_node_prefix(lhs);
        if from.is_empty() || to.is_empty() {
            return Err(bad("both sides of := must be non-empty"));
        }
        match from {
            "__ns" => {
                crate::names::validate_namespace(to).map_err(|e| bad(&e.to_string()))?;
                self.namespace.push((node, to.to_string()));
            }
            "__node" | "__name" => {
                crate::names::validate_node_name(to).map_err(|e| bad(&e.to_string()))?;
                self.node_name.push((node, to.to_string()));
            }
            _ if from.starts_with("__") => {
                return Err(bad("unknown special remap (known: __ns, __node)"))
            }
            _ => {
                crate::names::validate_topic_name(from).map_err(|e| bad(&format!("from: {e}")))?;
                crate::names::validate_topic_name(to).map_err(|e| bad(&format!("to: {e}")))?;
                self.remaps.push(RemapRule {
                    node,
                    from: from.to_string(),
                    to: to.to_string(),
                });
            }
        }
        Ok(())
    }

    /// The node name after `__node` remaps that apply to a node created as `default_name`.
    pub fn resolved_node_name(&self, default_name: &str) -> String {
        last_applying(&self.node_name, default_name)
            .unwrap_or(default_name)
            .to_string()
    }

    /// The namespace after `__ns` remaps (`default_namespace` if none applies).
    pub fn resolved_namespace(&self, default_name: &str, default_namespace: &str) -> String {
        last_applying(&self.namespace, default_name)
            .unwrap_or(default_namespace)
            .to_string()
    }

    /// The `-p` overrides that apply to the node called `node_name`, in order.
    pub fn params_for<'a>(
        &'a self,
        node_name: &'a str,
    ) -> impl Iterator<Item = &'a ParamOverride> + 'a {
        self.params
            .iter()
            .filter(move |p| p.node.as_deref().is_none_or(|n| n == node_name))
    }
}

fn last_applying<'a>(rules: &'a [(Option<String>, String)], node: &str) -> Option<&'a str> {
    rules
        .iter()
        .rev()
        .find(|(n, _)| n.as_deref().is_none_or(|n| n == node))
        .map(|(_, v)| v.as_str())
}

/// `node:rest` → (Some(node), rest); a name that starts with `/` or `~` has no node prefix.
fn split_node_prefix(lhs: &str) -> (Option<String>, &str) {
    match lhs.split_once(':') {
        Some((node, rest)) if !node.is_empty() && !node.starts_with(['/', '~']) => {
            (Some(node.to_string()), rest)
        }
        _ => (None, lhs),
    }
}

fn parse_param_rule(flag: &str, rule: &str) -> Result<ParamOverride, ArgsError> {
    let bad = |reason: String| ArgsError::BadRule {
        flag: flag.to_string(),
        rule: rule.to_string(),
        reason,
    };
    let (lhs, value) = rule
        .split_once(":=")
        .ok_or_else(|| bad("expected name:=value".into()))?;
    let (node, name) = split_node_prefix(lhs);
    crate::names::validate_parameter_name(name).map_err(|e| bad(e.to_string()))?;
    let value = ParamValue::parse_cli(value).map_err(|e| bad(e.to_string()))?;
    Ok(ParamOverride {
        node,
        name: name.to_string(),
        value,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<(RosArgs, Vec<String>), ArgsError> {
        RosArgs::parse(s.split_whitespace())
    }

    #[test]
    fn full_command_line() {
        let (ros, own) = parse(
            "--rate 5 --ros-args -p gain:=1.5 -p n:=3 -p on:=true -p list:=[1,2] -p mode:=pid \
             --params-file a.yaml --params-file b.yaml -r joint_states:=/sim/joints -r __ns:=/elbow \
             -r __node:=plant --log-level debug --log-level rcl:=warn -- --extra",
        )
        .unwrap();
        assert_eq!(own, vec!["--rate", "5", "--extra"]);
        let values: Vec<_> = ros
            .params
            .iter()
            .map(|p| (p.name.as_str(), p.value.clone()))
            .collect();
        assert_eq!(
            values,
            vec![
                ("gain", ParamValue::Double(1.5)),
                ("n", ParamValue::Integer(3)),
                ("on", ParamValue::Bool(true)),
                ("list", ParamValue::IntegerArray(vec![1, 2])),
                ("mode", ParamValue::String("pid".into())),
            ]
        );
        assert_eq!(
            ros.params_files,
            vec![PathBuf::from("a.yaml"), PathBuf::from("b.yaml")]
        );
        assert_eq!(
            ros.remaps,
            vec![RemapRule {
                node: None,
                from: "joint_states".into(),
                to: "/sim/joints".into()
            }]
        );
        assert_eq!(ros.resolved_namespace("plant_sim", "/"), "/elbow");
        assert_eq!(ros.resolved_node_name("plant_sim"), "plant");
        assert_eq!(ros.log_level, Some(LogLevel::Debug));
        assert_eq!(ros.logger_levels, vec![("rcl".to_string(), LogLevel::Warn)]);
    }

    #[test]
    fn node_prefixed_rules_apply_to_that_node_only() {
        let (ros, _) = parse(
            "--ros-args -r other:__ns:=/x -r plant_sim:__node:=p -p other:k:=1 -p plant_sim:k:=2",
        )
        .unwrap();
        assert_eq!(ros.resolved_namespace("plant_sim", "/"), "/");
        assert_eq!(ros.resolved_node_name("plant_sim"), "p");
        let mine: Vec<_> = ros
            .params_for("plant_sim")
            .map(|p| p.value.clone())
            .collect();
        assert_eq!(mine, vec![ParamValue::Integer(2)]);
    }

    #[test]
    fn several_ros_args_sections_and_plain_args() {
        let (ros, own) = parse("a --ros-args -p x:=1 -- b --ros-args -p y:=2").unwrap();
        assert_eq!(own, vec!["a", "b"]);
        assert_eq!(ros.params.len(), 2);
        let (ros, own) = parse("a b").unwrap();
        assert_eq!(own, vec!["a", "b"]);
        assert_eq!(ros, RosArgs::default());
    }

    #[test]
    fn mistakes_are_errors_that_say_what_was_wrong() {
        let e = parse("--ros-args --param-file x.yaml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown ROS argument '--param-file'"), "{e}");
        let e = parse("--ros-args -p").unwrap_err().to_string();
        assert!(e.contains("'-p' needs a value"), "{e}");
        let e = parse("--ros-args -p gain=1").unwrap_err().to_string();
        assert!(e.contains("expected name:=value"), "{e}");
        let e = parse("--ros-args -p gain:=[1,a]").unwrap_err().to_string();
        assert!(e.contains("mixes types"), "{e}");
        let e = parse("--ros-args -r __ns:=elbow").unwrap_err().to_string();
        assert!(e.contains("must start with '/'"), "{e}");
        let e = parse("--ros-args -r __node:=9lives")
            .unwrap_err()
            .to_string();
        assert!(e.contains("9lives"), "{e}");
        let e = parse("--ros-args --log-level loud")
            .unwrap_err()
            .to_string();
        assert!(e.contains("level must be"), "{e}");
        let e = parse("--ros-args -r a b").unwrap_err().to_string();
        assert!(e.contains("expected from:=to"), "{e}");
        let e = parse("--ros-args -r __foo:=x").unwrap_err().to_string();
        assert!(e.contains("unknown special remap"), "{e}");
    }
}
