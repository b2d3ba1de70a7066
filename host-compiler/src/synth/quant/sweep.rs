//! The sweeps of interval iteration: the undecided states cut into at
//! most two blocks, each a Gauss–Seidel pass, on one or two threads
//! (chosen by timing, never changing the result).

use super::*;

/// From this many undecided states on, each sweep is split into two blocks
/// (see [`Sweep`]); below it a sweep takes well under a millisecond and
/// one block on the calling thread is best. Whether the two blocks then run
/// on two threads or one after the other is decided by timing
/// ([`ThreadChoice`]), since it depends on whether the second core is free:
/// on an idle 2-core machine two threads were 1.8× faster per state and
/// sweep at 3·10^5 states, on the shared machine at load 10 they were
/// 1.7× slower at 4·10^4 (`docs/benchmarks/synth.md`).
pub(super) const PARALLEL_MIN_MAYBE: usize = 1 << 15;

/// Interval iteration over the undecided states, on one or two threads.
///
/// The undecided states (in descending order) are cut into at most two
/// blocks of consecutive ids, one per thread. A sweep writes `next` from
/// `cur`: each block is Gauss–Seidel on its own states (it reads the values
/// it has already updated in this sweep) and reads the other block's values
/// of the previous sweep from `cur`. With one block this is exactly the
/// in-place Gauss–Seidel sweep; with two it is still a monotone chaotic
/// iteration (every value read is a valid bound from this or the previous
/// sweep, and every update is clamped against the state's previous bound),
/// so the soundness argument of the module docs holds unchanged. The split
/// depends only on the input (always two blocks from
/// [`PARALLEL_MIN_MAYBE`] on, whatever the core count), and each block
/// reads the other's values from `cur` whether the two run concurrently or
/// one after the other, so results are reproducible and do not depend on
/// the thread choice. A sweep that changes nothing is a fixed point of the
/// combined update, as in the sequential case.
pub(super) struct Sweep<'a> {
    /// The blocks: `(first owned id, states)`; a block owns ids from its
    /// first up to the next block's (descending: block 0 owns the top).
    pub(super) blocks: Vec<(usize, &'a [usize])>,
    pub(super) cur: (Vec<f64>, Vec<f64>),
    pub(super) next: (Vec<f64>, Vec<f64>),
    pub(super) threads: ThreadChoice,
}

/// Whether the two blocks of a sweep run on two threads: measured, not
/// guessed. The first sweep runs on two threads (it also warms the caches),
/// the second on one, and from then on the faster mode is used, with the
/// other one re-timed every [`ThreadChoice::REPROBE`] sweeps in case the
/// load changed. Every sweep does the same work (all undecided states), so
/// their wall times compare directly.
#[derive(Debug, Default)]
pub(super) struct ThreadChoice {
    /// Latest wall time of a sweep on one thread (`[0]`) and two (`[1]`).
    pub(super) seen: [Option<std::time::Duration>; 2],
    /// The faster mode so far.
    pub(super) parallel: bool,
    /// Sweeps timed so far.
    pub(super) sweeps: u32,
    /// Sweeps that ran on two threads.
    pub(super) parallel_sweeps: u64,
    /// A fixed mode instead of timing (for the test that both give the
    /// same values).
    #[cfg(test)]
    pub(super) forced: Option<bool>,
}

impl ThreadChoice {
    /// Sweeps between two timings of the mode not in use.
    pub(super) const REPROBE: u32 = 64;

    /// The mode of the next sweep.
    pub(super) fn next_parallel(&self) -> bool {
        #[cfg(test)]
        if let Some(f) = self.forced {
            return f;
        }
        match self.seen {
            [_, None] => true,
            [None, _] => false,
            _ if self.sweeps.is_multiple_of(Self::REPROBE) => !self.parallel,
            _ => self.parallel,
        }
    }

    /// Records the wall time of a sweep in mode `parallel`.
    pub(super) fn record(&mut self, parallel: bool, took: std::time::Duration) {
        self.seen[parallel as usize] = Some(took);
        self.sweeps += 1;
        self.parallel_sweeps += parallel as u64;
        if let [Some(one), Some(two)] = self.seen {
            self.parallel = two < one;
        }
    }
}

impl<'a> Sweep<'a> {
    pub(super) fn new(maybe: &'a [usize], lo: &[f64], hi: &[f64]) -> Self {
        let blocks = if maybe.len() >= PARALLEL_MIN_MAYBE {
            let (a, b) = maybe.split_at(maybe.len() / 2);
            // `a` holds the larger ids; it owns everything from its smallest.
            vec![(a[a.len() - 1], a), (0, b)]
        } else {
            vec![(0, maybe)]
        };
        Sweep {
            blocks,
            cur: (lo.to_vec(), hi.to_vec()),
            next: (lo.to_vec(), hi.to_vec()),
            threads: ThreadChoice::default(),
        }
    }

