//! Matching the inputs of one period: a controller acts on period k only when it has every input
//! stamped k (lockstep), or on the newest state with the latest other inputs (realtime).

use crate::StampNs;

/// Latest value per input slot, with its stamp.
#[derive(Debug, Clone)]
pub struct Inbox<T: Clone> {
    slots: Vec<Option<(StampNs, T)>>,
}

impl<T: Clone> Inbox<T> {
    pub fn new(slots: usize) -> Self {
        Self {
            slots: vec![None; slots],
        }
    }

    pub fn put(&mut self, slot: usize, stamp: StampNs, value: T) {
        self.slots[slot] = Some((stamp, value));
    }

    pub fn get(&self, slot: usize) -> Option<&(StampNs, T)> {
        self.slots[slot].as_ref()
    }

    /// The stamp every slot has, if they all hold the same one.
    pub fn common_stamp(&self) -> Option<StampNs> {
        let first = self.slots.first()?.as_ref()?.0;
        self.slots
            .iter()
            .all(|s| matches!(s, Some((t, _)) if *t == first))
            .then_some(first)
    }

    /// True when every slot holds a value (any stamp).
    pub fn complete(&self) -> bool {
        self.slots.iter().all(Option::is_some)
    }

    /// True when every slot but `except` holds a value (any stamp).
    pub fn complete_except(&self, except: usize) -> bool {
        self.slots
            .iter()
            .enumerate()
            .all(|(i, s)| i == except || s.is_some())
    }

    /// The values in slot order, when every slot holds one.
    pub fn values(&self) -> Option<Vec<T>> {
        self.slots
            .iter()
            .map(|s| s.as_ref().map(|(_, v)| v.clone()))
            .collect()
    }

    /// The values of the slots that hold one, in slot order.
    pub fn present_values(&self) -> Vec<T> {
        self.slots
            .iter()
            .filter_map(|s| s.as_ref().map(|(_, v)| v.clone()))
            .collect()
    }

    pub fn clear(&mut self) {
        self.slots.iter_mut().for_each(|s| *s = None);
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
