//! The standard ROS 2 environment variables that choose the DDS domain and discovery range.
//!
//! * `ROS_DOMAIN_ID` (0–232, default 0).
//! * `ROS_AUTOMATIC_DISCOVERY_RANGE` = `SUBNET` (default) | `LOCALHOST` | `OFF` | `SYSTEM_DEFAULT`
//!   (Jazzy and later), and the older `ROS_LOCALHOST_ONLY=1` when the range is not set.
//!
//! `LOCALHOST` (and `OFF`, which this glue cannot implement more strictly) restricts the rustdds
//! participant to 127.0.0.1 with `with_only_networks`: nothing is sent to other interfaces.
//!
//! Two more variables are read only to say what this build does with them ([`middleware_from_lookup`],
//! [`unhonoured_from_lookup`]; decision 0025): `RMW_IMPLEMENTATION=rmw_zenoh_cpp` is refused (no
//! Zenoh backend yet: a node that quietly ran DDS instead would simply never meet its Zenoh peers),
//! any other value (or none) is DDS; `ROS_STATIC_PEERS` is validated and reported as not honoured
//! (rustdds 0.15 has no way to add unicast discovery peers).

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
    #[error("RMW_IMPLEMENTATION='{0}': this build has only the DDS middleware (rmw_zenoh_cpp is not supported yet: docs/decisions/0025-across-machines.md); unset it or name a DDS rmw")]
    Zenoh(String),
    #[error("ROS_STATIC_PEERS='{value}': entry '{entry}' is not a host name or IP address")]
    StaticPeer { value: String, entry: String },
    #[error("cannot create DDS participant on domain {domain_id}: {source}")]
    Participant {
        domain_id: u16,
        #[source]
        source: rustdds::dds::CreateError,
    },
}

/// The middleware `RMW_IMPLEMENTATION` chooses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Middleware {
    /// Unset, empty or any DDS rmw (`rmw_fastrtps_cpp`, `rmw_cyclonedds_cpp`, `rmw_connextdds`, …):
    /// the wire is RTPS either way, and rustdds speaks it. The name is kept for messages.
    Dds { rmw: Option<String> },
}

/// `RMW_IMPLEMENTATION` through `get`: DDS, or [`EnvError::Zenoh`] for `rmw_zenoh_cpp` (this build
/// has no Zenoh backend; decision 0025).
pub fn middleware_from_lookup(
    get: impl Fn(&str) -> Option<String>,
) -> Result<Middleware, EnvError> {
    match get("RMW_IMPLEMENTATION").map(|s| s.trim().to_string()) {
        None => Ok(Middleware::Dds { rmw: None }),
        Some(s) if s.is_empty() => Ok(Middleware::Dds { rmw: None }),
        Some(s) if s.to_ascii_lowercase().contains("zenoh") => Err(EnvError::Zenoh(s)),
        Some(s) => Ok(Middleware::Dds { rmw: Some(s) }),
    }
}

/// `ROS_STATIC_PEERS` through `get`: the `;`-separated hosts (rmw's syntax; blanks ignored), each
/// an IP address or a host name, or [`EnvError::StaticPeer`] naming the entry that is neither.
pub fn static_peers_from_lookup(
    get: impl Fn(&str) -> Option<String>,
) -> Result<Vec<String>, EnvError> {
    let Some(value) = get("ROS_STATIC_PEERS") else {
        return Ok(Vec::new());
    };
    value
        .split(';')
        .map(str::trim)
        .filter(|e| !e.is_empty())
        .map(|entry| {
            let host_name = entry.len() <= 253
                && entry.split('.').all(|label| {
                    !label.is_empty()
                        && label.len() <= 63
                        && !label.starts_with('-')
                        && !label.ends_with('-')
                        && label.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
                });
            if entry.parse::<IpAddr>().is_ok() || host_name {
                Ok(entry.to_string())
            } else {
                Err(EnvError::StaticPeer {
                    value: value.clone(),
                    entry: entry.to_string(),
                })
            }
        })
        .collect()
}

/// The warnings a node logs at start for ROS variables it reads but cannot honour: today a
/// non-empty `ROS_STATIC_PEERS` (rustdds 0.15's participant builder has no unicast discovery
/// peers; discovery stays multicast on the range `ROS_AUTOMATIC_DISCOVERY_RANGE` gives).
pub fn unhonoured_from_lookup(
    get: impl Fn(&str) -> Option<String>,
) -> Result<Vec<String>, EnvError> {
    let peers = static_peers_from_lookup(get)?;
    Ok(if peers.is_empty() {
        Vec::new()
    } else {
        vec![format!(
            "ROS_STATIC_PEERS={} is not honoured: rustdds 0.15 cannot send discovery to unicast peers, so peers are found by multicast only (docs/decisions/0025-across-machines.md)",
            peers.join(";")
        )]
    })
}

/// [`middleware_from_lookup`] and [`unhonoured_from_lookup`] on the process environment.
pub fn check_process_env() -> Result<Vec<String>, EnvError> {
    let get = |k: &str| std::env::var(k).ok();
    middleware_from_lookup(get)?;
    unhonoured_from_lookup(get)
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

    fn lookup<'a>(
        vars: &'a [(&'static str, &'static str)],
    ) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn rmw_zenoh_is_refused_and_every_other_rmw_is_dds() {
        assert_eq!(
            middleware_from_lookup(lookup(&[])).unwrap(),
            Middleware::Dds { rmw: None }
        );
        assert_eq!(
            middleware_from_lookup(lookup(&[("RMW_IMPLEMENTATION", " ")])).unwrap(),
            Middleware::Dds { rmw: None }
        );
        for rmw in ["rmw_fastrtps_cpp", "rmw_cyclonedds_cpp", "rmw_connextdds"] {
            assert_eq!(
                middleware_from_lookup(lookup(&[("RMW_IMPLEMENTATION", rmw)])).unwrap(),
                Middleware::Dds {
                    rmw: Some(rmw.to_string())
                }
            );
        }
        let e = middleware_from_lookup(lookup(&[("RMW_IMPLEMENTATION", "rmw_zenoh_cpp")]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("'rmw_zenoh_cpp'") && e.contains("0025"), "{e}");
    }

    #[test]
    fn static_peers_are_validated_and_reported_as_not_honoured() {
        assert!(static_peers_from_lookup(lookup(&[])).unwrap().is_empty());
        assert!(
            unhonoured_from_lookup(lookup(&[("ROS_STATIC_PEERS", " ; ")]))
                .unwrap()
                .is_empty()
        );
        let get = lookup(&[("ROS_STATIC_PEERS", "10.231.0.1; robot-pc.lab ;fe80::1")]);
        assert_eq!(
            static_peers_from_lookup(&get).unwrap(),
            ["10.231.0.1", "robot-pc.lab", "fe80::1"]
        );
        let w = unhonoured_from_lookup(&get).unwrap();
        assert_eq!(w.len(), 1);
        assert!(
            w[0].contains("10.231.0.1;robot-pc.lab;fe80::1") && w[0].contains("not honoured"),
            "{}",
            w[0]
        );
        let e = static_peers_from_lookup(lookup(&[("ROS_STATIC_PEERS", "10.0.0.1;bad host")]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("'bad host'"), "{e}");
        assert!(static_peers_from_lookup(lookup(&[("ROS_STATIC_PEERS", "-x.lab")])).is_err());
    }
}
