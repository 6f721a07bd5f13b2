//! Loopback-only network namespaces for DDS tests: [`limbact_netns`], shared with the DDS tests of
//! `limbact_ros`. A test calls [`isolate`] first; the parent requires that exactly that one test
//! ran inside the namespace and passed.

pub use limbact_netns::{
    check_single_test_passed, in_loopback_namespace, isolate, isolate_process, isolate_with,
    Isolation,
};
