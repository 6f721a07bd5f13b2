//! Two test hosts joined by a cable that a test can pull: the plant in one network namespace, the
//! controllers and the probe in another, connected by a veth pair (10.231.0.1/30 ↔ 10.231.0.2/30).
//! Both namespaces are made by the test and deleted after it; no other interface exists in them, so
//! DDS (with discovery on the subnet) can only reach the peer namespace.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

const INSIDE: &str = "LIMBACT_IN_LINK_TEST";
/// The controllers' end of the cable, inside their namespace.
pub const CONTROLLER_SIDE_IF: &str = "vlc";
const PLANT_SIDE_IF: &str = "vlp";

/// `ip netns exec NS ip ARGS…`, the failure with the command and ip's own message.
pub(crate) fn ip(ns: &str, args: &[&str]) -> Result<(), String> {
    let mut full = vec!["netns", "exec", ns, "ip"];
    full.extend_from_slice(args);
    let out = Command::new("ip")
        .args(&full)
        .output()
        .map_err(|e| format!("cannot run ip: {e} (needs iproute2 and root)"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "'ip {}' failed: {}",
            full.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Inside the controllers' namespace: takes the cable down or up (and restores the multicast route).
pub fn set_link(up: bool) {
    let out = Command::new("ip")
        .args([
            "link",
            "set",
            CONTROLLER_SIDE_IF,
            if up { "up" } else { "down" },
        ])
        .output()
        .expect("ip");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    if up {
        let _ = Command::new("ip")
            .args(["route", "replace", "224.0.0.0/4", "dev", CONTROLLER_SIDE_IF])
            .output();
    }
}

/// Returns `true` inside the controllers' namespace (run the body); `false` in the parent after the
/// body ran there with the plant running in the other namespace. `plant_args` are the plant's ROS
/// arguments.
pub fn with_plant_across_a_link(test_name: &str, plant_args: &[String]) -> bool {
    if std::env::var_os(INSIDE).is_some() {
        return true;
    }
    let id = std::process::id();
    let (ns_p, ns_c) = (format!("lkp-{id}"), format!("lkc-{id}"));
    let mut plant: Option<Child> = None;
    let log: PathBuf = std::env::temp_dir().join(format!("limbact-link-{id}-plant.log"));
    let mut run = || -> Result<(), String> {
        let status = |r: std::io::Result<std::process::ExitStatus>| r.map_err(|e| e.to_string());
        status(Command::new("ip").args(["netns", "add", &ns_p]).status())?;
        status(Command::new("ip").args(["netns", "add", &ns_c]).status())?;
        ip(
            &ns_p,
            &[
                "link",
                "add",
                PLANT_SIDE_IF,
                "type",
                "veth",
                "peer",
                "name",
                CONTROLLER_SIDE_IF,
                "netns",
                &ns_c,
            ],
        )?;
        for (ns, dev, addr) in [
            (&ns_p, PLANT_SIDE_IF, "10.231.0.1/30"),
            (&ns_c, CONTROLLER_SIDE_IF, "10.231.0.2/30"),
        ] {
            ip(ns, &["link", "set", "lo", "up"])?;
            ip(ns, &["addr", "add", addr, "dev", dev])?;
            ip(ns, &["link", "set", dev, "multicast", "on"])?;
            ip(ns, &["link", "set", dev, "up"])?;
            ip(ns, &["route", "add", "224.0.0.0/4", "dev", dev])?;
        }
        let file = std::fs::File::create(&log).map_err(|e| e.to_string())?;
        plant = Some(
            Command::new("ip")
                .args(["netns", "exec", &ns_p])
                .arg(crate::graph::node_exe("plant_sim"))
                .arg("--ros-args")
                .args(plant_args)
                .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
                .stdout(Stdio::null())
                .stderr(Stdio::from(file))
                .spawn()
                .map_err(|e| e.to_string())?,
        );
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        let st = Command::new("ip")
            .args(["netns", "exec", &ns_c])
            .arg(exe)
            .args(["--exact", test_name, "--nocapture", "--test-threads", "1"])
            .env(INSIDE, "1")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
            .status()
            .map_err(|e| e.to_string())?;
        if st.success() {
            Ok(())
        } else {
            Err(format!(
                "test {test_name} failed in namespace {ns_c} ({st}); plant log:\n{}",
                std::fs::read_to_string(&log).unwrap_or_default()
            ))
        }
    };
    let result = run();
    if let Some(mut p) = plant.take() {
        let _ = p.kill();
        let _ = p.wait();
    }
    for ns in [&ns_p, &ns_c] {
        let _ = Command::new("ip").args(["netns", "del", ns]).status();
    }
    if let Err(e) = result {
        panic!("{e}");
    }
    false
}
