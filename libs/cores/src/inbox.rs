//! Matching the inputs of one period: a controller acts on period k only when it has every input
//! stamped k (lockstep), or on the newest state with the latest other inputs (realtime).
//!
//! In lockstep a slot keeps its inputs by stamp, so that an input sent ahead for a later period
//! (the scenario's reference for k+1, sent when it sees state k) waits for its period instead of
//! replacing the one period k still needs (decision 0016). In realtime a slot keeps only the latest.

use crate::StampNs;
use std::collections::VecDeque;

/// Inputs kept per slot in lockstep: the current period's and a few sent ahead.
pub const LOCKSTEP_DEPTH: usize = 8;

/// Inputs per slot, with their stamps: the latest only (depth 1), or up to `depth` by stamp.
#[derive(Debug, Clone)]
pub struct Inbox<T: Clone> {
    depth: usize,
    /// per slot, ascending stamps (depth 1: the latest put, whatever its stamp)
    slots: Vec<VecDeque<(StampNs, T)>>,
}

impl<T: Clone> Inbox<T> {
    /// The latest value per slot (realtime).
    pub fn new(slots: usize) -> Self {
        Self::with_depth(slots, 1)
    }

    /// Up to `depth` values per slot by stamp (lockstep); the oldest go first when full.
    pub fn with_depth(slots: usize, depth: usize) -> Self {
        Self {
            depth: depth.max(1),
            slots: vec![VecDeque::new(); slots],
        }
    }

    pub fn put(&mut self, slot: usize, stamp: StampNs, value: T) {
        let q = &mut self.slots[slot];
        if self.depth == 1 {
            q.clear();
            q.push_back((stamp, value));
            return;
        }
        // a second copy of a stamp (a re-published period) replaces the first
        match q.binary_search_by_key(&stamp, |(t, _)| *t) {
            Ok(i) => q[i].1 = value,
            Err(i) => q.insert(i, (stamp, value)),
        }
        while q.len() > self.depth {
            q.pop_front();
        }
    }

    /// The newest value of a slot (by stamp; depth 1: the latest put).
    pub fn get(&self, slot: usize) -> Option<&(StampNs, T)> {
        self.slots[slot].back()
    }

    /// The value of a slot stamped `stamp`.
    pub fn at(&self, slot: usize, stamp: StampNs) -> Option<&T> {
        self.slots[slot]
            .iter()
            .find(|(t, _)| *t == stamp)
            .map(|(_, v)| v)
    }

    /// True when every slot holds a value stamped `stamp`.
    pub fn has_period(&self, stamp: StampNs) -> bool {
        (0..self.slots.len()).all(|s| self.at(s, stamp).is_some())
    }

    /// The values stamped `stamp` in slot order, when every slot holds one.
    pub fn values_at(&self, stamp: StampNs) -> Option<Vec<T>> {
        (0..self.slots.len())
            .map(|s| self.at(s, stamp).cloned())
            .collect()
    }

    /// The stamp every slot's newest value has, if they all have the same one.
    pub fn common_stamp(&self) -> Option<StampNs> {
        let first = self.get(0)?.0;
        (0..self.slots.len())
            .all(|s| matches!(self.get(s), Some((t, _)) if *t == first))
            .then_some(first)
    }

    /// True when every slot holds a value (any stamp).
    pub fn complete(&self) -> bool {
        self.slots.iter().all(|q| !q.is_empty())
    }

    /// True when every slot but `except` holds a value (any stamp).
    pub fn complete_except(&self, except: usize) -> bool {
        self.slots
            .iter()
            .enumerate()
            .all(|(i, q)| i == except || !q.is_empty())
    }

    /// The newest values in slot order, when every slot holds one.
    pub fn values(&self) -> Option<Vec<T>> {
        (0..self.slots.len())
            .map(|s| self.get(s).map(|(_, v)| v.clone()))
            .collect()
    }

