//! Starting and stopping the real node processes.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// The directory of the node executables: next to this test binary's `deps/` folder.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .expect("target/<profile>")
}

pub fn node_exe(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(
        p.exists(),
        "{} not built: run `cargo build --release --workspace` first (scripts/test.sh does)",
        p.display()
    );
    p
}

/// The repository's `params/` folder.
pub fn params_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../params")
}

pub fn params_file(name: &str) -> String {
    params_dir().join(name).display().to_string()
}

/// The `--ros-args` of a `limbact_container` hosting `nodes` (comma-separated) in namespace `ns`:
/// the namespace rule and the parameter file of every hosted node but the scenario (which has no
/// section of its own).
pub fn container_ros_args(nodes: &str, ns: &str) -> Vec<String> {
    let mut args = vec!["-r".to_string(), format!("__ns:={ns}")];
    for node in nodes.split(',').filter(|n| *n != "scenario") {
        args.push("--params-file".into());
        args.push(params_file(&format!("{node}.yaml")));
    }
    args
}

/// The `--ros-args` of [`Graph::start_node`]: the node's parameter file from `params/`
/// (`<exe>.yaml`), namespace `ns`, `-p name:=value` overrides.
pub fn node_ros_args(exe: &str, ns: &str, overrides: &[(&str, &str)]) -> Vec<String> {
    let mut args = vec![
        "--params-file".to_string(),
        params_file(&format!("{exe}.yaml")),
        "-r".into(),
        format!("__ns:={ns}"),
    ];
    for (k, v) in overrides {
        args.push("-p".into());
        args.push(format!("{k}:={v}"));
    }
    args
}

/// Node processes, killed when dropped; their stderr goes to log files for the failure message.
pub struct Graph {
    children: Vec<(String, Child, PathBuf)>,
    log_dir: PathBuf,
    /// CPU the processes started from now on are pinned to (all their threads)
    cpu: Option<usize>,
}

