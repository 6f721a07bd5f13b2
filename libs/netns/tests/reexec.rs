//! The re-run in a namespace end to end (needs root and iproute2, like every DDS test): a test
//! that runs its body inside, and a typo'd name, which used to pass because it ran 0 tests.

use limbact_netns::{in_loopback_namespace, isolate, isolate_with};

#[test]
fn the_body_runs_inside_a_loopback_only_namespace() {
    if !isolate("the_body_runs_inside_a_loopback_only_namespace") {
        return;
    }
    assert!(in_loopback_namespace());
    assert_eq!(
        std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref(),
        Ok("LOCALHOST")
    );
    println!("inside a loopback-only namespace");
}

#[test]
fn a_typo_in_the_test_name_fails_the_parent() {
    // an extra setup command makes it re-run in a fresh namespace even where this process already
    // is in a loopback-only one
    let outcome = std::panic::catch_unwind(|| {
        isolate_with(
            "the_body_runs_inside_a_loopback_only_namespac",
            &[&["ip", "link", "set", "lo", "up"]],
        )
    });
    let message = match outcome {
        Ok(ran) => panic!("a name that matches no test was accepted (isolate returned {ran})"),
        Err(e) => e
            .downcast_ref::<String>()
            .cloned()
            .unwrap_or_else(|| "?".into()),
    };
    println!("refused as it should be: {message}");
    assert!(message.contains("exactly 1 test"), "{message}");
}
