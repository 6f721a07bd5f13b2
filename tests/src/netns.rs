//! Loopback-only network namespaces for DDS tests.
//!
//! A test calls [`isolate`] first. Outside such a namespace it creates one (lo up, multicast on,
//! 224.0.0.0/4 routed to lo), re-runs only itself inside it (`--exact NAME`), deletes the namespace
//! and asserts that the child passed; inside, it returns `true` and the test body runs. Every
//! participant is also restricted to loopback by `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`.

use std::process::Command;

const INSIDE: &str = "LIMBACT_IN_TEST_NETNS";

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip").args(args).output().map_err(|e| {
        format!(
            "cannot run 'ip {}': {e} (needs iproute2 and root)",
            args.join(" ")
        )
    })?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "'ip {}' failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// True when the only network interface is `lo`.
pub fn in_loopback_namespace() -> bool {
    std::fs::read_dir("/sys/class/net")
        .map(|d| d.filter_map(|e| e.ok()).all(|e| e.file_name() == "lo"))
        .unwrap_or(false)
}

/// Returns `true` inside a loopback-only namespace (run the test body), `false` after having run
/// the test in a fresh one.
pub fn isolate(test_name: &str) -> bool {
    if std::env::var_os(INSIDE).is_some() {
        assert!(
            in_loopback_namespace(),
            "{INSIDE} is set but this namespace has interfaces other than lo"
        );
        std::env::set_var("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
        return true;
    }
    let short: String = test_name
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(12)
        .collect();
    let ns = format!("ls-{}-{short}", std::process::id());
    let setup = || -> Result<(), String> {
        ip(&["netns", "add", &ns])?;
        ip(&["netns", "exec", &ns, "ip", "link", "set", "lo", "up"])?;
        ip(&[
            "netns",
            "exec",
            &ns,
            "ip",
            "link",
            "set",
            "lo",
            "multicast",
            "on",
        ])?;
        ip(&[
            "netns",
            "exec",
            &ns,
            "ip",
            "route",
            "add",
            "224.0.0.0/4",
            "dev",
            "lo",
        ])
    };
    let result = setup().and_then(|()| {
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        let status = Command::new("ip")
            .args(["netns", "exec", &ns])
            .arg(exe)
            .args(["--exact", test_name, "--nocapture", "--test-threads", "1"])
            .env(INSIDE, "1")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .status()
            .map_err(|e| e.to_string())?;
        if status.success() {
            Ok(())
        } else {
            Err(format!(
                "test {test_name} failed inside namespace {ns} ({status})"
            ))
        }
    });
    let _ = ip(&["netns", "del", &ns]);
    if let Err(e) = result {
        panic!("{e}");
    }
    false
}
