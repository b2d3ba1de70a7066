//! Transition probabilities, stored as 2-byte indices into a table of the
//! distinct values.
//!
//! Models have few distinct probabilities: a PRISM command's update
//! probabilities are usually constants, so a grid world with 10^7
//! transitions has three values. Storing an `f64` per transition made the
//! probabilities two thirds of an [`Mdp`](super::Mdp)'s memory (8 of its
//! 12 bytes per transition), and the page faults of filling them a quarter
//! of the explorer's run. [`Probabilities`] keeps each distinct value once
//! and a `u16` per transition (6 bytes per transition with the successor).
//!
//! A model with more than [`TABLE_CAPACITY`] distinct values (a DRN file
//! written by a learner, say) switches to one `f64` per transition once,
//! when the value after the last table slot is pushed; from then on it
//! behaves exactly like a `Vec<f64>`. Values are stored bit for bit either
//! way: what is pushed is what is read back, `-0.0` and NaN payloads
//! included.

use rustc_hash::FxHashMap;
use std::ops::Range;

/// The most distinct values kept in the table (all `u16` indices).
pub const TABLE_CAPACITY: usize = 1 << 16;

/// The probability of each transition, in transition order.
///
/// Reads are `probs[t]` (through [`std::ops::Index`]) or
/// [`Probabilities::range`]; writes append ([`Probabilities::push`],
/// [`Probabilities::push_interned`]) or cut the end
/// ([`Probabilities::truncate`]), which is all a CSR builder needs.
///
/// ```
/// use host_compiler::model::Probabilities;
///
/// let mut p = Probabilities::new();
/// p.push(0.8);
/// p.push(0.1);
/// p.push(0.1);
/// assert_eq!(p[1], 0.1);
/// assert_eq!(p.distinct(), Some(2));
/// assert_eq!(p.range(1..3).sum::<f64>(), 0.2);
/// ```
pub struct Probabilities {
    repr: Repr,
}

/// The table of distinct values. It has a slot for every `u16`, so that
/// `values[i]` with `i: u16` needs no bounds check in the hot loops that
/// read probabilities (value iteration reads one per transition and
/// sweep). It is allocated zeroed, and the allocator maps large zeroed
/// blocks lazily, so only the first page (512 values) is usually
/// resident.
type Table = Box<[f64; TABLE_CAPACITY]>;

enum Repr {
    /// Nothing interned yet, and no table allocated: `Mdp::default()` and
    /// struct-update syntax build and drop many of these, and a 512 KiB
    /// allocation each would be wasted (and would steer the allocator's
    /// thresholds).
    Empty,
    /// `values[index[t]]` is transition `t`'s probability; `lookup` maps a
    /// value's bits to its index. Invariant: `len <= TABLE_CAPACITY` values
    /// are in use, every `index` entry is below `len`, and `lookup` is the
    /// inverse of `values[..len]` (no value twice).
    Table {
        values: Table,
        len: usize,
        index: Vec<u16>,
        lookup: FxHashMap<u64, u16>,
    },
    /// One value per transition, after the table overflowed.
    Raw(Vec<f64>),
}

/// A value already looked up in the table, for appending it many times
/// without hashing ([`Probabilities::intern`]). Valid only for the
/// [`Probabilities`] that made it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interned {
    value: f64,
    /// The value's table index, or `None` if the table was full.
    index: Option<u16>,
}

impl Interned {
    /// The probability.
    pub fn value(self) -> f64 {
        self.value
    }
}

/// Handles of values recently interned by one [`Probabilities`], for
/// [`Probabilities::push_cached`]; use one cache with one object only
/// (handles stay valid for the life of the object that made them).
#[derive(Debug, Default)]
pub struct InternCache {
    /// Direct-mapped: a value's bits and its handle.
    slots: [Option<(u64, Interned)>; 16],
}

/// A zeroed table.
fn zeroed_table() -> Table {
    // `vec![0.0; n]` asks the allocator for zeroed memory (no writes).
    let v = vec![0.0f64; TABLE_CAPACITY].into_boxed_slice();
    match v.try_into() {
        Ok(t) => t,
        // The slice has exactly `TABLE_CAPACITY` elements.
        Err(_) => unreachable!("a table of TABLE_CAPACITY values"),
    }
}

/// An empty table representation with room for `n` indices.
fn table_with_capacity(n: usize) -> Repr {
    Repr::Table {
        values: zeroed_table(),
        len: 0,
        index: Vec::with_capacity(n),
        lookup: FxHashMap::default(),
    }
}

