//! A node's live parameters: declared from its [`ParamSpecSet`], overridden at start by
//! `--params-file` and `-p`, changed at run time through the parameter services or
//! [`Params::set`]. Every accepted change is announced to subscribers ([`Params::subscribe`]) and
//! on `/parameter_events`.

use crate::args::ParamOverride;
use crate::convert::{from_msg, to_msg};
use crate::spec::{ParamSpec, ParamSpecSet, ParamValue, ParamValues, Refused, ValueSource};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::rcl_interfaces as rcl;
use limbact_params::ParamsFile;
use std::sync::{mpsc, Arc, Mutex};

/// The name of the parameter every node has.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// An accepted change: the names whose value changed, and all values after it.
#[derive(Debug, Clone)]
pub struct ParamChange {
    pub changed: Vec<String>,
    pub values: ParamValues,
}

type EventSink = Box<dyn Fn(&rcl::ParameterEvent) + Send + Sync>;
type Clock = Box<dyn Fn() -> Time + Send + Sync>;

struct Inner {
    spec: ParamSpecSet,
    fq_node: String,
    values: Mutex<ParamValues>,
    listeners: Mutex<Vec<mpsc::Sender<ParamChange>>>,
    event_sink: Mutex<Option<EventSink>>,
    clock: Mutex<Option<Clock>>,
}

/// Shared handle to a node's parameters (cheap to clone, usable from any thread).
#[derive(Clone)]
pub struct Params(Arc<Inner>);

/// A handle that does not keep the parameters alive (for objects the parameters refer to, such
/// as the node clock used to stamp events, so that no reference cycle forms).
#[derive(Clone)]
pub struct WeakParams(std::sync::Weak<Inner>);

impl WeakParams {
    pub fn upgrade(&self) -> Option<Params> {
        self.0.upgrade().map(Params)
    }
}

/// Why the start-up parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeclareError {
    #[error("{0}")]
    File(String),
    #[error(transparent)]
    Refused(#[from] Refused),
}

/// The spec with `use_sim_time` (live, false), which every node declares, added if missing.
pub fn with_use_sim_time(spec: ParamSpecSet) -> ParamSpecSet {
    if spec.get(USE_SIM_TIME).is_some() {
        spec
    } else {
        spec.param(
            ParamSpec::bool(USE_SIM_TIME, false)
                .live()
                .describe("use the /clock topic as time source instead of the wall clock"),
        )
    }
}

impl Params {
    /// Declares `spec` (plus `use_sim_time` if the spec lacks it) for node `fq_node`, then applies
    /// the parameter files (in order) and the `-p` overrides. A key in a section written for this
    /// node exactly (`/ns/node:`) must be declared; keys of wildcard sections (`/**:`) that this
    /// node does not declare are meant for other nodes and are skipped.
    pub fn declare(
        spec: ParamSpecSet,
        fq_node: &str,
        files: &[ParamsFile],
        cli: &[ParamOverride],
    ) -> Result<Self, DeclareError> {
        let spec = with_use_sim_time(spec);
        let defaults = spec.defaults()?;
        let mut changes: Vec<(String, ParamValue, ValueSource)> = Vec::new();
        for file in files {
            for (pattern, section) in file.sections_for_node(fq_node) {
                let typed = limbact_params::flatten(section).map_err(|(key, reason)| {
                    DeclareError::File(format!(
                        "{}: '{pattern}': parameter '{key}': {reason}",
                        file.path().display()
                    ))
                })?;
                let exact = !pattern.contains('*');
                for (name, value) in typed {
                    if spec.get(&name).is_none() {
                        if exact {
                            return Err(DeclareError::File(format!(
                                "{}: '{pattern}': parameter '{name}' is not declared by this node (declared: {})",
                                file.path().display(),
                                spec.names().join(", ")
                            )));
                        }
                        log::debug!(
                            "{}: '{pattern}': skipping '{name}', not a parameter of {fq_node}",
                            file.path().display()
                        );
                        continue;
                    }
                    changes.push((name, value, ValueSource::File(file.path().to_path_buf())));
                }
            }
        }
        for o in cli {
            changes.push((o.name.clone(), o.value.clone(), ValueSource::CommandLine));
        }
        let (values, _) =
            spec.apply_sourced(&defaults, &changes, ValueSource::CommandLine, true)?;
        Ok(Params(Arc::new(Inner {
            spec,
            fq_node: fq_node.to_string(),
            values: Mutex::new(values),
            listeners: Mutex::new(Vec::new()),
            event_sink: Mutex::new(None),
            clock: Mutex::new(None),
        })))
    }

