//! The drop-off box as the planner knows it from its own set-downs: how high
//! above its planned end each slot's last set-down stood. An object set down
//! gently stays where it was put, so a slot used twice holds a stack, and a
//! set-down that lets go on top of a stack above the box's walls drops the
//! object outside (random piles: 24 of 1,752 carries, `results/bin_clearing.md`,
//! "The random family's oracle rows with the set-down that ends on contact").
//! Only the robot's joint readings fill it; nothing here reads ground truth.

/// Where objects are set down, relative to the drop-off box's centre: six
/// spots over the box, each next one in the round-robin far from the last,
/// so that objects do not heap on one spot (on a heap a set-down touches
/// early and the object rolls off it). Off-centre by 3 cm only in x: the
/// drop pose closes the fingers along y, so a long object, held across its
/// narrow side, lies along x and, held near one end, reaches 10 cm or more
/// from the fingers.
pub const DROP_SLOTS: [(f64, f64); 6] = [
    (-0.03, -0.08),
    (0.03, 0.08),
    (0.03, -0.08),
    (-0.03, 0.08),
    (-0.03, 0.0),
    (0.03, 0.0),
];

/// At most this many slots are tried for one object; the last one tried
/// takes it however high it stands.
pub const MAX_SLOT_TRIES: usize = 3;

/// What the planner remembers of the drop-off box.
#[derive(Debug, Clone, PartialEq)]
pub struct DropOff {
    /// How far above its planned end (m) the last set-down in each slot
    /// stood, from the joint readings; 0 for a slot not used yet.
    stood: [f64; DROP_SLOTS.len()],
    /// Set-downs so far, which starts the round-robin among equal slots.
    count: usize,
}

impl Default for DropOff {
    fn default() -> Self {
        Self::new()
    }
}

impl DropOff {
    /// An empty box.
    pub fn new() -> Self {
        Self {
            stood: [0.0; DROP_SLOTS.len()],
            count: 0,
        }
    }

    /// The slots to try, best first: the lowest last stand (within 5 mm,
    /// which the joint readings do not tell apart), then round-robin from the
    /// set-down count, as the slots were used before this record (an empty
    /// box is filled in `DROP_SLOTS` order).
    pub fn order(&self) -> [usize; DROP_SLOTS.len()] {
        let n = DROP_SLOTS.len();
        let mut order: [usize; DROP_SLOTS.len()] = std::array::from_fn(|k| (self.count + k) % n);
        // Round-robin position breaks ties: a stable sort on 5 mm bins.
        order.sort_by_key(|&s| (self.stood[s].max(0.0) / 0.005) as u64);
        order
    }

    /// Records that a set-down in `slot` stood `stood` (m) above its planned
    /// end. NaN (a reading that makes no sense) counts as the worst stand.
    pub fn record(&mut self, slot: usize, stood: f64) {
        if let Some(s) = self.stood.get_mut(slot) {
            *s = if stood.is_nan() { f64::INFINITY } else { stood };
        }
    }

    /// One object set down (wherever it went).
    pub fn set_down(&mut self) {
        self.count += 1;
    }

    /// How high (m) above its planned end a set-down may stand and still let
    /// go: the object's bottom, planned `clearance` above the box's floor,
    /// stays `margin` below the top of walls `wall_height` high.
    pub fn max_stand(wall_height: f64, clearance: f64, margin: f64) -> f64 {
        (wall_height - clearance - margin).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_box_is_filled_in_slot_order() {
        let mut d = DropOff::new();
        let mut firsts = Vec::new();
        for _ in 0..8 {
            let s = d.order()[0];
            firsts.push(s);
            d.record(s, 0.0);
            d.set_down();
        }
        assert_eq!(firsts, vec![0, 1, 2, 3, 4, 5, 0, 1]);
    }

    #[test]
    fn a_slot_that_stood_high_is_tried_last() {
        let mut d = DropOff::new();
        for s in 0..DROP_SLOTS.len() {
            d.record(s, 0.010);
            d.set_down();
        }
        d.record(0, 0.102);
        d.record(3, 0.040);
        let order = d.order();
        assert_eq!(order[DROP_SLOTS.len() - 1], 0);
        assert_eq!(order[DROP_SLOTS.len() - 2], 3);
        // The others keep their round-robin order from the count (6).
        assert_eq!(&order[..4], &[1, 2, 4, 5]);
    }

    #[test]
    fn a_nan_reading_counts_as_the_worst_stand_and_bad_slots_are_ignored() {
        let mut d = DropOff::new();
        d.record(2, f64::NAN);
        d.record(99, 0.5);
        let order = d.order();
        assert_eq!(order[DROP_SLOTS.len() - 1], 2);
        let mut sorted = order;
        sorted.sort_unstable();
        assert_eq!(sorted, [0, 1, 2, 3, 4, 5]);
    }

    #[test]
    fn the_highest_stand_keeps_the_bottom_below_the_walls() {
        assert!((DropOff::max_stand(0.08, 0.012, 0.03) - 0.038).abs() < 1e-12);
        assert_eq!(DropOff::max_stand(0.02, 0.012, 0.03), 0.0);
    }
}