/// Copies only the values in use (a derived `Clone` would copy, and so
/// fault in, the whole 512 KiB table).
impl Clone for Probabilities {
    fn clone(&self) -> Self {
        let repr = match &self.repr {
            Repr::Empty => Repr::Empty,
            Repr::Table {
                values,
                len,
                index,
                lookup,
            } => {
                let mut copy = zeroed_table();
                copy[..*len].copy_from_slice(&values[..*len]);
                Repr::Table {
                    values: copy,
                    len: *len,
                    index: index.clone(),
                    lookup: lookup.clone(),
                }
            }
            Repr::Raw(v) => Repr::Raw(v.clone()),
        };
        Probabilities { repr }
    }
}

impl Default for Probabilities {
    fn default() -> Self {
        Self::new()
    }
}

impl Probabilities {
    /// No transitions (allocates nothing).
    pub fn new() -> Self {
        Probabilities { repr: Repr::Empty }
    }

    /// No transitions, with room for `n` before reallocating.
    pub fn with_capacity(n: usize) -> Self {
        Probabilities {
            repr: table_with_capacity(n),
        }
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        match &self.repr {
            Repr::Empty => 0,
            Repr::Table { index, .. } => index.len(),
            Repr::Raw(v) => v.len(),
        }
    }

    /// Whether there are no transitions.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The probability of transition `t`, or `None` past the end.
    #[inline]
    pub fn get(&self, t: usize) -> Option<f64> {
        match &self.repr {
            Repr::Empty => None,
            Repr::Table { values, index, .. } => index.get(t).map(|&i| values[i as usize]),
            Repr::Raw(v) => v.get(t).copied(),
        }
    }

    /// Appends `p`.
    #[inline]
    pub fn push(&mut self, p: f64) {
        let h = self.intern(p);
        self.push_interned(h);
    }

    /// Looks `p` up in the table (adding it), for [`Self::push_interned`].
    /// A handle stays valid for the life of `self`: the table only grows,
    /// and when it overflows, the handle still carries its value.
    pub fn intern(&mut self, p: f64) -> Interned {
        if let Repr::Empty = self.repr {
            self.repr = table_with_capacity(0);
        }
        if let Repr::Table {
            values,
            len,
            lookup,
            ..
        } = &mut self.repr
        {
            let next = *len;
            if let Some(&i) = lookup.get(&p.to_bits()) {
                return Interned {
                    value: p,
                    index: Some(i),
                };
            }
            if next < TABLE_CAPACITY {
                // `next < 2^16`, so it fits.
                let i = next as u16;
                values[next] = p;
                *len += 1;
                lookup.insert(p.to_bits(), i);
                return Interned {
                    value: p,
                    index: Some(i),
                };
            }
        }
        Interned {
            value: p,
            index: None,
        }
    }

    /// Appends an interned value: one `u16` store while the table holds,
    /// no hashing.
    #[inline]
    pub fn push_interned(&mut self, h: Interned) {
        match (&mut self.repr, h.index) {
            (Repr::Table { index, .. }, Some(i)) => index.push(i),
            (Repr::Raw(v), _) => v.push(h.value),
            _ => self.push_interned_cold(h),
        }
    }

    /// The rare cases of [`Self::push_interned`], out of line so that the
    /// common one inlines into the explorer's loop: a handle not from this
    /// object (nothing was interned here yet), or the first value after
    /// the table filled up.
    #[cold]
    #[inline(never)]
    fn push_interned_cold(&mut self, h: Interned) {
        if let Repr::Empty = self.repr {
            return self.push(h.value);
        }
        self.switch_to_raw();
        if let Repr::Raw(v) = &mut self.repr {
            v.push(h.value);
        }
    }

    /// Switches to one `f64` per transition (the table is full).
    fn switch_to_raw(&mut self) {
        if let Repr::Table { values, index, .. } = &self.repr {
            let mut raw = Vec::with_capacity(index.capacity().max(index.len() + 1));
            raw.extend(index.iter().map(|&i| values[i as usize]));
            self.repr = Repr::Raw(raw);
        }
    }

    /// No transitions, and one `f64` per transition from the start (no
    /// table): a handle [`Self::intern`]ed by any object may be pushed
    /// ([`Self::push_interned`] appends its value). For a block of
    /// transitions built apart and copied back with
    /// [`Self::push_cached`].
    pub fn raw() -> Probabilities {
        Probabilities {
            repr: Repr::Raw(Vec::new()),
        }
    }

    /// Removes every transition, keeping the table and the allocation.
    pub fn clear(&mut self) {
        self.truncate(0);
    }

    /// Appends `p` as [`Self::push`] does, looking it up in `cache` first
    /// (a few values this object interned before), so that a run of
    /// recurring values is appended without hashing.
    #[inline]
    pub fn push_cached(&mut self, p: f64, cache: &mut InternCache) {
        let bits = p.to_bits();
        // A multiplicative hash of all the bits: probabilities differ
        // mostly in the high mantissa bits.
        let k = (bits.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 60) as usize;
        let h = match cache.slots[k] {
            Some((b, h)) if b == bits => h,
            _ => {
                let h = self.intern(p);
                cache.slots[k] = Some((bits, h));
                h
            }
        };
        self.push_interned(h);
    }

