//! The state store of the PRISM explorer: packed states back to back,
//! their index (a dense mixed-radix slot vector for small spaces, a hash
//! table otherwise), and the cache of the successors already looked up
//! from the current state.

use hashbrown::HashTable;

use super::word_table::WordTable;

use super::super::compile::Program;

/// Largest number of slots of a [`Index::Dense`] index (128 MiB of address
/// space). The slot vector is zero-initialised, which the allocator serves
/// with lazily mapped zero pages, so only the pages holding reached
/// valuations become resident; above this bound the hash table is used.
pub(super) const DENSE_MAX_SLOTS: u64 = 1 << 25;

/// One digit of the mixed-radix number of a state: the packed field of one
/// variable (its value minus the low bound) times the product of the
/// ranges of the variables before it.
#[derive(Clone, Copy)]
pub(super) struct Digit {
    pub(super) word: u32,
    pub(super) shift: u32,
    pub(super) mask: u64,
    pub(super) stride: usize,
}

/// The mixed-radix number of packed state `s`.
#[inline]
pub(super) fn slot_number(digits: &[Digit], s: &[u64]) -> usize {
    digits
        .iter()
        .map(|d| ((s[d.word as usize] >> d.shift) & d.mask) as usize * d.stride)
        .sum()
}

/// How an explored state's index is found from its packed words.
pub(super) enum Index {
    /// Every valuation of the variables has its own slot (its mixed-radix
    /// number over the variables' ranges), holding `index + 1` of the
    /// state, or 0 while it is unreached. No hashing and no key
    /// comparison, and states that differ in one variable by one step sit
    /// next to each other, so BFS neighbours share cache lines.
    Dense {
        digits: Vec<Digit>,
        slots: Vec<u32>,
        /// Per variable (declaration order), the stride of its digit, 0
        /// for a variable with one value (it has no digit).
        strides: Vec<usize>,
    },
    /// One-word states, kept in the table next to their index, saving the
    /// second cache miss into `data` (see [`WordTable`]).
    Hash1(WordTable),
    /// Longer states: the table holds indices and keys are compared
    /// against `data`.
    Hash(HashTable<u32>),
}

/// The set of explored states: the packed states back to back in `data`
/// (in index order, which is the BFS order) and an [`Index`].
pub(super) struct StateStore {
    pub(super) words: usize,
    pub(super) data: Vec<u64>,
    pub(super) index: Index,
    pub(super) len: u32,
}

/// Appends packed state `s` to `data`. One-word states (the common case)
/// are pushed directly: `extend_from_slice` of a slice of unknown length
/// calls `memcpy`, which costs more than the copy.
#[inline(always)]
pub(super) fn push_words(data: &mut Vec<u64>, s: &[u64]) {
    if let [w] = s {
        data.push(*w);
    } else {
        data.extend_from_slice(s);
    }
}

/// Copies packed state `src` into `dst` (same length), without `memcpy`
/// for one word.
#[inline(always)]
pub(super) fn copy_words(dst: &mut [u64], src: &[u64]) {
    if let ([d], [s]) = (&mut *dst, src) {
        *d = *s;
    } else {
        dst.copy_from_slice(src);
    }
}

/// Hash of a packed state: a folded 64x64->128-bit multiply per word (the
/// mixing step of foldhash). Packed states differ mostly in a few low bits
/// of each variable, so the hash must spread every input bit over both the
/// low bits (bucket) and the high bits (tag) that hashbrown uses.
#[inline]
pub(super) fn hash_state(s: &[u64]) -> u64 {
    const K: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut h: u64 = 0x243F_6A88_85A3_08D3;
    for &w in s {
        let m = u128::from(h ^ w) * u128::from(K);
        h = (m as u64) ^ ((m >> 64) as u64);
    }
    h
}

