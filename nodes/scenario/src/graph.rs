//! The scenario's view of the node graph: configures the other nodes through their parameter
//! services (`rcl_interfaces/srv/SetParameters`), resets them (`std_srvs/srv/Trigger` on `~/reset`),
//! publishes the reference of each controller period and records every topic of the run.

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
use limbact_node::stamps::{ns_from_time, time_from_ns};
use limbact_node::{topics, TimeMode};
use limbact_recording::run::{RunRecording, Topic};
use limbact_ros::qos::TopicQos;
use limbact_ros::RosNode;
use ros2_client::{Client, Name, Publisher, ServiceMapping, ServiceTypeName, Subscription};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// How long one service call may take (resent every `SERVICE_RESEND`).
pub const SERVICE_TIMEOUT: Duration = Duration::from_secs(30);
const SERVICE_RESEND: Duration = Duration::from_millis(500);
/// After the plant's reset reply: let every in-flight message of the old state arrive and be dropped.
const SETTLE_AFTER_RESET: Duration = Duration::from_millis(150);
/// Lockstep: samples still missing this long after the run's last period are named on stderr when
/// they arrive (the grace time the main job used to give up after).
const LOCKSTEP_REPAIR_NOTE: Duration = Duration::from_millis(500);

struct Subs {
    joints: Subscription<JointState>,
    chamber_a: Subscription<FluidPressure>,
    chamber_b: Subscription<FluidPressure>,
    supply: Subscription<FluidPressure>,
    hydraulic: Subscription<HydraulicState>,
    valve: Subscription<ValveCommand>,
    torque_reference: Subscription<TorqueReference>,
    torque_state: Subscription<TorqueControllerState>,
    position_state: Subscription<PositionControllerState>,
    clock: Subscription<Clock>,
}

/// What the other nodes must be set to for one experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSettings {
    pub mechanics: String,
    pub load: String,
    pub torque_mode: String,
    pub position_mode: String,
}

pub struct Graph {
    node: RosNode,
    ns: String,
    time_mode: TimeMode,
    period_ns: u64,
    subs: Subs,
    torque_out: Publisher<TorqueReference>,
    position_out: Publisher<PositionReference>,
    set_clients: BTreeMap<String, Client<SetParametersRequest, SetParametersResponse>>,
    reset_clients: BTreeMap<String, Client<TriggerRequest, TriggerResponse>>,
    /// give up when the graph makes no progress for this long
    stall_timeout: Duration,
    /// stamps `prepare` drained per topic (explains a lost sample)
    drained: Vec<(&'static str, Vec<u64>)>,
    /// the newest plant stamp seen before the last reset: the plant stamps its fresh state after a
    /// reset later than anything it published before, so a run's periods are the stamps above this
    floor_ns: Option<u64>,
    /// the newest plant stamp seen so far
    newest_ns: Option<u64>,
}

fn stamp_ns(t: &limbact_msgs::builtin_interfaces::Time) -> u64 {
    ns_from_time(t).unwrap_or(0)
}

fn drain<M: RosMessage>(s: &Subscription<M>, stamp: impl Fn(&M) -> u64) -> Vec<u64> {
    let mut stamps = Vec::new();
    while let Ok(Some((m, _))) = s.take() {
        stamps.push(stamp(&m));
    }
    stamps
}

/// Takes everything waiting on `s` into `topic` (first copy of each stamp); returns how many arrived.
fn collect<M: RosMessage + Serialize>(
    s: &Subscription<M>,
    topic: &mut Topic<M>,
    stamp: impl Fn(&M) -> u64,
) -> usize {
    let mut n = 0;
    while let Ok(Some((m, _))) = s.take() {
        n += 1;
        topic.insert(stamp(&m), m);
    }
    n
}

impl Graph {
    pub fn new(
        mut node: RosNode,
        time_mode: TimeMode,
        period_ns: u64,
        stall_timeout: Duration,
    ) -> anyhow::Result<Self> {
        let rec = time_mode.recorder_qos();
        let subs = Subs {
            joints: node.subscription(topics::JOINT_STATES, rec)?,
            chamber_a: node.subscription(topics::CHAMBER_A_PRESSURE, rec)?,
            chamber_b: node.subscription(topics::CHAMBER_B_PRESSURE, rec)?,
            supply: node.subscription(topics::SUPPLY_PRESSURE, rec)?,
            hydraulic: node.subscription(topics::HYDRAULIC_STATE, rec)?,
            valve: node.subscription(topics::VALVE_COMMAND, rec)?,
            torque_reference: node.subscription(topics::TORQUE_REFERENCE, rec)?,
            torque_state: node.subscription("torque_controller/state", rec)?,
            position_state: node.subscription("position_controller/state", rec)?,
            clock: node.subscription("/clock", TopicQos::Clock)?,
        };
        let torque_out =
            node.publisher(topics::TORQUE_REFERENCE, time_mode.stream_publisher_qos())?;
        let position_out =
            node.publisher(topics::POSITION_REFERENCE, time_mode.stream_publisher_qos())?;
        let ns = node.namespace().trim_end_matches('/').to_string();
        Ok(Self {
            node,
            ns,
            time_mode,
            period_ns,
            subs,
            torque_out,
            position_out,
            set_clients: BTreeMap::new(),
            reset_clients: BTreeMap::new(),
            stall_timeout,
            drained: Vec::new(),
            floor_ns: None,
            newest_ns: None,
        })
    }

