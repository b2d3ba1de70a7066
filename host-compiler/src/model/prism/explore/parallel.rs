//! The BFS loop, sequential or on several threads, with the same result
//! either way: the same state numbering, the same rows (choices,
//! successors, probability bits), the same probability table, the same
//! labels and the same first error.
//!
//! # The parallel BFS
//!
//! While the frontier (the states found but not yet expanded) has at
//! least [`PARALLEL_FROM`] states, the BFS runs in *rounds*. A round takes
//! the next up to `threads ×` [`CHUNK`] frontier states, cuts them into
//! one block of consecutive indices per thread, and:
//!
//! 1. **Expands every block on its own thread** (the calling thread takes
//!    the first; the other threads are started once per exploration and
//!    wait for their blocks on a channel), with the sequential code (the
//!    same choice generation, sorting, merging and rescaling) appending to
//!    a fragment builder ([`MdpBuilder::fragment`]). The store is only
//!    read during the round (the workers share it through an [`Arc`]): a
//!    successor found in it has its final index; one that is not gets a
//!    provisional index `base + k` from the worker's [`Overlay`], where
//!    `base` is the store's size at the start of the round and `k` counts
//!    the worker's new states in the order it first looked them up.
//! 2. **Merges the blocks in order, on the calling thread** ([`merge`]):
//!    first the block's new states are interned into the store, in the
//!    worker's order, which gives each provisional index its final one;
//!    then each state's rows are copied into the model with the indices
//!    replaced.
//!
//! Why the numbering is the sequential one: the sequential BFS interns
//! successors in one order (source state, choice, successor within the
//! choice), and the index of a new state is the number of distinct states
//! looked up before its first lookup. A worker looks up the successors of
//! its block in exactly that order, so its new states, in order of first
//! lookup, are the block's states that are not in the store at the start
//! of the round, in the order the sequential BFS first looks them up
//! within the block. Interning them in that order after all earlier blocks
//! gives each either the index an earlier block already gave it (its
//! first lookup was there) or the next free index: exactly the sequential
//! index, by induction over the blocks.
//!
//! Why the rows are the sequential ones: a worker sorts each choice by
//! provisional index, merges duplicates (summing in update order) and
//! rescales (summing over the sorted successors). Replacing provisional
//! indices by final ones is a bijection on states, so the duplicates and
//! their sums are the same; if the replaced successors of every choice of
//! a state are still strictly increasing, the sequential sort gives the
//! same order, hence the same sums and the same rows, which are copied.
//! Otherwise (two new states of one choice whose order the renumbering
//! swaps: rare, at block boundaries) the state is expanded again on the
//! calling thread by the sequential code, which then finds every successor
//! in the store. States with a fixed deadlock are also expanded again (it
//! is cheap, and it records the deadlock in the model's builder).
//! Probabilities are copied by value ([`MdpBuilder::transition_from`]),
//! in transition order, so the probability table is built in the
//! sequential order too (its values are interned in order of first
//! occurrence).
//!
//! Why the errors are the sequential ones: a worker that meets any error
//! (an evaluation error, a deadlock, too many choices, or its own
//! conservative state-limit check) gives up its block, and the calling
//! thread expands that block with the sequential code when it reaches it
//! in the merge: every state before the block is merged by then, so the
//! sequential code reports the first error in sequential order (or none,
//! if the worker's limit check was the only cause). The exact limit check
//! is made before a block's new states are interned: if they would exceed
//! the limit, the block is expanded sequentially too.
//!
//! Interval commands are not expanded in parallel (a fragment's interval
//! bounds are not copied back), nor models whose frontier stays small.
//! The progress hook is called once per [`ProgressHook::EVERY`] expanded
//! states either way; in a round, the count of found states it reports
//! includes the new states of the block being merged.
//!
//! Whether a round runs on the threads or state by state on the calling
//! thread is decided by timing ([`Mode`]): the second core of the shared
//! machine is often busy, and then the rounds are slower than one thread.
//!
//! The number of threads is the available parallelism (at most 8), or
//! the value of the environment variable [`THREADS_VAR`] when it is a
//! positive number (`SHIELDC_EXPLORE_THREADS=1` forces the sequential
//! BFS).

use std::sync::mpsc;
use std::sync::Arc;

