//! The test's own ROS node: drives references period by period, records what the graph publishes,
//! and calls services the way `ros2 param set` / `ros2 service call` do (Fast-DDS-style requests).

use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{
    HydraulicState, PositionReference, TorqueControllerState, TorqueReference, ValveCommand,
};
use limbact_msgs::rcl_interfaces::{
    parameter_type, Parameter, ParameterValue, SetParametersRequest, SetParametersResponse,
};
use limbact_msgs::sensor_msgs::JointState;
use limbact_msgs::std_msgs::Header;
use limbact_msgs::std_srvs::{TriggerRequest, TriggerResponse};
use limbact_msgs::RosMessage;
use limbact_node::stamps::time_from_ns;
use limbact_node::{topics, TimeMode};
use limbact_ros::args::RosArgs;
use limbact_ros::env::{DdsEnv, DiscoveryRange};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::ParamSpecSet;
use limbact_ros::RosNode;
use ros2_client::{Name, Publisher, ServiceMapping, ServiceTypeName, Subscription};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// What to send in one period.
#[derive(Debug, Clone, Copy)]
pub enum Reference {
    Torque { torque_nm: f64, rate_nm_s: f64 },
    Position { position_rad: f64 },
}

/// Everything recorded for the driven periods, in period order.
#[derive(Debug, Default)]
pub struct Recording {
    pub stamps: Vec<Time>,
    pub joints: Vec<JointState>,
    pub valve_v: Vec<f64>,
    pub hydraulic: Vec<HydraulicState>,
}

pub struct Probe {
    pub node: RosNode,
    ns: String,
    time_mode: TimeMode,
    joints: Subscription<JointState>,
    hydraulic: Subscription<HydraulicState>,
    valve: Subscription<ValveCommand>,
    torque_state: Subscription<TorqueControllerState>,
    torque_reference: Publisher<TorqueReference>,
    position_reference: Publisher<PositionReference>,
    last_stamp: Option<Time>,
    /// lockstep: send period k+1's reference, stamped this much later, with period k's
    send_ahead_ns: Option<u64>,
    valve_seen: BTreeMap<u64, f64>,
    hydraulic_seen: BTreeMap<u64, HydraulicState>,
}

fn ns_of(t: &Time) -> u64 {
    t.sec as u64 * 1_000_000_000 + t.nanosec as u64
}

impl Probe {
    /// A probe in namespace `ns` (e.g. `/elbow`) of a graph running in `time_mode`, loopback
    /// only. Its subscriptions and publishers have the QoS of that mode (decision 0008).
    pub fn new(ns: &str, time_mode: TimeMode) -> Self {
        Self::with_range(ns, time_mode, DiscoveryRange::Localhost)
    }

    /// A probe with another discovery range (only inside the test's own network namespaces).
    pub fn with_range(ns: &str, time_mode: TimeMode, discovery_range: DiscoveryRange) -> Self {
        let (args, _) =
            RosArgs::parse(["--ros-args", "-r", &format!("__ns:={ns}")]).expect("probe args");
        let env = DdsEnv {
            domain_id: 0,
            discovery_range,
        };
        let mut node =
            RosNode::new("probe", "/", ParamSpecSet::new(), args, env).expect("probe node");
        let rec = time_mode.recorder_qos();
        let out = time_mode.stream_publisher_qos();
        Self {
            joints: node.subscription(topics::JOINT_STATES, rec).expect("sub"),
            hydraulic: node
                .subscription(topics::HYDRAULIC_STATE, rec)
                .expect("sub"),
            valve: node.subscription(topics::VALVE_COMMAND, rec).expect("sub"),
            torque_state: node
                .subscription("torque_controller/state", rec)
                .expect("sub"),
            torque_reference: node.publisher(topics::TORQUE_REFERENCE, out).expect("pub"),
            position_reference: node
                .publisher(topics::POSITION_REFERENCE, out)
                .expect("pub"),
            ns: ns.to_string(),
            time_mode,
            node,
            last_stamp: None,
            send_ahead_ns: None,
            valve_seen: BTreeMap::new(),
            hydraulic_seen: BTreeMap::new(),
        }
    }