    pub fn spec(&self) -> &ParamSpecSet {
        &self.0.spec
    }

    pub fn downgrade(&self) -> WeakParams {
        WeakParams(Arc::downgrade(&self.0))
    }
    pub fn fully_qualified_node_name(&self) -> &str {
        &self.0.fq_node
    }

    fn lock_values(&self) -> std::sync::MutexGuard<'_, ParamValues> {
        // a panic while holding the lock cannot leave the values half-changed (they are replaced whole)
        self.0.values.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A consistent snapshot of all values.
    pub fn values(&self) -> ParamValues {
        self.lock_values().clone()
    }
    pub fn get(&self, name: &str) -> Option<ParamValue> {
        self.lock_values().get(name).cloned()
    }
    pub fn f64(&self, name: &str) -> Result<f64, crate::spec::ValueError> {
        self.lock_values().f64(name)
    }
    pub fn i64(&self, name: &str) -> Result<i64, crate::spec::ValueError> {
        self.lock_values().i64(name)
    }
    pub fn bool(&self, name: &str) -> Result<bool, crate::spec::ValueError> {
        self.lock_values().bool(name)
    }
    pub fn str(&self, name: &str) -> Result<String, crate::spec::ValueError> {
        self.lock_values().str(name)
    }
    pub fn f64_array(&self, name: &str) -> Result<Vec<f64>, crate::spec::ValueError> {
        self.lock_values().f64_array(name)
    }

    /// A receiver of every accepted change from now on. Poll it with `try_recv` in the node's loop.
    pub fn subscribe(&self) -> mpsc::Receiver<ParamChange> {
        let (tx, rx) = mpsc::channel();
        self.0
            .listeners
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(tx);
        rx
    }

    /// Where to publish `/parameter_events` (set by the node once its publisher exists); the
    /// declaration event (all parameters as new) is sent at once.
    pub fn set_event_sink(&self, sink: impl Fn(&rcl::ParameterEvent) + Send + Sync + 'static) {
        let values = self.values();
        let event = rcl::ParameterEvent {
            stamp: self.now(),
            node: self.0.fq_node.clone(),
            new_parameters: values
                .iter()
                .map(|(n, v)| rcl::Parameter {
                    name: n.clone(),
                    value: to_msg(v),
                })
                .collect(),
            ..Default::default()
        };
        sink(&event);
        *self.0.event_sink.lock().unwrap_or_else(|e| e.into_inner()) = Some(Box::new(sink));
    }

    /// The time source for event stamps (the node's clock, which honours `use_sim_time`).
    pub fn set_clock(&self, clock: impl Fn() -> Time + Send + Sync + 'static) {
        *self.0.clock.lock().unwrap_or_else(|e| e.into_inner()) = Some(Box::new(clock));
    }

    fn now(&self) -> Time {
        match &*self.0.clock.lock().unwrap_or_else(|e| e.into_inner()) {
            Some(c) => c(),
            None => Time::now_system(),
        }
    }

    /// Changes several parameters as one: all are applied, or none (the reason says which and why).
    pub fn set(
        &self,
        changes: &[(String, ParamValue)],
        source: ValueSource,
    ) -> Result<Vec<String>, Refused> {
        let change = {
            let mut values = self.lock_values();
            let (next, changed) = self.0.spec.apply(&values, changes, source, false)?;
            *values = next.clone();
            ParamChange {
                changed,
                values: next,
            }
        };
        if !change.changed.is_empty() {
            self.announce(&change);
        }
        Ok(change.changed)
    }