    /// The newest values of the slots that hold one, in slot order.
    pub fn present_values(&self) -> Vec<T> {
        (0..self.slots.len())
            .filter_map(|s| self.get(s).map(|(_, v)| v.clone()))
            .collect()
    }

    /// Forgets every value stamped before `stamp` (a period answered needs nothing older).
    pub fn drop_before(&mut self, stamp: StampNs) {
        for q in &mut self.slots {
            while q.front().is_some_and(|(t, _)| *t < stamp) {
                q.pop_front();
            }
        }
    }

    /// Forgets everything, inputs sent ahead for later periods included.
    pub fn clear(&mut self) {
        self.slots.iter_mut().for_each(VecDeque::clear);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_period_is_ready_when_every_slot_has_its_stamp() {
        let mut inbox = Inbox::new(3);
        inbox.put(0, 1, 1.0);
        inbox.put(1, 1, 2.0);
        assert_eq!(inbox.common_stamp(), None);
        inbox.put(2, 0, 3.0);
        assert_eq!(inbox.common_stamp(), None);
        assert!(inbox.complete());
        inbox.put(2, 1, 3.0);
        assert_eq!(inbox.common_stamp(), Some(1));
        assert_eq!(inbox.values(), Some(vec![1.0, 2.0, 3.0]));
        inbox.clear();
        assert!(!inbox.complete());
    }

    #[test]
    fn an_input_for_a_later_period_waits_beside_the_current_one() {
        // slot 0: state, slot 1: reference
        let mut inbox = Inbox::with_depth(2, LOCKSTEP_DEPTH);
        inbox.put(0, 10, 1.0);
        inbox.put(1, 10, 100.0);
        inbox.put(1, 11, 101.0); // the reference of period 11, sent ahead
        assert!(inbox.has_period(10));
        assert_eq!(inbox.values_at(10), Some(vec![1.0, 100.0]));
        assert!(!inbox.has_period(11), "period 11 has no state yet");
        assert_eq!(inbox.get(1), Some(&(11, 101.0)), "newest by stamp");
        // the depth-1 inbox of before would have kept only 101 and lost period 10's reference
        let mut latest = Inbox::new(2);
        latest.put(0, 10, 1.0);
        latest.put(1, 10, 100.0);
        latest.put(1, 11, 101.0);
        assert_eq!(latest.common_stamp(), None);
        // once 10 is answered, what is older goes and 11 stays
        inbox.drop_before(11);
        assert_eq!(inbox.at(1, 10), None);
        inbox.put(0, 11, 2.0);
        assert_eq!(inbox.values_at(11), Some(vec![2.0, 101.0]));
    }

    #[test]
    fn a_second_copy_of_a_stamp_replaces_the_first_and_the_depth_is_bounded() {
        let mut inbox = Inbox::with_depth(1, 3);
        inbox.put(0, 5, 1.0);
        inbox.put(0, 5, 2.0);
        assert_eq!(inbox.at(0, 5), Some(&2.0));
        // out of order: kept sorted by stamp
        inbox.put(0, 7, 7.0);
        inbox.put(0, 6, 6.0);
        inbox.put(0, 8, 8.0);
        assert_eq!(inbox.at(0, 5), None, "the oldest went first");
        assert_eq!(inbox.get(0), Some(&(8, 8.0)));
        assert_eq!(inbox.at(0, 6), Some(&6.0));
    }

    #[test]
    fn a_period_without_one_slot_is_complete_except_that_slot() {
        let mut inbox = Inbox::new(3);
        inbox.put(0, 1, 1.0);
        inbox.put(2, 1, 3.0);
        assert!(!inbox.complete());
        assert!(inbox.complete_except(1));
        assert!(!inbox.complete_except(0));
        assert_eq!(inbox.values(), None);
        assert_eq!(inbox.present_values(), vec![1.0, 3.0]);
    }
}