    fn send(&self, stamp: Time, r: Reference) {
        let header = Header::new(stamp, "");
        match r {
            Reference::Torque {
                torque_nm,
                rate_nm_s,
            } => self
                .torque_reference
                .publish(TorqueReference {
                    header,
                    torque_nm,
                    torque_rate_nm_s: rate_nm_s,
                })
                .expect("publish"),
            Reference::Position { position_rad } => self
                .position_reference
                .publish(PositionReference {
                    header,
                    position_rad,
                    velocity_rad_s: 0.0,
                    acceleration_rad_s2: 0.0,
                })
                .expect("publish"),
        }
    }

    /// Lockstep: from now on [`Self::drive`] sends period k+1's reference (stamped `period_ns`
    /// after period k's) as soon as it sees period k's state, as the scenario does (decision 0016).
    pub fn send_ahead(&mut self, period_ns: u64) {
        self.send_ahead_ns = Some(period_ns);
    }

    /// Lockstep: answers `periods` consecutive plant periods with `reference(k)` (k from 0), and
    /// returns what was recorded for them. Re-sends a period's reference when the plant re-publishes
    /// it (a reference sent before the controller matched is lost).
    pub fn drive(
        &mut self,
        periods: usize,
        mut reference: impl FnMut(usize) -> Reference,
        timeout: Duration,
    ) -> Recording {
        let start = Instant::now();
        let mut rec = Recording::default();
        // kept across calls: a sample taken at the end of the previous call belongs to the next
        let mut valve = std::mem::take(&mut self.valve_seen);
        let mut hydraulic = std::mem::take(&mut self.hydraulic_seen);
        let mut current: Option<(Time, Reference)> = None;
        let mut ahead: Option<(Time, Reference)> = None;
        loop {
            if start.elapsed() >= timeout {
                let missing: Vec<String> = rec
                    .stamps
                    .iter()
                    .filter(|s| {
                        !valve.contains_key(&ns_of(s)) || !hydraulic.contains_key(&ns_of(s))
                    })
                    .map(|s| {
                        format!(
                            "{}.{:09} (valve {}, hydraulic {})",
                            s.sec,
                            s.nanosec,
                            valve.contains_key(&ns_of(s)),
                            hydraulic.contains_key(&ns_of(s))
                        )
                    })
                    .collect();
                panic!("lockstep drive stalled after {} of {periods} periods; periods without a recorded command or state: {missing:?}", rec.stamps.len());
            }
            let mut idle = true;
            while let Ok(Some((js, _))) = self.joints.take() {
                idle = false;
                let stamp = js.header.stamp;
                if self.last_stamp.is_some_and(|l| ns_of(&stamp) <= ns_of(&l)) {
                    if let Some((t, r)) = current {
                        if t == stamp {
                            self.send(t, r); // re-published period
                        }
                    }
                    continue;
                }
                if rec.stamps.len() == periods {
                    break;
                }
                let k = rec.stamps.len();
                let r = match ahead.take() {
                    Some((t, r)) if t == stamp => r, // sent with the previous period
                    _ => {
                        let r = reference(k);
                        self.send(stamp, r);
                        r
                    }
                };
                current = Some((stamp, r));
                if let Some(dt) = self.send_ahead_ns.filter(|_| k + 1 < periods) {
                    let next = time_from_ns(ns_of(&stamp) + dt);
                    let rn = reference(k + 1);
                    self.send(next, rn);
                    ahead = Some((next, rn));
                }
                self.last_stamp = Some(stamp);
                rec.stamps.push(stamp);
                rec.joints.push(js);
            }
            while let Ok(Some((v, _))) = self.valve.take() {
                idle = false;
                valve.insert(ns_of(&v.header.stamp), v.u_v);
            }
            while let Ok(Some((h, _))) = self.hydraulic.take() {
                idle = false;
                hydraulic.insert(ns_of(&h.header.stamp), h);
            }
            let done = rec.stamps.len() == periods
                && rec
                    .stamps
                    .iter()
                    .all(|s| valve.contains_key(&ns_of(s)) && hydraulic.contains_key(&ns_of(s)));
            if done {
                break;
            }
            if idle {
                std::thread::sleep(Duration::from_micros(50));
            }
        }
        rec.valve_v = rec.stamps.iter().map(|s| valve[&ns_of(s)]).collect();
        rec.hydraulic = rec
            .stamps
            .iter()
            .map(|s| hydraulic[&ns_of(s)].clone())
            .collect();
        // what already arrived for later periods waits for the next call
        let after = rec.stamps.last().map_or(0, |s| ns_of(s) + 1);
        self.valve_seen = valve.split_off(&after);
        self.hydraulic_seen = hydraulic.split_off(&after);
        rec
    }

