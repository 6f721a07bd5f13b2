//! The project's QoS table: one deliberate choice per kind of topic.
//!
//! In simulation (lockstep) publishers of data are reliable and volatile: a default
//! `ros2 topic echo` (which asks for reliable only if every publisher offers it) and a sensor-data
//! (best-effort) subscriber both receive, and a recorder that falls behind slows the simulation
//! instead of losing samples. In realtime the state and command streams are best effort
//! ([`TopicQos::RealtimePublisher`], decision 0008): a reliable writer must wait for its slowest
//! reliable reader, so one stuck observer would stall the 1 kHz loop. Control loops subscribe
//! best-effort, keep-last 1: they want the newest sample, and a best-effort reader matches any
//! publisher. The rows are printed by [`markdown_table`].

use ros2_client::ros2::policy::{Durability, History, Reliability};
use ros2_client::ros2::QosPolicyBuilder;

pub use ros2_client::QosProfile;

/// The kinds of topics of the project, each with its QoS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopicQos {
    /// Publishing plant/controller state (`/joint_states`, `~/hydraulic_state`, pressures,
    /// controller state) in lockstep.
    StatePublisher,
    /// Publishing commands and references (`/valve_command`, `/torque_reference`, …) in lockstep.
    CommandPublisher,
    /// Publishing state, commands and references in realtime: best effort, so that no subscriber
    /// can make a write wait (decision 0008).
    RealtimePublisher,
    /// A control loop reading state or commands: newest sample only.
    ControlSubscription,
    /// A recorder that wants every sample (reliable, keep last 100): lockstep.
    RecorderSubscription,
    /// A recorder or monitor of a realtime graph: every sample that arrives, never a brake on the
    /// publisher (best effort, keep last 100).
    MonitorSubscription,
    /// `/clock` publisher and subscription (rclcpp's ClockQoS).
    Clock,
    /// `/diagnostics`.
    Diagnostics,
    /// `/rosout` (rcl's rosout QoS: transient local, so late joiners see recent lines).
    Rosout,
    /// `/parameter_events` (`rmw_qos_profile_parameter_events`).
    ParameterEvents,
    /// Latched safety inputs (`estop`), publisher and subscription: a late joiner gets the last value.
    Latched,
    /// Events that must not be lost (`~/transition_event`), in every time mode.
    Events,
}

impl TopicQos {
    pub const ALL: [TopicQos; 12] = [
        TopicQos::StatePublisher,
        TopicQos::CommandPublisher,
        TopicQos::RealtimePublisher,
        TopicQos::ControlSubscription,
        TopicQos::RecorderSubscription,
        TopicQos::MonitorSubscription,
        TopicQos::Clock,
        TopicQos::Diagnostics,
        TopicQos::Rosout,
        TopicQos::ParameterEvents,
        TopicQos::Latched,
        TopicQos::Events,
    ];

    /// (reliable, transient_local, depth, lifespan seconds)
    fn row(self) -> (bool, bool, i32, Option<f64>) {
        match self {
            TopicQos::StatePublisher => (true, false, 10, None),
            TopicQos::CommandPublisher => (true, false, 10, None),
            TopicQos::RealtimePublisher => (false, false, 10, None),
            TopicQos::ControlSubscription => (false, false, 1, None),
            TopicQos::RecorderSubscription => (true, false, 100, None),
            TopicQos::MonitorSubscription => (false, false, 100, None),
            TopicQos::Clock => (false, false, 1, None),
            TopicQos::Diagnostics => (true, false, 10, None),
            TopicQos::Rosout => (true, true, 1000, Some(10.0)),
            TopicQos::ParameterEvents => (true, false, 1000, None),
            TopicQos::Latched => (true, true, 1, None),
            TopicQos::Events => (true, false, 10, None),
        }
    }

    pub fn policies(self) -> rustdds::QosPolicies {
        let (reliable, transient, depth, lifespan) = self.row();
        let mut b = QosPolicyBuilder::new()
            .reliability(if reliable {
                Reliability::Reliable {
                    max_blocking_time: rustdds::Duration::from_millis(100),
                }
            } else {
                Reliability::BestEffort
            })
            .durability(if transient {
                Durability::TransientLocal
            } else {
                Durability::Volatile
            })
            .history(History::KeepLast { depth });
        if let Some(s) = lifespan {
            b = b.lifespan(rustdds::policy::Lifespan {
                duration: rustdds::Duration::from_frac_seconds(s),
            });
        }
        b.build()
    }

