//! A small helper for `/diagnostics` (`diagnostic_msgs/msg/DiagnosticArray`): statuses are named
//! `<node>: <what>` (the diagnostic_updater convention) and stamped with the node's clock.

use crate::clock::NodeClock;
use crate::security::{Security, SecurityEvents};
use limbact_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use limbact_msgs::std_msgs::Header;
use ros2_client::Publisher;

/// Severity of a status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Ok,
    Warn,
    Error,
    Stale,
}

impl Level {
    pub fn code(self) -> u8 {
        match self {
            Level::Ok => DiagnosticStatus::LEVEL_OK,
            Level::Warn => DiagnosticStatus::LEVEL_WARN,
            Level::Error => DiagnosticStatus::LEVEL_ERROR,
            Level::Stale => DiagnosticStatus::LEVEL_STALE,
        }
    }
}

/// Builds one `DiagnosticStatus`.
#[derive(Debug, Clone)]
pub struct Status(DiagnosticStatus);

impl Status {
    pub fn new(level: Level, what: &str, message: impl Into<String>) -> Self {
        Status(DiagnosticStatus {
            level: level.code(),
            name: what.to_string(),
            message: message.into(),
            ..Default::default()
        })
    }
    pub fn hardware_id(mut self, id: impl Into<String>) -> Self {
        self.0.hardware_id = id.into();
        self
    }
    pub fn value(mut self, key: impl Into<String>, value: impl ToString) -> Self {
        self.0.values.push(KeyValue {
            key: key.into(),
            value: value.to_string(),
        });
        self
    }
    pub fn into_msg(self) -> DiagnosticStatus {
        self.0
    }
}

/// A `/diagnostics` sample that DDS did not take (the DDS library's reason).
#[derive(Debug, thiserror::Error)]
#[error("/diagnostics: {0}")]
pub struct PublishError(String);

pub struct Diagnostics {
    publisher: Publisher<DiagnosticArray>,
    node_name: String,
    clock: NodeClock,
    security: Security,
}

impl Diagnostics {
    pub(crate) fn new(
        publisher: Publisher<DiagnosticArray>,
        node_name: &str,
        clock: NodeClock,
        security: Security,
    ) -> Self {
        Self {
            publisher,
            node_name: node_name.to_string(),
            clock,
            security,
        }
    }

    /// The message that [`Self::publish`] sends (names prefixed with the node name); the last
    /// status is always the node's DDS security (secured or not, the enclave, refused endpoints).
    pub fn message(&self, statuses: impl IntoIterator<Item = Status>) -> DiagnosticArray {
        DiagnosticArray {
            header: Header {
                stamp: self.clock.now(),
                frame_id: String::new(),
            },
            status: statuses
                .into_iter()
                .chain(std::iter::once(security_status(&self.security)))
                .map(|s| {
                    let mut m = s.into_msg();
                    m.name = format!("{}: {}", self.node_name, m.name);
                    m
                })
                .collect(),
        }
    }

    pub fn publish(&self, statuses: impl IntoIterator<Item = Status>) -> Result<(), PublishError> {
        self.publisher
            .publish(self.message(statuses))
            .map_err(|e| PublishError(format!("{e:?}")))
    }
}

/// The node's DDS security as a status: secured or not, with which enclave, and what the DDS
/// plugins refused.
pub fn security_status(security: &Security) -> Status {
    let events = SecurityEvents::global();
    let s = match security {
        Security::Off => Status::new(
            Level::Ok,
            "dds security",
            "not secured (ROS_SECURITY_ENABLE is not true)",
        )
        .value("secured", false),
        Security::Unsecured { enclave, warning } => {
            Status::new(Level::Warn, "dds security", warning.clone())
                .value("secured", false)
                .value("enclave", enclave)
        }
        Security::Secured { enclave, dir } => Status::new(
            Level::Ok,
            "dds security",
            format!("secured, enclave {enclave}"),
        )
        .value("secured", true)
        .value("enclave", enclave)
        .value("enclave_dir", dir.display()),
    };
    s.value("refused_remote_writers", events.refused_writers())
        .value("refused_remote_readers", events.refused_readers())
        .value("last_refused_topic", events.last_refused_topic())
}