    fn announce(&self, change: &ParamChange) {
        self.0
            .listeners
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|tx| tx.send(change.clone()).is_ok());
        if let Some(sink) = &*self.0.event_sink.lock().unwrap_or_else(|e| e.into_inner()) {
            let event = rcl::ParameterEvent {
                stamp: self.now(),
                node: self.0.fq_node.clone(),
                changed_parameters: change
                    .changed
                    .iter()
                    .filter_map(|n| {
                        change.values.get(n).map(|v| rcl::Parameter {
                            name: n.clone(),
                            value: to_msg(v),
                        })
                    })
                    .collect(),
                ..Default::default()
            };
            sink(&event);
        }
    }

    // ---- the six rcl_interfaces services (transport-free) ----

    pub fn get_parameters(&self, req: &rcl::GetParametersRequest) -> rcl::GetParametersResponse {
        let values = self.lock_values();
        rcl::GetParametersResponse {
            values: req
                .names
                .iter()
                .map(|n| values.get(n).map(to_msg).unwrap_or_default())
                .collect(),
        }
    }

    pub fn get_parameter_types(
        &self,
        req: &rcl::GetParameterTypesRequest,
    ) -> rcl::GetParameterTypesResponse {
        rcl::GetParameterTypesResponse {
            types: req
                .names
                .iter()
                .map(|n| {
                    self.0
                        .spec
                        .get(n)
                        .map(|s| s.ty.code())
                        .unwrap_or(rcl::parameter_type::NOT_SET)
                })
                .collect(),
        }
    }

    /// Decodes a request's parameters; the first undecodable one refuses the request.
    fn decode(params: &[rcl::Parameter]) -> Result<Vec<(String, ParamValue)>, Refused> {
        params
            .iter()
            .map(|p| {
                from_msg(&p.value)
                    .map(|v| (p.name.clone(), v))
                    .map_err(|reason| Refused {
                        name: p.name.clone(),
                        reason: reason.to_string(),
                        source_: ValueSource::Service,
                    })
            })
            .collect()
    }

    fn set_from_service(&self, params: &[rcl::Parameter]) -> Result<(), Refused> {
        let changes = Self::decode(params)?;
        self.set(&changes, ValueSource::Service).map(|_| ())
    }

    /// `set_parameters`: validated as a whole like `set_parameters_atomically` (one bad value
    /// changes nothing); each result says whether its parameter was set, and why not.
    pub fn set_parameters(&self, req: &rcl::SetParametersRequest) -> rcl::SetParametersResponse {
        let results = match self.set_from_service(&req.parameters) {
            Ok(()) => req
                .parameters
                .iter()
                .map(|_| rcl::SetParametersResult {
                    successful: true,
                    reason: String::new(),
                })
                .collect(),
            Err(refused) => req
                .parameters
                .iter()
                .map(|p| rcl::SetParametersResult {
                    successful: false,
                    reason: if p.name == refused.name || self.0.spec.get(&refused.name).is_none() {
                        refusal_text(&refused)
                    } else {
                        format!(
                            "not set: the same request was refused ({})",
                            refusal_text(&refused)
                        )
                    },
                })
                .collect(),
        };
        rcl::SetParametersResponse { results }
    }

    pub fn set_parameters_atomically(
        &self,
        req: &rcl::SetParametersAtomicallyRequest,
    ) -> rcl::SetParametersAtomicallyResponse {
        let result = match self.set_from_service(&req.parameters) {
            Ok(()) => rcl::SetParametersResult {
                successful: true,
                reason: String::new(),
            },
            Err(refused) => rcl::SetParametersResult {
                successful: false,
                reason: refusal_text(&refused),
            },
        };
        rcl::SetParametersAtomicallyResponse { result }
    }

    /// `list_parameters` with rcl's prefix and depth rules (`depth` 0 = unlimited).
    pub fn list_parameters(&self, req: &rcl::ListParametersRequest) -> rcl::ListParametersResponse {
        let depth = req.depth as usize;
        let within = |rest: &str| depth == 0 || rest.matches('.').count() < depth;
        let mut result = rcl::ListParametersResult::default();
        for name in self.0.spec.names() {
            let take = if req.prefixes.is_empty() {
                within(&name)
            } else {
                req.prefixes
                    .iter()
                    .any(|p| name == *p || name.strip_prefix(&format!("{p}.")).is_some_and(within))
            };
            if take {
                if let Some((group, _)) = name.rsplit_once('.') {
                    if !result.prefixes.iter().any(|g| g == group) {
                        result.prefixes.push(group.to_string());
                    }
                }
                result.names.push(name);
            }
        }
        rcl::ListParametersResponse { result }
    }

    pub fn describe_parameters(
        &self,
        req: &rcl::DescribeParametersRequest,
    ) -> rcl::DescribeParametersResponse {
        rcl::DescribeParametersResponse {
            descriptors: req
                .names
                .iter()
                .map(|n| {
                    self.0
                        .spec
                        .descriptor(n)
                        .unwrap_or_else(|| rcl::ParameterDescriptor {
                            name: n.clone(),
                            ..Default::default()
                        })
                })
                .collect(),
        }
    }
}