    /// The profile in ros2-client's terms.
    pub fn profile(self) -> QosProfile {
        QosProfile::from(&self.policies())
    }

    pub fn describe(self) -> &'static str {
        match self {
            TopicQos::StatePublisher => {
                "lockstep state publishers: /joint_states, hydraulic state, pressures, interaction torque, arm state, controller state"
            }
            TopicQos::CommandPublisher => "lockstep command and reference publishers",
            TopicQos::RealtimePublisher => "realtime state, command and reference publishers",
            TopicQos::ControlSubscription => "control-loop subscriptions (newest sample wins)",
            TopicQos::RecorderSubscription => "lockstep recorder subscriptions",
            TopicQos::MonitorSubscription => "realtime recorder / monitor subscriptions",
            TopicQos::Clock => "/clock (publisher and subscription)",
            TopicQos::Diagnostics => "/diagnostics",
            TopicQos::Rosout => "/rosout",
            TopicQos::ParameterEvents => "/parameter_events",
            TopicQos::Latched => "latched safety inputs: estop",
            TopicQos::Events => "lifecycle transition_event",
        }
    }
}

/// The QoS table as Markdown, for the README.
pub fn markdown_table() -> String {
    let mut t =
        limbact_table::Table::new(["topics", "reliability", "durability", "history", "lifespan"]);
    for q in TopicQos::ALL {
        let (reliable, transient, depth, lifespan) = q.row();
        t.row([
            q.describe().to_string(),
            if reliable { "reliable" } else { "best effort" }.to_string(),
            if transient {
                "transient local"
            } else {
                "volatile"
            }
            .to_string(),
            format!("keep last {depth}"),
            lifespan
                .map(|s| format!("{s} s"))
                .unwrap_or_else(|| "∞".into()),
        ]);
    }
    t.row([
        "services (parameters, triggers)",
        "reliable",
        "volatile",
        "keep last 10",
        "∞",
    ]);
    t.markdown()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn publishers_are_compatible_with_echo_and_sensor_data_subscribers() {
        let echo_default = QosPolicyBuilder::new()
            .reliability(Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(100),
            })
            .durability(Durability::Volatile)
            .build();
        let sensor_data = QosPolicyBuilder::new()
            .reliability(Reliability::BestEffort)
            .durability(Durability::Volatile)
            .build();
        for publisher in [
            TopicQos::Events,
            TopicQos::StatePublisher,
            TopicQos::CommandPublisher,
            TopicQos::Diagnostics,
            TopicQos::Rosout,
            TopicQos::ParameterEvents,
        ] {
            let offered = publisher.policies();
            assert_eq!(
                offered.compliance_failure_wrt(&echo_default),
                None,
                "{publisher:?} vs ros2 topic echo"
            );
            assert_eq!(
                offered.compliance_failure_wrt(&sensor_data),
                None,
                "{publisher:?} vs sensor-data reader"
            );
            assert_eq!(
                offered.compliance_failure_wrt(&TopicQos::ControlSubscription.policies()),
                None
            );
        }
        // realtime streams are best effort: every best-effort reader matches, a reliable one does
        // not (`ros2 topic echo` and rosbag2 adapt to the offered QoS, decision 0008)
        let realtime = TopicQos::RealtimePublisher.policies();
        for reader in [
            sensor_data.clone(),
            TopicQos::ControlSubscription.policies(),
            TopicQos::MonitorSubscription.policies(),
        ] {
            assert_eq!(realtime.compliance_failure_wrt(&reader), None);
        }
        assert!(realtime.compliance_failure_wrt(&echo_default).is_some());
        assert!(realtime
            .compliance_failure_wrt(&TopicQos::RecorderSubscription.policies())
            .is_some());
        // /clock is best effort, so a reliable reader would not match: echo adapts (best effort)
        assert_eq!(
            TopicQos::Clock
                .policies()
                .compliance_failure_wrt(&sensor_data),
            None
        );
        assert!(markdown_table()
            .contains("| /rosout | reliable | transient local | keep last 1000 | 10 s |"));
    }
}
