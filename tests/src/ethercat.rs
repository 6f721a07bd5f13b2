//! The emulated EtherCAT segment for the driver tests: a veth pair inside the test's own
//! loopback-only namespace (`ecm` for the MainDevice, `ecs` for the emulator), and the emulator
//! process (`limbact-sim ethercat`) with its fault commands on stdin and its event log read line by
//! line as it comes.

use crate::graph::{node_exe, params_file};
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The MainDevice's end of the veth pair.
pub const DRIVER_IF: &str = "ecm";
/// The emulator's end.
pub const EMULATOR_IF: &str = "ecs";

/// `ip` commands (run inside the new namespace) that make the veth pair.
pub const VETH_SETUP: &[&[&str]] = &[
    &[
        "ip",
        "link",
        "add",
        DRIVER_IF,
        "type",
        "veth",
        "peer",
        "name",
        EMULATOR_IF,
    ],
    &["ip", "link", "set", DRIVER_IF, "up"],
    &["ip", "link", "set", EMULATOR_IF, "up"],
];

/// Real-time priority of the emulator (`chrt -f`): on this shared VM a normal-priority emulator
/// answers 1 % of frames more than 4 ms late; a real terminal answers in microseconds.
pub const EMULATOR_PRIORITY: &str = "40";

/// One line of the emulator's log: when it arrived here, and its own clock (`t=` seconds).
#[derive(Debug, Clone)]
pub struct LogLine {
    pub arrived: Instant,
    pub t_s: Option<f64>,
    pub text: String,
}

/// The emulator process, killed when dropped.
pub struct Emulator {
    child: Child,
    stdin: Option<ChildStdin>,
    log: Arc<Mutex<Vec<LogLine>>>,
}

impl Emulator {
    /// Starts `limbact-sim ethercat --interface ecs` with the reference rig's files and `extra`
    /// arguments (e.g. `--mechanics rigid --load blocked`), at real-time priority when allowed.
    pub fn start(extra: &[&str]) -> Self {
        let sim = node_exe("limbact-sim");
        let mut cmd = if chrt_works() {
            let mut c = Command::new("chrt");
            c.args(["-f", EMULATOR_PRIORITY]).arg(sim);
            c
        } else {
            Command::new(sim)
        };
        cmd.args(["ethercat", "--interface", EMULATOR_IF])
            .args(["--params", &params_file("joint_driver.yaml")])
            .args(["--params", &params_file("plant_sim.yaml")])
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        let mut child = cmd.spawn().expect("start the emulator");
        let stdin = child.stdin.take();
        let out = child.stdout.take().expect("emulator stdout");
        let log = Arc::new(Mutex::new(Vec::new()));
        let l = log.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(text) = line else { break };
                let t_s = text
                    .strip_prefix("t=")
                    .and_then(|r| r.split_whitespace().next())
                    .and_then(|v| v.parse().ok());
                if let Ok(mut v) = l.lock() {
                    v.push(LogLine {
                        arrived: Instant::now(),
                        t_s,
                        text,
                    });
                }
            }
        });
        let e = Self { child, stdin, log };
        e.wait_for("emulating", Duration::from_secs(10));
        e
    }

    /// Sends one fault command (`drop N`, `leave-op SLOT`, `corrupt-wkc N`, …).
    pub fn command(&mut self, line: &str) {
        let stdin = self.stdin.as_mut().expect("emulator stdin");
        writeln!(stdin, "{line}").expect("write to the emulator");
        stdin.flush().expect("flush");
    }

    pub fn lines(&self) -> Vec<LogLine> {
        self.log.lock().map(|v| v.clone()).unwrap_or_default()
    }

    /// The first line from index `from` on that contains `what`, waiting up to `timeout`.
    pub fn wait_for_from(&self, from: usize, what: &str, timeout: Duration) -> Option<LogLine> {
        let start = Instant::now();
        loop {
            if let Some(l) = self
                .lines()
                .into_iter()
                .skip(from)
                .find(|l| l.text.contains(what))
            {
                return Some(l);
            }
            if start.elapsed() > timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    pub fn wait_for(&self, what: &str, timeout: Duration) -> LogLine {
        self.wait_for_from(0, what, timeout).unwrap_or_else(|| {
            panic!(
                "the emulator did not log '{what}' within {timeout:?}:\n{}",
                self.text()
            )
        })
    }

    pub fn text(&self) -> String {
        self.lines()
            .iter()
            .map(|l| l.text.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Sends SIGKILL and returns at once (the process is reaped when dropped).
    pub fn signal_kill(&mut self) {
        let _ = self.child.kill();
    }

    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.kill();
    }
}

/// `chrt -f` can be used here (root, and the kernel allows SCHED_FIFO).
fn chrt_works() -> bool {
    Command::new("chrt")
        .args(["-f", EMULATOR_PRIORITY, "true"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// `ip ARGS…` in this process's namespace (the test's own).
pub fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("run ip");
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Wall-clock time in ns since the Unix epoch (the clock of the driver's stamps).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}
