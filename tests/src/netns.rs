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

/// Creates namespace `ns` with only loopback: lo up, multicast on, 224.0.0.0/4 routed to lo.
fn setup_namespace(ns: &str) -> Result<(), String> {
    ip(&["netns", "add", ns])?;
    ip(&["netns", "exec", ns, "ip", "link", "set", "lo", "up"])?;
    ip(&[
        "netns",
        "exec",
        ns,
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
        ns,
        "ip",
        "route",
        "add",
        "224.0.0.0/4",
        "dev",
        "lo",
    ])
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
    let result = setup_namespace(&ns).and_then(|()| {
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

/// Where [`isolate_process`] left the caller.
#[derive(Debug)]
pub enum Isolation {
    /// This process runs inside a loopback-only namespace: do the work here.
    Inside,
    /// The same program, with the same arguments, ran to completion in a fresh namespace (now
    /// deleted); this is its exit status.
    RanInChild(std::process::ExitStatus),
}

/// [`isolate`] for a whole program (a benchmark or tool binary): outside a loopback-only namespace
/// it creates one, re-runs the current executable with the same arguments inside it (with
/// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`), deletes the namespace and returns the child's exit
/// status; inside one (marked by the harness, or already loopback-only) it returns
/// [`Isolation::Inside`]. Child processes the program starts inherit the namespace.
pub fn isolate_process(label: &str) -> Result<Isolation, String> {
    if std::env::var_os(INSIDE).is_some() {
        if !in_loopback_namespace() {
            return Err(format!(
                "{INSIDE} is set but this namespace has interfaces other than lo"
            ));
        }
        std::env::set_var("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
        return Ok(Isolation::Inside);
    }
    let short: String = label
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(12)
        .collect();
    let ns = format!("lp-{}-{short}", std::process::id());
    let result = setup_namespace(&ns).and_then(|()| {
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        Command::new("ip")
            .args(["netns", "exec", &ns])
            .arg(exe)
            .args(std::env::args_os().skip(1))
            .env(INSIDE, "1")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .status()
            .map_err(|e| e.to_string())
    });
    let _ = ip(&["netns", "del", &ns]);
    result.map(Isolation::RanInChild)
}
