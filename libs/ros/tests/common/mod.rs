//! Keeps DDS tests on loopback: a test that starts DDS calls [`isolate`] first
//! ([`limbact_netns::isolate`]: outside a loopback-only network namespace it re-runs just that test
//! in a fresh one and requires that exactly that test ran there and passed).
#![allow(dead_code)]

// each test file uses a part of these
#[allow(unused_imports)]
pub use limbact_netns::{in_loopback_namespace, isolate, isolate_with};

/// A loopback-only DDS environment on the given domain.
pub fn loopback_env(domain_id: u16) -> limbact_ros::env::DdsEnv {
    limbact_ros::env::DdsEnv {
        domain_id,
        discovery_range: limbact_ros::env::DiscoveryRange::Localhost,
    }
}