use super::guards::GuardIndex;
use super::store::{copy_words, NewStates, Overlay, StateStore};
use super::{Explorer, Paths, Tables};
use crate::model::builder::MdpBuilder;
use crate::model::error::ModelError;
use crate::model::prism::compile::Program;
use crate::model::{ExploreProgress, InternCache, LoadOptions, ProgressHook};

/// A frontier of fewer states is expanded state by state on the calling
/// thread: a round's blocks would be too small to pay for the hand-over.
/// The grid world's frontier is one diagonal (about `N` states), and its
/// rounds of about 1,000 states were 0.65–0.75× the speed of one thread
/// (`docs/benchmarks/explore.md`), so it stays below this.
pub(super) const PARALLEL_FROM: u32 = 1 << 12;

/// The most states of one block of a round (a round also ends where the
/// frontier ends). Larger blocks mean fewer rounds (hand-overs and waits)
/// but larger fragments in memory.
const CHUNK: u32 = 1 << 14;

/// The environment variable that sets the number of threads of the BFS.
pub const THREADS_VAR: &str = "SHIELDC_EXPLORE_THREADS";

/// The number of threads for the BFS (see the module docs).
pub(super) fn threads() -> usize {
    if let Some(n) = std::env::var(THREADS_VAR)
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
    {
        return n.min(64);
    }
    std::thread::available_parallelism().map_or(1, |t| t.get().min(8))
}

/// Calls the progress hook when `expanded` is a multiple of
/// [`ProgressHook::EVERY`].
fn progress(options: &LoadOptions, expanded: u32, found: u32) {
    if expanded.is_multiple_of(ProgressHook::EVERY) {
        options.progress.report(ExploreProgress {
            expanded: u64::from(expanded),
            found: u64::from(found),
        });
    }
}

#[cfg(test)]
thread_local! {
    /// Rounds, states expanded in rounds and states of a round expanded
    /// again by this thread's explorations (tests check that the parallel
    /// BFS and its fallback ran).
    pub(super) static COUNTS: std::cell::Cell<[u64; 3]> = const { std::cell::Cell::new([0; 3]) };
}

/// Whether the next round runs on the threads or state by state on the
/// calling thread: measured, not guessed, since it depends on whether the
/// other cores are free (on the shared 2-core machine they often are not),
/// as `synth::quant::sweep::ThreadChoice` does for sweeps. The first round
/// runs on the threads, the second on one, then the faster mode per state
/// is used, the other re-timed every [`Mode::REPROBE`] rounds. Both modes
/// give the same rows, so the choice only changes the time.
#[derive(Debug, Default)]
struct Mode {
    /// Latest time per state on one thread (`[0]`) and on the threads.
    seen: [Option<f64>; 2],
    /// The faster mode so far.
    parallel: bool,
    /// Rounds timed so far.
    rounds: u32,
}

impl Mode {
    /// Rounds between two timings of the mode not in use.
    const REPROBE: u32 = 16;

    /// The mode of the next round.
    fn next_parallel(&self) -> bool {
        match self.seen {
            [_, None] => true,
            [None, _] => false,
            _ if self.rounds.is_multiple_of(Self::REPROBE) => !self.parallel,
            _ => self.parallel,
        }
    }

    /// Records a round of `states` states that took `took` in mode
    /// `parallel`.
    fn record(&mut self, parallel: bool, took: std::time::Duration, states: u32) {
        self.seen[usize::from(parallel)] = Some(took.as_secs_f64() / f64::from(states.max(1)));
        self.rounds += 1;
        if let [Some(one), Some(many)] = self.seen {
            self.parallel = many < one;
        }
    }
}

/// The buffers of one block of a round, handed from the calling thread to
/// a worker and back, and reused from round to round.
struct Fragment {
    /// The block's rows, numbered from the block's first state, with
    /// provisional successor indices.
    b: MdpBuilder,
    /// The block's states that are not in the store at the start of the
    /// round (the `k`-th has the provisional index `base + k`).
    new: NewStates,
    /// Whether the block was expanded without error.
    ok: bool,
}

/// A block for a worker: the store of the round, the buffers and the
/// block's states.
struct Job {
    store: Arc<StateStore>,
    fragment: Fragment,
    block: (u32, u32),
}