impl StateStore {
    /// A store for the states of `prog`: dense when the product of the
    /// variables' ranges is at most `dense_max` (normally
    /// [`DENSE_MAX_SLOTS`]), hashed otherwise.
    pub(super) fn new(prog: &Program, dense_max: u64) -> Self {
        let mut digits = Vec::with_capacity(prog.vars.len());
        let mut strides = Vec::with_capacity(prog.vars.len());
        let mut slots: Option<u64> = Some(1);
        for v in &prog.vars {
            let radix = (v.high - v.low) as u64 + 1;
            let mut var_stride = 0;
            if let Some(stride) = slots {
                if radix > 1 {
                    digits.push(Digit {
                        word: v.vref.word,
                        shift: v.vref.shift,
                        mask: v.vref.mask,
                        stride: stride as usize,
                    });
                    var_stride = stride as usize;
                }
            }
            strides.push(var_stride);
            slots = slots
                .and_then(|s| s.checked_mul(radix))
                .filter(|&s| s <= dense_max);
        }
        let index = match slots {
            Some(n) => Index::Dense {
                digits,
                slots: vec![0; n as usize],
                strides,
            },
            None if prog.words == 1 => Index::Hash1(WordTable::new()),
            None => Index::Hash(HashTable::new()),
        };
        StateStore {
            words: prog.words,
            data: Vec::new(),
            index,
            len: 0,
        }
    }

    /// An empty store holding nothing, to stand in for the real one while
    /// that is shared with the workers of a round.
    pub(super) fn placeholder(words: usize) -> Self {
        StateStore {
            words,
            data: Vec::new(),
            index: Index::Hash(HashTable::new()),
            len: 0,
        }
    }

    /// Whether the index is dense (lookups are a few shifts and one load,
    /// cheaper than any cache in front of them).
    pub(super) fn is_dense(&self) -> bool {
        matches!(self.index, Index::Dense { .. })
    }

    /// The dense slot of `s` (its mixed-radix number); 0 for a hashed
    /// index.
    #[inline]
    pub(super) fn slot(&self, s: &[u64]) -> usize {
        match &self.index {
            Index::Dense { digits, .. } => slot_number(digits, s),
            _ => 0,
        }
    }

    /// How much the dense slot of a state grows per unit of the field of
    /// variable `var`; 0 for a hashed index.
    pub(super) fn stride(&self, var: u32) -> usize {
        match &self.index {
            Index::Dense { strides, .. } => strides[var as usize],
            _ => 0,
        }
    }

    /// Loads dense slot `k` (or, for one-word states in a hashed index,
    /// the first table slot of `s`) without using it. Called for all
    /// successors of a choice before any is interned, so their (possibly
    /// missing) cache lines are fetched in parallel rather than one miss
    /// after the other; the interning loop then hits the cache. A no-op for
    /// longer states.
    #[inline]
    pub(super) fn touch_slot(&self, k: usize, s: &[u64]) {
        match &self.index {
            Index::Dense { slots, .. } => {
                if let Some(slot) = slots.get(k) {
                    super::word_table::prefetch(slot);
                }
            }
            Index::Hash1(table) => table.touch(s[0]),
            Index::Hash(_) => {}
        }
    }

    /// [`Self::intern`] of `s` whose dense slot `k` is already known (the
    /// explorer derives it from the current state's slot and the changed
    /// fields); the same as `intern` for a hashed index.
    #[inline]
    pub(super) fn intern_slot(&mut self, k: usize, s: &[u64], limit: u64) -> Result<u32, ()> {
        let next = self.len;
        let Index::Dense { digits, slots, .. } = &mut self.index else {
            return self.intern(s, limit);
        };
        debug_assert_eq!(k, slot_number(digits, s), "incremental slot of {s:?}");
        let slot = &mut slots[k];
        if *slot != 0 {
            return Ok(*slot - 1);
        }
        if u64::from(next) >= limit {
            return Err(());
        }
        // `limit < u32::MAX`, so `next + 1` does not overflow.
        *slot = next + 1;
        push_words(&mut self.data, s);
        self.len += 1;
        Ok(next)
    }

    pub(super) fn state(&self, i: u32) -> &[u64] {
        let start = i as usize * self.words;
        &self.data[start..start + self.words]
    }

