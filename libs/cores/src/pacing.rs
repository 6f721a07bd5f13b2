//! When the lockstep plant re-publishes the period it waits on.
//!
//! The re-publish exists so that a late subscriber or a lost sample cannot stall the graph. Its
//! deadline counts from the last time the state was *published*, never from the last message
//! received: a steady stream of unrelated messages (an e-stop, parameter events, another
//! period's command) must not postpone it.

use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy)]
pub struct RepublishTimer {
    interval: Duration,
    last_published: Instant,
}

impl RepublishTimer {
    pub fn new(interval: Duration, now: Instant) -> Self {
        Self {
            interval,
            last_published: now,
        }
    }

    /// A live change of `lockstep_republish_s`: takes effect for the current wait.
    pub fn set_interval(&mut self, interval: Duration) {
        self.interval = interval;
    }

    /// The state was published at `now` (a new period, a reset, or a re-publish).
    pub fn published(&mut self, now: Instant) {
        self.last_published = now;
    }

    /// When the current state is due to be published again.
    pub fn deadline(&self) -> Instant {
        self.last_published + self.interval
    }

    pub fn due(&self, now: Instant) -> bool {
        now >= self.deadline()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unrelated_traffic_does_not_postpone_the_republish() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let timer = RepublishTimer::new(ms(50), t0);
        // messages arrive every 10 ms, none of them a new period: nothing touches the timer, so
        // the deadline stays at t0 + 50 ms (before, each message re-armed a fresh 50 ms sleep and
        // the re-publish never came)
        for i in 1..10 {
            let now = t0 + ms(10 * i);
            assert_eq!(timer.due(now), 10 * i >= 50, "at {} ms", 10 * i);
            assert_eq!(timer.deadline(), t0 + ms(50));
        }
    }

    #[test]
    fn publishing_restarts_the_wait_and_a_new_interval_applies_at_once() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let mut timer = RepublishTimer::new(ms(50), t0);
        timer.published(t0 + ms(30));
        assert_eq!(timer.deadline(), t0 + ms(80));
        timer.set_interval(ms(10));
        assert!(timer.due(t0 + ms(40)));
    }
}
