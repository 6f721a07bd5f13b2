//! The realtime plant's tick logic, without DDS or threads (issue 11, "an honest realtime loop"):
//!
//! - [`TickSchedule`]: absolute deadlines every period; a wake-up that is late by several periods
//!   reports how many periods really elapsed, so the simulated time follows the wall clock instead
//!   of drifting behind the stamps (the skipped periods are accounted, never replayed);
//! - [`TickHandoff`]: the hand-off from the timer thread to the node loop holds at most one pending
//!   tick: a loop that was busy sees one tick that says how many periods passed, never a queued
//!   burst of ticks replayed back to back;
//! - [`MissedPeriods`]: a period whose command did not arrive before the next tick is missed; it is
//!   counted as **late** when the command for it arrives afterwards, and as **no command** when none
//!   ever does (a controller that is not answering, e.g. before its first reference).

use std::sync::atomic::{AtomicU64, Ordering};

/// Absolute 1/period deadlines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickSchedule {
    period_ns: u64,
    next_ns: u64,
}

impl TickSchedule {
    /// The first deadline one period after `start_ns`.
    pub fn new(start_ns: u64, period_ns: u64) -> Self {
        let period_ns = period_ns.max(1);
        Self {
            period_ns,
            next_ns: start_ns + period_ns,
        }
    }
    /// When to wake up next.
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }
    /// Woke up at `now_ns` (at or after the deadline): how many periods have elapsed since the last
    /// tick (≥ 1; more when deadlines were missed); the next deadline is the first one after now.
    pub fn woke(&mut self, now_ns: u64) -> u64 {
        if now_ns < self.next_ns {
            return 0; // early (a spurious wake-up): no tick
        }
        let elapsed = (now_ns - self.next_ns) / self.period_ns + 1;
        self.next_ns += elapsed * self.period_ns;
        elapsed
    }
}

/// Timer thread → node loop: a running total of elapsed periods; the loop takes what has accrued
/// since it last looked. Any number of ticks fired while the loop was busy is one pending tick.
#[derive(Debug, Default)]
pub struct TickHandoff {
    fired: AtomicU64,
}

impl TickHandoff {
    /// Timer side: `periods` more have elapsed.
    pub fn fire(&self, periods: u64) {
        self.fired.fetch_add(periods, Ordering::AcqRel);
    }
    /// Total periods fired so far.
    pub fn fired(&self) -> u64 {
        self.fired.load(Ordering::Acquire)
    }
}

/// Loop side of [`TickHandoff`]: how many periods to advance for the tick just taken.
#[derive(Debug, Default, Clone, Copy)]
pub struct TickTaker {
    taken: u64,
}

impl TickTaker {
    /// Periods elapsed since the previous call (0: nothing pending).
    pub fn take(&mut self, handoff: &TickHandoff) -> u64 {
        let fired = handoff.fired();
        let n = fired.saturating_sub(self.taken);
        self.taken = fired;
        n
    }
}

/// Missed-period accounting of the realtime plant.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct MissedPeriods {
    /// periods the command came too late for (it arrived after the next tick)
    pub late: u64,
    /// periods no command ever answered
    pub no_command: u64,
    /// periods skipped by the timer itself (the loop woke up more than a period late)
    pub skipped_ticks: u64,
    /// stamp (ns) of the last missed period, until its late command arrives or the next tick
    pending_ns: Option<u64>,
}

impl MissedPeriods {
    /// A tick ends the period stamped `stamp_ns`; `answered`: its command arrived in time;
    /// `elapsed`: periods the tick stands for (the ones beyond the first were skipped by the timer).
    pub fn on_tick(&mut self, stamp_ns: u64, answered: bool, elapsed: u64) {
        if self.pending_ns.take().is_some() {
            self.no_command += 1; // the previous missed period never got its command
        }
        if !answered {
            self.pending_ns = Some(stamp_ns);
        }
        self.skipped_ticks += elapsed.saturating_sub(1);
    }
    /// A command stamped `stamp_ns` arrived for a period that has already ended.
    pub fn on_command_for_past(&mut self, stamp_ns: u64) {
        if self.pending_ns == Some(stamp_ns) {
            self.pending_ns = None;
            self.late += 1;
        }
    }
    /// Missed periods so far (late + no command, the pending one included).
    pub fn missed(&self) -> u64 {
        self.late + self.no_command + u64::from(self.pending_ns.is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_late_wake_up_accounts_for_every_elapsed_period_without_drift() {
        let mut s = TickSchedule::new(0, MS);
        assert_eq!(s.woke(MS / 2), 0, "early: no tick");
        assert_eq!(s.woke(MS + 10), 1);
        assert_eq!(s.next_deadline_ns(), 2 * MS);
        // 3.5 periods late: the tick stands for 4 periods, the next deadline is on the grid
        assert_eq!(s.woke(5 * MS + MS / 2), 4);
        assert_eq!(s.next_deadline_ns(), 6 * MS);
        // the elapsed periods add up to the wall clock: 1 + 4 = 5 periods by 5.5 ms
        assert_eq!(s.woke(6 * MS), 1);
    }

    #[test]
    fn the_handoff_holds_at_most_one_pending_tick() {
        let h = TickHandoff::default();
        let mut t = TickTaker::default();
        assert_eq!(t.take(&h), 0);
        h.fire(1);
        h.fire(1);
        h.fire(3);
        // a busy loop takes one tick standing for five periods, not five ticks back to back
        assert_eq!(t.take(&h), 5);
        assert_eq!(t.take(&h), 0);
        h.fire(1);
        assert_eq!(t.take(&h), 1);
    }

    #[test]
    fn missed_periods_separate_late_commands_from_none() {
        let mut m = MissedPeriods::default();
        m.on_tick(MS, true, 1);
        assert_eq!(m.missed(), 0);
        m.on_tick(2 * MS, false, 1); // period 2 missed: late or none, not known yet
        assert_eq!(m.missed(), 1);
        m.on_command_for_past(2 * MS);
        assert_eq!((m.late, m.no_command), (1, 0));
        m.on_tick(3 * MS, false, 1);
        m.on_tick(4 * MS, true, 3); // no command ever came for period 3; the timer skipped 2
        assert_eq!((m.late, m.no_command, m.skipped_ticks), (1, 1, 2));
        m.on_command_for_past(3 * MS); // too late to matter: already counted as none
        assert_eq!((m.late, m.no_command), (1, 1));
        assert_eq!(m.missed(), 2);
    }
}