    /// Room for `n` more transitions.
    pub fn reserve(&mut self, n: usize) {
        match &mut self.repr {
            Repr::Empty => self.repr = table_with_capacity(n),
            Repr::Table { index, .. } => index.reserve(n),
            Repr::Raw(v) => v.reserve(n),
        }
    }

    /// Appends the probabilities of `other`, in order, as
    /// [`Self::push`] of each would: a value is interned here when it
    /// first occurs (so the table's order is the order of first
    /// occurrence, as if one object had seen every value), and each of
    /// `other`'s distinct values is looked up once.
    pub fn append(&mut self, other: &Probabilities) {
        match &other.repr {
            Repr::Empty => {}
            Repr::Raw(v) => {
                for &p in v {
                    self.push(p);
                }
            }
            Repr::Table {
                values, len, index, ..
            } => {
                let mut here: Vec<Option<Interned>> = vec![None; *len];
                for &i in index {
                    let h = match here[i as usize] {
                        Some(h) => h,
                        None => {
                            let h = self.intern(values[i as usize]);
                            here[i as usize] = Some(h);
                            h
                        }
                    };
                    self.push_interned(h);
                }
            }
        }
    }

    /// Keeps the first `len` transitions (no effect if there are fewer).
    /// The table keeps its values.
    pub fn truncate(&mut self, len: usize) {
        match &mut self.repr {
            Repr::Empty => {}
            Repr::Table { index, .. } => index.truncate(len),
            Repr::Raw(v) => v.truncate(len),
        }
    }

    /// The probabilities of the transitions in `r`, in order.
    ///
    /// # Panics
    /// If `r` is not within `0..self.len()`, as slicing does.
    #[inline]
    pub fn range(&self, r: Range<usize>) -> RangeIter<'_> {
        match &self.repr {
            Repr::Empty => RangeIter::Raw([][r].iter()),
            Repr::Table { values, index, .. } => RangeIter::Table {
                values,
                index: index[r].iter(),
            },
            Repr::Raw(v) => RangeIter::Raw(v[r].iter()),
        }
    }

    /// All probabilities, in transition order.
    pub fn iter(&self) -> RangeIter<'_> {
        self.range(0..self.len())
    }

    /// The storage itself, for loops that read many probabilities and
    /// want to resolve the representation once, outside the loop.
    #[inline]
    pub fn view(&self) -> ProbView<'_> {
        match &self.repr {
            Repr::Empty => ProbView::Raw(&[]),
            Repr::Table { values, index, .. } => ProbView::Table { values, index },
            Repr::Raw(v) => ProbView::Raw(v),
        }
    }

    /// Number of distinct values while they are kept in a table; `None`
    /// after the switch to one value per transition.
    pub fn distinct(&self) -> Option<usize> {
        match &self.repr {
            Repr::Empty => Some(0),
            Repr::Table { len, .. } => Some(*len),
            Repr::Raw(_) => None,
        }
    }
}

/// The storage of [`Probabilities`] ([`Probabilities::view`]): transition
/// `t`'s probability is `values[index[t]]` or `raw[t]`.
#[derive(Clone, Copy)]
pub enum ProbView<'a> {
    /// Indices into the table of distinct values (a slot per `u16`, so
    /// indexing it with one needs no bounds check; slots not in use hold
    /// 0).
    Table {
        /// The distinct values.
        values: &'a [f64; TABLE_CAPACITY],
        /// One index per transition.
        index: &'a [u16],
    },
    /// One value per transition.
    Raw(&'a [f64]),
}

/// Iterator over the probabilities of a transition range
/// ([`Probabilities::range`]).
#[derive(Clone)]
pub enum RangeIter<'a> {
    /// Indices into the value table.
    Table {
        /// The distinct values.
        values: &'a [f64; TABLE_CAPACITY],
        /// The range's indices.
        index: std::slice::Iter<'a, u16>,
    },
    /// One value per transition.
    Raw(std::slice::Iter<'a, f64>),
}

impl Iterator for RangeIter<'_> {
    type Item = f64;

    #[inline]
    fn next(&mut self) -> Option<f64> {
        match self {
            RangeIter::Table { values, index } => index.next().map(|&i| values[i as usize]),
            RangeIter::Raw(v) => v.next().copied(),
        }
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        match self {
            RangeIter::Table { index, .. } => index.size_hint(),
            RangeIter::Raw(v) => v.size_hint(),
        }
    }
}

impl ExactSizeIterator for RangeIter<'_> {}

impl std::ops::Index<usize> for Probabilities {
    type Output = f64;