    pub fn namespace(&self) -> &str {
        if self.ns.is_empty() {
            "/"
        } else {
            &self.ns
        }
    }

    fn see(&mut self, stamp: u64) {
        self.newest_ns = Some(self.newest_ns.map_or(stamp, |f| f.max(stamp)));
    }

    fn node_path(&self, node: &str) -> String {
        format!("{}/{node}", self.ns)
    }

    /// Waits for the plant's first `joint_states`.
    pub fn wait_for_plant(&mut self, timeout: Duration) -> anyhow::Result<()> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(Some((js, _))) = self.subs.joints.take() {
                self.see(stamp_ns(&js.header.stamp));
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(5));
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
                    Ok(_) => std::thread::sleep(Duration::from_millis(1)),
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
    pub fn set_strings(&mut self, node: &str, values: &[(&str, &str)]) -> anyhow::Result<()> {
        let parameters = values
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
        self.set_parameters(node, parameters)
    }

    /// `ros2 param set` of any parameters on one node, all in one request; refuses on the first
    /// parameter the node refused, with its reason.
    pub fn set_parameters(&mut self, node: &str, parameters: Vec<Parameter>) -> anyhow::Result<()> {
        let service = format!("{}/set_parameters", self.node_path(node));
        if !self.set_clients.contains_key(&service) {
            let c = Self::client(&mut self.node, &service, "rcl_interfaces", "SetParameters")?;
            self.set_clients.insert(service.clone(), c);
        }
        let client = self.set_clients.get(&service).context("client vanished")?;
        let names: Vec<String> = parameters.iter().map(|p| p.name.clone()).collect();
        let req = SetParametersRequest { parameters };
        let resp = Self::call(client, &service, req)?;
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

    /// The scenario's node, for the subscriptions and publishers of other sequences (the
    /// diagnostic experiments on the graph, `crate::diagnostic_graph`).
    pub fn ros_node(&mut self) -> &mut RosNode {
        &mut self.node
    }

    /// Calls `node/reset`; fails when the node says it did not reset.
    pub fn reset(&mut self, node: &str) -> anyhow::Result<String> {
        let service = format!("{}/reset", self.node_path(node));
        if !self.reset_clients.contains_key(&service) {
            let c = Self::client(&mut self.node, &service, "std_srvs", "Trigger")?;
            self.reset_clients.insert(service.clone(), c);
        }
        let client = self
            .reset_clients
            .get(&service)
            .context("client vanished")?;
        let r = Self::call(client, &service, TriggerRequest::default())?;
        if r.success {
            Ok(r.message)
        } else {
            Err(anyhow!("{service} refused: {}", r.message))
        }
    }

    /// Sets the plant and the controllers for an experiment and resets them (controllers first, so
    /// that none answers the fresh state with an old integrator); returns when the fresh state is the
    /// only one in flight.
    pub fn prepare(&mut self, settings: &NodeSettings) -> anyhow::Result<()> {
        self.set_strings(
            "plant_sim",
            &[("mechanics", &settings.mechanics), ("load", &settings.load)],
        )?;
        self.set_strings("torque_controller", &[("mode", &settings.torque_mode)])?;
        self.set_strings("position_controller", &[("mode", &settings.position_mode)])?;
        // what is queued now is the old state: thrown away, its newest stamp is the floor of the run
        self.drain_all();
        self.floor_ns = self.newest_ns;
        self.reset("torque_controller")?;
        self.reset("position_controller")?;
        self.reset("plant_sim")?;
        if self.time_mode == TimeMode::Realtime {
            // the wall clock runs on: start from the samples after the reset has settled
            std::thread::sleep(SETTLE_AFTER_RESET);
            self.drain_all();
        }
        // lockstep: nothing after the reset is drained; the samples of the fresh state are told from
        // copies of the old one by their stamps (the plant's reset moves to the next period), so a
        // drain cannot take half of a period's topics (the cause of the lost samples of issue 11)
        Ok(())
    }

    fn drain_all(&mut self) {
        let s = &self.subs;
        let h = |m: &FluidPressure| stamp_ns(&m.header.stamp);
        let drained = vec![
            (
                "joint_states",
                drain(&s.joints, |m| stamp_ns(&m.header.stamp)),
            ),
            ("chamber_a/pressure", drain(&s.chamber_a, h)),
            ("chamber_b/pressure", drain(&s.chamber_b, h)),
            ("supply/pressure", drain(&s.supply, h)),
            (
                "hydraulic_state",
                drain(&s.hydraulic, |m| stamp_ns(&m.header.stamp)),
            ),
            (
                "valve_command",
                drain(&s.valve, |m| stamp_ns(&m.header.stamp)),
            ),
        ];
        drain(&s.torque_reference, |m| stamp_ns(&m.header.stamp));
        drain(&s.torque_state, |m| stamp_ns(&m.header.stamp));
        drain(&s.position_state, |m| stamp_ns(&m.header.stamp));
        drain(&s.clock, |m| stamp_ns(&m.clock));
        for stamp in drained
            .iter()
            .flat_map(|(_, d)| d.iter().copied())
            .collect::<Vec<_>>()
        {
            self.see(stamp);
        }
        self.drained = drained;
    }

    /// Which periods each incomplete topic of `rec` lacks, and whether `prepare` drained them.
    pub fn explain_lost(&self, rec: &RunRecording) -> String {
        let mut out = Vec::new();
        let first = rec.stamps.first().copied().unwrap_or(0);
        let topics: Vec<(&str, Vec<bool>)> = vec![
            (
                "chamber_a/pressure",
                rec.stamps
                    .iter()
                    .map(|s| rec.chamber_a.by_stamp.contains_key(s))
                    .collect(),
            ),
            (
                "chamber_b/pressure",
                rec.stamps
                    .iter()
                    .map(|s| rec.chamber_b.by_stamp.contains_key(s))
                    .collect(),
            ),
            (
                "supply/pressure",
                rec.stamps
                    .iter()
                    .map(|s| rec.supply.by_stamp.contains_key(s))
                    .collect(),
            ),
            (
                "hydraulic_state",
                rec.stamps
                    .iter()
                    .map(|s| rec.hydraulic.by_stamp.contains_key(s))
                    .collect(),
            ),
            (
                "valve_command",
                rec.stamps
                    .iter()
                    .map(|s| rec.valve.by_stamp.contains_key(s))
                    .collect(),
            ),
        ];
        for (name, present) in topics {
            let missing: Vec<usize> = present
                .iter()
                .enumerate()
                .filter(|(_, p)| !**p)
                .map(|(k, _)| k)
                .collect();
            if missing.is_empty() {
                continue;
            }
            let drained = self
                .drained
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, d)| d.clone())
                .unwrap_or_default();
            let detail: Vec<String> = missing
                .iter()
                .take(5)
                .map(|k| {
                    let s = rec.stamps[*k];
                    format!(
                        "k={k} (stamp {s} ns{})",
                        if drained.contains(&s) {
                            ", taken and thrown away by the drain after the reset"
                        } else {
                            ""
                        }
                    )
                })
                .collect();
            out.push(format!("{name} lacks {}", detail.join(", ")));
        }
        let drained: Vec<String> = self
            .drained
            .iter()
            .map(|(n, d)| {
                format!(
                    "{n}: {:?}",
                    d.iter()
                        .map(|s| s.wrapping_sub(first) as i64)
                        .collect::<Vec<_>>()
                )
            })
            .collect();
        format!(
            "{}; the drain after the reset took (stamps relative to the run's first): {}",
            out.join("; "),
            drained.join(", ")
        )
    }