    /// Drains the torque controller's `~/state` messages received so far.
    pub fn torque_states(&self) -> Vec<TorqueControllerState> {
        let mut out = Vec::new();
        while let Ok(Some((s, _))) = self.torque_state.take() {
            out.push(s);
        }
        out
    }

    /// For `duration`, the (stamp ns, load joint position rad) of every `joint_states` received
    /// (references are not sent: a trajectory controller gives them).
    pub fn watch_load(&mut self, duration: Duration) -> Vec<(u64, f64)> {
        let start = Instant::now();
        let mut out = Vec::new();
        while start.elapsed() < duration {
            let mut idle = true;
            while let Ok(Some((js, _))) = self.joints.take() {
                idle = false;
                if let Some(&q) = js.position.get(1) {
                    out.push((ns_of(&js.header.stamp), q));
                }
            }
            if idle {
                std::thread::sleep(Duration::from_micros(200));
            }
        }
        out
    }

    /// The joint names of the next `joint_states` received within `timeout`.
    pub fn joint_names(&mut self, timeout: Duration) -> Vec<String> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(Some((js, _))) = self.joints.take() {
                return js.name;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        panic!("no joint_states within {timeout:?}");
    }

    /// Waits until the plant publishes (discovery done).
    pub fn wait_for_plant(&mut self, timeout: Duration) {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(Some(_)) = self.joints.take() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!("no joint_states in {} within {timeout:?}", self.ns);
    }

    /// Calls a service Fast-DDS style (as `ros2 service call` under the default RMW), resending every
    /// 500 ms until answered or `timeout`.
    pub fn call<Req: RosMessage, Resp: RosMessage>(
        &mut self,
        service: &str,
        pkg: &str,
        ty: &str,
        req: Req,
        timeout: Duration,
    ) -> Result<Resp, String> {
        let (base, leaf) = service
            .rsplit_once('/')
            .ok_or_else(|| format!("service name {service} needs a namespace"))?;
        let base = if base.is_empty() { "/" } else { base };
        let qos = TopicQos::StatePublisher.profile();
        let client = self
            .node
            .ros2_client_node()
            .create_client::<Req, Resp>(
                ServiceMapping::Enhanced,
                &Name::new(base, leaf).map_err(|e| format!("{e:?}"))?,
                &ServiceTypeName::new(pkg, ty),
                qos.clone(),
                qos,
            )
            .map_err(|e| format!("{e:?}"))?;
        let start = Instant::now();
        while start.elapsed() < timeout {
            let id = client
                .send_request(req.clone())
                .map_err(|e| format!("{e:?}"))?;
            let sent = Instant::now();
            while sent.elapsed() < Duration::from_millis(500) {
                match client.receive_response() {
                    Ok(Some((rid, resp))) if rid == id => return Ok(resp),
                    Ok(_) => std::thread::sleep(Duration::from_millis(2)),
                    Err(e) => return Err(format!("bad response: {e:?}")),
                }
            }
        }
        Err(format!("no answer from {service} within {timeout:?}"))
    }

    /// `ros2 param set NODE NAME VALUE` for a double; returns (successful, reason).
    pub fn set_double(&mut self, node: &str, name: &str, value: f64) -> (bool, String) {
        let req = SetParametersRequest {
            parameters: vec![Parameter {
                name: name.into(),
                value: ParameterValue {
                    type_: parameter_type::DOUBLE,
                    double_value: value,
                    ..Default::default()
                },
            }],
        };
        let resp: SetParametersResponse = self
            .call(
                &format!("{node}/set_parameters"),
                "rcl_interfaces",
                "SetParameters",
                req,
                Duration::from_secs(20),
            )
            .expect("set_parameters answered");
        let r = &resp.results[0];
        (r.successful, r.reason.clone())
    }

    /// `ros2 param set NODE NAME VALUE` for a string.
    pub fn set_string(&mut self, node: &str, name: &str, value: &str) -> (bool, String) {
        let req = SetParametersRequest {
            parameters: vec![Parameter {
                name: name.into(),
                value: ParameterValue {
                    type_: parameter_type::STRING,
                    string_value: value.into(),
                    ..Default::default()
                },
            }],
        };
        let resp: SetParametersResponse = self
            .call(
                &format!("{node}/set_parameters"),
                "rcl_interfaces",
                "SetParameters",
                req,
                Duration::from_secs(20),
            )
            .expect("set_parameters answered");
        let r = &resp.results[0];
        (r.successful, r.reason.clone())
    }