    /// One sweep; returns the largest gap and whether any bound moved.
    pub(super) fn run(
        &mut self,
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
    ) -> (f64, bool) {
        let (cur_lo, cur_hi) = (&self.cur.0[..], &self.cur.1[..]);
        let n = cur_lo.len();
        let result = if self.blocks.len() == 1 {
            let (_, states) = self.blocks[0];
            sweep_block(
                mdp,
                groups,
                product,
                states,
                0..n,
                (cur_lo, cur_hi),
                (&mut self.next.0, &mut self.next.1),
            )
        } else {
            let (top, top_states) = self.blocks[0];
            let (_, low_states) = self.blocks[1];
            let (low_lo, top_lo) = self.next.0.split_at_mut(top);
            let (low_hi, top_hi) = self.next.1.split_at_mut(top);
            let mut top_block = move || {
                sweep_block(
                    mdp,
                    groups,
                    product,
                    top_states,
                    top..n,
                    (cur_lo, cur_hi),
                    (top_lo, top_hi),
                )
            };
            let mut low_block = move || {
                sweep_block(
                    mdp,
                    groups,
                    product,
                    low_states,
                    0..top,
                    (cur_lo, cur_hi),
                    (low_lo, low_hi),
                )
            };
            let parallel = self.threads.next_parallel();
            let started = std::time::Instant::now();
            let (low, top) = if parallel {
                std::thread::scope(|scope| {
                    let helper = scope.spawn(top_block);
                    let low = low_block();
                    let top = helper
                        .join()
                        .unwrap_or_else(|p| std::panic::resume_unwind(p));
                    (low, top)
                })
            } else {
                (low_block(), top_block())
            };
            self.threads.record(parallel, started.elapsed());
            (low.0.max(top.0), low.1 || top.1)
        };
        std::mem::swap(&mut self.cur, &mut self.next);
        result
    }

    /// The bounds after the last sweep, for deflation between sweeps (the
    /// next sweep starts from them).
    pub(super) fn bounds_mut(&mut self) -> (&mut [f64], &[f64]) {
        (&mut self.cur.0, &self.cur.1)
    }

    /// The bounds after the last sweep.
    pub(super) fn into_bounds(self) -> (Vec<f64>, Vec<f64>) {
        self.cur
    }

    /// How many sweeps ran on two threads.
    pub(super) fn parallel_sweeps(&self) -> u64 {
        self.threads.parallel_sweeps
    }
}

/// One block of a [`Sweep`]: updates `states` (all in `own`, descending)
/// into `next` (which covers exactly `own`), reading `own` from `next` and
/// everything else from `cur`.
pub(super) fn sweep_block(
    mdp: &Mdp,
    groups: &ActionGroups,
    product: &Product,
    states: &[usize],
    own: std::ops::Range<usize>,
    cur: (&[f64], &[f64]),
    next: (&mut [f64], &mut [f64]),
) -> (f64, bool) {
    let (cur_lo, cur_hi) = cur;
    let (next_lo, next_hi) = next;
    let off = own.start;
    // Undecided states start the sweep from their previous bounds (the
    // others never change and are equal in both buffers).
    for &p in states {
        next_lo[p - off] = cur_lo[p];
        next_hi[p - off] = cur_hi[p];
    }
    let (mut buf, mut buf2) = (Vec::new(), Vec::new());
    let (mut gap, mut changed) = (0.0f64, false);
    for &p in states {
        {
            let (nl, nh) = (&*next_lo, &*next_hi);
            let read = |x: &[f64], cur: &[f64], q: usize| {
                if own.contains(&q) {
                    x[q - off]
                } else {
                    cur[q]
                }
            };
            group_values_by(mdp, groups, product, p, |q| read(nl, cur_lo, q), &mut buf);
            group_values_by(mdp, groups, product, p, |q| read(nh, cur_hi, q), &mut buf2);
        }
        let l = buf.iter().copied().fold(0.0, f64::max);
        let h = buf2.iter().copied().fold(0.0, f64::max);
        // Monotone by construction; the max/min guard against rounding
        // moving a bound the wrong way.
        let (l, h) = (cur_lo[p].max(l), cur_hi[p].min(h));
        changed |= l != cur_lo[p] || h != cur_hi[p];
        next_lo[p - off] = l;
        next_hi[p - off] = h;
        gap = gap.max(h - l);
    }
    (gap, changed)
}
