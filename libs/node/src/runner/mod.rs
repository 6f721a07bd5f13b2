//! One runner for every node: the DDS side around a core of `limbact_cores`.
//!
//! [`Shell::start`] does what every node does at start (command line, parameters, scheduling,
//! `/diagnostics`, `~/reset`, the parameter-change channel); [`run_controller`] and
//! [`run_plant`] then own the loop: subscriptions into the core, the core's answers onto the
//! topics, parameter changes, lifecycle requests, resets, the realtime tick and the lockstep
//! re-publish. A node's `main.rs` is its parameter spec and one call.

mod controller;
pub mod diagnostic;
pub mod local;
mod plant;

pub use controller::{
    prepare_controller, prepare_controller_with, run_controller, run_controller_with, Before,
    Companion, CompanionTask, ControllerIo, MakeCompanion,
};
pub use local::LocalBus;
pub use plant::{prepare_plant, run_plant};

use crate::convert::JointNames;
use crate::realtime::Scheduling;
use crate::reset::ResetRequest;
use crate::TimeMode;
use limbact_cores::{InvalidStamp, Log, Pacing, Report, StampNs};
use limbact_msgs::builtin_interfaces::Time;
use limbact_ros::args::RosArgs;
use limbact_ros::diagnostics::{Diagnostics, Level, Status};
use limbact_ros::env::DdsEnv;
use limbact_ros::params::{ParamChange, Params};
use limbact_ros::rosout::Logger;
use limbact_ros::services::ServiceServer;
use limbact_ros::spec::values::ValueError;
use limbact_ros::spec::ParamSpecSet;
use limbact_ros::RosNode;
use std::future::Future;
use std::pin::Pin;
use std::process::ExitCode;
use std::rc::Rc;
use std::sync::mpsc::Receiver;

/// A node's loop, owning everything it needs (run on the process's one thread).
pub type NodeLoop = Pin<Box<dyn Future<Output = Result<(), RunnerError>>>>;

/// A node whose publishers exist: called once every node of the process has made its publishers,
/// it makes the node's subscriptions (in-process where [`LocalBus`] says so) and gives its loop.
pub type Connect = Box<dyn FnOnce(&LocalBus) -> Result<NodeLoop, RunnerError>>;

