//! [`RosNode`]: one call gives a node its command line, parameters (with services that answer
//! both RMW styles), names, clock, `/rosout` and typed publishers/subscriptions with the
//! project's QoS.
//!
//! ```no_run
//! use limbact_ros::{RosNode, spec::{ParamSpec, ParamSpecSet}, qos::TopicQos};
//! use limbact_msgs::limbact_interfaces::ValveCommand;
//! let spec = ParamSpecSet::new().param(ParamSpec::double("kp_v_per_nm", 0.05).unit("V/(N·m)").live().describe("torque loop gain"));
//! let (mut node, _own_args) = RosNode::from_command_line("torque_controller", "/", spec).expect("start");
//! let cmd = node.publisher::<ValveCommand>("valve_command", TopicQos::CommandPublisher).expect("publisher");
//! let changes = node.params().subscribe();
//! let kp = node.params().f64("kp_v_per_nm").expect("declared");
//! ```

use crate::args::{LogLevel, RosArgs};
use crate::clock::NodeClock;
use crate::diagnostics::Diagnostics;
use crate::env::DdsEnv;
use crate::names::NameResolver;
use crate::params::{DeclareError, Params};
use crate::participant::Participant;
use crate::qos::TopicQos;
use crate::rosout::Logger;
use crate::security::{Security, SecurityEnv};
use crate::services::{ServiceDef, ServiceServer};
use crate::spec::ParamSpecSet;
use limbact_msgs::rcl_interfaces as rcl;
use limbact_msgs::rosgraph_msgs::Clock;
use limbact_msgs::RosMessage;
use limbact_params::ParamsFile;
use ros2_client::{Context, MessageTypeName, Node, NodeName, NodeOptions, Publisher, Subscription};
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Args(#[from] crate::args::ArgsError),
    #[error(transparent)]
    Params(#[from] limbact_params::ParamsError),
    #[error(transparent)]
    Declare(#[from] DeclareError),
    #[error(transparent)]
    Name(#[from] crate::names::NameError),
    /// ros2-client refuses the node's name.
    #[error("node name {namespace}/{name}: {detail}")]
    NodeName {
        namespace: String,
        name: String,
        detail: String,
    },
    #[error("environment: {0}")]
    Env(#[source] crate::env::EnvError),
    #[error("DDS: {0}")]
    Participant(#[source] crate::env::EnvError),
    /// `ROS_SECURITY_*` / `--enclave` cannot be honoured (names the file and what is wrong).
    #[error(transparent)]
    Security(#[from] crate::security::SecurityError),
    /// A DDS entity (`what`: e.g. `publisher /elbow/valve_command`) cannot be made; `detail` is the
    /// DDS library's reason.
    #[error("DDS: {what}: {detail}")]
    Dds { what: String, detail: String },
    #[error("DDS: {0}")]
    Services(#[from] crate::services::ServiceError),
    #[error("DDS: {0}")]
    Discovery(#[from] crate::discovery::DiscoveryError),
    #[error(transparent)]
    PrintFormat(#[from] crate::spec::docs::UnknownPrintFormat),
    #[error("the parameter spec is broken: {0}")]
    Spec(crate::spec::Refused),
}

/// Everything a node needs from ROS 2.
pub struct RosNode {
    // field order = drop order: the service thread stops before the node and the context go
    /// takes the node's services out of the participant's `ros_discovery_info`
    _listed: Listed,
    services: ServiceServer,
    params: Params,
    names: NameResolver,
    clock: NodeClock,
    logger: Logger,
    node: Node,
    context: Context,
    args: RosArgs,
    env: DdsEnv,
    security: Security,
    /// the participant (shared with the other nodes of the process when it shares, see
    /// [`crate::participant`])
    participant: Arc<Participant>,
}

/// A node's entry of services in its participant's `ros_discovery_info`, removed on drop.
struct Listed {
    participant: Arc<Participant>,
    name: String,
}

impl Drop for Listed {
    fn drop(&mut self) {
        self.participant.discovery.remove_node(&self.name);
    }
}

impl RosNode {
    /// Reads `std::env::args()` and the ROS environment; returns the node and the program's own
    /// (non-ROS) arguments.
    ///
    /// With `--print-params[=markdown|yaml]` among the program's own arguments it prints the
    /// node's parameter documentation (its section of docs/parameters.md, or an example parameter
    /// file) and ends the process with status 0, like `--help`: no DDS participant is made, no
    /// root is needed.
    pub fn from_command_line(
        default_name: &str,
        default_namespace: &str,
        spec: ParamSpecSet,
    ) -> Result<(Self, Vec<String>), NodeError> {
        let (args, own) = RosArgs::from_env()?;
        if Self::print_params_if_asked(default_name, &spec, &args, &own)? {
            std::process::exit(0);
        }
        let env = DdsEnv::from_env().map_err(NodeError::Env)?;
        Ok((
            Self::new(default_name, default_namespace, spec, args, env)?,
            own,
        ))
    }

    /// `--print-params[=markdown|yaml]` among `own` (the program's own arguments): prints the
    /// node's parameter documentation (with `use_sim_time`) to stdout and returns `true`; without
    /// it, `false`. No DDS participant is made. For programs that read their own options before
    /// they start the node (`scenario`); [`Self::from_command_line`] calls it itself.
    pub fn print_params_if_asked(
        default_name: &str,
        spec: &ParamSpecSet,
        args: &RosArgs,
        own: &[String],
    ) -> Result<bool, NodeError> {
        let Some(format) = crate::spec::PrintFormat::from_args(own)? else {
            return Ok(false);
        };
        let spec = crate::params::with_use_sim_time(spec.clone());
        // a spec that cannot give its defaults (e.g. an undescribed parameter) is not printed
        spec.defaults().map_err(NodeError::Spec)?;
        print!(
            "{}",
            spec.print_params(&args.resolved_node_name(default_name), format)
        );
        Ok(true)
    }

    /// A node with the DDS security the process environment asks for (`ROS_SECURITY_*`, as rcl).
    pub fn new(
        default_name: &str,
        default_namespace: &str,
        spec: ParamSpecSet,
        args: RosArgs,
        env: DdsEnv,
    ) -> Result<Self, NodeError> {
        Self::with_security(
            default_name,
            default_namespace,
            spec,
            args,
            env,
            &SecurityEnv::from_env(),
        )
    }

    /// A node with the given security variables (the enclave from them or from `--enclave`).
    pub fn with_security(
        default_name: &str,
        default_namespace: &str,
        spec: ParamSpecSet,
        args: RosArgs,
        env: DdsEnv,
        security_env: &SecurityEnv,
    ) -> Result<Self, NodeError> {
        let security = security_env.resolve(args.enclave.as_deref())?;
        let node_name = args.resolved_node_name(default_name);
        let namespace = args.resolved_namespace(default_name, default_namespace);
        let names = NameResolver::new(&namespace, &node_name, &args.remaps)?;
        let fq = names.fully_qualified_node_name();

        let files = args
            .params_files
            .iter()
            .map(ParamsFile::load)
            .collect::<Result<Vec<_>, _>>()?;
        let cli: Vec<_> = args.params_for(&node_name).cloned().collect();
        let params = Params::declare(spec, &fq, &files, &cli)?;

        // RMW_IMPLEMENTATION=rmw_zenoh_cpp is refused; ROS_STATIC_PEERS warned about (decision 0025)
        let unhonoured = crate::env::check_process_env().map_err(NodeError::Env)?;
        let shared = crate::participant::obtain(&env, &security, || {
            let participant = match env.build_participant_secured(&security) {
                Ok(p) => p,
                Err(e) => {
                    return Err(match &security {
                        Security::Secured { dir, .. } => {
                            crate::security::SecurityError::Participant {
                                dir: dir.clone(),
                                detail: e.to_string(),
                            }
                            .into()
                        }
                        _ => NodeError::Participant(e),
                    })
                }
            };
            let context = Context::from_domain_participant(participant)
                .map_err(|e| dds("context", format!("{e:?}")))?;
            // `ros2 node info` finds the services in ros_discovery_info
            let discovery = crate::discovery::DiscoveryInfo::start(&context)?;
            Ok(Participant { discovery, context })
        })?;
        let context = shared.context.clone();
        let participant = context.domain_participant();
        let ros_name = NodeName::new(&namespace, &node_name).map_err(|e| NodeError::NodeName {
            namespace: namespace.clone(),
            name: node_name.clone(),
            detail: e.to_string(),
        })?;
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let mut node = context
            .new_node(ros_name, options)
            .map_err(|e| dds(&format!("node {fq}"), e.to_string()))?;

        let clock_sub =
            create_subscription::<Clock>(&context, &mut node, "/clock", TopicQos::Clock)?;
        let clock = NodeClock::new(clock_sub, params.clone());
        let clock_for_params = clock.clone();
        params.set_clock(move || clock_for_params.now());

        let rosout = if args.rosout_logs.unwrap_or(true) {
            Some(create_publisher::<rcl::Log>(
                &context,
                &mut node,
                "/rosout",
                TopicQos::Rosout,
            )?)
        } else {
            None
        };
        let level = args
            .logger_levels
            .iter()
            .rev()
            .find(|(n, _)| *n == node_name)
            .map(|(_, l)| *l)
            .or(args.log_level)
            .unwrap_or(LogLevel::Info);
        let logger = Logger::new(
            &fq,
            level,
            rosout,
            args.stdout_logs.unwrap_or(true),
            clock.clone(),
        );

        unhonoured.iter().for_each(|w| logger.warn(w));
        match &security {
            Security::Unsecured { warning, .. } => {
                logger.warn(warning);
                if args.stdout_logs == Some(false) {
                    eprintln!("[WARN] [{fq}]: {warning}");
                }
            }
            Security::Secured { enclave, .. } => {
                logger.info(&format!("DDS security on: enclave {enclave}"));
                // rustdds reports refused remote endpoints only in its log: count them
                // (diagnostics); the first node of a process installs the backend
                let _ = logger.install_as_log_backend(args.external_lib_logs.unwrap_or(false));
            }
            Security::Off => {}
        }

        let events = create_publisher::<rcl::ParameterEvent>(
            &context,
            &mut node,
            "/parameter_events",
            TopicQos::ParameterEvents,
        )?;
        let event_logger = logger.clone();
        params.set_event_sink(move |e| {
            if let Err(err) = events.publish(e.clone()) {
                event_logger.warn(&format!("cannot publish /parameter_events: {err:?}"));
            }
        });

        let services = ServiceServer::start(&participant, parameter_services(&fq, &params))?;
        shared
            .discovery
            .add_services(&fq, services.endpoint_guids());
        Ok(Self {
            _listed: Listed {
                participant: shared.clone(),
                name: fq.clone(),
            },
            services,
            params,
            names,
            clock,
            logger,
            node,
            context,
            args,
            env,
            security,
            participant: shared,
        })
    }

    /// The DDS security this node runs with.
    pub fn security(&self) -> &Security {
        &self.security
    }

    pub fn params(&self) -> &Params {
        &self.params
    }
    pub fn logger(&self) -> &Logger {
        &self.logger
    }

    /// Routes the `log` crate's records (this glue's warnings, rustdds, ros2-client) through the
    /// node logger; honours `--enable-external-lib-logs`. Once per process.
    pub fn install_log_backend(&self) -> Result<(), log::SetLoggerError> {
        self.logger
            .install_as_log_backend(self.args.external_lib_logs.unwrap_or(false))
    }
    pub fn clock(&self) -> &NodeClock {
        &self.clock
    }
    pub fn now(&self) -> limbact_msgs::builtin_interfaces::Time {
        self.clock.now()
    }
    pub fn name(&self) -> &str {
        self.names.node_name()
    }
    pub fn namespace(&self) -> &str {
        self.names.namespace()
    }
    pub fn fully_qualified_name(&self) -> String {
        self.names.fully_qualified_node_name()
    }
    pub fn args(&self) -> &RosArgs {
        &self.args
    }
    pub fn dds_env(&self) -> &DdsEnv {
        &self.env
    }
    pub fn service_stats(&self) -> &crate::services::ServiceStats {
        self.services.stats()
    }

    /// Resolves a topic or service name (relative, `~/`, remaps).
    pub fn resolve(&self, name: &str) -> Result<String, NodeError> {
        Ok(self.names.resolve(name)?)
    }

    /// A publisher on `topic` (resolved and remapped) with the QoS of `qos`.
    pub fn publisher<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: TopicQos,
    ) -> Result<Publisher<M>, NodeError> {
        let resolved = self.resolve(topic)?;
        create_publisher::<M>(&self.context, &mut self.node, &resolved, qos)
    }

    /// A subscription on `topic` (resolved and remapped) with the QoS of `qos`.
    pub fn subscription<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: TopicQos,
    ) -> Result<Subscription<M>, NodeError> {
        let resolved = self.resolve(topic)?;
        create_subscription::<M>(&self.context, &mut self.node, &resolved, qos)
    }

    /// Whether any DDS reader of `topic` (resolved and remapped) is known outside this node's
    /// participant, looked up again at most every `refresh` (see [`ReaderWatch`]).
    pub fn reader_watch(&self, topic: &str) -> Result<ReaderWatch, NodeError> {
        Ok(ReaderWatch::new(
            self.context.domain_participant(),
            format!("rt{}", self.resolve(topic)?),
        ))
    }

    /// Whether a DDS writer of `topic` (resolved and remapped) is known to this node's participant
    /// (a test waits with it until discovery has matched a node it started).
    pub fn writer_known(&self, topic: &str) -> Result<bool, NodeError> {
        let dds_topic = format!("rt{}", self.resolve(topic)?);
        Ok(self
            .context
            .domain_participant()
            .discovered_writers()
            .iter()
            .any(|w| w.publication_topic_data.topic_name() == &dds_topic))
    }

    /// A `/clock` publisher (for the simulator).
    pub fn clock_publisher(&mut self) -> Result<Publisher<Clock>, NodeError> {
        create_publisher::<Clock>(&self.context, &mut self.node, "/clock", TopicQos::Clock)
    }

    /// A `/diagnostics` helper.
    pub fn diagnostics(&mut self) -> Result<Diagnostics, NodeError> {
        let p = create_publisher(
            &self.context,
            &mut self.node,
            "/diagnostics",
            TopicQos::Diagnostics,
        )?;
        Ok(Diagnostics::new(
            p,
            self.names.node_name(),
            self.clock.clone(),
            self.security.clone(),
        ))
    }

    /// Serves more services (e.g. `std_srvs/Trigger` resets) in both RMW styles.
    pub fn serve(&mut self, defs: Vec<ServiceDef>) -> Result<ServiceServer, NodeError> {
        let server = ServiceServer::start(&self.context.domain_participant(), defs)?;
        self.participant.discovery.add_services(
            &self.names.fully_qualified_node_name(),
            server.endpoint_guids(),
        );
        Ok(server)
    }

    /// The underlying ros2-client node, for what this crate does not wrap.
    pub fn ros2_client_node(&mut self) -> &mut Node {
        &mut self.node
    }
}

fn topic<M: RosMessage>(
    context: &Context,
    resolved: &str,
    qos: TopicQos,
) -> Result<rustdds::Topic, NodeError> {
    let (pkg, kind, name) = M::ros_type_parts();
    if kind != "msg" {
        // an action's feedback message (`pkg::action::dds_::Name_`): ros2-client's type names
        // know only `msg` from outside the crate
        return context
            .domain_participant()
            .create_topic(
                format!("rt{resolved}"),
                M::dds_type_name(),
                &qos.policies(),
                rustdds::TopicKind::NoKey,
            )
            .map_err(|e| dds(&format!("topic {resolved}"), e.to_string()));
    }
    context
        .create_topic(
            format!("rt{resolved}"),
            MessageTypeName::new(pkg, name),
            &qos.profile(),
        )
        .map_err(|e| dds(&format!("topic {resolved}"), e.to_string()))
}

fn dds(what: &str, detail: String) -> NodeError {
    NodeError::Dds {
        what: what.to_string(),
        detail,
    }
}

fn create_publisher<M: RosMessage>(
    context: &Context,
    node: &mut Node,
    resolved: &str,
    qos: TopicQos,
) -> Result<Publisher<M>, NodeError> {
    let t = topic::<M>(context, resolved, qos)?;
    node.create_publisher::<M>(&t, Some(qos.profile()))
        .map_err(|e| dds(&format!("publisher {resolved}"), e.to_string()))
}

fn create_subscription<M: RosMessage>(
    context: &Context,
    node: &mut Node,
    resolved: &str,
    qos: TopicQos,
) -> Result<Subscription<M>, NodeError> {
    let t = topic::<M>(context, resolved, qos)?;
    node.create_subscription::<M>(&t, Some(qos.profile()))
        .map_err(|e| dds(&format!("subscription {resolved}"), e.to_string()))
}

/// The six `rcl_interfaces` services of a node.
fn parameter_services(fq: &str, params: &Params) -> Vec<ServiceDef> {
    let p = params.clone();
    let get = ServiceDef::new(
        format!("{fq}/get_parameters"),
        move |r: &rcl::GetParametersRequest| p.get_parameters(r),
    );
    let p = params.clone();
    let types = ServiceDef::new(
        format!("{fq}/get_parameter_types"),
        move |r: &rcl::GetParameterTypesRequest| p.get_parameter_types(r),
    );
    let p = params.clone();
    let set = ServiceDef::new(
        format!("{fq}/set_parameters"),
        move |r: &rcl::SetParametersRequest| p.set_parameters(r),
    );
    let p = params.clone();
    let atomic = ServiceDef::new(
        format!("{fq}/set_parameters_atomically"),
        move |r: &rcl::SetParametersAtomicallyRequest| p.set_parameters_atomically(r),
    );
    let p = params.clone();
    let list = ServiceDef::new(
        format!("{fq}/list_parameters"),
        move |r: &rcl::ListParametersRequest| p.list_parameters(r),
    );
    let p = params.clone();
    let describe = ServiceDef::new(
        format!("{fq}/describe_parameters"),
        move |r: &rcl::DescribeParametersRequest| p.describe_parameters(r),
    );
    vec![get, types, set, atomic, list, describe]
}

/// Whether a DDS topic has a reader anywhere but in this participant: a publisher whose every
/// subscriber takes its samples another way (in-process, decision 0017) skips the DDS write when
/// nobody on DDS would take it, as rclcpp does with intra-process publishing. The answer comes from
/// the participant's discovery database, looked up again every [`ReaderWatch::RECHECK_NONE`] while
/// no reader is known (a reader discovered now gets the samples from then on; a volatile writer
/// delivers nothing written before its reader matched anyway) and every
/// [`ReaderWatch::RECHECK_SOME`] while one is (a reader gone costs only the writes meanwhile).
pub struct ReaderWatch {
    participant: rustdds::DomainParticipant,
    dds_topic: String,
    /// when the database was read, and what it said
    last: std::cell::Cell<Option<(std::time::Instant, bool)>>,
}

impl ReaderWatch {
    pub const RECHECK_NONE: std::time::Duration = std::time::Duration::from_millis(10);
    pub const RECHECK_SOME: std::time::Duration = std::time::Duration::from_millis(200);

    fn new(participant: rustdds::DomainParticipant, dds_topic: String) -> Self {
        Self {
            participant,
            dds_topic,
            last: std::cell::Cell::new(None),
        }
    }

    /// Whether a reader of the topic is known (cheap between two lookups).
    pub fn has_readers(&self) -> bool {
        let now = std::time::Instant::now();
        if let Some((at, known)) = self.last.get() {
            let recheck = if known {
                Self::RECHECK_SOME
            } else {
                Self::RECHECK_NONE
            };
            if now.duration_since(at) < recheck {
                return known;
            }
        }
        // this participant's own readers (rustdds lists what it hears of itself too) are not
        // counted: with the participant shared by the hosted nodes (issue 25) they are the hosted
        // nodes', fed in-process
        let own = rustdds::RTPSEntity::guid(&self.participant).prefix;
        let known = self.participant.discovered_readers().iter().any(|r| {
            r.reader_proxy.remote_reader_guid.prefix != own
                && r.subscription_topic_data.topic_name() == &self.dds_topic
        });
        self.last.set(Some((now, known)));
        known
    }
}
