//! Extra subscribers in a process of their own: the node-graph benchmark re-executed with
//! `LIMBACT_BENCH_ROLE=observers` (`benches/graph.rs`, `observers_main`). Used by benchmark part 5
//! and by the safety test that suspends observers. The process inherits this process's network
//! namespace and environment (loopback only, `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`).
//!
//! Protocol on its stdout: `ready` once every subscription exists, then every second `taken` and
//! `topic=count` per observed topic, the samples taken so far summed over the observers.

use std::io::BufRead;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

/// How the observers behave.
#[derive(Debug, Clone, Copy)]
pub struct ObserverSpec {
    /// participants (one thread and one DDS participant each, like separate `ros2 topic echo`s)
    pub participants: usize,
    /// subscriptions per topic in each participant
    pub readers: usize,
    /// ask for reliable on the realtime streams too, instead of adapting as `ros2 topic echo`
    pub insist_reliable: bool,
}

/// A running observers' process; killed when dropped.
pub struct Observers {
    child: Child,
    reports: Receiver<String>,
    last: String,
    started: Instant,
}

impl Observers {
    /// Starts `exe` as the observers of namespace `ns` and waits (up to 60 s) until every
    /// subscription exists.
    pub fn start(exe: &Path, ns: &str, spec: ObserverSpec) -> Result<Self, String> {
        let mut child = Command::new(exe)
            .env("LIMBACT_BENCH_ROLE", "observers")
            .env("LIMBACT_BENCH_OBSERVERS", spec.participants.to_string())
            .env("LIMBACT_BENCH_READERS", spec.readers.to_string())
            .env(
                "LIMBACT_BENCH_OBSERVER_QOS",
                if spec.insist_reliable {
                    "reliable"
                } else {
                    "adapted"
                },
            )
            .env("LIMBACT_BENCH_NS", ns)
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start the observers ({}): {e}", exe.display()))?;
        let stdout = child.stdout.take().ok_or("observers: no stdout")?;
        let (tx, reports) = channel();
        // read on, so that the observers never block on a full pipe
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                if tx.send(line).is_err() {
                    return;
                }
            }
        });
        let mut me = Self {
            child,
            reports,
            last: String::new(),
            started: Instant::now(),
        };
        match me.reports.recv_timeout(Duration::from_secs(60)) {
            Ok(line) if line == "ready" => {
                me.started = Instant::now();
                Ok(me)
            }
            Ok(other) => Err(format!("observers: '{other}' instead of 'ready'")),
            Err(_) => Err(format!(
                "{} observers: not ready within 60 s",
                spec.participants
            )),
        }
    }

    /// Takes the reports that arrived; keeps the newest.
    fn refresh(&mut self) {
        while let Ok(line) = self.reports.try_recv() {
            if let Some(rest) = line.strip_prefix("taken ") {
                self.last = rest.to_string();
            }
        }
    }

    /// Samples taken so far of each topic (summed over the observers), from the newest report.
    pub fn taken(&mut self) -> Vec<(String, u64)> {
        self.refresh();
        self.last
            .split_whitespace()
            .filter_map(|kv| kv.split_once('='))
            .filter_map(|(k, v)| v.parse().ok().map(|v| (k.to_string(), v)))
            .collect()
    }

    /// Samples taken so far of `topic`.
    pub fn taken_of(&mut self, topic: &str) -> u64 {
        self.taken()
            .into_iter()
            .find(|(t, _)| t == topic)
            .map_or(0, |(_, n)| n)
    }

    /// Waits up to `timeout` until `ok` holds for the reports.
    pub fn wait_until(
        &mut self,
        timeout: Duration,
        mut ok: impl FnMut(&mut Self) -> bool,
    ) -> Result<(), String> {
        let start = Instant::now();
        while !ok(self) {
            if start.elapsed() > timeout {
                return Err(format!(
                    "observers: condition not met within {timeout:?}; last report: {}",
                    self.last
                ));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        Ok(())
    }

    /// Seconds since every subscription existed.
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Sends a signal (`-STOP`, `-CONT`) to the observers' process.
    pub fn signal(&self, sig: &str) -> Result<(), String> {
        let status = Command::new("kill")
            .args([sig, &self.child.id().to_string()])
            .status()
            .map_err(|e| format!("kill {sig}: {e}"))?;
        if status.success() {
            Ok(())
        } else {
            Err(format!("kill {sig} {} failed ({status})", self.child.id()))
        }
    }
}

impl Drop for Observers {
    fn drop(&mut self) {
        // a suspended process dies on SIGKILL as well
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