/// Why a node could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    #[error(transparent)]
    Node(#[from] limbact_ros::NodeError),
    #[error("unknown argument '{arg}' ({node} takes only ROS arguments after --ros-args)")]
    UnknownArgument { node: &'static str, arg: String },
    #[error("parameter spec: {0}")]
    Spec(String),
    #[error("parameter: {0}")]
    Value(#[from] ValueError),
    #[error("parameters: {0}")]
    Params(#[from] crate::spec::SpecError),
    #[error("parameter time_mode: {0}")]
    TimeMode(#[from] limbact_param_doc::ChoiceError),
    #[error("controller parameters: {0}")]
    Gains(#[from] limbact_control::GainError),
    #[error("cannot start {what}: {reason}")]
    Setup { what: &'static str, reason: String },
    #[error("tokio runtime: {0}")]
    Runtime(std::io::Error),
    #[error(transparent)]
    Plant(#[from] limbact_cores::plant::PlantCoreError),
    #[error("{node}: {reason}")]
    Hosted { node: &'static str, reason: String },
    #[error("the node's clock is not a time: {0}")]
    Clock(#[from] InvalidStamp),
}

/// What every node has once it has started.
pub struct Shell {
    pub node: RosNode,
    pub params: Params,
    pub time_mode: TimeMode,
    pub scheduling: Scheduling,
    pub logger: Logger,
    diagnostics: Diagnostics,
    pub changes: Receiver<ParamChange>,
    pub resets: Receiver<ResetRequest>,
    /// SIGINT/SIGTERM of the process (decision 0019)
    pub stop: crate::shutdown::Stop,
    _reset_server: ServiceServer,
}

impl Shell {
    /// Reads the command line (`--ros-args` only), declares the parameters of `spec`, sets the
    /// scheduling of `time_mode`, starts `/diagnostics` and `~/reset`.
    pub fn start(
        name: &'static str,
        spec: Result<ParamSpecSet, impl std::fmt::Display>,
    ) -> Result<Self, RunnerError> {
        let spec = spec.map_err(|e| RunnerError::Spec(e.to_string()))?;
        let (node, own) = RosNode::from_command_line(name, "/", spec)?;
        if let Some(arg) = own.first() {
            return Err(RunnerError::UnknownArgument {
                node: name,
                arg: arg.clone(),
            });
        }
        Self::around(node)
    }

    /// The same for a node hosted with others in one process (the container): its `--ros-args`
    /// are the process's (rules with a `node:` prefix apply to that node only).
    pub fn hosted(
        name: &'static str,
        spec: Result<ParamSpecSet, impl std::fmt::Display>,
        args: RosArgs,
        env: DdsEnv,
    ) -> Result<Self, RunnerError> {
        let spec = spec.map_err(|e| RunnerError::Spec(e.to_string()))?;
        Self::around(RosNode::new(name, "/", spec, args, env)?)
    }

    fn around(mut node: RosNode) -> Result<Self, RunnerError> {
        let stop = crate::shutdown::install().map_err(|e| RunnerError::Setup {
            what: "SIGINT/SIGTERM handling",
            reason: e.to_string(),
        })?;
        let params = node.params().clone();
        let time_mode: TimeMode = params.str("time_mode")?.parse()?;
        let priority = params.i64("thread_priority")?;
        let scheduling =
            crate::realtime::schedule_node(time_mode, priority, |m| node.logger().warn(m));
        let (reset_server, resets) =
            crate::reset::serve_reset(&mut node).map_err(|e| RunnerError::Setup {
                what: "~/reset",
                reason: e.to_string(),
            })?;
        let changes = params.subscribe();
        let diagnostics = node.diagnostics()?;
        let logger = node.logger().clone();
        Ok(Self {
            node,
            params,
            time_mode,
            scheduling,
            logger,
            diagnostics,
            changes,
            resets,
            stop,
            _reset_server: reset_server,
        })
    }

    pub fn pacing(&self) -> Pacing {
        pacing(self.time_mode)
    }

    pub fn joint_names(&self) -> Result<JointNames, RunnerError> {
        Ok(JointNames::with_prefix(&self.params.str("joint_prefix")?))
    }

    /// The node clock in nanoseconds (refused, not read as 0, if it is not a time).
    pub fn now_ns(&self) -> Result<StampNs, RunnerError> {
        Ok(ns(&self.node.clock().now())?)
    }

    /// Publishes a core's status on `/diagnostics`, with the node's scheduling.
    pub fn report(&self, r: Report) {
        let level = match r.level {
            limbact_cores::Level::Ok => Level::Ok,
            limbact_cores::Level::Warn => Level::Warn,
            limbact_cores::Level::Error => Level::Error,
        };
        let status = r
            .values
            .into_iter()
            .fold(Status::new(level, r.name, r.message), |s, (k, v)| {
                s.value(k, v)
            })
            .value("scheduling", self.scheduling.describe());
        if let Err(e) = self.diagnostics.publish([status]) {
            self.logger
                .warn(&format!("cannot publish /diagnostics: {e}"));
        }
    }

    /// A core's log lines onto `/rosout`.
    pub fn log(&self, logs: Vec<Log>) {
        for l in logs {
            match l {
                Log::Info(m) => self.logger.info(&m),
                Log::Warn(m) => self.logger.warn(&m),
                Log::Error(m) => self.logger.error(&m),
            }
        }
    }
}

/// The core's pacing of a `time_mode`.
pub fn pacing(t: TimeMode) -> Pacing {
    match t {
        TimeMode::Lockstep => Pacing::Lockstep,
        TimeMode::Realtime => Pacing::Realtime,
    }
}

/// A message stamp in nanoseconds.
pub fn ns(t: &Time) -> Result<StampNs, InvalidStamp> {
    limbact_cores::stamp_ns(t.sec, t.nanosec)
}

/// A current-thread tokio runtime with timers, as every node loop uses.
pub fn runtime() -> Result<tokio::runtime::Runtime, RunnerError> {
    tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .map_err(RunnerError::Runtime)
}

/// Runs one node alone in its process: no in-process path, its loop on a current-thread runtime.
pub fn run_alone(
    shell: Shell,
    prepare: impl FnOnce(Shell, &LocalBus) -> Result<Connect, RunnerError>,
) -> Result<(), RunnerError> {
    let bus = LocalBus::none();
    let node_loop = prepare(shell, &bus)?(&bus)?;
    runtime()?.block_on(node_loop)
}

/// Runs the loops of the nodes hosted in one process on one thread (each its own task; a lockstep
/// period then passes from node to node without a thread switch) until one fails or every one has
/// shut down (SIGINT/SIGTERM: each hosted node takes its own shutdown path).
pub fn run_hosted(loops: Vec<NodeLoop>) -> Result<(), RunnerError> {
    let rt = runtime()?;
    let local = tokio::task::LocalSet::new();
    let mut set = tokio::task::JoinSet::new();
    for l in loops {
        set.spawn_local_on(l, &local);
    }
    local.block_on(&rt, async {
        while let Some(done) = set.join_next().await {
            match done {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return Err(e),
                Err(e) => {
                    return Err(RunnerError::Setup {
                        what: "a hosted node's loop",
                        reason: e.to_string(),
                    })
                }
            }
        }
        Ok(())
    })
}

/// The hosted nodes' loops on the process's one thread, run while the caller waits: the hosted
/// scenario waits by running them (decision 0017), so a lockstep period passes from the plant
/// through the controllers to the scenario and back without a thread switch. A loop that fails
/// ends the process with its error, as a node process that fails would.
pub struct HostedLoops {
    rt: tokio::runtime::Runtime,
    local: tokio::task::LocalSet,
}

impl HostedLoops {
    /// Takes the loops; they run only inside [`Self::run_for`] and [`Self::run_until`]. Once every
    /// loop has shut down on SIGINT/SIGTERM the process ends with 128 + the signal's number: the
    /// nodes stopped cleanly, but the job the caller was running (the scenario) did not finish.
    pub fn start(process: &'static str, loops: Vec<NodeLoop>) -> Result<Self, RunnerError> {
        let local = tokio::task::LocalSet::new();
        let running = Rc::new(std::cell::Cell::new(loops.len()));
        for l in loops {
            let running = running.clone();
            local.spawn_local(async move {
                if let Err(e) = l.await {
                    eprintln!("{process}: {e}");
                    std::process::exit(1);
                }
                running.set(running.get() - 1);
                if running.get() == 0 {
                    let signal = crate::shutdown::install().ok().and_then(|s| s.now());
                    let status = signal.map_or(0, |s| s.immediate_exit_status());
                    eprintln!(
                        "{process}: every hosted node shut down{}; the job is interrupted (status {status})",
                        signal.map(|s| format!(" on {s}")).unwrap_or_default()
                    );
                    std::process::exit(status);
                }
            });
        }
        Ok(Self {
            rt: runtime()?,
            local,
        })
    }

    /// Runs the loops for `d`.
    pub fn run_for(&self, d: std::time::Duration) {
        self.local
            .block_on(&self.rt, async { tokio::time::sleep(d).await });
    }

    /// Runs the loops until `f` is done (its output) or `timeout` has passed (`None`).
    pub fn run_until<F: Future>(&self, f: F, timeout: std::time::Duration) -> Option<F::Output> {
        self.local
            .block_on(&self.rt, async { tokio::time::timeout(timeout, f).await })
            .ok()
    }
}

/// `main` of a node: runs `run`, prints the error on failure.
pub fn exit_code(name: &str, result: Result<(), RunnerError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;
    use std::rc::Rc;
    use std::time::Duration;

    /// A loop that sends `n` numbers, one per loop turn, then waits for ever.
    fn counting_loop(n: u32, tx: tokio::sync::mpsc::UnboundedSender<u32>) -> NodeLoop {
        Box::pin(async move {
            for k in 0..n {
                let _ = tx.send(k);
                tokio::task::yield_now().await;
            }
            std::future::pending().await
        })
    }

    #[test]
    fn the_hosted_loops_run_only_while_the_caller_waits_and_hand_over_without_a_thread() {
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
        let loops = HostedLoops::start("test", vec![counting_loop(3, tx)]).unwrap();
        // nothing ran before the first wait
        assert!(rx.try_recv().is_err());
        // each wait returns with the loop's next value, taken on this thread
        for k in 0..3 {
            assert_eq!(
                loops.run_until(rx.recv(), Duration::from_secs(5)),
                Some(Some(k))
            );
        }
        // a wait for what never comes ends at its timeout
        assert_eq!(loops.run_until(rx.recv(), Duration::from_millis(20)), None);
    }

    #[test]
    fn a_pause_runs_the_loops_for_its_length() {
        let turns = Rc::new(Cell::new(0u32));
        let seen = turns.clone();
        let ticking: NodeLoop = Box::pin(async move {
            loop {
                seen.set(seen.get() + 1);
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
        });
        let loops = HostedLoops::start("test", vec![ticking]).unwrap();
        let t0 = std::time::Instant::now();
        loops.run_for(Duration::from_millis(30));
        assert!(t0.elapsed() >= Duration::from_millis(30));
        assert!(turns.get() >= 2, "the loop ran {} times", turns.get());
        let after = turns.get();
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(turns.get(), after, "the loop ran outside a wait");
    }
}