    /// The probability of transition `t`.
    ///
    /// # Panics
    /// If `t >= self.len()`, as slice indexing does.
    #[inline]
    fn index(&self, t: usize) -> &f64 {
        match &self.repr {
            Repr::Empty => &[][t],
            Repr::Table { values, index, .. } => &values[index[t] as usize],
            Repr::Raw(v) => &v[t],
        }
    }
}

/// The values as a list, as a `Vec<f64>` prints (however they are stored).
impl std::fmt::Debug for Probabilities {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

/// Equal when the sequences are equal bit for bit (so the relation is
/// reflexive even with NaN), however they are stored.
impl PartialEq for Probabilities {
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len()
            && self
                .iter()
                .zip(other.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

impl Extend<f64> for Probabilities {
    fn extend<I: IntoIterator<Item = f64>>(&mut self, iter: I) {
        for p in iter {
            self.push(p);
        }
    }
}

impl FromIterator<f64> for Probabilities {
    fn from_iter<I: IntoIterator<Item = f64>>(iter: I) -> Self {
        let mut p = Probabilities::new();
        p.extend(iter);
        p
    }
}

impl From<Vec<f64>> for Probabilities {
    fn from(v: Vec<f64>) -> Self {
        v.into_iter().collect()
    }
}

impl From<&[f64]> for Probabilities {
    fn from(v: &[f64]) -> Self {
        v.iter().copied().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_come_back_bit_for_bit() {
        let xs = [0.5, -0.0, 0.0, f64::NAN, 1e-300, 0.5, 0.1 + 0.2];
        let p: Probabilities = xs.iter().copied().collect();
        assert_eq!(p.len(), xs.len());
        for (t, &x) in xs.iter().enumerate() {
            assert_eq!(p[t].to_bits(), x.to_bits());
            assert_eq!(p.get(t).map(f64::to_bits), Some(x.to_bits()));
        }
        assert_eq!(p.get(xs.len()), None);
        // -0.0 and 0.0 are different bit patterns: 6 distinct values.
        assert_eq!(p.distinct(), Some(6));
        assert_eq!(p, p.clone());
    }

    #[test]
    fn overflow_switches_to_raw_and_keeps_every_value() {
        let n = TABLE_CAPACITY + 10;
        let value = |t: usize| 1.0 / (t as f64 + 2.0);
        let mut p = Probabilities::with_capacity(4);
        let early = p.intern(0.25);
        for t in 0..n {
            p.push(value(t));
        }
        assert_eq!(p.distinct(), None);
        assert!(matches!(p.view(), ProbView::Raw(v) if v.len() == n));
        // A handle made while the table held still appends its value.
        p.push_interned(early);
        assert_eq!(p.len(), n + 1);
        for t in 0..n {
            assert_eq!(p[t], value(t));
        }
        assert_eq!(p[n], 0.25);
        let table: Probabilities = (0..n).map(value).chain([0.25]).collect();
        assert_eq!(p, table);
        p.truncate(3);
        assert_eq!(p.iter().collect::<Vec<_>>(), [0.5, 1.0 / 3.0, 0.25]);
    }

    #[test]
    fn the_last_table_slot_is_used_before_switching() {
        let mut p: Probabilities = (0..TABLE_CAPACITY).map(|t| t as f64).collect();
        assert_eq!(p.distinct(), Some(TABLE_CAPACITY));
        // A value already in the table does not switch.
        p.push(7.0);
        assert_eq!(p.distinct(), Some(TABLE_CAPACITY));
        p.push(-1.0);
        assert_eq!(p.distinct(), None);
        assert_eq!(p[TABLE_CAPACITY], 7.0);
        assert_eq!(p[TABLE_CAPACITY + 1], -1.0);
    }

    #[test]
    fn empty_probabilities_allocate_nothing_and_behave_as_empty() {
        let mut p = Probabilities::new();
        assert!(p.is_empty());
        assert_eq!(p.get(0), None);
        assert_eq!(p.iter().count(), 0);
        assert_eq!(p.distinct(), Some(0));
        assert!(matches!(p.view(), ProbView::Raw([])));
        assert_eq!(p, Probabilities::with_capacity(8));
        p.truncate(0);
        p.push(0.5);
        assert_eq!(p[0], 0.5);
        assert_eq!(p.distinct(), Some(1));
    }

    #[test]
    fn truncate_and_ranges() {
        let mut p = Probabilities::from(vec![0.75, 0.25, 1.0]);
        assert_eq!(p.range(0..2).len(), 2);
        assert_eq!(p.range(0..2).sum::<f64>(), 1.0);
        p.truncate(1);
        p.push(0.25);
        assert_eq!(p, Probabilities::from(&[0.75, 0.25][..]));
        assert_ne!(p, Probabilities::from(vec![0.75]));
        assert_eq!(p.distinct(), Some(3));
    }
}