/// Pins the calling thread (and every thread it starts later; after fork, the child) to `cpu`.
pub(crate) fn pin_self_to(cpu: usize) -> std::io::Result<()> {
    // SAFETY: cpu_set_t is plain data; CPU_SET and sched_setaffinity only read/write it
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

impl Graph {
    pub fn new(label: &str) -> Self {
        let log_dir =
            std::env::temp_dir().join(format!("limbact-graph-{}-{label}", std::process::id()));
        let _ = std::fs::remove_dir_all(&log_dir);
        std::fs::create_dir_all(&log_dir).expect("log dir");
        Self {
            children: Vec::new(),
            log_dir,
            cpu: None,
        }
    }

    /// Pins the processes started from now on to one CPU (`None`: no pinning). A serial loop
    /// (plant → controller → plant) on one core is frozen as a whole when the VM stalls that core,
    /// which the plant excuses as its own stall; spread over cores, one frozen core looks like a
    /// dead controller to the others.
    pub fn pin_to_cpu(&mut self, cpu: Option<usize>) -> &mut Self {
        self.cpu = cpu;
        self
    }

    /// Starts `exe --ros-args ARGS…`.
    pub fn start(&mut self, exe: &str, ros_args: &[&str]) -> &mut Self {
        self.start_with_own_args(exe, &[], ros_args)
    }

    /// Starts `exe OWN… --ros-args ARGS…`.
    pub fn start_with_own_args(&mut self, exe: &str, own: &[&str], ros_args: &[&str]) -> &mut Self {
        let tag = format!("{}-{}", self.children.len(), exe);
        let log = self.log_dir.join(format!("{tag}.log"));
        let file = std::fs::File::create(&log).expect("log file");
        let mut command = Command::new(node_exe(exe));
        command
            .args(own)
            .arg("--ros-args")
            .args(ros_args)
            .stdout(Stdio::null())
            .stderr(Stdio::from(file));
        if let Some(cpu) = self.cpu {
            use std::os::unix::process::CommandExt;
            // SAFETY: between fork and exec only the async-signal-safe sched_setaffinity runs
            unsafe {
                command.pre_exec(move || pin_self_to(cpu));
            }
        }
        let child = command
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {exe}: {e}"));
        self.children.push((tag, child, log));
        self
    }

    /// Starts `limbact_container --nodes NODES` in `ns` ([`container_ros_args`]) with `extra`
    /// ROS arguments after them.
    pub fn start_container(&mut self, nodes: &str, ns: &str, extra: &[&str]) -> &mut Self {
        let mut args = container_ros_args(nodes, ns);
        args.extend(extra.iter().map(|a| a.to_string()));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        self.start_with_own_args("limbact_container", &["--nodes", nodes], &refs)
    }

    /// Starts a node with its parameter file from `params/` (`<exe>.yaml`), in namespace `ns`, with
    /// `-p name:=value` overrides: the usual way the tests bring up a node.
    pub fn start_node(&mut self, exe: &str, ns: &str, overrides: &[(&str, &str)]) -> &mut Self {
        let args = node_ros_args(exe, ns, overrides);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        self.start(exe, &refs)
    }

    /// Kills one process (by start order), e.g. to test a controller crash.
    pub fn kill(&mut self, index: usize) {
        let (_, child, _) = &mut self.children[index];
        let _ = child.kill();
        let _ = child.wait();
    }

    /// Sends `signal` (e.g. `libc::SIGINT`) to one process (by start order).
    pub fn signal(&mut self, index: usize, signal: i32) {
        let (tag, child, _) = &self.children[index];
        let pid = child.id() as libc::pid_t;
        // SAFETY: kill(2) with the pid of a child this graph started and has not reaped
        let r = unsafe { libc::kill(pid, signal) };
        assert_eq!(r, 0, "kill({tag}, {signal}) failed");
    }

    /// Waits up to `timeout` for one process (by start order) to exit; its status, or `None` if
    /// it still runs.
    pub fn wait_exit(
        &mut self,
        index: usize,
        timeout: std::time::Duration,
    ) -> Option<std::process::ExitStatus> {
        let start = std::time::Instant::now();
        let (_, child, _) = &mut self.children[index];
        loop {
            if let Ok(Some(status)) = child.try_wait() {
                return Some(status);
            }
            if start.elapsed() >= timeout {
                return None;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    /// The log (stderr) of one process so far.
    pub fn log(&self, index: usize) -> String {
        std::fs::read_to_string(&self.children[index].2).unwrap_or_default()
    }

    /// Waits up to `timeout` until the log of one process contains `what`.
    pub fn wait_for_log(&self, index: usize, what: &str, timeout: std::time::Duration) -> bool {
        let start = std::time::Instant::now();
        while start.elapsed() < timeout {
            if self.log(index).contains(what) {
                return true;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        false
    }

    /// Every process still running? Returns the first that exited, with its log.
    pub fn check_alive(&mut self) -> Result<(), String> {
        for (tag, child, log) in &mut self.children {
            if let Ok(Some(status)) = child.try_wait() {
                return Err(format!(
                    "{tag} exited ({status}): {}",
                    std::fs::read_to_string(log).unwrap_or_default()
                ));
            }
        }
        Ok(())
    }

    /// (tag, process id) of every process started, in start order (tag = `<index>-<exe>`).
    pub fn pids(&self) -> Vec<(String, u32)> {
        self.children
            .iter()
            .map(|(tag, child, _)| (tag.clone(), child.id()))
            .collect()
    }

    /// All logs, for failure messages.
    pub fn logs(&self) -> String {
        self.children
            .iter()
            .map(|(tag, _, log)| {
                format!(
                    "--- {tag}\n{}",
                    std::fs::read_to_string(log).unwrap_or_default()
                )
            })
            .collect()
    }
}

impl Drop for Graph {
    fn drop(&mut self) {
        for (_, child, _) in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
