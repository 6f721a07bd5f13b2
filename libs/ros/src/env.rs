//! The standard ROS 2 environment variables that choose the DDS domain and discovery range.
//!
//! * `ROS_DOMAIN_ID` (0–232, default 0).
//! * `ROS_AUTOMATIC_DISCOVERY_RANGE` = `SUBNET` (default) | `LOCALHOST` | `OFF` | `SYSTEM_DEFAULT`
//!   (Jazzy and later), and the older `ROS_LOCALHOST_ONLY=1` when the range is not set.
//!
//! `LOCALHOST` (and `OFF`, which this glue cannot implement more strictly) restricts the rustdds
//! participant to 127.0.0.1 with `with_only_networks`: nothing is sent to other interfaces.

use std::net::{IpAddr, Ipv4Addr};

/// A ROS environment variable with a value ROS 2 does not define, or a participant that cannot be
/// made; each names the variable (and its value) or the domain.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("ROS_DOMAIN_ID='{0}': must be an integer from 0 to 232")]
    DomainId(String),
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE='{0}': must be SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT"
    )]
    DiscoveryRange(String),
    #[error("ROS_LOCALHOST_ONLY='{0}': must be 0 or 1")]
    LocalhostOnly(String),
    #[error("cannot create DDS participant on domain {domain_id}: {source}")]
    Participant {
        domain_id: u16,
        #[source]
        source: rustdds::dds::CreateError,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscoveryRange {
    Subnet,
    Localhost,
    /// rcl: no discovery at all, even on this host. Treated as `Localhost` here (stricter is not
    /// possible with rustdds); a warning says so.
    Off,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DdsEnv {
    pub domain_id: u16,
    pub discovery_range: DiscoveryRange,
}

impl DdsEnv {
    /// Reads the process environment.
    pub fn from_env() -> Result<Self, EnvError> {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    /// Reads the variables through `get` (for tests and for other sources).
    pub fn from_lookup(get: impl Fn(&str) -> Option<String>) -> Result<Self, EnvError> {
        let domain_id = match get("ROS_DOMAIN_ID").map(|s| s.trim().to_string()) {
            None => 0,
            Some(s) if s.is_empty() => 0,
            Some(s) => match s.parse::<u16>() {
                Ok(d) if d <= 232 => d,
                _ => return Err(EnvError::DomainId(s)),
            },
        };
        let range = get("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .map(|s| s.trim().to_ascii_uppercase())
            .filter(|s| !s.is_empty());
        let discovery_range = match range.as_deref() {
            Some("LOCALHOST") => DiscoveryRange::Localhost,
            Some("OFF") => DiscoveryRange::Off,
            Some("SUBNET") | Some("SYSTEM_DEFAULT") => DiscoveryRange::Subnet,
            Some(other) => return Err(EnvError::DiscoveryRange(other.to_string())),
            None => match get("ROS_LOCALHOST_ONLY")
                .map(|s| s.trim().to_string())
                .as_deref()
            {
                Some("1") => DiscoveryRange::Localhost,
                None | Some("") | Some("0") => DiscoveryRange::Subnet,
                Some(other) => return Err(EnvError::LocalhostOnly(other.to_string())),
            },
        };
        Ok(Self {
            domain_id,
            discovery_range,
        })
    }

    /// True when the participant must use loopback only.
    pub fn localhost_only(&self) -> bool {
        self.discovery_range != DiscoveryRange::Subnet
    }

    /// Builds the DDS participant these variables ask for.
    pub fn build_participant(&self) -> Result<rustdds::DomainParticipant, EnvError> {
        self.build_participant_secured(&crate::security::Security::Off)
    }

    /// Builds the participant with DDS Security when `security` is [`Security::Secured`]
    /// (the built-in plugins with the enclave's files).
    ///
    /// [`Security::Secured`]: crate::security::Security::Secured
    pub fn build_participant_secured(
        &self,
        security: &crate::security::Security,
    ) -> Result<rustdds::DomainParticipant, EnvError> {
        let mut b = rustdds::DomainParticipantBuilder::new(self.domain_id);
        if let Some(files) = security.config_files() {
            b = b.builtin_security(files);
        }
        if self.localhost_only() {
            if self.discovery_range == DiscoveryRange::Off {
                log::warn!("ROS_AUTOMATIC_DISCOVERY_RANGE=OFF is treated as LOCALHOST: discovery stays on 127.0.0.1");
            }
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        b.build().map_err(|source| EnvError::Participant {
            domain_id: self.domain_id,
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &[(&str, &str)]) -> Result<DdsEnv, EnvError> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        DdsEnv::from_lookup(|k| vars.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone()))
    }

    #[test]
    fn domain_and_range() {
        assert_eq!(
            env(&[]).unwrap(),
            DdsEnv {
                domain_id: 0,
                discovery_range: DiscoveryRange::Subnet
            }
        );
        assert_eq!(env(&[("ROS_DOMAIN_ID", "42")]).unwrap().domain_id, 42);
        assert!(env(&[("ROS_DOMAIN_ID", "300")])
            .unwrap_err()
            .to_string()
            .contains("0 to 232"));
        assert!(env(&[("ROS_DOMAIN_ID", "x")]).is_err());
        assert!(env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")])
            .unwrap()
            .localhost_only());
        assert!(env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "localhost")])
            .unwrap()
            .localhost_only());
        assert!(env(&[("ROS_LOCALHOST_ONLY", "1")])
            .unwrap()
            .localhost_only());
        // the newer variable wins over the older one
        assert!(!env(&[
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
            ("ROS_LOCALHOST_ONLY", "1")
        ])
        .unwrap()
        .localhost_only());
        assert!(env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")])
            .unwrap()
            .localhost_only());
        assert!(env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LAN")])
            .unwrap_err()
            .to_string()
            .contains("SUBNET, LOCALHOST"));
        assert!(env(&[("ROS_LOCALHOST_ONLY", "yes")]).is_err());
    }
}
