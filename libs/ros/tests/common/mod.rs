//! Keeps DDS tests on loopback: a test that starts DDS calls [`isolate`] first. Outside a
//! loopback-only network namespace, `isolate` creates one, re-runs just that test inside it
//! (this test binary, `--exact NAME`), deletes the namespace and reports the child's result.
#![allow(dead_code)]

use std::process::Command;

/// True when the only network interface is `lo`.
pub fn in_loopback_namespace() -> bool {
    match std::fs::read_dir("/sys/class/net") {
        Ok(dir) => dir.filter_map(|e| e.ok()).all(|e| e.file_name() == "lo"),
        Err(_) => false,
    }
}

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

/// Returns `true` when the caller is inside a loopback-only namespace and should run its body;
/// `false` after it has run the test in a fresh namespace (and asserted that it passed).
/// `extra_setup`: commands (full argv) run inside the namespace before the test, e.g. to add a
/// veth pair whose traffic the test counts.
pub fn isolate_with(test_name: &str, extra_setup: &[&[&str]]) -> bool {
    if std::env::var_os("LIMBACT_IN_TEST_NETNS").is_some() {
        return true;
    }
    if extra_setup.is_empty() && in_loopback_namespace() {
        return true;
    }
    let ns = format!(
        "lt-{}-{}",
        std::process::id(),
        &test_name[..test_name.len().min(20)]
    );
    let exe = std::env::current_exe().expect("test binary path");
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
        ])?;
        for cmd in extra_setup {
            let mut full = vec!["netns", "exec", ns.as_str()];
            full.extend_from_slice(cmd);
            ip(&full)?;
        }
        Ok(())
    };
    let result = setup().and_then(|()| {
        Command::new("ip")
            .args(["netns", "exec", &ns])
            .arg(&exe)
            .args(["--exact", test_name, "--nocapture", "--test-threads=1"])
            .env("LIMBACT_IN_TEST_NETNS", &ns)
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .output()
            .map_err(|e| format!("cannot run the test in namespace {ns}: {e}"))
    });
    let _ = ip(&["netns", "del", &ns]);
    let out = result.unwrap_or_else(|e| panic!("{e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    print!("{stdout}");
    eprint!("{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "test {test_name} failed inside namespace {ns}"
    );
    false
}

pub fn isolate(test_name: &str) -> bool {
    isolate_with(test_name, &[])
}

/// A loopback-only DDS environment on the given domain.
pub fn loopback_env(domain_id: u16) -> limbact_ros::env::DdsEnv {
    limbact_ros::env::DdsEnv {
        domain_id,
        discovery_range: limbact_ros::env::DiscoveryRange::Localhost,
    }
}
