//! The scenario's view of the node graph: configures the other nodes through their parameter
//! services (`rcl_interfaces/srv/SetParameters`), resets them (`std_srvs/srv/Trigger` on `~/reset`),
//! publishes the reference of each controller period and records every topic of the run: the DDS
//! side of `limbact_scenario::ScenarioCore`, which decides what to do and when.

use anyhow::{anyhow, Context};
use limbact_experiments::{ExperimentSpec, LoopKind};
use limbact_msgs::limbact_interfaces::{
    HydraulicState, PositionControllerState, PositionReference, TorqueControllerState,
    TorqueReference, ValveCommand,
};
use limbact_msgs::rcl_interfaces::{
    parameter_type, Parameter, ParameterValue, SetParametersRequest, SetParametersResponse,
};
use limbact_msgs::rosgraph_msgs::Clock;
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::Header;
use limbact_msgs::std_srvs::{TriggerRequest, TriggerResponse};
use limbact_msgs::RosMessage;
use limbact_node::runner::local::{LoopInput, LoopOutput};
use limbact_node::runner::{HostedLoops, LocalBus};
use limbact_node::stamps::{ns_from_time, time_from_ns};
use limbact_node::{topics, TimeMode};
use limbact_recording::run::{RunRecording, Topic};
use limbact_ros::qos::TopicQos;
use limbact_ros::RosNode;
use limbact_scenario::{
    Event, ParameterSet, Prepare, Recorded, ReferenceOut, RunOutcome, RunStatus, ScenarioCore,
};
use ros2_client::{Client, Name, ServiceMapping, ServiceTypeName, Subscription};
use serde::Serialize;
use std::collections::BTreeMap;
use std::rc::Rc;
use std::time::{Duration, Instant};

/// How long one service call may take (resent every `SERVICE_RESEND`).
pub const SERVICE_TIMEOUT: Duration = Duration::from_secs(30);
const SERVICE_RESEND: Duration = Duration::from_millis(500);
/// The scenario node's name (the node kind on the in-process bus).
const NAME: &str = "scenario";
/// The longest wait for an in-process `joint_states` before the other topics are polled again.
const IN_PROCESS_WAIT: Duration = Duration::from_millis(1);
/// The sleep between two polls of the DDS readers when nothing arrived.
const DDS_POLL: Duration = Duration::from_micros(20);

/// How the scenario waits: sleeping (in its own process), or running the hosted nodes' loops (in
/// the container, on their thread: a lockstep period then passes through every node without a
/// thread switch).
#[derive(Clone, Default)]
pub struct Waits {
    loops: Option<Rc<HostedLoops>>,
}

impl Waits {
    /// Waits are sleeps.
    pub fn sleeping() -> Self {
        Self { loops: None }
    }

    /// Waits run `loops` (the nodes hosted with the scenario, on this thread).
    pub fn driving(loops: Rc<HostedLoops>) -> Self {
        Self { loops: Some(loops) }
    }

    /// Waits `d`: sleeping, or running the hosted loops.
    pub fn pause(&self, d: Duration) {
        match &self.loops {
            Some(loops) => loops.run_for(d),
            None => std::thread::sleep(d),
        }
    }
}

struct Subs {
    joints: LoopInput<JointState>,
    chamber_a: LoopInput<FluidPressure>,
    chamber_b: LoopInput<FluidPressure>,
    supply: LoopInput<FluidPressure>,
    hydraulic: LoopInput<HydraulicState>,
    valve: LoopInput<ValveCommand>,
    torque_reference: LoopInput<TorqueReference>,
    torque_state: LoopInput<TorqueControllerState>,
    position_state: LoopInput<PositionControllerState>,
    clock: LoopInput<Clock>,
}

/// The scenario's node with its publishers, before its subscriptions ([`Graph::publishers`]).
pub struct Unconnected {
    node: RosNode,
    time_mode: TimeMode,
    torque_out: LoopOutput<TorqueReference>,
    position_out: LoopOutput<PositionReference>,
}

pub struct Graph {
    node: RosNode,
    ns: String,
    subs: Subs,
    torque_out: LoopOutput<TorqueReference>,
    position_out: LoopOutput<PositionReference>,
    /// how the scenario waits (sleeping, or running the hosted nodes' loops)
    waits: Waits,
    /// a `joint_states` taken while waiting
    waited: Option<JointState>,
    set_clients: BTreeMap<String, Client<SetParametersRequest, SetParametersResponse>>,
    reset_clients: BTreeMap<String, Client<TriggerRequest, TriggerResponse>>,
}