    /// The index of `s`, adding it if new; `Err(())` when the limit is hit.
    /// One probe of the index either way.
    #[inline]
    pub(super) fn intern(&mut self, s: &[u64], limit: u64) -> Result<u32, ()> {
        let next = self.len;
        match &mut self.index {
            Index::Dense { digits, .. } => {
                // In range: every field holds `value - low` of a value that
                // was checked against the variable's bounds when written, so
                // each digit is below its radix.
                let k = slot_number(digits, s);
                return self.intern_slot(k, s, limit);
            }
            Index::Hash1(table) => {
                let i = table.intern(s[0], next, limit)?;
                if i != next {
                    return Ok(i);
                }
                self.data.push(s[0]);
            }
            Index::Hash(table) => {
                let (w, data) = (self.words, &self.data);
                match table.entry(
                    hash_state(s),
                    |&i| &data[i as usize * w..i as usize * w + w] == s,
                    |&j| hash_state(&data[j as usize * w..j as usize * w + w]),
                ) {
                    hashbrown::hash_table::Entry::Occupied(o) => return Ok(*o.get()),
                    hashbrown::hash_table::Entry::Vacant(v) => {
                        if u64::from(next) >= limit {
                            return Err(());
                        }
                        v.insert(next);
                    }
                }
                push_words(&mut self.data, s);
            }
        }
        self.len += 1;
        Ok(next)
    }
}

impl StateStore {
    /// The index of `s` if it is stored (no insertion).
    #[inline]
    pub(super) fn find(&self, s: &[u64]) -> Option<u32> {
        match &self.index {
            Index::Dense { digits, slots, .. } => {
                let v = slots[slot_number(digits, s)];
                v.checked_sub(1)
            }
            Index::Hash1(table) => table.find(s[0]),
            Index::Hash(table) => {
                let (w, data) = (self.words, &self.data);
                table
                    .find(hash_state(s), |&i| {
                        &data[i as usize * w..i as usize * w + w] == s
                    })
                    .copied()
            }
        }
    }

    /// [`Self::find`] of `s` whose dense slot `k` is known (see
    /// [`Self::intern_slot`]).
    #[inline]
    pub(super) fn find_slot(&self, k: usize, s: &[u64]) -> Option<u32> {
        match &self.index {
            Index::Dense { slots, .. } => slots[k].checked_sub(1),
            _ => self.find(s),
        }
    }
}

/// Where the explorer's choice generation interns successors: the
/// [`StateStore`] itself (the sequential BFS), or an [`Overlay`] on a
/// read-only store (a worker of the parallel BFS). The methods are those
/// of [`StateStore`] of the same names.
pub(super) trait Interner {
    /// See [`StateStore::is_dense`].
    fn is_dense(&self) -> bool;
    /// See [`StateStore::touch_slot`].
    fn touch_slot(&self, k: usize, s: &[u64]);
    /// See [`StateStore::intern_slot`].
    fn intern_slot(&mut self, k: usize, s: &[u64], limit: u64) -> Result<u32, ()>;
    /// See [`StateStore::intern`].
    fn intern(&mut self, s: &[u64], limit: u64) -> Result<u32, ()>;
}

impl Interner for StateStore {
    #[inline(always)]
    fn is_dense(&self) -> bool {
        StateStore::is_dense(self)
    }
    #[inline(always)]
    fn touch_slot(&self, k: usize, s: &[u64]) {
        StateStore::touch_slot(self, k, s)
    }
    #[inline(always)]
    fn intern_slot(&mut self, k: usize, s: &[u64], limit: u64) -> Result<u32, ()> {
        StateStore::intern_slot(self, k, s, limit)
    }
    #[inline(always)]
    fn intern(&mut self, s: &[u64], limit: u64) -> Result<u32, ()> {
        StateStore::intern(self, s, limit)
    }
}

/// The states a worker of the parallel BFS found that are not in the
/// store it reads, in the order it first looked them up: the `k`-th has
/// the *provisional* index `store.len + k`. Kept from round to round (the
/// allocations are reused).
#[derive(Default)]
pub(super) struct NewStates {
    /// The states back to back.
    pub(super) data: Vec<u64>,
    /// Their numbers `k`, keyed by the state.
    table: HashTable<u32>,
}

impl NewStates {
    /// Number of states.
    pub(super) fn len(&self) -> u32 {
        self.table.len() as u32
    }

    /// Removes every state, keeping the allocations.
    pub(super) fn clear(&mut self) {
        self.data.clear();
        self.table.clear();
    }
}

/// A [`StateStore`] that is not written (`base`, shared by the workers of
/// one round of the parallel BFS) plus the worker's [`NewStates`]: a state
/// of `base` has its own index, a new one its provisional index. The
/// calling thread later interns the new states in their order, which
/// gives their final indices (see `parallel` in the parent module).
pub(super) struct Overlay<'s> {
    pub(super) base: &'s StateStore,
    pub(super) new: &'s mut NewStates,
}

