//! Anti-windup across the cascade on a node graph: the position controller learns from the torque
//! controller's state (`torque_controller/state`, field `saturation_direction`) that the torque loop
//! could not deliver the torque reference of a period, and holds its integrator against it
//! ([`PositionController::hold_against_inner_saturation`]). Decision 0013.
//!
//! The in-process closed loop calls [`PositionController::hold_against_inner_saturation`] right
//! after the torque loop's update of the same period. On the graph the torque loop's answer to
//! period k arrives after the position loop has answered k, over DDS; [`InnerLoopReports`] pairs the
//! answer with the update it answers (by stamp) and, in lockstep, tells the node to answer period
//! k + 1 only once the answer to k is in, so the graph applies the same rule at the same point of
//! the sequence as the in-process loop and the two stay bit-identical.

use crate::position::{PositionCommand, PositionController};

/// The torque loop's answers to the position loop's torque references, matched by stamp.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InnerLoopReports {
    /// the stamp of the newest torque reference sent whose answer has not come in yet
    awaiting: Option<u64>,
    /// a newer period seen once while the answer was awaited (lockstep)
    blocked: Option<u64>,
    applied: u64,
    ignored: u64,
    missed: u64,
}

impl InnerLoopReports {
    pub fn new() -> Self {
        Self::default()
    }

    /// The position loop answered the period stamped `stamp_ns` with `command`: a torque reference
    /// waits for the torque loop's answer; a valve command (`seha_pi`) has no inner loop.
    pub fn sent(&mut self, stamp_ns: u64, command: &PositionCommand) {
        self.awaiting = match command {
            PositionCommand::Torque { .. } => Some(stamp_ns),
            PositionCommand::Valve { .. } => None,
        };
        self.blocked = None;
    }

    /// Every `joint_states` sample received. Lockstep: a newer period that arrives a second time
    /// while the answer is still awaited has been re-published by the plant, which waited a whole
    /// `lockstep_republish_s` for its command: the awaited answer is taken as lost (a torque loop
    /// reset between the position loop's answer and its own), the wait ends and the miss is
    /// counted ([`Self::counts`]), so the graph cannot stall on it. Returns whether it ended a wait.
    pub fn state_received(&mut self, stamp_ns: u64) -> bool {
        match self.awaiting {
            Some(t) if stamp_ns > t => {
                if self.blocked == Some(stamp_ns) {
                    self.awaiting = None;
                    self.blocked = None;
                    self.missed += 1;
                    return true;
                }
                self.blocked = Some(stamp_ns);
                false
            }
            _ => false,
        }
    }

    /// The torque loop's answer to the period stamped `stamp_ns`, saturated towards
    /// `saturation_direction` (+1, −1, 0). Applied to `position` when it answers the newest torque
    /// reference sent (the update whose integrator step it judges); returns whether it was.
    /// An answer to an older period (realtime: the position loop has moved on) changes nothing.
    pub fn answer(
        &mut self,
        stamp_ns: u64,
        saturation_direction: f64,
        position: &mut PositionController,
    ) -> bool {
        match self.awaiting {
            Some(t) if t == stamp_ns => {
                self.awaiting = None;
                position.hold_against_inner_saturation(saturation_direction);
                self.applied += 1;
                true
            }
            // the torque loop has answered a newer period: the one awaited will not come
            Some(t) if t < stamp_ns => {
                self.awaiting = None;
                self.ignored += 1;
                false
            }
            _ => {
                self.ignored += 1;
                false
            }
        }
    }

    /// Lockstep: whether the period stamped `stamp_ns` may be answered now. Not while the answer
    /// to an earlier period is still missing (the in-process loop applies it before the next
    /// update); the same or an earlier period (re-published by the plant) always.
    pub fn may_answer(&self, stamp_ns: u64) -> bool {
        self.awaiting.is_none_or(|t| stamp_ns <= t)
    }

