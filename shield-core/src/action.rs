//! Actions and sets of actions.

/// The largest number of actions a table may have (one bit per action in an
/// [`ActionSet`]).
pub const MAX_ACTIONS: usize = 32;

/// The index of an action of the model, in `0..num_actions`.
pub type ActionId = u8;

/// A set of actions as a 32-bit mask: bit `a` is set iff action `a` is in the set.
///
/// ```
/// use shield_core::ActionSet;
/// let s = ActionSet::from_bits(0b101);
/// assert!(s.contains(0) && !s.contains(1) && s.contains(2));
/// assert_eq!(s.len(), 2);
/// assert_eq!(s.iter().collect::<Vec<_>>(), vec![0, 2]);
/// ```
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ActionSet(u32);

impl ActionSet {
    /// The empty set.
    pub const EMPTY: ActionSet = ActionSet(0);

    /// The set whose bit mask is `bits`.
    pub const fn from_bits(bits: u32) -> Self {
        ActionSet(bits)
    }

    /// The bit mask of this set.
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// Whether `action` is in the set (false for any `action >= 32`).
    pub const fn contains(self, action: ActionId) -> bool {
        action < 32 && (self.0 >> action) & 1 == 1
    }

    /// Whether the set is empty.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The number of actions in the set.
    pub const fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// This set with `action` added (unchanged for `action >= 32`).
    pub const fn with(self, action: ActionId) -> Self {
        if action < 32 {
            ActionSet(self.0 | (1 << action))
        } else {
            self
        }
    }

    /// The actions of the set in increasing order.
    pub fn iter(self) -> impl Iterator<Item = ActionId> {
        let bits = self.0;
        (0..32u8).filter(move |a| (bits >> a) & 1 == 1)
    }
}

impl core::fmt::Debug for ActionSet {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_set().entries(self.iter()).finish()
    }
}