impl Overlay<'_> {
    /// The provisional index of `s`, which is not in `base`, adding it if
    /// new; `Err(())` when `base` and the new states reach `limit` (the
    /// final count can only be higher, and the calling thread checks the
    /// limit exactly).
    #[cold]
    #[inline(never)]
    fn local(&mut self, s: &[u64], limit: u64) -> Result<u32, ()> {
        let (w, first) = (self.base.words, self.base.len);
        let new = &mut *self.new;
        let next = new.table.len() as u32;
        let data = &new.data;
        match new.table.entry(
            hash_state(s),
            // One word (the common case) without `memcmp`.
            |&k| match s {
                [x] => data[k as usize] == *x,
                _ => &data[k as usize * w..k as usize * w + w] == s,
            },
            |&k| hash_state(&data[k as usize * w..k as usize * w + w]),
        ) {
            hashbrown::hash_table::Entry::Occupied(o) => Ok(first + *o.get()),
            hashbrown::hash_table::Entry::Vacant(v) => {
                if u64::from(first) + u64::from(next) >= limit {
                    return Err(());
                }
                v.insert(next);
                push_words(&mut new.data, s);
                Ok(first + next)
            }
        }
    }
}

impl Interner for Overlay<'_> {
    #[inline(always)]
    fn is_dense(&self) -> bool {
        self.base.is_dense()
    }
    #[inline(always)]
    fn touch_slot(&self, k: usize, s: &[u64]) {
        self.base.touch_slot(k, s)
    }
    #[inline(always)]
    fn intern_slot(&mut self, k: usize, s: &[u64], limit: u64) -> Result<u32, ()> {
        match self.base.find_slot(k, s) {
            Some(i) => Ok(i),
            None => self.local(s, limit),
        }
    }
    #[inline(always)]
    fn intern(&mut self, s: &[u64], limit: u64) -> Result<u32, ()> {
        match self.base.find(s) {
            Some(i) => Ok(i),
            None => self.local(s, limit),
        }
    }
}

/// Successors already looked up from the current state: most models
/// reach the same few states through several updates (e.g. moves into a
/// wall), and a short linear scan is cheaper than a hash-table probe.
#[derive(Default)]
pub(super) struct RecentSuccessors {
    /// Whether the cache is used at all.
    pub(super) enabled: bool,
    pub(super) states: Vec<u64>,
    pub(super) index: Vec<u32>,
}

/// The index of successor `s`: from `recent` when it is enabled and knows
/// `s`, otherwise interned into `store` (and remembered); `Err(())` when the
/// state limit is hit.
#[inline]
pub(super) fn lookup<S: Interner>(
    store: &mut S,
    recent: &mut RecentSuccessors,
    s: &[u64],
    limit: u64,
) -> Result<u32, ()> {
    if recent.enabled {
        if let Some(i) = recent.find(s) {
            return Ok(i);
        }
    }
    let i = store.intern(s, limit)?;
    if recent.enabled {
        recent.add(s, i);
    }
    Ok(i)
}

/// How many successors of one state [`RecentSuccessors`] remembers.
pub(super) const RECENT: usize = 16;

impl RecentSuccessors {
    pub(super) fn clear(&mut self) {
        self.states.clear();
        self.index.clear();
    }

    #[inline]
    pub(super) fn find(&self, s: &[u64]) -> Option<u32> {
        let w = s.len();
        if w == 1 {
            return self
                .states
                .iter()
                .position(|&x| x == s[0])
                .map(|k| self.index[k]);
        }
        self.states
            .chunks_exact(w)
            .position(|x| x == s)
            .map(|k| self.index[k])
    }

    #[inline]
    pub(super) fn add(&mut self, s: &[u64], i: u32) {
        if self.index.len() < RECENT {
            self.states.extend_from_slice(s);
            self.index.push(i);
        }
    }
}

/// The index of successor `s` (dense slot `slot`), added if new: through
/// the dense index, or the recent successors and the hash table.
#[inline(always)]
pub(super) fn intern_successor<S: Interner>(
    store: &mut S,
    recent: &mut RecentSuccessors,
    slot: usize,
    s: &[u64],
    limit: u64,
) -> Result<u32, ()> {
    if store.is_dense() {
        store.intern_slot(slot, s, limit)
    } else {
        lookup(store, recent, s, limit)
    }
}