    fn send_reference(
        &self,
        spec: &ExperimentSpec,
        k: usize,
        stamp: u64,
        rec: &mut RunRecording,
    ) -> anyhow::Result<()> {
        let t = k as f64 * self.period_ns as f64 * 1e-9;
        let header = Header::new(time_from_ns(stamp), "");
        match spec.loop_kind {
            LoopKind::Torque => {
                let m = TorqueReference {
                    header,
                    torque_nm: spec.reference.value(t),
                    torque_rate_nm_s: spec.reference.rate(t),
                };
                rec.torque_reference.insert(stamp, m.clone());
                self.torque_out
                    .publish(m)
                    .map_err(|e| anyhow!("publishing torque_reference: {e:?}"))
            }
            LoopKind::Position => {
                let m = PositionReference {
                    header,
                    position_rad: spec.reference.value(t),
                    velocity_rad_s: spec.reference.rate(t),
                    acceleration_rad_s2: 0.0,
                };
                rec.position_reference.insert(stamp, m.clone());
                self.position_out
                    .publish(m)
                    .map_err(|e| anyhow!("publishing position_reference: {e:?}"))
            }
        }
    }

    fn collect_side_topics(&self, rec: &mut RunRecording) -> usize {
        let s = &self.subs;
        collect(&s.chamber_a, &mut rec.chamber_a, |m| {
            stamp_ns(&m.header.stamp)
        }) + collect(&s.chamber_b, &mut rec.chamber_b, |m| {
            stamp_ns(&m.header.stamp)
        }) + collect(&s.supply, &mut rec.supply, |m| stamp_ns(&m.header.stamp))
            + collect(&s.hydraulic, &mut rec.hydraulic, |m| {
                stamp_ns(&m.header.stamp)
            })
            + collect(&s.valve, &mut rec.valve, |m| stamp_ns(&m.header.stamp))
            + collect(&s.torque_reference, &mut rec.torque_reference, |m| {
                stamp_ns(&m.header.stamp)
            })
            + collect(&s.torque_state, &mut rec.torque_state, |m| {
                stamp_ns(&m.header.stamp)
            })
            + collect(&s.position_state, &mut rec.position_state, |m| {
                stamp_ns(&m.header.stamp)
            })
            + collect(&s.clock, &mut rec.clock, |m| stamp_ns(&m.clock))
    }

