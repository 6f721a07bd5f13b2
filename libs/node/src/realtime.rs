//! Real-time scheduling of a node's threads (decision 0008).
//!
//! On a shared machine the 1 kHz loop competes for the CPU with whatever else runs: monitors,
//! `ros2 topic echo`, recorders. A node in realtime mode therefore moves all of its threads (its
//! own, the DDS participant's event loop and discovery threads, and every thread it starts later,
//! which inherit the policy) to `SCHED_FIFO` at the `thread_priority` parameter, as ros2_control's
//! controller manager does with its `thread_priority`. Where the system refuses (no
//! `CAP_SYS_NICE`, no `RLIMIT_RTPRIO`, a container without real-time budget) the node keeps the
//! normal scheduler, says so on `/rosout` and in its `/diagnostics`, and runs on.

use limbact_ros::spec::ParamSpec;

/// The highest `SCHED_FIFO` priority Linux accepts.
pub const MAX_PRIORITY: i64 = 99;
/// ros2_control's default `thread_priority`.
pub const DEFAULT_PRIORITY: i64 = 50;

/// The node-level `thread_priority` parameter of the realtime nodes.
pub fn thread_priority_spec() -> ParamSpec {
    ParamSpec::integer("thread_priority", DEFAULT_PRIORITY)
        .int_range(0, MAX_PRIORITY)
        .read_only()
        .describe("realtime mode only: SCHED_FIFO priority of all the node's threads (0 = the normal scheduler); refused by the system → normal scheduler and a warning")
}

/// How a node's threads are scheduled.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Scheduling {
    /// The normal (`SCHED_OTHER`) scheduler, as asked.
    Normal,
    /// Every thread of the process at `SCHED_FIFO` with this priority.
    Fifo(i64),
    /// `SCHED_FIFO` was asked for and refused; the threads kept the normal scheduler.
    Refused { priority: i64, reason: String },
}

impl Scheduling {
    /// One line for `/diagnostics` and the log.
    pub fn describe(&self) -> String {
        match self {
            Scheduling::Normal => "SCHED_OTHER".into(),
            Scheduling::Fifo(p) => format!("SCHED_FIFO {p}"),
            Scheduling::Refused { priority, reason } => {
                format!("SCHED_OTHER (SCHED_FIFO {priority} refused: {reason})")
            }
        }
    }
}

/// A `/proc` file that cannot be read or does not say what it should; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ProcError {
    #[error("cannot list /proc/self/task: {0}")]
    ListThreads(#[source] std::io::Error),
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}: no command name")]
    NoCommandName(String),
    #[error("{path}: no field {field}")]
    NoField { path: String, field: usize },
    #[error("{path}: scheduling policy '{text}' is not a number")]
    Policy { path: String, text: String },
}

/// The ids of the threads of this process.
pub fn thread_ids() -> Result<Vec<i32>, ProcError> {
    let dir = std::fs::read_dir("/proc/self/task").map_err(ProcError::ListThreads)?;
    let mut ids = Vec::new();
    for entry in dir {
        let entry = entry.map_err(ProcError::ListThreads)?;
        if let Some(id) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<i32>().ok())
        {
            ids.push(id);
        }
    }
    ids.sort_unstable();
    Ok(ids)
}

/// Field `n` (1-based, as in proc(5)) of a `/proc/…/stat` file. The command name (field 2) may
/// hold spaces and parentheses, so the fields after it are counted from its last ')'.
pub fn proc_stat_field(path: &str, n: usize) -> Result<String, ProcError> {
    let stat = std::fs::read_to_string(path).map_err(|source| ProcError::Read {
        path: path.to_string(),
        source,
    })?;
    let rest = stat
        .rsplit_once(')')
        .map(|(_, r)| r)
        .ok_or_else(|| ProcError::NoCommandName(path.to_string()))?;
    // after ')' come fields 3, 4, …
    n.checked_sub(3)
        .and_then(|i| rest.split_whitespace().nth(i))
        .map(str::to_string)
        .ok_or_else(|| ProcError::NoField {
            path: path.to_string(),
            field: n,
        })
}

