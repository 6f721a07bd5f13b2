//! Managed (lifecycle) nodes seen from the probe, the way `ros2 lifecycle` and a lifecycle manager
//! see them: `~/get_state`, `~/change_state`, `~/transition_event`; and the last command a
//! controller sent (its stamp, value and `frame_id`), for the shutdown tests.

use crate::Probe;
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::lifecycle_msgs::{
    ChangeStateRequest, ChangeStateResponse, GetStateRequest, GetStateResponse, Transition,
    TransitionEvent,
};
use limbact_msgs::limbact_interfaces::{TorqueReference, ValveCommand};
use limbact_ros::qos::TopicQos;
use ros2_client::Subscription;
use std::time::{Duration, Instant};

/// The current state's label of `node` (e.g. `/t/plant_sim`).
pub fn get_state(probe: &mut Probe, node: &str) -> String {
    let r: GetStateResponse = probe
        .call(
            &format!("{node}/get_state"),
            "lifecycle_msgs",
            "GetState",
            GetStateRequest::default(),
            Duration::from_secs(20),
        )
        .unwrap_or_else(|e| panic!("{node}/get_state: {e}"));
    r.current_state.label
}

/// `ros2 lifecycle set NODE LABEL`: true when the node took the transition.
pub fn change_state(probe: &mut Probe, node: &str, label: &str) -> bool {
    let r: ChangeStateResponse = probe
        .call(
            &format!("{node}/change_state"),
            "lifecycle_msgs",
            "ChangeState",
            ChangeStateRequest {
                transition: Transition {
                    id: 0,
                    label: label.into(),
                },
            },
            Duration::from_secs(20),
        )
        .unwrap_or_else(|e| panic!("{node}/change_state {label}: {e}"));
    r.success
}

/// A node's `~/transition_event`, recorded from its creation on.
pub struct Events {
    node: String,
    sub: Subscription<TransitionEvent>,
    /// (transition label, start state, goal state)
    pub seen: Vec<(String, String, String)>,
}

impl Events {
    pub fn new(probe: &mut Probe, node: &str) -> Self {
        Self {
            node: node.to_string(),
            sub: probe
                .node
                .subscription(&format!("{node}/transition_event"), TopicQos::Events)
                .expect("transition_event subscription"),
            seen: Vec::new(),
        }
    }

    /// Waits until the probe knows the node's `transition_event` writer (discovery done), then a
    /// little more for the writer to know the probe's reader.
    pub fn wait_for_writer(&self, probe: &Probe, timeout: Duration) {
        let topic = format!("{}/transition_event", self.node);
        let start = Instant::now();
        while !probe.node.writer_known(&topic).unwrap_or(false) {
            assert!(
                start.elapsed() < timeout,
                "no writer of {topic} discovered within {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
    }

    /// Takes what arrived (call it while the node still runs: the samples of a writer whose
    /// participant has left are gone from the reader).
    pub fn take(&mut self) {
        while let Ok(Some((e, _))) = self.sub.take() {
            self.seen
                .push((e.transition.label, e.start_state.label, e.goal_state.label));
        }
    }

    /// Waits up to `timeout` for the event `label`: `from` → `to`.
    pub fn wait_for(&mut self, label: &str, from: &str, to: &str, timeout: Duration) -> bool {
        let start = Instant::now();
        loop {
            self.take();
            if self
                .seen
                .iter()
                .any(|(l, f, t)| l == label && f == from && t == to)
            {
                return true;
            }
            if start.elapsed() >= timeout {
                eprintln!("{}: transition events seen: {:?}", self.node, self.seen);
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// One command as a controller sent it.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    pub stamp: Time,
    pub value: f64,
    pub frame_id: String,
}

/// The commands on `valve_command` and `torque_reference` (reliable subscriptions in lockstep,
/// best effort in realtime, as the recorder's).
pub struct Commands {
    valve: Subscription<ValveCommand>,
    torque: Subscription<TorqueReference>,
    pub valve_seen: Vec<Command>,
    pub torque_seen: Vec<Command>,
}

impl Commands {
    pub fn new(probe: &mut Probe, qos: TopicQos) -> Self {
        Self {
            valve: probe
                .node
                .subscription(limbact_node::topics::VALVE_COMMAND, qos)
                .expect("valve_command subscription"),
            torque: probe
                .node
                .subscription(limbact_node::topics::TORQUE_REFERENCE, qos)
                .expect("torque_reference subscription"),
            valve_seen: Vec::new(),
            torque_seen: Vec::new(),
        }
    }

    /// Takes what arrived (call it while the senders still run: the samples of a writer whose
    /// participant has left are gone from the reader).
    pub fn take(&mut self) {
        while let Ok(Some((c, _))) = self.valve.take() {
            self.valve_seen.push(Command {
                stamp: c.header.stamp,
                value: c.u_v,
                frame_id: c.header.frame_id,
            });
        }
        while let Ok(Some((c, _))) = self.torque.take() {
            self.torque_seen.push(Command {
                stamp: c.header.stamp,
                value: c.torque_nm,
                frame_id: c.header.frame_id,
            });
        }
    }

    /// Waits up to `timeout` for a command marked as a controlled stop on `valve_command`
    /// (`valve: true`) or `torque_reference`; returns it and every command of that topic after it.
    pub fn wait_for_stop(&mut self, valve: bool, timeout: Duration) -> Option<(Command, usize)> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            self.take();
            let seen = if valve {
                &self.valve_seen
            } else {
                &self.torque_seen
            };
            if let Some(i) = seen
                .iter()
                .rposition(|c| c.frame_id == limbact_node::topics::CONTROLLED_STOP_FRAME_ID)
            {
                return Some((seen[i].clone(), seen.len() - 1 - i));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        None
    }
}