    /// Runs one experiment of `periods` controller periods (after [`Self::prepare`]) and returns
    /// everything recorded. `progress(done)` is called as periods complete.
    pub fn run(
        &mut self,
        spec: &ExperimentSpec,
        periods: usize,
        mut progress: impl FnMut(usize),
    ) -> anyhow::Result<RunRecording> {
        let mut rec = RunRecording::new(spec.clone(), self.namespace(), Vec::new());
        // lockstep: the stamp of period k is first + k·T; realtime: whatever the plant stamps
        let mut first: Option<u64> = None;
        let mut answered: Vec<u64> = Vec::with_capacity(periods);
        let mut last_progress = Instant::now();
        let mut finished_at: Option<Instant> = None;
        let mut late_report: Option<String> = None;
        let mut newest: u64 = 0;
        loop {
            let mut busy = false;
            while let Ok(Some((js, _))) = self.subs.joints.take() {
                busy = true;
                let stamp = stamp_ns(&js.header.stamp);
                if self.floor_ns.is_some_and(|f| stamp <= f) {
                    continue; // a copy of the state before the reset
                }
                newest = newest.max(stamp);
                let first_stamp = *first.get_or_insert(stamp);
                if stamp < first_stamp {
                    continue;
                }
                let k = match self.time_mode {
                    TimeMode::Lockstep => {
                        let d = stamp - first_stamp;
                        if !d.is_multiple_of(self.period_ns) {
                            return Err(anyhow!("joint_states stamp {stamp} ns is not on the period grid of the run (T = {} ns)", self.period_ns));
                        }
                        (d / self.period_ns) as usize
                    }
                    TimeMode::Realtime => match answered.last() {
                        Some(last) if *last == stamp => answered.len() - 1,
                        Some(last) if *last > stamp => continue,
                        _ => answered.len(),
                    },
                };
                if k >= periods {
                    if finished_at.is_none() {
                        finished_at = Some(Instant::now());
                    }
                    continue;
                }
                rec.joint_states.insert(stamp, js);
                if k == answered.len() {
                    self.send_reference(spec, k, stamp, &mut rec)?;
                    answered.push(stamp);
                    last_progress = Instant::now();
                    if k % 100 == 99 || k + 1 == periods {
                        progress(k + 1);
                    }
                    if self.time_mode == TimeMode::Realtime && k + 1 == periods {
                        finished_at = Some(Instant::now());
                    }
                } else if k < answered.len() {
                    // the plant re-published a period: its reference may have been lost
                    self.send_reference(spec, k, stamp, &mut rec)?;
                } else {
                    return Err(anyhow!("{}: the plant skipped from period {} to {k}: is another reference source running?", spec.id, answered.len()));
                }
            }
            if self.collect_side_topics(&mut rec) > 0 {
                busy = true;
            }
            if let Some(at) = finished_at {
                rec.stamps = answered.clone();
                let complete = rec
                    .counts()
                    .iter()
                    .all(|c| c.count == 0 || c.count == periods)
                    && rec.has_core_samples();
                if complete {
                    if late_report.is_some() || at.elapsed() > LOCKSTEP_REPAIR_NOTE {
                        eprintln!(
                            "{}: the last samples arrived {} ms after the run's last period{}",
                            spec.id,
                            at.elapsed().as_millis(),
                            late_report
                                .as_deref()
                                .map(|r| format!(
                                    " (missing {} ms after it: {r})",
                                    LOCKSTEP_REPAIR_NOTE.as_millis()
                                ))
                                .unwrap_or_default()
                        );
                    }
                    break;
                }
                match self.time_mode {
                    // stragglers of the last period: a short grace time, losses are reported
                    TimeMode::Realtime if at.elapsed() > Duration::from_millis(500) => break,
                    // no sample may be lost: a reliable sample lost on the wire comes back with the
                    // writer's next heartbeat (up to 1 s in rustdds); wait for it
                    TimeMode::Lockstep if at.elapsed() > self.stall_timeout => {
                        return Err(anyhow!("{}: samples of the last periods still missing {:?} after the run ended: {}", spec.id, self.stall_timeout, self.explain_lost(&rec)));
                    }
                    TimeMode::Lockstep
                        if late_report.is_none() && at.elapsed() > LOCKSTEP_REPAIR_NOTE =>
                    {
                        late_report = Some(self.explain_lost(&rec));
                    }
                    _ => {}
                }
            }
            if last_progress.elapsed() > self.stall_timeout {
                return Err(anyhow!(
                    "{}: the graph stalled at period {} of {periods} (no new plant period for {:?}); are plant_sim, torque_controller and position_controller running with time_mode {:?}?",
                    spec.id,
                    answered.len(),
                    self.stall_timeout,
                    self.time_mode
                ));
            }
            if !busy {
                std::thread::sleep(Duration::from_micros(20));
            }
        }
        self.see(newest);
        rec.stamps = answered;
        Ok(rec)
    }
}
