//! Every `/diagnostics` status a run published, by status name, in arrival order: for tests and
//! the soak that judge the whole run (holds, faults, lifecycle state at the end).

use limbact_msgs::diagnostic_msgs::DiagnosticArray;
use limbact_ros::args::RosArgs;
use limbact_ros::env::{DdsEnv, DiscoveryRange};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::ParamSpecSet;
use limbact_ros::RosNode;
use ros2_client::Subscription;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Every `/diagnostics` status of the run, by name, in arrival order.
pub struct DiagnosticsLog {
    _node: RosNode,
    sub: Subscription<DiagnosticArray>,
    pub statuses: BTreeMap<String, Vec<BTreeMap<String, String>>>,
}

impl Default for DiagnosticsLog {
    fn default() -> Self {
        Self::new()
    }
}

impl DiagnosticsLog {
    pub fn new() -> Self {
        Self::with_range(DiscoveryRange::Localhost)
    }

    /// A log with another discovery range (only inside the test's own network namespaces).
    pub fn with_range(discovery_range: DiscoveryRange) -> Self {
        let (args, _) = RosArgs::parse(["--ros-args"]).expect("args");
        let env = DdsEnv {
            domain_id: 0,
            discovery_range,
        };
        let mut node =
            RosNode::new("diagnostics_log", "/", ParamSpecSet::new(), args, env).expect("node");
        let sub = node
            .subscription("/diagnostics", TopicQos::RecorderSubscription)
            .expect("diagnostics");
        Self {
            _node: node,
            sub,
            statuses: BTreeMap::new(),
        }
    }

    /// Takes what has arrived.
    pub fn take(&mut self) {
        while let Ok(Some((a, _))) = self.sub.take() {
            for s in a.status {
                let mut kv: BTreeMap<String, String> =
                    s.values.into_iter().map(|v| (v.key, v.value)).collect();
                kv.insert("_level".into(), s.level.to_string());
                kv.insert("_message".into(), s.message);
                self.statuses.entry(s.name).or_default().push(kv);
            }
        }
    }

    /// Waits (taking) until the newest status of `name` satisfies `accept`.
    pub fn wait_for(
        &mut self,
        name: &str,
        timeout: Duration,
        accept: impl Fn(&BTreeMap<String, String>) -> bool,
    ) -> BTreeMap<String, String> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            self.take();
            if let Some(kv) = self.statuses.get(name).and_then(|v| v.last()) {
                if accept(kv) {
                    return kv.clone();
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!(
            "'{name}' diagnostics not accepted within {timeout:?}; last: {:?}",
            self.statuses.get(name).and_then(|v| v.last())
        );
    }
}

/// The value of `key` in a status ("" when absent).
pub fn value<'a>(kv: &'a BTreeMap<String, String>, key: &str) -> &'a str {
    kv.get(key).map(String::as_str).unwrap_or("")
}
