//! ROS 2 names: validation, expansion (relative, `~/` private) and remapping, as rcl does it.
//!
//! * `/a/b` is absolute; `b` is relative to the node's namespace; `~` is the node itself
//!   (`/ns/node`), `~/x` is private to it (`/ns/node/x`).
//! * A remap rule `from:=to` is applied after expanding both sides for the node: it matches an
//!   expanded name exactly, and the first matching rule wins (rcl's order).

/// A `-r from:=to` rule of `--ros-args`; `node` restricts it to one node name (`-r node:from:=to`).
#[derive(Debug, Clone, PartialEq)]
pub struct RemapRule {
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// A name that ROS 2 would not accept; each variant quotes the name it refuses.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    #[error("node name '{0}' must be letters, digits and '_', not starting with a digit")]
    Node(String),
    #[error("namespace '{0}' must start with '/'")]
    NamespaceNotAbsolute(String),
    #[error("namespace '{0}' must be '/'-separated names of letters, digits and '_' (no empty part, no trailing '/')")]
    Namespace(String),
    #[error("'{0}' is not a valid topic name (tokens of letters, digits and '_' separated by '/', optional leading '/' or '~/')")]
    Topic(String),
    #[error("parameter name '{0}' must be '.'-separated names of letters, digits and '_'")]
    Parameter(String),
}

fn valid_token(token: &str) -> bool {
    let mut chars = token.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A node name: letters, digits and `_`, not starting with a digit.
pub fn validate_node_name(name: &str) -> Result<(), NameError> {
    if valid_token(name) {
        Ok(())
    } else {
        Err(NameError::Node(name.to_string()))
    }
}

/// A namespace: `/`, or `/`-separated valid tokens starting with `/` and not ending with it.
pub fn validate_namespace(ns: &str) -> Result<(), NameError> {
    if ns == "/" {
        return Ok(());
    }
    let Some(rest) = ns.strip_prefix('/') else {
        return Err(NameError::NamespaceNotAbsolute(ns.to_string()));
    };
    if rest.split('/').all(valid_token) {
        Ok(())
    } else {
        Err(NameError::Namespace(ns.to_string()))
    }
}

/// A topic or service name before expansion: absolute, relative, `~` or `~/…`.
pub fn validate_topic_name(name: &str) -> Result<(), NameError> {
    let body = if name == "~" {
        return Ok(());
    } else if let Some(rest) = name.strip_prefix("~/") {
        rest
    } else if let Some(rest) = name.strip_prefix('/') {
        rest
    } else {
        name
    };
    if !body.is_empty() && body.split('/').all(valid_token) {
        Ok(())
    } else {
        Err(NameError::Topic(name.to_string()))
    }
}

/// A parameter name: tokens of letters, digits and `_`, separated by `.`.
pub fn validate_parameter_name(name: &str) -> Result<(), NameError> {
    if !name.is_empty() && name.split('.').all(valid_token) {
        Ok(())
    } else {
        Err(NameError::Parameter(name.to_string()))
    }
}

/// `/ns` + `node` → `/ns/node`.
pub fn fully_qualified_node_name(namespace: &str, node: &str) -> String {
    if namespace == "/" {
        format!("/{node}")
    } else {
        format!("{namespace}/{node}")
    }
}

/// Expands a topic/service name for a node (no remapping).
pub fn expand_name(name: &str, namespace: &str, node: &str) -> Result<String, NameError> {
    validate_topic_name(name)?;
    let fq_node = fully_qualified_node_name(namespace, node);
    Ok(if name == "~" {
        fq_node
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{fq_node}/{rest}")
    } else if name.starts_with('/') {
        name.to_string()
    } else if namespace == "/" {
        format!("/{name}")
    } else {
        format!("{namespace}/{name}")
    })
}

/// A node's name context: its namespace, its name and the remap rules that apply to it.
#[derive(Debug, Clone)]
pub struct NameResolver {
    namespace: String,
    node: String,
    /// (expanded from, expanded to), in command-line order.
    rules: Vec<(String, String)>,
}

impl NameResolver {
    pub fn new(namespace: &str, node: &str, remaps: &[RemapRule]) -> Result<Self, NameError> {
        validate_namespace(namespace)?;
        validate_node_name(node)?;
        let mut rules = Vec::new();
        for r in remaps
            .iter()
            .filter(|r| r.node.as_deref().is_none_or(|n| n == node))
        {
            rules.push((
                expand_name(&r.from, namespace, node)?,
                expand_name(&r.to, namespace, node)?,
            ));
        }
        Ok(Self {
            namespace: namespace.to_string(),
            node: node.to_string(),
            rules,
        })
    }

    pub fn namespace(&self) -> &str {
        &self.namespace
    }
    pub fn node_name(&self) -> &str {
        &self.node
    }
    pub fn fully_qualified_node_name(&self) -> String {
        fully_qualified_node_name(&self.namespace, &self.node)
    }

    /// Expands `name` and applies the first remap rule that matches it.
    pub fn resolve(&self, name: &str) -> Result<String, NameError> {
        let expanded = expand_name(name, &self.namespace, &self.node)?;
        Ok(self
            .rules
            .iter()
            .find(|(from, _)| *from == expanded)
            .map(|(_, to)| to.clone())
            .unwrap_or(expanded))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(from: &str, to: &str) -> RemapRule {
        RemapRule {
            node: None,
            from: from.into(),
            to: to.into(),
        }
    }

    #[test]
    fn expansion() {
        assert_eq!(
            expand_name("joint_states", "/elbow", "plant").unwrap(),
            "/elbow/joint_states"
        );
        assert_eq!(
            expand_name("joint_states", "/", "plant").unwrap(),
            "/joint_states"
        );
        assert_eq!(expand_name("/clock", "/elbow", "plant").unwrap(), "/clock");
        assert_eq!(
            expand_name("~/state", "/elbow", "plant").unwrap(),
            "/elbow/plant/state"
        );
        assert_eq!(expand_name("~", "/", "plant").unwrap(), "/plant");
        assert!(expand_name("a//b", "/", "n").is_err());
        assert!(expand_name("1a", "/", "n").is_err());
        assert!(expand_name("", "/", "n").is_err());
    }

    #[test]
    fn remaps_match_expanded_names_and_the_first_wins() {
        let r = NameResolver::new(
            "/elbow",
            "plant",
            &[
                rule("joint_states", "/sim/joints"),
                rule("/elbow/joint_states", "/never"),
                rule("~/state", "state_out"),
            ],
        )
        .unwrap();
        assert_eq!(r.resolve("joint_states").unwrap(), "/sim/joints");
        assert_eq!(r.resolve("/elbow/joint_states").unwrap(), "/sim/joints");
        assert_eq!(r.resolve("~/state").unwrap(), "/elbow/state_out");
        assert_eq!(r.resolve("other").unwrap(), "/elbow/other");
        let only_other = NameResolver::new(
            "/",
            "plant",
            &[RemapRule {
                node: Some("ctl".into()),
                from: "a".into(),
                to: "b".into(),
            }],
        )
        .unwrap();
        assert_eq!(only_other.resolve("a").unwrap(), "/a");
    }

    #[test]
    fn validation() {
        assert!(validate_namespace("/").is_ok());
        assert!(validate_namespace("/a/b_2").is_ok());
        assert!(validate_namespace("/a/").is_err());
        assert!(validate_namespace("a").is_err());
        assert!(validate_node_name("plant_sim").is_ok());
        assert!(validate_node_name("plant-sim").is_err());
        assert!(validate_parameter_name("valve.underlap_m").is_ok());
        assert!(validate_parameter_name("valve..x").is_err());
    }
}