/// Expands every state of `ex`'s store, in index order (the BFS), from
/// the initial states on: in parallel rounds where `paths` allows it and
/// the frontier is large (see the module docs), otherwise state by state.
pub(super) fn bfs(
    ex: &mut Explorer<'_>,
    simple: Option<&[(u32, GuardIndex)]>,
    options: &LoadOptions,
    paths: Paths,
) -> Result<(), ModelError> {
    let threads = paths.threads.clamp(1, 64) as u32;
    let from = paths.parallel_from.max(threads);
    if threads == 1 || ex.t.interval_cmds.iter().any(|&x| x) {
        let mut i = 0;
        while i < ex.store.len {
            // States are expanded in index order, so the builder's state
            // is `i`.
            ex.expand_stored(i, simple)?;
            i += 1;
            progress(options, i, ex.store.len);
        }
        return Ok(());
    }
    let (prog, t, limit, one_word) = (ex.prog, ex.t, ex.limit, ex.one_word);
    std::thread::scope(|scope| {
        // Per worker: where its jobs go and where its fragments come back.
        let mut workers = Vec::new();
        for _ in 1..threads {
            let (job_tx, job_rx) = mpsc::channel::<Job>();
            let (done_tx, done_rx) = mpsc::channel::<Fragment>();
            scope.spawn(move || {
                for job in job_rx {
                    let Job {
                        store,
                        mut fragment,
                        block,
                    } = job;
                    expand_block(
                        prog,
                        t,
                        &store,
                        &mut fragment,
                        block,
                        limit,
                        one_word,
                        simple,
                    );
                    // Dropped before the fragment is sent: once the calling
                    // thread has every fragment of the round, its handle is
                    // the only one left.
                    drop(store);
                    if done_tx.send(fragment).is_err() {
                        break;
                    }
                }
            });
            workers.push((job_tx, done_rx));
        }
        let new_fragment = |b: &MdpBuilder| Fragment {
            b: b.fragment(0),
            new: NewStates::default(),
            ok: false,
        };
        // One per block; every round hands them all back.
        let mut spare: Vec<Fragment> = (0..threads).map(|_| new_fragment(&ex.b)).collect();
        let mut cache = InternCache::default();
        let mut mode = Mode::default();
        let mut i = 0u32;
        while i < ex.store.len {
            let frontier = ex.store.len - i;
            if frontier < from {
                ex.expand_stored(i, simple)?;
                i += 1;
                progress(options, i, ex.store.len);
                continue;
            }
            let round = frontier.min(threads.saturating_mul(CHUNK));
            let started = std::time::Instant::now();
            if paths.adaptive && !mode.next_parallel() {
                // The same states one by one: the same result.
                for k in i..i + round {
                    ex.expand_stored(k, simple)?;
                    progress(options, k + 1, ex.store.len);
                }
                mode.record(false, started.elapsed(), round);
                i += round;
                continue;
            }
            let per = round.div_ceil(threads);
            let blocks: Vec<(u32, u32)> = (0..threads)
                .map(|k| (i + k * per, (i + (k + 1) * per).min(i + round)))
                .filter(|(lo, hi)| lo < hi)
                .collect();
            let base = ex.store.len;
            let store = Arc::new(std::mem::replace(
                &mut ex.store,
                StateStore::placeholder(prog.words),
            ));
            let mut fragments = Vec::with_capacity(blocks.len());
            for (k, &block) in blocks.iter().enumerate().skip(1) {
                let fragment = spare.pop().unwrap_or_else(|| new_fragment(&ex.b));
                let job = Job {
                    store: Arc::clone(&store),
                    fragment,
                    block,
                };
                // A worker only stops when its channel is closed or it
                // panicked; the panic is re-raised when the scope ends.
                if workers[k - 1].0.send(job).is_err() {
                    panic!("an exploration thread stopped");
                }
            }
            let mut first = spare.pop().unwrap_or_else(|| new_fragment(&ex.b));
            expand_block(
                prog, t, &store, &mut first, blocks[0], limit, one_word, simple,
            );
            fragments.push(first);
            for (_, done) in workers.iter().take(blocks.len() - 1) {
                match done.recv() {
                    Ok(f) => fragments.push(f),
                    Err(_) => panic!("an exploration thread stopped"),
                }
            }
            // Every worker dropped its handle before sending its fragment.
            ex.store = match Arc::into_inner(store) {
                Some(s) => s,
                None => panic!("the store is still shared after the round"),
            };
            for (fragment, &block) in fragments.iter().zip(&blocks) {
                merge(ex, fragment, block, base, &mut cache, simple, options)?;
            }
            spare.extend(fragments);
            mode.record(true, started.elapsed(), round);
            i += round;
            #[cfg(test)]
            COUNTS.with(|c| {
                let [rounds, states, again] = c.get();
                c.set([rounds + 1, states + u64::from(round), again]);
            });
        }
        Ok(())
    })
}