    /// `ros2 service call NODE/reset std_srvs/srv/Trigger`.
    pub fn reset(&mut self, node: &str) -> TriggerResponse {
        let plant_in_lockstep = node.ends_with("plant_sim") && self.time_mode == TimeMode::Lockstep;
        let floor = if plant_in_lockstep {
            Some(self.newest_state_before_reset(Duration::from_secs(2)))
        } else {
            None
        };
        let response: TriggerResponse = self
            .call(
                &format!("{node}/reset"),
                "std_srvs",
                "Trigger",
                TriggerRequest::default(),
                Duration::from_secs(20),
            )
            .expect("reset answered");
        if let (true, Some(floor)) = (response.success, floor) {
            self.start_after_reset_from_the_fresh_state(floor, Duration::from_secs(20));
        }
        response
    }

    /// The newest state stamp the plant published before a reset: after a drive, the plant parks on
    /// the period after the last one answered and re-publishes it while it waits, so this waits (up
    /// to `timeout`) for a stamp beyond the last one driven.
    fn newest_state_before_reset(&mut self, timeout: Duration) -> u64 {
        let start = Instant::now();
        let driven = self.last_stamp.map(|t| ns_of(&t));
        let mut newest = driven.unwrap_or(0);
        loop {
            while let Ok(Some((js, _))) = self.joints.take() {
                newest = newest.max(ns_of(&js.header.stamp));
            }
            if driven.is_none_or(|d: u64| newest > d) || start.elapsed() >= timeout {
                return newest;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// After a plant reset in lockstep the plant stamps its fresh state with a period it has never
    /// published; a state from before the reset may still be in flight. The next drive starts from
    /// the first state newer than `floor` and skips everything older.
    fn start_after_reset_from_the_fresh_state(&mut self, floor: u64, timeout: Duration) {
        let start = Instant::now();
        while start.elapsed() < timeout {
            while let Ok(Some((js, _))) = self.joints.take() {
                let ns = ns_of(&js.header.stamp);
                if ns > floor {
                    let before = ns - 1;
                    self.last_stamp = Some(Time {
                        sec: (before / 1_000_000_000) as i32,
                        nanosec: (before % 1_000_000_000) as u32,
                    });
                    self.valve_seen.clear();
                    self.hydraulic_seen.clear();
                    return;
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        panic!("no plant state newer than {floor} ns within {timeout:?} after the reset");
    }
}

/// One sample seen while following the plant in realtime.
#[derive(Debug, Clone)]
pub struct Seen {
    pub stamp_ns: u64,
    /// the valve command the plant applied over the previous period
    pub applied_u_v: f64,
    pub hydraulic: HydraulicState,
}

impl Probe {
    /// A latched `estop` publisher (std_msgs/Bool, transient local).
    pub fn estop_publisher(&mut self) -> Publisher<limbact_msgs::std_msgs::Bool> {
        self.node
            .publisher(topics::ESTOP, TopicQos::Latched)
            .expect("estop publisher")
    }

    /// Realtime: for `duration`, answers every new `joint_states` with `reference(elapsed_s)` stamped
    /// like the state (as a reference generator on the same clock would), and records what the plant
    /// applied. Returns the samples and the stamps of the valve commands seen.
    /// `reference` gets the time since the start and the state it answers.
    pub fn follow(
        &mut self,
        duration: Duration,
        mut reference: impl FnMut(f64, &JointState) -> Option<Reference>,
    ) -> (Vec<Seen>, Vec<(u64, f64)>) {
        let start = Instant::now();
        let mut seen = Vec::new();
        let mut commands = Vec::new();
        while start.elapsed() < duration {
            let mut idle = true;
            while let Ok(Some((js, _))) = self.joints.take() {
                idle = false;
                if let Some(r) = reference(start.elapsed().as_secs_f64(), &js) {
                    self.send(js.header.stamp, r);
                }
            }
            while let Ok(Some((h, _))) = self.hydraulic.take() {
                idle = false;
                seen.push(Seen {
                    stamp_ns: ns_of(&h.header.stamp),
                    applied_u_v: h.valve_command_v,
                    hydraulic: h,
                });
            }
            while let Ok(Some((v, _))) = self.valve.take() {
                idle = false;
                commands.push((ns_of(&v.header.stamp), v.u_v));
            }
            if idle {
                std::thread::sleep(Duration::from_micros(100));
            }
        }
        (seen, commands)
    }

    /// Publishes raw valve commands (for fuzzing the plant's input stage).
    pub fn valve_publisher(&mut self) -> Publisher<ValveCommand> {
        self.node
            .publisher(topics::VALVE_COMMAND, self.time_mode.stream_publisher_qos())
            .expect("valve publisher")
    }

    /// The newest `joint_states` stamp, waiting up to `timeout`.
    pub fn latest_stamp(&mut self, timeout: Duration) -> Time {
        let start = Instant::now();
        let mut latest = None;
        while start.elapsed() < timeout {
            while let Ok(Some((js, _))) = self.joints.take() {
                latest = Some(js.header.stamp);
            }
            if let Some(t) = latest {
                return t;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        panic!("no joint_states within {timeout:?}");
    }

    /// Drains recorded hydraulic states.
    pub fn hydraulic_states(&mut self) -> Vec<HydraulicState> {
        let mut out = Vec::new();
        while let Ok(Some((h, _))) = self.hydraulic.take() {
            out.push(h);
        }
        out
    }

    /// Several `set_parameters` requests through one client (as a script calling `ros2 param set`
    /// in a loop would, without a new discovery per call).
    pub fn set_many(
        &mut self,
        node: &str,
        sets: Vec<Vec<Parameter>>,
    ) -> Vec<limbact_msgs::rcl_interfaces::SetParametersResult> {
        let (base, leaf) = node.rsplit_once('/').expect("namespaced node");
        let qos = TopicQos::StatePublisher.profile();
        let client = self
            .node
            .ros2_client_node()
            .create_client::<SetParametersRequest, SetParametersResponse>(
                ServiceMapping::Enhanced,
                &Name::new(&format!("{base}/{leaf}"), "set_parameters").expect("name"),
                &ServiceTypeName::new("rcl_interfaces", "SetParameters"),
                qos.clone(),
                qos,
            )
            .expect("client");
        let mut out = Vec::new();
        for params in sets {
            let req = SetParametersRequest { parameters: params };
            let start = Instant::now();
            'call: loop {
                assert!(
                    start.elapsed() < Duration::from_secs(20),
                    "set_parameters on {node} unanswered"
                );
                let id = client.send_request(req.clone()).expect("send");
                let sent = Instant::now();
                while sent.elapsed() < Duration::from_millis(500) {
                    match client.receive_response() {
                        Ok(Some((rid, resp))) if rid == id => {
                            out.extend(resp.results);
                            break 'call;
                        }
                        Ok(_) => std::thread::sleep(Duration::from_micros(200)),
                        Err(e) => panic!("bad response: {e:?}"),
                    }
                }
            }
        }
        out
    }
}

/// Reads `/diagnostics` statuses by name.
pub struct DiagnosticsReader {
    sub: Subscription<limbact_msgs::diagnostic_msgs::DiagnosticArray>,
}

impl DiagnosticsReader {
    pub fn new(probe: &mut Probe) -> Self {
        Self {
            sub: probe
                .node
                .subscription("/diagnostics", TopicQos::RecorderSubscription)
                .expect("diagnostics"),
        }
    }

    /// Waits for the next status named `name` whose key/values satisfy `accept`.
    pub fn wait_for(
        &self,
        name: &str,
        timeout: Duration,
        accept: impl Fn(&BTreeMap<String, String>) -> bool,
    ) -> BTreeMap<String, String> {
        let start = Instant::now();
        let mut last = BTreeMap::new();
        while start.elapsed() < timeout {
            while let Ok(Some((a, _))) = self.sub.take() {
                for s in a.status.iter().filter(|s| s.name == name) {
                    let mut kv: BTreeMap<String, String> = s
                        .values
                        .iter()
                        .map(|v| (v.key.clone(), v.value.clone()))
                        .collect();
                    kv.insert("_level".into(), s.level.to_string());
                    kv.insert("_message".into(), s.message.clone());
                    if accept(&kv) {
                        return kv;
                    }
                    last = kv;
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        panic!("no '{name}' diagnostics accepted within {timeout:?}; last: {last:?}");
    }
}