/// The reason text ROS users read after `Setting parameter failed:`.
fn refusal_text(r: &Refused) -> String {
    if r.reason.starts_with("rule broken") {
        format!("{} ({})", r.reason, r.name)
    } else {
        format!("parameter '{}' {}", r.name, r.reason)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::tests::example_spec;

    fn param(name: &str, v: ParamValue) -> rcl::Parameter {
        rcl::Parameter {
            name: name.into(),
            value: to_msg(&v),
        }
    }

    #[test]
    fn files_then_command_line_later_wins_and_errors_name_file_and_key() {
        let a = ParamsFile::parse(
            "/**:\n  ros__parameters:\n    kp: 1.0\n    other_nodes_param: 3\n",
            "a.yaml",
        )
        .unwrap();
        let b = ParamsFile::parse(
            "/elbow/ctl:\n  ros__parameters:\n    kp: 2.0\n    limits: {u_max_v: 5.0}\n",
            "b.yaml",
        )
        .unwrap();
        let cli = vec![ParamOverride {
            node: None,
            name: "mode".into(),
            value: ParamValue::String("pid".into()),
        }];
        let p = Params::declare(example_spec(), "/elbow/ctl", &[a.clone(), b], &cli).unwrap();
        assert_eq!(p.f64("kp").unwrap(), 2.0);
        assert_eq!(p.f64("limits.u_max_v").unwrap(), 5.0);
        assert_eq!(p.str("mode").unwrap(), "pid");
        assert!(!p.bool(USE_SIM_TIME).unwrap());

        let typo = ParamsFile::parse(
            "/elbow/ctl:\n  ros__parameters:\n    kq: 2.0\n",
            "typo.yaml",
        )
        .unwrap();
        let e = Params::declare(example_spec(), "/elbow/ctl", &[typo], &[])
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("typo.yaml") && e.contains("'kq' is not declared"),
            "{e}"
        );
        let wrong =
            ParamsFile::parse("/**:\n  ros__parameters:\n    kp: fast\n", "wrong.yaml").unwrap();
        let e = Params::declare(example_spec(), "/elbow/ctl", &[wrong], &[])
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.starts_with("wrong.yaml: parameter 'kp' is of type double"),
            "{e}"
        );
        let cli = vec![ParamOverride {
            node: None,
            name: "kp".into(),
            value: ParamValue::Double(99.0),
        }];
        let e = Params::declare(example_spec(), "/elbow/ctl", &[], &cli)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.starts_with("command line (-p): parameter 'kp' 99.0 is outside"),
            "{e}"
        );
    }

    #[test]
    fn services_get_set_refuse_list_describe() {
        let p = Params::declare(example_spec(), "/ctl", &[], &[]).unwrap();
        let events = Arc::new(Mutex::new(Vec::new()));
        let ev = events.clone();
        p.set_event_sink(move |e| ev.lock().unwrap().push(e.clone()));
        let changes = p.subscribe();

        let r = p.get_parameters(&rcl::GetParametersRequest {
            names: vec!["kp".into(), "nope".into()],
        });
        assert_eq!(r.values[0].double_value, 0.5);
        assert_eq!(r.values[1].type_, rcl::parameter_type::NOT_SET);

        let ok = p.set_parameters(&rcl::SetParametersRequest {
            parameters: vec![param("kp", ParamValue::Double(1.5))],
        });
        assert!(ok.results[0].successful);
        assert_eq!(p.f64("kp").unwrap(), 1.5);
        let change = changes.try_recv().expect("a change notification");
        assert_eq!(change.changed, vec!["kp"]);

        let bad = p.set_parameters(&rcl::SetParametersRequest {
            parameters: vec![
                param("kp", ParamValue::Double(2.0)),
                param("mode", ParamValue::String("bang".into())),
            ],
        });
        assert!(!bad.results[0].successful && !bad.results[1].successful);
        assert_eq!(
            bad.results[1].reason,
            "parameter 'mode' 'bang' is not one of: pi, pid"
        );
        assert!(
            bad.results[0]
                .reason
                .starts_with("not set: the same request was refused"),
            "{:?}",
            bad.results
        );
        // a broken cross-field rule refuses every parameter of the request with the rule's reason
        let rule = p.set_parameters(&rcl::SetParametersRequest {
            parameters: vec![
                param("kp", ParamValue::Double(2.0)),
                param("limits.u_min_v", ParamValue::Double(50.0)),
            ],
        });
        assert!(
            rule.results
                .iter()
                .all(|r| !r.successful && r.reason.contains("must be below")),
            "{:?}",
            rule.results
        );
        assert_eq!(p.f64("kp").unwrap(), 1.5, "nothing changed");
        assert!(changes.try_recv().is_err());

        let r = p.set_parameters_atomically(&rcl::SetParametersAtomicallyRequest {
            parameters: vec![param("rate_hz", ParamValue::Integer(5))],
        });
        assert!(!r.result.successful);
        assert!(
            r.result
                .reason
                .starts_with("parameter 'rate_hz' is read-only"),
            "{}",
            r.result.reason
        );

        let all = p
            .list_parameters(&rcl::ListParametersRequest {
                prefixes: vec![],
                depth: 0,
            })
            .result;
        assert!(
            all.names.contains(&"valve.underlap_m".to_string())
                && all.names.contains(&USE_SIM_TIME.to_string())
        );
        assert_eq!(all.prefixes, vec!["limits", "valve"]);
        let top = p
            .list_parameters(&rcl::ListParametersRequest {
                prefixes: vec![],
                depth: 1,
            })
            .result;
        assert!(!top.names.iter().any(|n| n.contains('.')), "{top:?}");
        let limits = p
            .list_parameters(&rcl::ListParametersRequest {
                prefixes: vec!["limits".into()],
                depth: 0,
            })
            .result;
        assert_eq!(limits.names, vec!["limits.u_min_v", "limits.u_max_v"]);

        let d = p.describe_parameters(&rcl::DescribeParametersRequest {
            names: vec!["kp".into()],
        });
        assert_eq!(d.descriptors[0].description, "proportional gain [V/(N·m)]");
        let t = p.get_parameter_types(&rcl::GetParameterTypesRequest {
            names: vec!["mode".into(), "x".into()],
        });
        assert_eq!(
            t.types,
            vec![rcl::parameter_type::STRING, rcl::parameter_type::NOT_SET]
        );

        let ev = events.lock().unwrap();
        assert_eq!(ev.len(), 2, "declaration + one accepted change");
        assert_eq!(ev[0].new_parameters.len(), p.spec().specs().len());
        assert_eq!(
            ev[1].changed_parameters,
            vec![param("kp", ParamValue::Double(1.5))]
        );
        assert_eq!(ev[1].node, "/ctl");
    }
}