/// Step 1 for one block: expands the states `lo..hi` of `base` into
/// `fragment` (reset first), against an [`Overlay`] on `base`, up to the
/// first error.
#[allow(clippy::too_many_arguments)]
fn expand_block(
    prog: &Program,
    t: &Tables,
    base: &StateStore,
    fragment: &mut Fragment,
    (lo, hi): (u32, u32),
    limit: u64,
    one_word: bool,
    simple: Option<&[(u32, GuardIndex)]>,
) {
    let mut b = std::mem::replace(&mut fragment.b, MdpBuilder::new(Vec::new(), false));
    b.reuse_fragment(lo);
    fragment.new.clear();
    let overlay = Overlay {
        base,
        new: &mut fragment.new,
    };
    let mut ex = Explorer::new(prog, t, overlay, b, limit, one_word);
    let mut ok = true;
    for i in lo..hi {
        copy_words(&mut ex.cur, base.state(i));
        ex.cur_slot = base.slot(&ex.cur);
        if ex.expand(simple).is_err() {
            ok = false;
            break;
        }
    }
    fragment.b = ex.b;
    fragment.ok = ok;
}

/// Step 2 for the block `lo..hi`: interns the fragment's new states and
/// copies its rows into `ex` with final indices, expanding a state again
/// where the copy could differ from the sequential rows; the whole block
/// sequentially when the worker gave up or the state limit would be
/// crossed. `base` is the store's size at the start of the round; `cache`
/// holds handles of `ex`'s probabilities.
fn merge(
    ex: &mut Explorer<'_>,
    fragment: &Fragment,
    (lo, hi): (u32, u32),
    base: u32,
    cache: &mut InternCache,
    simple: Option<&[(u32, GuardIndex)]>,
    options: &LoadOptions,
) -> Result<(), ModelError> {
    let new_count = fragment.new.len();
    if !fragment.ok || u64::from(ex.store.len) + u64::from(new_count) > ex.limit {
        // The worker met an error, or the new states might not fit: the
        // sequential code finds the same first error (or none).
        for i in lo..hi {
            ex.expand_stored(i, simple)?;
            progress(options, i + 1, ex.store.len);
        }
        return Ok(());
    }
    // Final indices of the new states, interned in the worker's order
    // (below the limit: checked above).
    let w = ex.prog.words;
    let mut final_index = Vec::with_capacity(new_count as usize);
    for k in 0..new_count as usize {
        let s = &fragment.new.data[k * w..k * w + w];
        let i = ex.store.intern(s, ex.limit).map_err(|()| ex.too_many())?;
        final_index.push(i);
    }
    let renumber = |s: u32| match s.checked_sub(base) {
        None => s,
        Some(k) => final_index[k as usize],
    };
    let fb = &fragment.b;
    let rows = fb.mdp();
    let mut deadlocks = fb.fixed_deadlocks().iter().peekable();
    for i in lo..hi {
        let r = (i - lo) as usize;
        let choices = rows.state_choices[r] as usize..rows.state_choices[r + 1] as usize;
        let trans = |c: usize| rows.choice_trans[c] as usize..rows.choice_trans[c + 1] as usize;
        let fixed = deadlocks.next_if_eq(&&i).is_some();
        // Strictly increasing after renumbering: the sequential sort
        // gives the worker's order (see the module docs).
        let same_order = choices.clone().all(|c| {
            rows.succ[trans(c)]
                .windows(2)
                .all(|w| renumber(w[0]) < renumber(w[1]))
        });
        if fixed || !same_order || choices.is_empty() {
            #[cfg(test)]
            COUNTS.with(|c| {
                let [rounds, states, again] = c.get();
                c.set([rounds, states, again + 1]);
            });
            ex.expand_stored(i, simple)?;
        } else {
            ex.b.begin_state();
            for c in choices {
                for t in trans(c) {
                    ex.b.transition_from(renumber(rows.succ[t]), fb, t, cache);
                }
                ex.b.close_choice(rows.choice_action[c])?;
            }
            // The state has a choice, so this is no deadlock.
            ex.b.end_state()?.map_err(|_| ex.deadlock(i))?;
        }
        progress(options, i + 1, ex.store.len);
    }
    Ok(())
}
