//! The machine's own limit for a 1 kHz loop, without DDS: a thread at `SCHED_FIFO` sleeping to
//! absolute 1 ms deadlines (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`) and measuring how
//! late it wakes up. The benchmark (part 2) and the soak print their loop figures next to it,
//! measured in the same run (issue 11: this shared VM's bare timer wakes up to 31 ms late).

use std::time::Duration;

/// What the bare timer saw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimerBaseline {
    pub wakeups: u64,
    /// wake-ups later than 500 µs after their deadline
    pub late: u64,
    pub worst_us: f64,
    pub p99_us: f64,
    /// how the thread was scheduled (`SCHED_FIFO 50`, or why not)
    pub scheduling: String,
}

impl TimerBaseline {
    /// Share of wake-ups later than 500 µs.
    pub fn late_share(&self) -> f64 {
        self.late as f64 / self.wakeups.max(1) as f64
    }

    pub fn describe(&self) -> String {
        format!(
            "{} of {} wake-ups later than 500 µs ({:.3} %), p99 {:.0} µs late, worst {:.0} µs ({})",
            self.late,
            self.wakeups,
            self.late_share() * 100.0,
            self.p99_us,
            self.worst_us,
            self.scheduling
        )
    }
}

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid timespec pointer for the duration of the call
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: a valid timespec; EINTR only makes the wake-up early, which the loop tolerates
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// Runs the bare 1 kHz timer for `duration` on the calling thread at `SCHED_FIFO` `priority`
/// (0 or refused: the normal scheduler, said in `scheduling`). Skipped deadlines are not replayed.
pub fn measure(duration: Duration, priority: i32) -> TimerBaseline {
    let scheduling = if priority > 0 {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: 0 = this thread; a valid sched_param
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc == 0 {
            format!("SCHED_FIFO {priority}")
        } else {
            format!(
                "SCHED_OTHER (SCHED_FIFO {priority} refused: {})",
                std::io::Error::last_os_error()
            )
        }
    } else {
        "SCHED_OTHER".to_string()
    };
    const PERIOD_NS: u64 = 1_000_000;
    let start = monotonic_ns();
    let end = start + duration.as_nanos() as u64;
    let mut next = start + PERIOD_NS;
    let mut lateness_us = Vec::with_capacity(duration.as_millis() as usize + 1);
    while next < end {
        sleep_until_ns(next);
        let now = monotonic_ns();
        lateness_us.push(now.saturating_sub(next) as f64 * 1e-3);
        next += PERIOD_NS;
        if now > next {
            next += (now - next) / PERIOD_NS * PERIOD_NS + PERIOD_NS;
        }
    }
    if priority > 0 {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: back to the normal scheduler for this thread
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    }
    let mut sorted = lateness_us.clone();
    sorted.sort_by(f64::total_cmp);
    let p99_us = sorted
        .get(((sorted.len().saturating_sub(1)) as f64 * 0.99).round() as usize)
        .copied()
        .unwrap_or(f64::NAN);
    TimerBaseline {
        wakeups: lateness_us.len() as u64,
        late: lateness_us.iter().filter(|l| **l > 500.0).count() as u64,
        worst_us: sorted.last().copied().unwrap_or(f64::NAN),
        p99_us,
        scheduling,
    }
}

/// [`measure`] on a thread of its own, beside whatever the caller runs meanwhile.
pub fn spawn(duration: Duration, priority: i32) -> std::thread::JoinHandle<TimerBaseline> {
    spawn_on(duration, priority, None)
}

/// [`spawn`] with the thread pinned to `cpu` (`None`: not pinned): beside a loop pinned to that
/// CPU, the baseline sees the same vCPU the loop does (its stalls included).
pub fn spawn_on(
    duration: Duration,
    priority: i32,
    cpu: Option<usize>,
) -> std::thread::JoinHandle<TimerBaseline> {
    std::thread::spawn(move || {
        let pinned = cpu.map(|c| (c, crate::loop_cpu::pin_this_thread(c)));
        let mut b = measure(duration, priority);
        match pinned {
            Some((c, Ok(()))) => b.scheduling.push_str(&format!(", pinned to CPU {c}")),
            Some((c, Err(e))) => b
                .scheduling
                .push_str(&format!(", not pinned to CPU {c}: {e}")),
            None => {}
        }
        b
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bare_timer_counts_its_wake_ups() {
        let b = measure(Duration::from_millis(200), 0);
        // about 200 deadlines; a stalled VM may skip some, never replay them
        assert!(b.wakeups > 20 && b.wakeups <= 200, "{b:?}");
        assert!(b.late <= b.wakeups && b.worst_us >= 0.0, "{b:?}");
        eprintln!("FIGURE bare timer 200 ms: {}", b.describe());
    }
}