fn stamp_ns(t: &limbact_msgs::builtin_interfaces::Time) -> u64 {
    ns_from_time(t).unwrap_or(0)
}

/// Where a recorded topic's samples come from: a loop input (in-process or DDS) or a plain DDS
/// subscription (`/clock`).
trait Source<M> {
    /// The next waiting sample, if any (a read error ends the draining like an empty queue).
    fn next_waiting(&self) -> Option<M>;
}

impl<M: RosMessage + 'static> Source<M> for LoopInput<M> {
    fn next_waiting(&self) -> Option<M> {
        self.try_take().ok().flatten()
    }
}

impl<M: RosMessage> Source<M> for Subscription<M> {
    fn next_waiting(&self) -> Option<M> {
        self.take().ok().flatten().map(|(m, _)| m)
    }
}

fn drain<M>(s: &impl Source<M>, stamp: impl Fn(&M) -> u64) -> Vec<u64> {
    let mut stamps = Vec::new();
    while let Some(m) = s.next_waiting() {
        stamps.push(stamp(&m));
    }
    stamps
}

/// Takes everything waiting on `s` into `topic` (first copy of each stamp) and tells the core;
/// returns how many arrived.
fn collect<M: RosMessage + Serialize>(
    s: &impl Source<M>,
    topic: &mut Topic<M>,
    core: &mut ScenarioCore,
    which: Recorded,
    stamp: impl Fn(&M) -> u64,
) -> usize {
    let mut n = 0;
    while let Some(m) = s.next_waiting() {
        n += 1;
        let t = stamp(&m);
        core.recorded(which, t);
        topic.insert(t, m);
    }
    n
}

impl Graph {
    /// The scenario's publishers (the references), on DDS and on `bus`.
    pub fn publishers(
        mut node: RosNode,
        time_mode: TimeMode,
        bus: &LocalBus,
    ) -> anyhow::Result<Unconnected> {
        let qos = time_mode.stream_publisher_qos();
        let torque_out = bus.publisher(&mut node, NAME, topics::TORQUE_REFERENCE, qos)?;
        let position_out = bus.publisher(&mut node, NAME, topics::POSITION_REFERENCE, qos)?;
        Ok(Unconnected {
            node,
            time_mode,
            torque_out,
            position_out,
        })
    }
}

impl Unconnected {
    /// The subscriptions to every recorded topic: in-process from the nodes on `bus`, DDS from the
    /// others (`/clock`, best effort, always DDS).
    pub fn connect(self, bus: &LocalBus) -> anyhow::Result<Graph> {
        let Unconnected {
            mut node,
            time_mode,
            torque_out,
            position_out,
        } = self;
        let rec = time_mode.recorder_qos();
        let n = &mut node;
        let subs = Subs {
            joints: bus.subscription(n, topics::JOINT_STATES, rec)?,
            chamber_a: bus.subscription(n, topics::CHAMBER_A_PRESSURE, rec)?,
            chamber_b: bus.subscription(n, topics::CHAMBER_B_PRESSURE, rec)?,
            supply: bus.subscription(n, topics::SUPPLY_PRESSURE, rec)?,
            hydraulic: bus.subscription(n, topics::HYDRAULIC_STATE, rec)?,
            valve: bus.subscription(n, topics::VALVE_COMMAND, rec)?,
            torque_reference: bus.subscription(n, topics::TORQUE_REFERENCE, rec)?,
            torque_state: bus.subscription(n, topics::TORQUE_CONTROLLER_STATE, rec)?,
            position_state: bus.subscription(n, topics::POSITION_CONTROLLER_STATE, rec)?,
            clock: bus.subscription(n, topics::CLOCK, TopicQos::Clock)?,
        };
        let ns = node.namespace().trim_end_matches('/').to_string();
        Ok(Graph {
            node,
            ns,
            subs,
            torque_out,
            position_out,
            waits: Waits::sleeping(),
            waited: None,
            set_clients: BTreeMap::new(),
            reset_clients: BTreeMap::new(),
        })
    }
}

impl Graph {
    pub fn namespace(&self) -> &str {
        if self.ns.is_empty() {
            "/"
        } else {
            &self.ns
        }
    }

