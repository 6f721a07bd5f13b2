//! What a node tells about its parameters, all from its [`ParamSpecSet`]: the
//! `describe_parameters` descriptors (`ros2 param describe`), the Markdown table of
//! `docs/parameters.md`, an example parameter file, and `--print-params`, which prints them without
//! starting DDS.

use super::model::{Constraint, Mutability, ParamSpec, ParamType};
use super::set::ParamSpecSet;
use limbact_msgs::rcl_interfaces::{FloatingPointRange, IntegerRange, ParameterDescriptor};
use std::fmt::Write as _;

/// What `--print-params` prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrintFormat {
    /// `## <node>` and the table of docs/parameters.md (`--print-params`, `--print-params=markdown`)
    Markdown,
    /// a parameter file with every default, each with its description as a comment
    /// (`--print-params=yaml`)
    Yaml,
}

/// A `--print-params=` value that is neither `markdown` nor `yaml`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "--print-params={0}: expected --print-params, --print-params=markdown or --print-params=yaml"
)]
pub struct UnknownPrintFormat(pub String);

impl PrintFormat {
    /// The option among a program's own (non-ROS) arguments: `None` without it.
    pub fn from_args(own: &[String]) -> Result<Option<Self>, UnknownPrintFormat> {
        for a in own {
            match a.as_str() {
                "--print-params" | "--print-params=markdown" => return Ok(Some(Self::Markdown)),
                "--print-params=yaml" => return Ok(Some(Self::Yaml)),
                other => {
                    if let Some(v) = other.strip_prefix("--print-params=") {
                        return Err(UnknownPrintFormat(v.to_string()));
                    }
                }
            }
        }
        Ok(None)
    }
}

impl ParamSpecSet {
    /// What `<node> --print-params[=FORMAT]` prints: node `node`'s section of
    /// docs/parameters.md, or its example parameter file (section `/**/<node>`).
    pub fn print_params(&self, node: &str, format: PrintFormat) -> String {
        match format {
            PrintFormat::Markdown => format!("## {node}\n\n{}", self.markdown_table()),
            PrintFormat::Yaml => self.example_yaml(&format!("/**/{node}")),
        }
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
            .rules()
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
        let mut table = limbact_table::Table::new([
            "parameter",
            "type",
            "unit",
            "default",
            "allowed",
            "changeable",
            "description",
        ]);
        for s in self.specs() {
            let or_dash = |text: String| {
                if text.is_empty() {
                    "–".to_string()
                } else {
                    text
                }
            };
            table.row([
                format!("`{}`", s.name),
                s.ty.name().to_string(),
                or_dash(s.unit.clone()),
                format!("`{}`", s.default),
                or_dash(s.constraint_text()),
                if s.mutability == Mutability::Live {
                    "live"
                } else {
                    "at start"
                }
                .to_string(),
                s.description.replace('|', "\\|"),
            ]);
        }
        let mut t = table.markdown();
        if !self.rules().is_empty() {
            t.push_str("\nRules between parameters: ");
            t.push_str(
                &self
                    .rules()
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
        let mut specs: Vec<&ParamSpec> = self.specs().iter().collect();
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

#[cfg(test)]
mod tests {
    use super::super::tests::example_spec;
    use super::super::*;
    use limbact_msgs::rcl_interfaces::{parameter_type, FloatingPointRange, IntegerRange};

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
    fn print_params_reads_its_option_and_prints_markdown_or_yaml() {
        let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(PrintFormat::from_args(&args(&["x"])), Ok(None));
        assert_eq!(
            PrintFormat::from_args(&args(&["--print-params"])),
            Ok(Some(PrintFormat::Markdown))
        );
        assert_eq!(
            PrintFormat::from_args(&args(&["--print-params=yaml"])),
            Ok(Some(PrintFormat::Yaml))
        );
        let e = PrintFormat::from_args(&args(&["--print-params=html"])).unwrap_err();
        assert!(
            e.to_string().starts_with("--print-params=html: expected"),
            "{e}"
        );
        let spec = example_spec();
        let md = spec.print_params("ctl", PrintFormat::Markdown);
        assert!(md.starts_with("## ctl\n\n| parameter | type |"), "{md}");
        let yaml = spec.print_params("ctl", PrintFormat::Yaml);
        assert!(yaml.starts_with("/**/ctl:\n  ros__parameters:\n"), "{yaml}");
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
}
