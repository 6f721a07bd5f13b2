//! Running a whole program under a deadline: for the tests that start a long program (the graph
//! benchmark in quick mode) and must fail with a useful message, not hang CI, if it stalls.
//!
//! The program gets a process group of its own, so that on a stall every process it started (node
//! processes, observers, ping-pong peers) is killed with it. Before killing, the state of every
//! thread of every process in the group is read from `/proc` (and, where `gdb` is installed, each
//! process's stacks), so that the failure says where it stalled.

use limbact_node::realtime::proc_stat_field;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// What the program printed and how it ended.
#[derive(Debug)]
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `command` to its end, or kills its whole process group once `deadline` has passed and
/// returns an error with what it printed so far and where each of its threads was.
pub fn run_with_deadline(command: &mut Command, deadline: Duration) -> Result<Finished, String> {
    let dir = std::env::temp_dir().join(format!(
        "limbact-deadline-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let out_path = dir.join("stdout");
    let err_path = dir.join("stderr");
    let file = |p: &Path| std::fs::File::create(p).map_err(|e| format!("{}: {e}", p.display()));
    let mut child = command
        .stdout(Stdio::from(file(&out_path)?))
        .stderr(Stdio::from(file(&err_path)?))
        .process_group(0)
        .spawn()
        .map_err(|e| format!("cannot start {:?}: {e}", command.get_program()))?;
    let pgid = child.id() as i32;
    let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(status)) => {
                // whatever the program left running goes with it
                kill_group(pgid);
                let finished = Finished {
                    status,
                    stdout: read(&out_path),
                    stderr: read(&err_path),
                };
                let _ = std::fs::remove_dir_all(&dir);
                return Ok(finished);
            }
            Ok(None) => {}
            Err(e) => return Err(format!("waiting for {:?}: {e}", command.get_program())),
        }
        if start.elapsed() > deadline {
            let threads = describe_group(pgid);
            kill_group(pgid);
            let _ = child.kill();
            let _ = child.wait();
            let message = format!(
                "{:?} still running after {:.0} s: killed with its process group.\n\
                 --- where its processes were:\n{threads}\n--- stdout so far:\n{}\n--- stderr so far:\n{}",
                command.get_program(),
                deadline.as_secs_f64(),
                read(&out_path),
                read(&err_path),
            );
            let _ = std::fs::remove_dir_all(&dir);
            return Err(message);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn kill_group(pgid: i32) {
    // SAFETY: kill(2) with a negative pid signals the process group; no memory is involved
    unsafe {
        libc::kill(-pgid, libc::SIGKILL);
    }
}

/// Every process of group `pgid`: its command line and each thread's name, state, scheduling
/// policy and kernel wait channel; then gdb's stacks where gdb is installed.
pub fn describe_group(pgid: i32) -> String {
    let mut text = String::new();
    let mut pids = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return "/proc unreadable".into();
    };
    for entry in entries.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<i32>().ok())
        else {
            continue;
        };
        if proc_stat_field(&format!("/proc/{pid}/stat"), 5).ok() == Some(pgid.to_string()) {
            pids.push(pid);
        }
    }
    pids.sort_unstable();
    for pid in &pids {
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline"))
            .map(|b| String::from_utf8_lossy(&b).replace('\0', " "))
            .unwrap_or_default();
        text.push_str(&format!("process {pid}: {cmdline}\n"));
        let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
            continue;
        };
        let mut tids: Vec<i32> = tasks
            .flatten()
            .filter_map(|t| t.file_name().to_str().and_then(|s| s.parse().ok()))
            .collect();
        tids.sort_unstable();
        for tid in tids {
            let base = format!("/proc/{pid}/task/{tid}");
            let comm = std::fs::read_to_string(format!("{base}/comm")).unwrap_or_default();
            let wchan = std::fs::read_to_string(format!("{base}/wchan")).unwrap_or_default();
            let stat = format!("{base}/stat");
            // fields after the command name: 3 state, 14 utime, 15 stime, 41 policy
            text.push_str(&format!(
                "  thread {tid} {:<16} state {} utime {} stime {} policy {} wchan {}\n",
                comm.trim(),
                proc_stat_field(&stat, 3).unwrap_or_default(),
                proc_stat_field(&stat, 14).unwrap_or_default(),
                proc_stat_field(&stat, 15).unwrap_or_default(),
                proc_stat_field(&stat, 41).unwrap_or_default(),
                wchan.trim(),
            ));
        }
    }
    let gdb = Command::new("gdb").arg("--version").output();
    if gdb.is_ok_and(|o| o.status.success()) {
        for pid in &pids {
            if let Ok(out) = Command::new("timeout")
                .args(["20", "gdb", "-p", &pid.to_string(), "-batch", "-nx"])
                .args(["-ex", "thread apply all bt 10"])
                .output()
            {
                let stacks = String::from_utf8_lossy(&out.stdout);
                text.push_str(&format!("--- gdb stacks of {pid}\n"));
                for line in stacks
                    .lines()
                    .filter(|l| l.starts_with('#') || l.starts_with("Thread"))
                {
                    text.push_str(line);
                    text.push('\n');
                }
            }
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_finished_program_returns_its_output() {
        let done = run_with_deadline(
            Command::new("sh").args(["-c", "echo out; echo err >&2; exit 3"]),
            Duration::from_secs(30),
        )
        .expect("ran");
        assert_eq!(done.status.code(), Some(3));
        assert_eq!(done.stdout, "out\n");
        assert_eq!(done.stderr, "err\n");
    }

    #[test]
    fn a_stalled_program_and_its_children_are_killed_and_described() {
        let marker = format!("limbact-deadline-test-{}", std::process::id());
        let started = Instant::now();
        let err = run_with_deadline(
            Command::new("bash").args([
                "-c",
                &format!("echo begun; (exec -a {marker} sleep 1000) & sleep 1000"),
            ]),
            Duration::from_secs(1),
        )
        .expect_err("must stall");
        assert!(started.elapsed() < Duration::from_secs(60), "{err}");
        assert!(err.contains("still running after 1 s"), "{err}");
        assert!(err.contains("begun"), "{err}");
        assert!(err.contains("thread "), "{err}");
        // the grandchild went with the group
        std::thread::sleep(Duration::from_millis(200));
        let alive = std::fs::read_dir("/proc")
            .into_iter()
            .flatten()
            .flatten()
            .any(|e| {
                std::fs::read(e.path().join("cmdline"))
                    .is_ok_and(|c| String::from_utf8_lossy(&c).starts_with(&marker))
            });
        assert!(!alive, "the program's child outlived the deadline kill");
    }
}