    fn node_path(&self, node: &str) -> String {
        format!("{}/{node}", self.ns)
    }

    /// Waits for the plant's first `joint_states`.
    pub fn wait_for_plant(
        &mut self,
        core: &mut ScenarioCore,
        timeout: Duration,
    ) -> anyhow::Result<()> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(Some(js)) = self.subs.joints.try_take() {
                core.plant_seen(stamp_ns(&js.header.stamp));
                return Ok(());
            }
            self.waits.pause(Duration::from_millis(5));
        }
        Err(anyhow!("no joint_states from {}/plant_sim within {timeout:?}: is plant_sim running in this namespace and network?", self.ns))
    }

    fn client<Req: RosMessage, Resp: RosMessage>(
        node: &mut RosNode,
        service: &str,
        pkg: &str,
        ty: &str,
    ) -> anyhow::Result<Client<Req, Resp>> {
        let (base, leaf) = service
            .rsplit_once('/')
            .ok_or_else(|| anyhow!("service name {service} needs a namespace"))?;
        let base = if base.is_empty() { "/" } else { base };
        let qos = TopicQos::StatePublisher.profile();
        node.ros2_client_node()
            .create_client::<Req, Resp>(
                ServiceMapping::Enhanced,
                &Name::new(base, leaf).map_err(|e| anyhow!("service name {service}: {e:?}"))?,
                &ServiceTypeName::new(pkg, ty),
                qos.clone(),
                qos,
            )
            .map_err(|e| anyhow!("cannot create a client for {service}: {e:?}"))
    }

    fn call<Req: RosMessage, Resp: RosMessage>(
        client: &Client<Req, Resp>,
        service: &str,
        req: Req,
        waits: &Waits,
    ) -> anyhow::Result<Resp> {
        let start = Instant::now();
        while start.elapsed() < SERVICE_TIMEOUT {
            let id = client
                .send_request(req.clone())
                .map_err(|e| anyhow!("{service}: {e:?}"))?;
            let sent = Instant::now();
            while sent.elapsed() < SERVICE_RESEND {
                match client.receive_response() {
                    Ok(Some((rid, resp))) if rid == id => return Ok(resp),
                    Ok(_) => waits.pause(Duration::from_millis(1)),
                    Err(e) => return Err(anyhow!("{service}: bad response: {e:?}")),
                }
            }
        }
        Err(anyhow!(
            "no answer from {service} within {SERVICE_TIMEOUT:?}: is the node running?"
        ))
    }

    /// `ros2 param set` of string parameters on one node, all in one request; refuses on the first
    /// parameter the node refused, with its reason.
    pub fn set_parameters(&mut self, set: &ParameterSet) -> anyhow::Result<()> {
        let parameters = set
            .values
            .iter()
            .map(|(name, value)| Parameter {
                name: name.to_string(),
                value: ParameterValue {
                    type_: parameter_type::STRING,
                    string_value: value.to_string(),
                    ..Default::default()
                },
            })
            .collect();
        self.set_parameter_values(set.node, parameters)
    }

    /// `ros2 param set` of parameters of any type on one node, all in one request; refuses on the
    /// first parameter the node refused, with its reason.
    pub fn set_parameter_values(
        &mut self,
        node: &str,
        parameters: Vec<Parameter>,
    ) -> anyhow::Result<()> {
        let service = self.set_client(node)?;
        let client = self.set_clients.get(&service).context("client vanished")?;
        let names: Vec<String> = parameters.iter().map(|p| p.name.clone()).collect();
        let req = SetParametersRequest { parameters };
        let resp = Self::call(client, &service, req, &self.waits)?;
        for (name, r) in names.iter().zip(&resp.results) {
            if !r.successful {
                return Err(anyhow!(
                    "{}: setting {name} was refused: {}",
                    self.node_path(node),
                    r.reason
                ));
            }
        }
        if resp.results.len() != names.len() {
            return Err(anyhow!(
                "{service}: {} results for {} parameters",
                resp.results.len(),
                names.len()
            ));
        }
        Ok(())
    }

    /// The `set_parameters` client of `node`, made at its first use; its service name.
    fn set_client(&mut self, node: &str) -> anyhow::Result<String> {
        let service = format!("{}/set_parameters", self.node_path(node));
        if !self.set_clients.contains_key(&service) {
            let c = Self::client(&mut self.node, &service, "rcl_interfaces", "SetParameters")?;
            self.set_clients.insert(service.clone(), c);
        }
        Ok(service)
    }

    /// The `~/reset` client of `node`, made at its first use; its service name.
    fn reset_client(&mut self, node: &str) -> anyhow::Result<String> {
        let service = format!("{}/reset", self.node_path(node));
        if !self.reset_clients.contains_key(&service) {
            let c = Self::client(&mut self.node, &service, "std_srvs", "Trigger")?;
            self.reset_clients.insert(service.clone(), c);
        }
        Ok(service)
    }

    /// Makes the `set_parameters` and `~/reset` clients of `nodes` now (issue 25): a client's
    /// first request written before its writer matched the server's reader is lost and resent
    /// only after `SERVICE_RESEND`; made while the scenario waits for the graph, they have matched
    /// by the first run.
    pub fn make_clients(&mut self, nodes: &[&str]) -> anyhow::Result<()> {
        for node in nodes {
            self.set_client(node)?;
            self.reset_client(node)?;
        }
        Ok(())
    }

    /// The scenario's node, for the subscriptions and publishers of other sequences (the
    /// diagnostic experiments on the graph, `crate::diagnostic_graph`).
    pub fn ros_node(&mut self) -> &mut RosNode {
        &mut self.node
    }

    /// Calls `node/reset`; fails when the node says it did not reset.
    pub fn reset(&mut self, node: &str) -> anyhow::Result<String> {
        let service = self.reset_client(node)?;
        let client = self
            .reset_clients
            .get(&service)
            .context("client vanished")?;
        let r = Self::call(client, &service, TriggerRequest::default(), &self.waits)?;
        if r.success {
            Ok(r.message)
        } else {
            Err(anyhow!("{service} refused: {}", r.message))
        }
    }

    /// Does the steps that prepare the graph for a run, in the core's order.
    pub fn prepare(&mut self, core: &mut ScenarioCore, steps: &[Prepare]) -> anyhow::Result<()> {
        for step in steps {
            match step {
                Prepare::SetParameters(set) => self.set_parameters(set)?,
                Prepare::DropOldState => {
                    let taken = self.drain_all();
                    core.drained(step, taken);
                }
                Prepare::Reset(node) => {
                    self.reset(node)?;
                }
                Prepare::Settle(d) => {
                    self.waits.pause(*d);
                    let taken = self.drain_all();
                    core.drained(step, taken);
                }
            }
        }
        Ok(())
    }

    /// Takes and throws away everything queued; the stamps taken per topic.
    fn drain_all(&mut self) -> Vec<(Recorded, Vec<u64>)> {
        let s = &self.subs;
        let h = |m: &FluidPressure| stamp_ns(&m.header.stamp);
        vec![
            (
                Recorded::JointStates,
                drain(&s.joints, |m| stamp_ns(&m.header.stamp)),
            ),
            (Recorded::ChamberA, drain(&s.chamber_a, h)),
            (Recorded::ChamberB, drain(&s.chamber_b, h)),
            (Recorded::Supply, drain(&s.supply, h)),
            (
                Recorded::Hydraulic,
                drain(&s.hydraulic, |m| stamp_ns(&m.header.stamp)),
            ),
            (
                Recorded::Valve,
                drain(&s.valve, |m| stamp_ns(&m.header.stamp)),
            ),
            (
                Recorded::TorqueReference,
                drain(&s.torque_reference, |m| stamp_ns(&m.header.stamp)),
            ),
            (
                Recorded::TorqueState,
                drain(&s.torque_state, |m| stamp_ns(&m.header.stamp)),
            ),
            (
                Recorded::PositionState,
                drain(&s.position_state, |m| stamp_ns(&m.header.stamp)),
            ),
            (Recorded::Clock, drain(&s.clock, |m| stamp_ns(&m.clock))),
        ]
    }

    fn publish(&self, r: &ReferenceOut, rec: &mut RunRecording) -> anyhow::Result<()> {
        let header = Header::new(time_from_ns(r.stamp_ns), "");
        match r.kind {
            LoopKind::Torque => {
                let m = TorqueReference {
                    header,
                    torque_nm: r.value,
                    torque_rate_nm_s: r.rate,
                };
                rec.torque_reference.insert(r.stamp_ns, m.clone());
                self.torque_out.publish(m).map_err(|e| anyhow!("{e}"))
            }
            LoopKind::Position => {
                let m = PositionReference {
                    header,
                    position_rad: r.value,
                    velocity_rad_s: r.rate,
                    acceleration_rad_s2: 0.0,
                };
                rec.position_reference.insert(r.stamp_ns, m.clone());
                self.position_out.publish(m).map_err(|e| anyhow!("{e}"))
            }
        }
    }

    /// Takes every recorded topic but `joint_states` into `rec` and tells the core; how many came.
    fn collect_side_topics(&self, core: &mut ScenarioCore, rec: &mut RunRecording) -> usize {
        let s = &self.subs;
        let h = |m: &FluidPressure| stamp_ns(&m.header.stamp);
        collect(
            &s.chamber_a,
            &mut rec.chamber_a,
            core,
            Recorded::ChamberA,
            h,
        ) + collect(
            &s.chamber_b,
            &mut rec.chamber_b,
            core,
            Recorded::ChamberB,
            h,
        ) + collect(&s.supply, &mut rec.supply, core, Recorded::Supply, h)
            + collect(
                &s.hydraulic,
                &mut rec.hydraulic,
                core,
                Recorded::Hydraulic,
                |m| stamp_ns(&m.header.stamp),
            )
            + collect(&s.valve, &mut rec.valve, core, Recorded::Valve, |m| {
                stamp_ns(&m.header.stamp)
            })
            + collect(
                &s.torque_reference,
                &mut rec.torque_reference,
                core,
                Recorded::TorqueReference,
                |m| stamp_ns(&m.header.stamp),
            )
            + collect(
                &s.torque_state,
                &mut rec.torque_state,
                core,
                Recorded::TorqueState,
                |m| stamp_ns(&m.header.stamp),
            )
            + collect(
                &s.position_state,
                &mut rec.position_state,
                core,
                Recorded::PositionState,
                |m| stamp_ns(&m.header.stamp),
            )
            + collect(&s.clock, &mut rec.clock, core, Recorded::Clock, |m| {
                stamp_ns(&m.clock)
            })
    }

    /// Runs the core's current run (after [`Self::prepare`] and [`ScenarioCore::begin`]) and
    /// returns everything recorded; the core's events go to `on_event` as they happen.
    pub fn run(
        &mut self,
        core: &mut ScenarioCore,
        spec: &ExperimentSpec,
        mut on_event: impl FnMut(Event),
    ) -> anyhow::Result<(RunRecording, RunOutcome)> {
        let mut rec = RunRecording::new(spec.clone(), self.namespace(), Vec::new());
        loop {
            let mut busy = false;
            while let Some(js) = self.next_joint_state() {
                busy = true;
                let stamp = stamp_ns(&js.header.stamp);
                let seen = core.joint_state(stamp, Instant::now())?;
                if seen.record {
                    rec.joint_states.insert(stamp, js);
                }
                for r in &seen.references {
                    self.publish(r, &mut rec)?;
                }
            }
            if self.collect_side_topics(core, &mut rec) > 0 {
                busy = true;
            }
            let status = core.poll(Instant::now());
            core.take_events().into_iter().for_each(&mut on_event);
            if let RunStatus::Complete(outcome) = status? {
                rec.stamps = outcome.stamps.clone();
                return Ok((rec, outcome));
            }
            if !busy {
                self.idle();
            }
        }
    }

    fn next_joint_state(&mut self) -> Option<JointState> {
        match self.waited.take() {
            Some(js) => Some(js),
            None => self.subs.joints.try_take().ok().flatten(),
        }
    }

    /// Nothing arrived: with the plant's loop run by this thread (the container), runs the hosted
    /// loops until the plant's next `joint_states` (at most [`IN_PROCESS_WAIT`], so the side topics
    /// and the core's timers are looked at again); otherwise waits [`DDS_POLL`].
    fn idle(&mut self) {
        match &self.waits.loops {
            Some(loops) if self.subs.joints.in_process_only() => {
                if let Some(Ok(js)) = loops.run_until(self.subs.joints.take(), IN_PROCESS_WAIT) {
                    self.waited = Some(js);
                }
            }
            _ => self.waits.pause(DDS_POLL),
        }
    }

    /// How the scenario waits from now on.
    pub fn wait_by(&mut self, waits: Waits) {
        self.waits = waits;
    }

    /// How the scenario waits (for the diagnostic sequences on the graph).
    pub fn waits(&self) -> Waits {
        self.waits.clone()
    }
}
