//! Two hosts for one test, as a lab has them: the robot PC (plant or driver and the controllers)
//! and the lab PC (the scenario, recorders and observers: here the test's probe). Each is a network
//! namespace the test makes, with nothing in it but `lo` and one end of a veth pair
//! ([`ROBOT_ADDR`] ↔ [`LAB_ADDR`], a /30 of its own); both are deleted after the test. DDS runs
//! with `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`, so it can reach the other namespace and nothing
//! else. (Discovery is multicast on the veth link: rustdds 0.15 cannot do unicast static peers,
//! decision 0025.)

use crate::link::ip as ip_in;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// Set in the child that runs the test body on the lab host.
const INSIDE: &str = "LIMBACT_ON_LAB_HOST";
/// The robot PC's end of the cable and its address.
pub const ROBOT_IF: &str = "vrobot";
pub const ROBOT_ADDR: &str = "10.232.0.1";
/// The lab PC's end of the cable (inside the lab namespace) and its address.
pub const LAB_IF: &str = "vlab";
pub const LAB_ADDR: &str = "10.232.0.2";

/// On the lab host: takes the cable down or up (up restores the multicast route DDS discovery
/// needs on it).
pub fn set_lab_link(up: bool) -> Result<(), String> {
    let run = |args: &[&str]| -> Result<(), String> {
        let out = Command::new("ip")
            .args(args)
            .output()
            .map_err(|e| format!("cannot run ip: {e}"))?;
        if out.status.success() {
            Ok(())
        } else {
            Err(format!(
                "'ip {}' failed: {}",
                args.join(" "),
                String::from_utf8_lossy(&out.stderr).trim()
            ))
        }
    };
    run(&["link", "set", LAB_IF, if up { "up" } else { "down" }])?;
    if up {
        run(&["route", "replace", "224.0.0.0/4", "dev", LAB_IF])?;
    }
    Ok(())
}

/// One process of the robot PC: an executable of the build, its `--ros-args` and environment
/// variables set on top of `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`.
pub struct RobotProcess {
    pub exe: String,
    pub ros_args: Vec<String>,
    pub env: Vec<(String, String)>,
}

impl RobotProcess {
    /// A node with its parameter file, namespace and overrides ([`crate::graph::node_ros_args`]).
    pub fn node(exe: &str, ns: &str, overrides: &[(&str, &str)]) -> Self {
        Self {
            exe: exe.to_string(),
            ros_args: crate::graph::node_ros_args(exe, ns, overrides),
            env: Vec::new(),
        }
    }

    /// The same with an environment variable set (e.g. another discovery range).
    pub fn with_env(mut self, key: &str, value: &str) -> Self {
        self.env.push((key.to_string(), value.to_string()));
        self
    }
}

/// The nftables table a lossy link adds to each namespace: every packet that arrives on the veth
/// is dropped with probability `percent`/100 (each direction: the kernel here has no `netem`,
/// decision 0025), counted.
fn loss_rules(dev: &str, percent: u32) -> String {
    format!(
        "table inet limbact_loss {{\n  chain input {{\n    type filter hook input priority 0; policy accept;\n    iifname \"{dev}\" numgen random mod 100 < {percent} counter drop\n  }}\n}}\n"
    )
}