/// The scheduling policy of thread `tid` of process `pid` as the kernel reports it
/// (`/proc/PID/task/TID/stat`, field 41): 0 = SCHED_OTHER, 1 = SCHED_FIFO, 2 = SCHED_RR, …
pub fn policy_of(pid: u32, tid: i32) -> Result<u32, ProcError> {
    let path = format!("/proc/{pid}/task/{tid}/stat");
    let policy = proc_stat_field(&path, 41)?;
    policy.parse().map_err(|_| ProcError::Policy {
        text: policy.clone(),
        path,
    })
}

/// Sets `threads` to `SCHED_FIFO` at `priority` (1–99), or back to the normal scheduler for 0.
/// A thread that has ended since it was listed (`ESRCH`) is skipped: a node's threads come and go
/// while they are being changed. Otherwise all or nothing: when one thread is refused, those
/// already changed go back to the normal scheduler and the reason is returned. Going back to the
/// normal scheduler (0) goes through every thread even after a refusal, and reports the first one.
pub fn set_thread_priority(threads: &[i32], priority: i64) -> Scheduling {
    if !(0..=MAX_PRIORITY).contains(&priority) {
        return Scheduling::Refused {
            priority,
            reason: format!("priority must be 0 to {MAX_PRIORITY}"),
        };
    }
    // a thread that has ended is not a refusal
    let set = |tid: i32, policy: libc::c_int, prio: i64| -> Result<(), std::io::Error> {
        let param = libc::sched_param {
            sched_priority: prio as libc::c_int,
        };
        // SAFETY: `param` is a valid sched_param for the duration of the call; the call only
        // reads it. A tid that has exited gives ESRCH, which is reported, not undefined.
        let rc = unsafe { libc::sched_setscheduler(tid, policy, &param) };
        if rc == 0 {
            return Ok(());
        }
        let err = std::io::Error::last_os_error();
        if err.raw_os_error() == Some(libc::ESRCH) {
            Ok(())
        } else {
            Err(err)
        }
    };
    if priority == 0 {
        let mut first_refusal = None;
        for &tid in threads {
            if let Err(err) = set(tid, libc::SCHED_OTHER, 0) {
                first_refusal.get_or_insert(format!("thread {tid}: {err}"));
            }
        }
        return match first_refusal {
            None => Scheduling::Normal,
            Some(reason) => Scheduling::Refused { priority, reason },
        };
    }
    for (i, &tid) in threads.iter().enumerate() {
        if let Err(err) = set(tid, libc::SCHED_FIFO, priority) {
            let reason = format!("thread {tid}: {err}");
            for &back in &threads[..i] {
                let _ = set(back, libc::SCHED_OTHER, 0);
            }
            return Scheduling::Refused { priority, reason };
        }
    }
    Scheduling::Fifo(priority)
}

/// Moves every thread of this process to `SCHED_FIFO` at `priority` (0: the normal scheduler).
/// Threads started afterwards by any of them inherit the policy. A thread started while the
/// threads are being changed, by one not yet changed, is caught by listing the threads again
/// (up to 5 passes, until a pass finds none new).
pub fn set_process_priority(priority: i64) -> Scheduling {
    let mut done: Vec<i32> = Vec::new();
    let mut result = Scheduling::Normal;
    for _pass in 0..5 {
        let ids = match thread_ids() {
            Ok(ids) => ids,
            Err(reason) => {
                if priority > 0 {
                    let _ = set_thread_priority(&done, 0);
                }
                return Scheduling::Refused {
                    priority,
                    reason: reason.to_string(),
                };
            }
        };
        let new: Vec<i32> = ids.into_iter().filter(|t| !done.contains(t)).collect();
        if new.is_empty() {
            break;
        }
        result = set_thread_priority(&new, priority);
        if let Scheduling::Refused { .. } = result {
            if priority > 0 {
                // all or nothing across the passes too
                let _ = set_thread_priority(&done, 0);
            }
            return result;
        }
        done.extend(new);
    }
    result
}