    /// The stamp of the torque reference whose answer is awaited.
    pub fn awaiting(&self) -> Option<u64> {
        self.awaiting
    }

    /// (answers applied to an update, answers that came too late or unasked, awaited answers
    /// given up in lockstep), for `/diagnostics`.
    pub fn counts(&self) -> (u64, u64, u64) {
        (self.applied, self.ignored, self.missed)
    }

    /// A reset of the position loop: nothing is awaited any more.
    pub fn reset(&mut self) {
        self.awaiting = None;
        self.blocked = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{JointFeedback, PositionControllerParams};

    fn torque() -> PositionCommand {
        PositionCommand::Torque {
            torque_nm: 1.0,
            rate_nm_s: 0.0,
        }
    }

    /// The i term of the next update after `n` updates towards 20 mrad, each answered through
    /// `reports` as saturated (+1) by the torque loop (no answer where `answer_stamp` gives none).
    /// `lockstep`: the node waits for each answer before the next update.
    fn i_term_with_answers(
        n: u64,
        lockstep: bool,
        answer_stamp: impl Fn(u64) -> Option<u64>,
    ) -> (f64, (u64, u64, u64)) {
        let mut pos = PositionController::new(PositionControllerParams::default()).unwrap();
        let mut reports = InnerLoopReports::new();
        let fb = JointFeedback::default();
        for k in 0..n {
            if lockstep {
                assert!(reports.may_answer(k));
            }
            let (cmd, _) = pos.update(0.02, &fb);
            reports.sent(k, &cmd);
            assert!(!reports.may_answer(k + 1), "the answer to {k} is awaited");
            assert!(
                reports.may_answer(k),
                "a re-published period is re-answered"
            );
            if let Some(stamp) = answer_stamp(k) {
                reports.answer(stamp, 1.0, &mut pos);
            }
        }
        (pos.update(0.02, &fb).1.i_term, reports.counts())
    }

    #[test]
    fn an_answer_holds_the_integrator_of_the_update_it_answers_and_only_that_one() {
        // answered in time: no integration behind the saturated torque loop
        let (held, counts) = i_term_with_answers(100, true, Some);
        assert_eq!((held, counts), (0.0, (100, 0, 0)));
        // realtime, every answer one update late (the loop moved on): it changes nothing, the
        // integrator runs
        let (wound, counts) = i_term_with_answers(100, false, |k| k.checked_sub(1));
        assert!(wound > 0.5, "{wound}");
        assert_eq!(counts, (0, 99, 0));
    }

    #[test]
    fn a_valve_command_and_a_reset_await_nothing() {
        let mut r = InnerLoopReports::new();
        r.sent(3, &torque());
        assert_eq!(r.awaiting(), Some(3));
        r.sent(4, &PositionCommand::Valve { u_v: 1.0 });
        assert!(r.may_answer(5));
        r.sent(5, &torque());
        r.reset();
        assert!(r.may_answer(6));
        // an answer to a newer period than the one awaited releases the wait, unapplied
        let mut pos = PositionController::new(PositionControllerParams::default()).unwrap();
        r.sent(7, &torque());
        assert!(!r.answer(8, 1.0, &mut pos));
        assert!(r.may_answer(9));
    }

    #[test]
    fn a_period_the_plant_re_publishes_while_an_answer_is_awaited_ends_the_wait() {
        let mut r = InnerLoopReports::new();
        r.sent(10, &torque());
        // the plant's current period, first arrival: wait for the answer to 10
        assert!(!r.state_received(11));
        assert!(!r.may_answer(11));
        // a re-published earlier period does not count
        assert!(!r.state_received(10));
        // the same period again: the plant has waited a re-publish interval, the answer is lost
        assert!(r.state_received(11));
        assert!(r.may_answer(11));
        assert_eq!(r.counts(), (0, 0, 1));
        // a fresh command starts a fresh wait
        r.sent(11, &torque());
        assert!(!r.state_received(12));
        assert!(!r.may_answer(12));
    }
}