/// Packets the lossy link dropped in namespace `ns` so far (the rule's counter).
fn dropped_packets(ns: &str) -> Result<u64, String> {
    let out = Command::new("ip")
        .args([
            "netns",
            "exec",
            ns,
            "nft",
            "list",
            "chain",
            "inet",
            "limbact_loss",
            "input",
        ])
        .output()
        .map_err(|e| format!("cannot run nft: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    text.split_whitespace()
        .skip_while(|w| *w != "packets")
        .nth(1)
        .and_then(|n| n.parse().ok())
        .ok_or_else(|| format!("no packet counter in namespace {ns}: {text}"))
}

/// Returns `true` on the lab host (run the test body there); `false` in the parent, after the
/// body ran on the lab host while `robot` ran on the robot host (panics if the body failed, with
/// the robot processes' logs, or if a robot process exited before the body ended).
pub fn with_robot_host(test_name: &str, robot: &[RobotProcess]) -> bool {
    with_robot_host_over(test_name, robot, 0).is_none()
}

/// Whether this process is the lab host's part of a two-host run (the parent set the mark).
pub fn on_lab_host() -> bool {
    std::env::var_os(INSIDE).is_some()
}

/// [`with_robot_host`] over a link that loses `loss_percent` % of the packets in each direction
/// (nftables in both namespaces; needs `nft`). `None` on the lab host (run the body);
/// `Some((dropped towards the robot, dropped towards the lab))` in the parent after the body passed.
pub fn with_robot_host_over(
    test_name: &str,
    robot: &[RobotProcess],
    loss_percent: u32,
) -> Option<(u64, u64)> {
    if on_lab_host() {
        return None;
    }
    let args: Vec<String> = ["--exact", test_name, "--nocapture", "--test-threads", "1"]
        .map(String::from)
        .to_vec();
    match run_on_two_hosts(&args, robot, loss_percent).and_then(|run| {
        limbact_netns::check_single_test_passed(&run.lab_stdout, test_name)
            .map_err(|e| e.to_string())?;
        Ok(run.dropped)
    }) {
        Ok(dropped) => Some(dropped),
        Err(e) => panic!("{e}"),
    }
}

/// What [`run_on_two_hosts`] brings back.
#[derive(Debug)]
pub struct TwoHostRun {
    /// the lab side's standard output (also echoed)
    pub lab_stdout: String,
    /// packets the lossy link dropped (towards the robot host, towards the lab host)
    pub dropped: (u64, u64),
    /// when the robot processes were started, ns since the Unix epoch (wall clock)
    pub robot_started_ns: u64,
}

/// Makes the two hosts, starts `robot` on the robot host, runs this program again with
/// `lab_args` on the lab host (marked, so that [`on_lab_host`] is true there; the environment
/// variable `LIMBACT_ROBOT_STARTED_NS` says when the robot processes were started), and tears
/// everything down. Fails when the lab side fails or a robot process exited before it ended.
pub fn run_on_two_hosts(
    lab_args: &[String],
    robot: &[RobotProcess],
    loss_percent: u32,
) -> Result<TwoHostRun, String> {
    let mut dropped = (0, 0);
    let mut robot_started_ns = 0;
    let mut lab_stdout = String::new();
    // resolved before any namespace exists: a missing executable panics with nothing to clean up
    let exes: Vec<PathBuf> = robot
        .iter()
        .map(|p| crate::graph::node_exe(&p.exe))
        .collect();
    let id = std::process::id();
    let (ns_r, ns_l) = (format!("robot-{id}"), format!("lab-{id}"));
    let log_dir = std::env::temp_dir().join(format!("limbact-hosts-{id}"));
    let mut children: Vec<(String, Child, PathBuf)> = Vec::new();
    let mut run = || -> Result<(), String> {
        std::fs::create_dir_all(&log_dir).map_err(|e| e.to_string())?;
        for ns in [&ns_r, &ns_l] {
            let st = Command::new("ip")
                .args(["netns", "add", ns])
                .status()
                .map_err(|e| format!("cannot run ip: {e}"))?;
            if !st.success() {
                return Err(format!("'ip netns add {ns}' failed ({st})"));
            }
        }
        ip_in(
            &ns_r,
            &[
                "link", "add", ROBOT_IF, "type", "veth", "peer", "name", LAB_IF, "netns", &ns_l,
            ],
        )?;
        for (ns, dev, addr) in [(&ns_r, ROBOT_IF, ROBOT_ADDR), (&ns_l, LAB_IF, LAB_ADDR)] {
            ip_in(ns, &["link", "set", "lo", "up"])?;
            ip_in(ns, &["addr", "add", &format!("{addr}/30"), "dev", dev])?;
            ip_in(ns, &["link", "set", dev, "multicast", "on"])?;
            ip_in(ns, &["link", "set", dev, "up"])?;
            ip_in(ns, &["route", "add", "224.0.0.0/4", "dev", dev])?;
            if loss_percent > 0 {
                use std::io::Write;
                let mut nft = Command::new("ip")
                    .args(["netns", "exec", ns, "nft", "-f", "-"])
                    .stdin(Stdio::piped())
                    .spawn()
                    .map_err(|e| format!("cannot run nft: {e} (apt package nftables)"))?;
                nft.stdin
                    .take()
                    .ok_or("nft stdin")?
                    .write_all(loss_rules(dev, loss_percent).as_bytes())
                    .map_err(|e| e.to_string())?;
                let st = nft.wait().map_err(|e| e.to_string())?;
                if !st.success() {
                    return Err(format!("nft refused the loss rules in {ns} ({st})"));
                }
            }
        }
        robot_started_ns = wall_ns();
        for (i, (p, exe)) in robot.iter().zip(&exes).enumerate() {
            let tag = format!("{i}-{}", p.exe);
            let log = log_dir.join(format!("{tag}.log"));
            let file = std::fs::File::create(&log).map_err(|e| e.to_string())?;
            let child = Command::new("ip")
                .args(["netns", "exec", &ns_r])
                .arg(exe)
                .arg("--ros-args")
                .args(&p.ros_args)
                .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
                .envs(p.env.iter().map(|(k, v)| (k, v)))
                .stdout(Stdio::null())
                .stderr(Stdio::from(file))
                .spawn()
                .map_err(|e| format!("cannot start {} on the robot host: {e}", p.exe))?;
            children.push((tag, child, log));
        }
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        let out = Command::new("ip")
            .args(["netns", "exec", &ns_l])
            .arg(exe)
            .args(lab_args)
            .env(INSIDE, "1")
            .env("LIMBACT_ROBOT_STARTED_NS", robot_started_ns.to_string())
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
            .stderr(Stdio::inherit())
            .output()
            .map_err(|e| e.to_string())?;
        let stdout = String::from_utf8_lossy(&out.stdout);
        print!("{stdout}");
        let robot_logs = || -> String {
            children
                .iter()
                .map(|(tag, _, log)| {
                    format!(
                        "--- robot host: {tag}\n{}",
                        std::fs::read_to_string(log).unwrap_or_default()
                    )
                })
                .collect()
        };
        if !out.status.success() {
            return Err(format!(
                "{lab_args:?} failed on the lab host {ns_l} ({}); robot host logs:\n{}",
                out.status,
                robot_logs()
            ));
        }
        lab_stdout = stdout.to_string();
        // a robot process that died would make "not seen on the lab host" pass for nothing
        for (tag, child, log) in &mut children {
            if let Ok(Some(status)) = child.try_wait() {
                return Err(format!(
                    "{tag} on the robot host exited during the test ({status}):\n{}",
                    std::fs::read_to_string(log).unwrap_or_default()
                ));
            }
        }
        if loss_percent > 0 {
            dropped = (dropped_packets(&ns_r)?, dropped_packets(&ns_l)?);
        }
        Ok(())
    };
    let result = run();
    for (_, child, _) in &mut children {
        let _ = child.kill();
        let _ = child.wait();
    }
    for ns in [&ns_r, &ns_l] {
        let _ = Command::new("ip").args(["netns", "del", ns]).status();
    }
    let _ = std::fs::remove_dir_all(&log_dir);
    result.map(|()| TwoHostRun {
        lab_stdout,
        dropped,
        robot_started_ns,
    })
}

/// Wall-clock time, ns since the Unix epoch.
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}