/// The scheduling of a node in `time_mode`: `SCHED_FIFO` at `priority` in realtime (0: the
/// normal scheduler), the normal scheduler in lockstep (a simulation that runs flat out must not
/// hold the CPUs against everything else). A refusal is passed to `warn` (the node's `/rosout`).
pub fn schedule_node(
    time_mode: crate::TimeMode,
    priority: i64,
    warn: impl FnOnce(&str),
) -> Scheduling {
    let scheduling = match time_mode {
        crate::TimeMode::Realtime => set_process_priority(priority),
        crate::TimeMode::Lockstep => Scheduling::Normal,
    };
    if let Scheduling::Refused { .. } = scheduling {
        warn(&format!("realtime scheduling: {}", scheduling.describe()));
    }
    scheduling
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    /// A thread that reports its id, then waits until told to spawn a child (reporting the
    /// child's id) and to end.
    fn parked_thread() -> (i32, mpsc::Sender<()>, mpsc::Receiver<i32>) {
        let (id_tx, id_rx) = mpsc::channel();
        let (go_tx, go_rx) = mpsc::channel::<()>();
        std::thread::spawn(move || {
            // SAFETY: gettid has no preconditions.
            let _ = id_tx.send(unsafe { libc::gettid() });
            if go_rx.recv().is_ok() {
                let (child_tx, child_rx) = mpsc::channel();
                let child = std::thread::spawn(move || {
                    // SAFETY: as above
                    let _ = child_tx.send(unsafe { libc::gettid() });
                    std::thread::sleep(std::time::Duration::from_millis(200));
                });
                if let Ok(c) = child_rx.recv() {
                    let _ = id_tx.send(c);
                }
                let _ = child.join();
            }
        });
        let tid = id_rx.recv().expect("thread id");
        (tid, go_tx, id_rx)
    }

    #[test]
    fn fifo_is_set_inherited_and_undone_or_refused_with_nothing_changed() {
        let pid = std::process::id();
        let (tid, go, ids) = parked_thread();
        assert_eq!(
            policy_of(pid, tid).unwrap(),
            0,
            "starts on the normal scheduler"
        );
        match set_thread_priority(&[tid], 1) {
            Scheduling::Fifo(1) => {
                assert_eq!(policy_of(pid, tid).unwrap(), 1, "SCHED_FIFO");
                go.send(()).unwrap();
                let child = ids.recv().unwrap();
                assert_eq!(
                    policy_of(pid, child).unwrap(),
                    1,
                    "a thread it starts inherits FIFO"
                );
                assert_eq!(set_thread_priority(&[tid, child], 0), Scheduling::Normal);
                assert_eq!(policy_of(pid, tid).unwrap(), 0);
            }
            Scheduling::Refused { reason, .. } => {
                // no CAP_SYS_NICE here: the refusal says why and nothing changed
                assert!(!reason.is_empty());
                assert_eq!(policy_of(pid, tid).unwrap(), 0);
                eprintln!("SCHED_FIFO refused on this machine: {reason}");
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    /// The id of a thread that has ended.
    fn ended_thread() -> i32 {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            // SAFETY: gettid has no preconditions.
            let _ = tx.send(unsafe { libc::gettid() });
        })
        .join()
        .expect("thread");
        let tid = rx.recv().expect("thread id");
        // the kernel has forgotten it once it is joined
        assert!(policy_of(std::process::id(), tid).is_err());
        tid
    }

    #[test]
    fn a_thread_that_ended_meanwhile_is_skipped_not_a_refusal() {
        let pid = std::process::id();
        let (tid, _go, _ids) = parked_thread();
        let gone = ended_thread();
        match set_thread_priority(&[gone, tid], 1) {
            Scheduling::Fifo(1) => {
                assert_eq!(
                    policy_of(pid, tid).unwrap(),
                    1,
                    "the live thread is on FIFO"
                );
                // and back: the ended thread does not stop the others from being reset
                assert_eq!(set_thread_priority(&[gone, tid], 0), Scheduling::Normal);
                assert_eq!(policy_of(pid, tid).unwrap(), 0);
            }
            Scheduling::Refused { reason, .. } => {
                assert!(!reason.contains("No such process"), "{reason}");
                assert_eq!(policy_of(pid, tid).unwrap(), 0);
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn out_of_range_priorities_are_refused_and_change_nothing() {
        let pid = std::process::id();
        let (tid, _go, _ids) = parked_thread();
        for p in [-1, 100, 1000] {
            assert!(matches!(
                set_thread_priority(&[tid], p),
                Scheduling::Refused { .. }
            ));
            assert_eq!(policy_of(pid, tid).unwrap(), 0);
        }
        assert!(thread_ids().unwrap().contains(&tid));
        assert_eq!(Scheduling::Fifo(50).describe(), "SCHED_FIFO 50");
    }
}
