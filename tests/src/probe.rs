//! The test's own ROS node: drives references period by period, records what the graph publishes,
//! and calls services the way `ros2 param set` / `ros2 service call` do (Fast-DDS-style requests).

use limbact_graph::topics;
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{
    ControllerState, HydraulicState, PositionReference, TorqueReference, ValveCommand,
};
use limbact_msgs::rcl_interfaces::{
    parameter_type, Parameter, ParameterValue, SetParametersRequest, SetParametersResponse,
};
use limbact_msgs::sensor_msgs::JointState;
use limbact_msgs::std_msgs::Header;
use limbact_msgs::std_srvs::{TriggerRequest, TriggerResponse};
use limbact_msgs::RosMessage;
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
    joints: Subscription<JointState>,
    hydraulic: Subscription<HydraulicState>,
    valve: Subscription<ValveCommand>,
    torque_state: Subscription<ControllerState>,
    torque_reference: Publisher<TorqueReference>,
    position_reference: Publisher<PositionReference>,
    last_stamp: Option<Time>,
}

fn ns_of(t: &Time) -> u64 {
    t.sec as u64 * 1_000_000_000 + t.nanosec as u64
}

impl Probe {
    /// A probe in namespace `ns` (e.g. `/elbow`), loopback only.
    pub fn new(ns: &str) -> Self {
        let (args, _) =
            RosArgs::parse(["--ros-args", "-r", &format!("__ns:={ns}")]).expect("probe args");
        let env = DdsEnv {
            domain_id: 0,
            discovery_range: DiscoveryRange::Localhost,
        };
        let mut node =
            RosNode::new("probe", "/", ParamSpecSet::new(), args, env).expect("probe node");
        let rec = TopicQos::RecorderSubscription;
        Self {
            joints: node.subscription(topics::JOINT_STATES, rec).expect("sub"),
            hydraulic: node
                .subscription(topics::HYDRAULIC_STATE, rec)
                .expect("sub"),
            valve: node.subscription(topics::VALVE_COMMAND, rec).expect("sub"),
            torque_state: node
                .subscription("torque_controller/state", rec)
                .expect("sub"),
            torque_reference: node
                .publisher(topics::TORQUE_REFERENCE, TopicQos::CommandPublisher)
                .expect("pub"),
            position_reference: node
                .publisher(topics::POSITION_REFERENCE, TopicQos::CommandPublisher)
                .expect("pub"),
            ns: ns.to_string(),
            node,
            last_stamp: None,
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
        let mut valve: BTreeMap<u64, f64> = BTreeMap::new();
        let mut hydraulic: BTreeMap<u64, HydraulicState> = BTreeMap::new();
        let mut current: Option<(Time, Reference)> = None;
        loop {
            assert!(
                start.elapsed() < timeout,
                "lockstep drive stalled after {} of {periods} periods",
                rec.stamps.len()
            );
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
                let r = reference(rec.stamps.len());
                self.send(stamp, r);
                current = Some((stamp, r));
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
        rec
    }

    /// Drains the torque controller's `~/state` messages received so far.
    pub fn torque_states(&self) -> Vec<ControllerState> {
        let mut out = Vec::new();
        while let Ok(Some((s, _))) = self.torque_state.take() {
            out.push(s);
        }
        out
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
        self.call(
            &format!("{node}/reset"),
            "std_srvs",
            "Trigger",
            TriggerRequest::default(),
            Duration::from_secs(20),
        )
        .expect("reset answered")
    }
}
