//! The hash index of one-word packed states: open addressing with linear
//! probing, each slot holding the key next to its index in 16 bytes.
//!
//! Why not `hashbrown`: its control bytes and its buckets sit in different
//! cache lines, so every probe of a table far larger than the caches costs
//! two misses (the control group, then the bucket), and an insertion writes
//! both lines. Here a probe reads one slot and, mostly, nothing else: four
//! slots share a cache line, and the load factor stays at most 3/4, so a
//! probe sequence mostly ends within its first line or the next (which
//! the hardware fetches in sequence). At most 3/4 rather than 1/2: on
//! csma.3-4 (1.46·10^6 states) that is a table of 2^21 slots rather than
//! 2^22 (32 MiB less to fault in), and the run was no slower. The slot of a key is known
//! before the probe, so [`WordTable::touch`] can fetch it while other work
//! goes on (the explorer touches every successor of a choice before it
//! interns the first).

/// One slot: `key` in the low 64 bits, `index + 1` in the high 64 (0: the
/// slot is empty). A `u128` so that a table of empty slots is a zeroed
/// allocation, which the allocator maps lazily.
type Slot = u128;

/// Asks the processor to fetch the cache line of `x`, without waiting for
/// it (a no-op on targets other than x86_64).
#[inline(always)]
pub(super) fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: `_mm_prefetch` is a hint with no effect on memory or on the
    // program's state, for any address (and this one is a live reference);
    // SSE is part of the x86_64 baseline.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
            (x as *const T).cast(),
        );
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Size of a huge page of the x86_64 and AArch64 Linux kernels (the
/// transparent huge pages of `madvise`).
const HUGE_PAGE: usize = 2 << 20;

/// The zeroed slots of a table. A table of at least [`HUGE_PAGE`] bytes
/// takes its slots from a huge-page-aligned range of a slightly larger
/// zeroed allocation, and asks Linux to back that range with huge pages.
///
/// Why: probes land anywhere in the table, so with 4 KiB pages nearly
/// every probe of a table of tens of MiB also misses the TLB, and filling
/// the table faults in every page once. With 2 MiB pages both go: on
/// csma.3-4 and firewire (deadline 800), whose tables are 32 and 64 MiB,
/// `solve` ran about 5–10 % faster (docs/benchmarks/explore.md). The
/// advice is only that: where the kernel has transparent huge pages off or
/// no huge page free, the slots are ordinary pages and nothing else
/// changes. The padding of one huge page is address space that is never
/// touched (the allocation is zeroed lazily by the allocator), so it is
/// counted by `--max-memory` but not resident.
struct Slots {
    buf: Vec<Slot>,
    /// The first slot in `buf`.
    start: usize,
    /// Number of slots.
    len: usize,
}

impl Slots {
    fn zeroed(len: usize) -> Self {
        let per_page = HUGE_PAGE / std::mem::size_of::<Slot>();
        if len < per_page {
            return Slots {
                buf: vec![0; len],
                start: 0,
                len,
            };
        }
        let buf: Vec<Slot> = vec![0; len + per_page];
        let misalign = buf.as_ptr() as usize % HUGE_PAGE;
        let start = (HUGE_PAGE - misalign) % HUGE_PAGE / std::mem::size_of::<Slot>();
        let slots = Slots { buf, start, len };
        advise_huge_pages(&slots);
        slots
    }
}

/// Asks the kernel to back `slots` with transparent huge pages.
#[cfg(target_os = "linux")]
fn advise_huge_pages(slots: &[Slot]) {
    // SAFETY: `madvise` with `MADV_HUGEPAGE` is advice about how to back a
    // range of this process's memory; it changes neither the contents nor
    // the validity of any memory. The range is inside the live allocation
    // `slots` borrows from. Its result is ignored on purpose: without huge
    // pages the table works the same, only slower.
    unsafe {
        libc::madvise(
            slots.as_ptr() as *mut libc::c_void,
            std::mem::size_of_val(slots),
            libc::MADV_HUGEPAGE,
        );
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge_pages(_: &[Slot]) {}

impl std::ops::Deref for Slots {
    type Target = [Slot];
    #[inline(always)]
    fn deref(&self) -> &[Slot] {
        &self.buf[self.start..self.start + self.len]
    }
}

impl std::ops::DerefMut for Slots {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [Slot] {
        &mut self.buf[self.start..self.start + self.len]
    }
}

/// Slots of a new table (a power of two).
const INITIAL_SLOTS: usize = 1 << 12;

/// A map from one-word packed states to their indices (below `u32::MAX`).
///
/// # Examples (crate-internal)
///
/// ```ignore
/// let mut t = WordTable::new();
/// assert_eq!(t.intern(7, 0, u64::MAX), Ok(0)); // new: gets the offered index
/// assert_eq!(t.intern(7, 1, u64::MAX), Ok(0)); // known: keeps its index
/// assert_eq!(t.find(7), Some(0));
/// ```
pub(super) struct WordTable {
    /// `slots.len()` is a power of two, at least `4/3 · len`.
    slots: Slots,
    /// Number of keys.
    len: usize,
}

/// The slot where the probe sequence of `key` starts, in a table of
/// `mask + 1` slots.
#[inline(always)]
fn home(key: u64, mask: usize) -> usize {
    super::store::hash_state(std::slice::from_ref(&key)) as usize & mask
}

impl WordTable {
    /// An empty table.
    pub(super) fn new() -> Self {
        WordTable {
            slots: Slots::zeroed(INITIAL_SLOTS),
            len: 0,
        }
    }

    /// Number of keys.
    #[cfg(test)]
    fn len(&self) -> usize {
        self.len
    }

    /// Fetches the first slot of `key`'s probe sequence into the cache,
    /// without waiting for it.
    #[inline(always)]
    pub(super) fn touch(&self, key: u64) {
        let mask = self.slots.len() - 1;
        prefetch(&self.slots[home(key, mask)]);
    }

    /// The probe sequence of `key`: `Ok(index)` where it is stored, or
    /// `Err(slot)`, the empty slot that ends the sequence (where it would
    /// go). The table is never full (at most 3/4), so the loop ends.
    #[inline(always)]
    fn probe(&self, key: u64) -> Result<u32, usize> {
        let slots: &[Slot] = &self.slots;
        let mask = slots.len() - 1;
        let mut i = home(key, mask);
        loop {
            let slot = slots[i];
            let stored = (slot >> 64) as u32;
            if stored == 0 {
                return Err(i);
            }
            if slot as u64 == key {
                return Ok(stored - 1);
            }
            i = (i + 1) & mask;
        }
    }

    /// The index of `key`, if it is in the table.
    #[inline]
    pub(super) fn find(&self, key: u64) -> Option<u32> {
        self.probe(key).ok()
    }

    /// The index of `key`; a new key gets index `next`, unless `next`
    /// reaches `limit`, which is `Err(())` (the table is then unchanged).
    /// `next` must be below `u32::MAX`.
    #[inline]
    pub(super) fn intern(&mut self, key: u64, next: u32, limit: u64) -> Result<u32, ()> {
        let mut i = match self.probe(key) {
            Ok(index) => return Ok(index),
            Err(empty) => empty,
        };
        if u64::from(next) >= limit {
            return Err(());
        }
        debug_assert!(next < u32::MAX);
        if 4 * (self.len + 1) > 3 * self.slots.len() {
            self.grow();
            i = self.first_empty(key);
        }
        self.slots[i] = (u128::from(next + 1) << 64) | u128::from(key);
        self.len += 1;
        Ok(next)
    }

    /// Doubles the slots and moves every key to its place in the new ones.
    #[cold]
    #[inline(never)]
    fn grow(&mut self) {
        let bigger = Slots::zeroed(2 * self.slots.len());
        let old = std::mem::replace(&mut self.slots, bigger);
        for slot in old.iter().copied().filter(|&s| s >> 64 != 0) {
            let i = self.first_empty(slot as u64);
            self.slots[i] = slot;
        }
    }

    /// The first empty slot of `key`'s probe sequence, for a key that is
    /// not in the table.
    #[inline]
    fn first_empty(&self, key: u64) -> usize {
        let slots: &[Slot] = &self.slots;
        let mask = slots.len() - 1;
        let mut i = home(key, mask);
        while slots[i] != 0 {
            i = (i + 1) & mask;
        }
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Agrees with a `HashMap` through several growths, on keys that differ
    /// in a few low bits (as packed states do) and on keys that collide in
    /// their low bits, including 0 and `u64::MAX`.
    #[test]
    fn agrees_with_a_hash_map() {
        let mut t = WordTable::new();
        let mut m: HashMap<u64, u32> = HashMap::new();
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut keys = vec![0, u64::MAX, 1 << 63];
        for k in 0..40_000u64 {
            keys.push(k);
            keys.push(k << 20);
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            keys.push(x % 50_000);
        }
        for &k in &keys {
            let next = m.len() as u32;
            let want = *m.entry(k).or_insert(next);
            assert_eq!(t.intern(k, next, u64::MAX), Ok(want), "key {k}");
        }
        assert_eq!(t.len(), m.len());
        assert!(3 * t.slots.len() >= 4 * t.len());
        for (&k, &i) in &m {
            assert_eq!(t.find(k), Some(i));
        }
        assert_eq!(t.find(1 << 40), None);
    }

    /// A new key at the limit is refused and leaves the table as it was;
    /// a known key is still found.
    #[test]
    fn the_limit_refuses_only_new_keys() {
        let mut t = WordTable::new();
        assert_eq!(t.intern(5, 0, 1), Ok(0));
        assert_eq!(t.intern(6, 1, 1), Err(()));
        assert_eq!(t.len(), 1);
        assert_eq!(t.find(6), None);
        assert_eq!(t.intern(5, 1, 1), Ok(0));
    }
}
