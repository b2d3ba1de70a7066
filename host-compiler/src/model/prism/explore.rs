//! Breadth-first exploration of a compiled PRISM [`Program`] into an
//! explicit [`Mdp`].
//!
//! States are bit-packed into `words` 64-bit words and stored back to back
//! in one vector; a `hashbrown::HashTable<u32>` maps a packed state to its
//! index (the table holds only indices, the keys live in the vector), so a
//! state costs `8 * words + ~5` bytes during exploration. Indices are
//! assigned in discovery order, so processing indices in increasing order
//! *is* the BFS and the CSR arrays can be appended to directly.

use hashbrown::HashTable;

use super::ast::{ModelType, Span};
use super::compile::{eval_error, InitSpec, Program};
use super::expr::{EvalError, Packed, Unpacked};
use super::kernel::{AssignKernel, Guard};
use crate::model::builder::MdpBuilder;
use crate::model::distribution;
use crate::model::error::ModelError;
use crate::model::interval::{self, Choice};
use crate::model::mdp::{Label, Mdp, Valuations};
use crate::model::probs::Interned;
use crate::model::{ExploreProgress, LoadOptions, ProgressHook};

/// Largest number of valuations an `init ... endinit` block is checked on.
const MAX_INIT_CANDIDATES: u128 = 1 << 26;

/// Largest number of slots of a [`Index::Dense`] index (128 MiB of address
/// space). The slot vector is zero-initialised, which the allocator serves
/// with lazily mapped zero pages, so only the pages holding reached
/// valuations become resident; above this bound the hash table is used.
const DENSE_MAX_SLOTS: u64 = 1 << 25;

/// One digit of the mixed-radix number of a state: the packed field of one
/// variable (its value minus the low bound) times the product of the
/// ranges of the variables before it.
#[derive(Clone, Copy)]
struct Digit {
    word: u32,
    shift: u32,
    mask: u64,
    stride: usize,
}

/// The mixed-radix number of packed state `s`.
#[inline]
fn slot_number(digits: &[Digit], s: &[u64]) -> usize {
    digits
        .iter()
        .map(|d| ((s[d.word as usize] >> d.shift) & d.mask) as usize * d.stride)
        .sum()
}

/// How an explored state's index is found from its packed words.
enum Index {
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
    /// second cache miss into `data`.
    Hash1(HashTable<(u64, u32)>),
    /// Longer states: the table holds indices and keys are compared
    /// against `data`.
    Hash(HashTable<u32>),
}

/// The set of explored states: the packed states back to back in `data`
/// (in index order, which is the BFS order) and an [`Index`].
struct StateStore {
    words: usize,
    data: Vec<u64>,
    index: Index,
    len: u32,
}

/// Appends packed state `s` to `data`. One-word states (the common case)
/// are pushed directly: `extend_from_slice` of a slice of unknown length
/// calls `memcpy`, which costs more than the copy.
#[inline(always)]
fn push_words(data: &mut Vec<u64>, s: &[u64]) {
    if let [w] = s {
        data.push(*w);
    } else {
        data.extend_from_slice(s);
    }
}

/// Copies packed state `src` into `dst` (same length), without `memcpy`
/// for one word.
#[inline(always)]
fn copy_words(dst: &mut [u64], src: &[u64]) {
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
fn hash_state(s: &[u64]) -> u64 {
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
    fn new(prog: &Program, dense_max: u64) -> Self {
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
            None if prog.words == 1 => Index::Hash1(HashTable::new()),
            None => Index::Hash(HashTable::new()),
        };
        StateStore {
            words: prog.words,
            data: Vec::new(),
            index,
            len: 0,
        }
    }

    /// Whether the index is dense (lookups are a few shifts and one load,
    /// cheaper than any cache in front of them).
    fn is_dense(&self) -> bool {
        matches!(self.index, Index::Dense { .. })
    }

    /// The dense slot of `s` (its mixed-radix number); 0 for a hashed
    /// index.
    #[inline]
    fn slot(&self, s: &[u64]) -> usize {
        match &self.index {
            Index::Dense { digits, .. } => slot_number(digits, s),
            _ => 0,
        }
    }

    /// How much the dense slot of a state grows per unit of the field of
    /// variable `var`; 0 for a hashed index.
    fn stride(&self, var: u32) -> usize {
        match &self.index {
            Index::Dense { strides, .. } => strides[var as usize],
            _ => 0,
        }
    }

    /// Loads dense slot `k` without using it. Called for all successors of
    /// a choice before any is interned, so their (possibly missing) cache
    /// lines are fetched in parallel rather than one miss after the other;
    /// the interning loop then hits the cache. A no-op for hashed indices.
    #[inline]
    fn touch_slot(&self, k: usize) {
        if let Index::Dense { slots, .. } = &self.index {
            std::hint::black_box(slots.get(k));
        }
    }

    /// [`Self::intern`] of `s` whose dense slot `k` is already known (the
    /// explorer derives it from the current state's slot and the changed
    /// fields); the same as `intern` for a hashed index.
    #[inline]
    fn intern_slot(&mut self, k: usize, s: &[u64], limit: u64) -> Result<u32, ()> {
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

    fn state(&self, i: u32) -> &[u64] {
        let start = i as usize * self.words;
        &self.data[start..start + self.words]
    }

    /// The index of `s`, adding it if new; `Err(())` when the limit is hit.
    /// One probe of the index either way.
    #[inline]
    fn intern(&mut self, s: &[u64], limit: u64) -> Result<u32, ()> {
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
                let key = s[0];
                match table.entry(
                    hash_state(s),
                    |e| e.0 == key,
                    |e| hash_state(std::slice::from_ref(&e.0)),
                ) {
                    hashbrown::hash_table::Entry::Occupied(o) => return Ok(o.get().1),
                    hashbrown::hash_table::Entry::Vacant(v) => {
                        if u64::from(next) >= limit {
                            return Err(());
                        }
                        v.insert((key, next));
                    }
                }
                self.data.push(key);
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

/// Successors already looked up from the current state: most models
/// reach the same few states through several updates (e.g. moves into a
/// wall), and a short linear scan is cheaper than a hash-table probe.
#[derive(Default)]
struct RecentSuccessors {
    /// Whether the cache is used at all.
    enabled: bool,
    states: Vec<u64>,
    index: Vec<u32>,
}

/// The index of successor `s`: from `recent` when it is enabled and knows
/// `s`, otherwise interned into `store` (and remembered); `Err(())` when the
/// state limit is hit.
#[inline]
fn lookup(
    store: &mut StateStore,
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
const RECENT: usize = 16;

impl RecentSuccessors {
    fn clear(&mut self) {
        self.states.clear();
        self.index.clear();
    }

    #[inline]
    fn find(&self, s: &[u64]) -> Option<u32> {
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
    fn add(&mut self, s: &[u64], i: u32) {
        if self.index.len() < RECENT {
            self.states.extend_from_slice(s);
            self.index.push(i);
        }
    }
}

/// Commands of one group (one module's unlabelled commands, or one
/// module's commands of one action) indexed by the value of the variable
/// that most of their guards test with `var = c` at the top level: a state
/// only evaluates the guards of the commands in its bucket. Each bucket
/// keeps the commands in their original order (commands without such a
/// test are in every bucket), so choices come out as without the index.
struct GuardIndex {
    var: Option<super::expr::VarRef>,
    buckets: Vec<Vec<u32>>,
}

/// Largest variable (in bits) a [`GuardIndex`] uses.
const MAX_INDEX_BITS: u32 = 12;

impl GuardIndex {
    fn new(prog: &Program, cmds: &[u32]) -> Self {
        use super::expr::BExpr;
        let atoms = |c: u32| -> Vec<(super::expr::VarRef, u64)> {
            match &prog.commands[c as usize].guard {
                BExpr::VarEq(v, b) => vec![(*v, *b)],
                BExpr::And(xs) => xs
                    .iter()
                    .filter_map(|x| match x {
                        BExpr::VarEq(v, b) => Some((*v, *b)),
                        _ => None,
                    })
                    .collect(),
                _ => Vec::new(),
            }
        };
        let mut counts: Vec<(super::expr::VarRef, usize)> = Vec::new();
        for &c in cmds {
            for (v, _) in atoms(c) {
                match counts.iter_mut().find(|(u, _)| u.index == v.index) {
                    Some(e) => e.1 += 1,
                    None => counts.push((v, 1)),
                }
            }
        }
        let best = counts
            .into_iter()
            .filter(|(v, n)| *n >= 2 && v.mask.count_ones() <= MAX_INDEX_BITS)
            .max_by_key(|(_, n)| *n);
        let Some((var, _)) = best else {
            return GuardIndex {
                var: None,
                buckets: vec![cmds.to_vec()],
            };
        };
        let mut buckets = vec![Vec::new(); var.mask as usize + 1];
        for &c in cmds {
            match atoms(c).into_iter().find(|(v, _)| v.index == var.index) {
                Some((_, b)) => buckets[b as usize].push(c),
                None => buckets.iter_mut().for_each(|bk| bk.push(c)),
            }
        }
        GuardIndex {
            var: Some(var),
            buckets,
        }
    }

    /// The bucket of the commands whose guards can hold in state `s`.
    #[inline]
    fn bucket(&self, s: &[u64]) -> usize {
        match &self.var {
            None => 0,
            Some(v) => ((s[v.word as usize] >> v.shift) & v.mask) as usize,
        }
    }

    /// The commands whose guards can hold in state `s`.
    #[inline]
    fn candidates(&self, s: &[u64]) -> &[u32] {
        self.buckets
            .get(self.bucket(s))
            .map_or(&[], |x| x.as_slice())
    }
}

/// An assignment in the form the explorer evaluates: its value as an
/// [`AssignKernel`] and where the value goes.
struct FlatAssign {
    kernel: AssignKernel,
    /// Index of the variable written.
    var: u32,
    /// Its field in the packed state.
    word: u32,
    shift: u32,
    mask: u64,
    /// Its bounds.
    low: i64,
    high: i64,
    /// The stride of its digit in a dense index (see [`StateStore::stride`]).
    stride: usize,
    /// The assignment in the source.
    span: Span,
}

/// A command in the form the explorer evaluates (see [`super::kernel`]).
struct FlatCommand {
    guard: Guard,
    /// The assignments of all updates, update after update.
    assigns: Vec<FlatAssign>,
    /// Per update, its range in `assigns`.
    updates: Vec<(u32, u32)>,
}

impl FlatCommand {
    fn new(prog: &Program, store: &StateStore, cmd: &super::compile::CCommand) -> Self {
        let mut assigns = Vec::new();
        let mut updates = Vec::with_capacity(cmd.updates.len());
        for u in &cmd.updates {
            let start = assigns.len() as u32;
            for a in &u.assigns {
                let v = &prog.vars[a.var as usize];
                assigns.push(FlatAssign {
                    kernel: AssignKernel::new(&a.value),
                    var: a.var,
                    word: v.vref.word,
                    shift: v.vref.shift,
                    mask: v.vref.mask,
                    low: v.low,
                    high: v.high,
                    stride: store.stride(a.var),
                    span: a.span,
                });
            }
            updates.push((start, assigns.len() as u32));
        }
        FlatCommand {
            guard: Guard::new(&cmd.guard),
            assigns,
            updates,
        }
    }

    /// The assignments of update `u`.
    #[inline]
    fn update(&self, u: usize) -> &[FlatAssign] {
        let (a, b) = self.updates[u];
        &self.assigns[a as usize..b as usize]
    }
}

impl FlatAssign {
    /// The value written in state `cur`, checked against the variable's
    /// bounds: the error of the tree walk, or the out-of-bounds error.
    #[inline(always)]
    fn value(&self, prog: &Program, cur: &[u64]) -> Result<i64, ModelError> {
        match self.kernel.eval(cur) {
            Ok(x) if x >= self.low && x <= self.high => Ok(x),
            Ok(x) => {
                let var = &prog.vars[self.var as usize];
                Err(ModelError::OutOfBounds {
                    var: var.name.clone(),
                    value: x,
                    low: var.low,
                    high: var.high,
                    state: state_string(prog, cur),
                    src: prog.src.clone(),
                    span: self.span.source_span(),
                })
            }
            Err(e) => Err(eval_error(&prog.src, e, state_string(prog, cur))),
        }
    }
}

/// One precomputed write of an update: `word = (word & !clear) | set`.
#[derive(Clone, Copy)]
struct Write {
    word: u32,
    clear: u64,
    set: u64,
}

/// Reusable buffers of the explorer.
#[derive(Default)]
struct Scratch {
    /// Probabilities of the updates of the commands of the current choice.
    probs: Vec<f64>,
    /// Write ranges per update, into `writes`.
    update_writes: Vec<(u32, u32)>,
    writes: Vec<Write>,
    /// First update of each command of the choice (plus the end).
    cmd_updates: Vec<usize>,
    /// Odometer over updates / over enabled commands.
    odo: Vec<usize>,
    /// Successors of the current choice.
    trans: Vec<(u32, f64)>,
    /// Enabled commands per module for one synchronised action.
    enabled: Vec<Vec<u32>>,
    /// The commands of the current choice.
    selected: Vec<u32>,
    /// DTMC: all choices of the state, merged.
    dtmc: Vec<(u32, f64)>,
    /// Packed successor states of the current single-command choice.
    succ_states: Vec<u64>,
    /// Their dense slots.
    succ_slots: Vec<usize>,
}

/// The valuation of a packed state as `(x=1, b=true)`.
pub fn state_string(prog: &Program, s: &[u64]) -> String {
    let view = Packed(s);
    let mut out = String::from("(");
    for (i, v) in prog.vars.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let x = super::expr::StateView::get(&view, &v.vref);
        if v.is_bool {
            out.push_str(&format!("{}={}", v.name, x != 0));
        } else {
            out.push_str(&format!("{}={x}", v.name));
        }
    }
    out.push(')');
    out
}

struct Explorer<'p> {
    prog: &'p Program,
    store: StateStore,
    limit: u64,
    /// The model's rows, appended state by state.
    b: MdpBuilder,
    /// The initial states, in the order found (indices `0..k`: they are
    /// interned first).
    initial: Vec<u32>,
    sc: Scratch,
    cur: Vec<u64>,
    /// The dense slot of `cur` (0 for a hashed index).
    cur_slot: usize,
    /// Whether [`Self::single_choice_word`] is used (see [`Paths`]).
    one_word: bool,
    next: Vec<u64>,
    recent: RecentSuccessors,
    /// Per command, its flat form.
    flat: Vec<FlatCommand>,
    /// Per command: its update probabilities when they are all constants
    /// that pass the checks of [`Explorer::choice`] (non-negative, finite,
    /// summing to one), so they need no evaluation or check per state;
    /// interned in the builder's probabilities, so the fast path appends
    /// them without hashing.
    const_probs: Vec<Option<Box<[Interned]>>>,
    /// Unlabelled commands per module.
    unlabelled: Vec<GuardIndex>,
    /// Per action, per participating module.
    sync: Vec<Vec<GuardIndex>>,
    /// Per command: whether it has interval updates (`[lo, hi] : ...`).
    interval_cmds: Vec<bool>,
}

/// Explores `prog` from its initial states.
pub fn explore(prog: &Program, options: &LoadOptions) -> Result<Mdp, ModelError> {
    explore_with(prog, options, Paths::FASTEST)
}

/// Which of the explorer's equivalent code paths to use. Every combination
/// gives the same MDP and the same errors; tests compare them.
#[derive(Debug, Clone, Copy)]
struct Paths {
    /// The largest dense index (0 forces the hash table).
    dense_max: u64,
    /// The expansion of simple programs (see [`Explorer::simple_groups`]).
    simple: bool,
    /// [`Explorer::single_choice_word`] for one-word states.
    one_word: bool,
}

impl Paths {
    /// What [`explore`] uses.
    const FASTEST: Paths = Paths {
        dense_max: DENSE_MAX_SLOTS,
        simple: true,
        one_word: true,
    };
}

/// [`explore`] with the code paths `paths`.
fn explore_with(prog: &Program, options: &LoadOptions, paths: Paths) -> Result<Mdp, ModelError> {
    let limit = options
        .max_states
        .unwrap_or(u64::MAX)
        .min(u64::from(u32::MAX - 1));
    let store = StateStore::new(prog, paths.dense_max);
    let flat = prog
        .commands
        .iter()
        .map(|c| FlatCommand::new(prog, &store, c))
        .collect();
    // Action 0 is the unlabelled action `""` (also that of fixed deadlocks).
    let mut b = MdpBuilder::new(
        std::iter::once(String::new())
            .chain(prog.actions.iter().cloned())
            .collect(),
        options.fix_deadlocks,
    );
    let const_probs = prog
        .commands
        .iter()
        .map(|cmd| {
            let ps = constant_probabilities(cmd)?;
            Some(
                ps.iter()
                    .map(|&p| b.probabilities_mut().intern(p))
                    .collect(),
            )
        })
        .collect();
    let interval_cmds = prog
        .commands
        .iter()
        .map(|c| c.updates.iter().any(|u| u.upper.is_some()))
        .collect();
    let mut ex = Explorer {
        prog,
        interval_cmds,
        store,
        flat,
        cur_slot: 0,
        limit,
        one_word: paths.one_word,
        b,
        initial: Vec::new(),
        sc: Scratch {
            enabled: vec![Vec::new(); prog.modules.len()],
            ..Scratch::default()
        },
        cur: vec![0; prog.words],
        next: vec![0; prog.words],
        recent: RecentSuccessors::default(),
        const_probs,
        unlabelled: (0..prog.modules.len() as u32)
            .map(|m| {
                let cmds: Vec<u32> = prog
                    .unlabelled
                    .iter()
                    .copied()
                    .filter(|&c| prog.commands[c as usize].module == m)
                    .collect();
                GuardIndex::new(prog, &cmds)
            })
            .collect(),
        sync: prog
            .sync
            .iter()
            .map(|mods| {
                mods.iter()
                    .map(|cmds| GuardIndex::new(prog, cmds))
                    .collect()
            })
            .collect(),
    };
    // A dense lookup is cheaper than the scan of the recent successors.
    ex.recent.enabled = !ex.store.is_dense();
    let simple = ex.simple_groups().filter(|_| paths.simple);
    ex.initial_states()?;
    let mut i = 0u32;
    while i < ex.store.len {
        copy_words(&mut ex.cur, ex.store.state(i));
        ex.cur_slot = ex.store.slot(&ex.cur);
        ex.recent.clear();
        // States are expanded in index order, so the builder's state is `i`.
        ex.b.begin_state();
        match &simple {
            Some(groups) => ex.simple_state_choices(groups)?,
            None => ex.state_choices()?,
        }
        ex.b.end_state()?.map_err(|_| ModelError::Deadlock {
            state: state_string(prog, &ex.cur),
            src: prog.src.clone(),
            span: prog.type_span.source_span(),
        })?;
        i += 1;
        // Once per `EVERY` states, outside the per-choice work.
        if i.is_multiple_of(ProgressHook::EVERY) {
            options.progress.report(ExploreProgress {
                expanded: u64::from(i),
                found: u64::from(ex.store.len),
            });
        }
    }
    let n = ex.store.len;
    let Explorer {
        store, b, initial, ..
    } = ex;
    let (label_bits, values) = annotate(prog, &store, n)?;
    let mut init = Label {
        name: "init".into(),
        bits: vec![0; (n as usize).div_ceil(64)],
    };
    for &s in &initial {
        init.bits[s as usize / 64] |= 1 << (s % 64);
    }
    let labels = std::iter::once(init)
        .chain(
            prog.labels
                .iter()
                .zip(label_bits)
                .map(|((name, _), bits)| Label {
                    name: name.clone(),
                    bits,
                }),
        )
        .collect();
    let mut mdp = b.finish(labels);
    mdp.valuations = Some(Valuations {
        names: prog.vars.iter().map(|v| v.name.clone()).collect(),
        values,
    });
    Ok(mdp)
}

/// Below this many states, labels and valuations are computed on the
/// calling thread (spawning costs more than it saves).
const PARALLEL_MIN_STATES: u32 = 1 << 16;

/// The model's own labels (bit sets, in declaration order) and the
/// valuations (`n * vars` values) of the explored states.
///
/// Both are independent per state, so the states are cut into one block
/// per core (block boundaries at multiples of 64, so every block owns whole
/// label words) and the blocks run on scoped threads, each writing its own
/// part of the final vectors (no per-block copies). The reported error is
/// the one a sequential pass (labels outer, states inner) would report
/// first: the smallest (label, state) pair over all blocks.
fn annotate(
    prog: &Program,
    store: &StateStore,
    n: u32,
) -> Result<(Vec<Vec<u64>>, Vec<i32>), ModelError> {
    type Failure = (usize, u32, ModelError);
    let nv = prog.vars.len();
    let words = (n as usize).div_ceil(64);
    let mut labels = vec![vec![0u64; words]; prog.labels.len()];
    let mut values = vec![0i32; n as usize * nv];
    // The labels in flat form: the same values and errors as the trees.
    let label_guards: Vec<Guard> = prog.labels.iter().map(|(_, e)| Guard::new(e)).collect();
    // States `lo..hi` into their label words (one slice per label) and
    // valuation rows.
    let block =
        |lo: u32, hi: u32, bits: Vec<&mut [u64]>, vals: &mut [i32]| -> Result<(), Failure> {
            for (l, (e, bits)) in label_guards.iter().zip(bits).enumerate() {
                for s in lo..hi {
                    let st = store.state(s);
                    let holds = e.eval(st).map_err(|err| {
                        (l, s, eval_error(&prog.src, err, state_string(prog, st)))
                    })?;
                    let k = (s - lo) as usize;
                    bits[k / 64] |= u64::from(holds) << (k % 64);
                }
            }
            if nv > 0 {
                for (row, s) in vals.chunks_exact_mut(nv).zip(lo..hi) {
                    let view = Packed(store.state(s));
                    for (x, v) in row.iter_mut().zip(&prog.vars) {
                        *x = super::expr::StateView::get(&view, &v.vref) as i32;
                    }
                }
            }
            Ok(())
        };
    let threads = if n < PARALLEL_MIN_STATES {
        1
    } else {
        std::thread::available_parallelism().map_or(1, |t| t.get().min(8)) as u32
    };
    // States per block: a multiple of 64, so blocks own whole label words.
    let per = (n.div_ceil(threads).div_ceil(64) * 64).max(64);
    let bounds: Vec<(u32, u32)> = (0..n.div_ceil(per))
        .map(|b| (b * per, ((b + 1) * per).min(n)))
        .collect();
    let mut parts: Vec<(Vec<&mut [u64]>, &mut [i32])> = bounds
        .iter()
        .map(|_| (Vec::with_capacity(labels.len()), Default::default()))
        .collect();
    for bits in labels.iter_mut() {
        for (part, chunk) in parts.iter_mut().zip(bits.chunks_mut(per as usize / 64)) {
            part.0.push(chunk);
        }
    }
    if nv > 0 {
        for (part, chunk) in parts.iter_mut().zip(values.chunks_mut(per as usize * nv)) {
            part.1 = chunk;
        }
    }
    let results: Vec<Result<(), Failure>> = if bounds.len() <= 1 {
        bounds
            .iter()
            .zip(parts)
            .map(|(&(lo, hi), (bits, vals))| block(lo, hi, bits, vals))
            .collect()
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = bounds
                .iter()
                .zip(parts)
                .map(|(&(lo, hi), (bits, vals))| {
                    let block = &block;
                    scope.spawn(move || block(lo, hi, bits, vals))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                .collect()
        })
    };
    let mut first_error: Option<Failure> = None;
    for e in results.into_iter().filter_map(Result::err) {
        if first_error.as_ref().is_none_or(|f| (e.0, e.1) < (f.0, f.1)) {
            first_error = Some(e);
        }
    }
    match first_error {
        Some((_, _, e)) => Err(e),
        None => Ok((labels, values)),
    }
}

/// At most this many choices per state, and successors per choice, before
/// they are enumerated. Synchronising commands multiply: six modules of ten
/// commands on one action make 10^6 choices in every state, which would
/// fill gigabytes before `--max-states` could trip.
pub const MAX_CHOICES_PER_STATE: u64 = 100_000;

impl Explorer<'_> {
    fn too_many_choices(&self, what: String, count: u128) -> ModelError {
        ModelError::TooManyChoices {
            what,
            count: u64::try_from(count).unwrap_or(u64::MAX),
            limit: MAX_CHOICES_PER_STATE,
            state: state_string(self.prog, &self.cur),
            src: self.prog.src.clone(),
            span: self.prog.type_span.source_span(),
        }
    }

    fn too_many(&self) -> ModelError {
        ModelError::TooManyStates {
            limit: self.limit,
            src: self.prog.src.clone(),
            span: self.prog.type_span.source_span(),
            help: crate::model::error::too_many_states_help(Some(self.prog.declared_valuations())),
        }
    }

    fn eval_err(&self, e: EvalError) -> ModelError {
        eval_error(&self.prog.src, e, state_string(self.prog, &self.cur))
    }

    fn initial_states(&mut self) -> Result<(), ModelError> {
        let prog = self.prog;
        match &prog.init {
            InitSpec::Values => {
                let mut s = vec![0u64; prog.words];
                for v in &prog.vars {
                    let x = (v.init.unwrap_or(v.low) - v.low) as u64;
                    s[v.vref.word as usize] |= x << v.vref.shift;
                }
                let i = self
                    .store
                    .intern(&s, self.limit)
                    .map_err(|()| self.too_many())?;
                self.initial.push(i);
            }
            InitSpec::Predicate(pred) => {
                let total: u128 = prog
                    .vars
                    .iter()
                    .map(|v| (v.high - v.low + 1) as u128)
                    .try_fold(1u128, |a, b| a.checked_mul(b))
                    .unwrap_or(u128::MAX);
                if total > MAX_INIT_CANDIDATES {
                    return Err(ModelError::Invalid {
                        message: format!(
                            "the init block ranges over {total} valuations; at most {MAX_INIT_CANDIDATES} are supported"
                        ),
                        src: prog.src.clone(),
                        span: prog.init_span.source_span(),
                    });
                }
                let mut vals: Vec<i64> = prog.vars.iter().map(|v| v.low).collect();
                let mut s = vec![0u64; prog.words];
                loop {
                    s.iter_mut().for_each(|w| *w = 0);
                    for (v, &x) in prog.vars.iter().zip(&vals) {
                        s[v.vref.word as usize] |= ((x - v.low) as u64) << v.vref.shift;
                    }
                    let holds = pred
                        .eval(&Packed(&s))
                        .map_err(|e| eval_error(&prog.src, e, state_string(prog, &s)))?;
                    if holds {
                        let i = self
                            .store
                            .intern(&s, self.limit)
                            .map_err(|()| self.too_many())?;
                        self.initial.push(i);
                    }
                    // Next valuation, last variable fastest.
                    let mut advanced = false;
                    for k in (0..vals.len()).rev() {
                        if vals[k] < prog.vars[k].high {
                            vals[k] += 1;
                            advanced = true;
                            break;
                        }
                        vals[k] = prog.vars[k].low;
                    }
                    if !advanced {
                        break;
                    }
                }
                if self.initial.is_empty() {
                    return Err(ModelError::Invalid {
                        message: "no valuation satisfies the init block".into(),
                        src: prog.src.clone(),
                        span: prog.init_span.source_span(),
                    });
                }
            }
        }
        Ok(())
    }

    /// The command groups of a *simple* program, in the order
    /// [`Self::state_choices`] visits them (each module's unlabelled
    /// commands, then each action), with their action numbers; `None` when
    /// the program is not simple.
    ///
    /// Simple: an MDP in which every choice is made of one command (no
    /// action is shared by two modules), every command has constant
    /// probabilities (see [`constant_probabilities`]) and every guard is
    /// made of atoms only, so that it cannot fail. Then
    /// [`Self::simple_state_choices`] may build each choice as soon as its
    /// guard holds: `state_choices` evaluates all guards of an action
    /// before building its choices, which differs only in which error
    /// comes first, and guards have no errors.
    fn simple_groups(&self) -> Option<Vec<(u32, GuardIndex)>> {
        let prog = self.prog;
        if !is_simple(prog) {
            return None;
        }
        let mut groups = Vec::new();
        for m in 0..prog.modules.len() as u32 {
            let cmds: Vec<u32> = prog
                .unlabelled
                .iter()
                .copied()
                .filter(|&c| prog.commands[c as usize].module == m)
                .collect();
            groups.push((0, GuardIndex::new(prog, &cmds)));
        }
        for (a, mods) in prog.sync.iter().enumerate() {
            groups.push((a as u32 + 1, GuardIndex::new(prog, &mods[0])));
        }
        Some(groups)
    }

    /// [`Self::state_choices`] of a simple program (see
    /// [`Self::simple_groups`]): one choice per command whose guard holds,
    /// in the same order.
    fn simple_state_choices(&mut self, groups: &[(u32, GuardIndex)]) -> Result<(), ModelError> {
        let mut unused = 0;
        for (action, g) in groups {
            for &c in g.candidates(&self.cur) {
                if self.flat[c as usize]
                    .guard
                    .eval(&self.cur)
                    .map_err(|e| self.eval_err(e))?
                {
                    self.single_choice(*action, c, &mut unused)?;
                }
            }
        }
        Ok(())
    }

    /// Generates all choices of the current state.
    fn state_choices(&mut self) -> Result<(), ModelError> {
        let prog = self.prog;
        self.sc.dtmc.clear();
        let mut dtmc_choices = 0usize;
        let unlabelled = std::mem::take(&mut self.unlabelled);
        let r = self.unlabelled_choices(&unlabelled, &mut dtmc_choices);
        self.unlabelled = unlabelled;
        r?;
        let sync = std::mem::take(&mut self.sync);
        let r = self.sync_choices(&sync, &mut dtmc_choices);
        self.sync = sync;
        r?;
        if prog.model_type == ModelType::Dtmc && dtmc_choices > 0 {
            // PRISM/Storm: a DTMC picks uniformly among enabled commands.
            let mut all = std::mem::take(&mut self.sc.dtmc);
            let w = 1.0 / dtmc_choices as f64;
            all.iter_mut().for_each(|t| t.1 *= w);
            merge_sorted(&mut all);
            let r = self.push_choice(0, &mut all);
            self.sc.dtmc = all;
            r?;
        }
        Ok(())
    }

    fn unlabelled_choices(
        &mut self,
        index: &[GuardIndex],
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        for g in index {
            let b = g.bucket(&self.cur);
            for &c in g.buckets.get(b).map_or(&[][..], |x| x.as_slice()) {
                if self.flat[c as usize]
                    .guard
                    .eval(&self.cur)
                    .map_err(|e| self.eval_err(e))?
                {
                    self.sc.selected.clear();
                    self.sc.selected.push(c);
                    self.choice(0, dtmc_choices)?;
                }
            }
        }
        Ok(())
    }

    fn sync_choices(
        &mut self,
        index: &[Vec<GuardIndex>],
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        for (a, mods) in index.iter().enumerate() {
            let mut all = true;
            for (k, g) in mods.iter().enumerate() {
                self.sc.enabled[k].clear();
                for &c in g.candidates(&self.cur) {
                    if self.flat[c as usize]
                        .guard
                        .eval(&self.cur)
                        .map_err(|e| self.eval_err(e))?
                    {
                        self.sc.enabled[k].push(c);
                    }
                }
                if self.sc.enabled[k].is_empty() {
                    all = false;
                    break;
                }
            }
            if !all {
                continue;
            }
            let m = mods.len();
            if m == 1 {
                // One participating module: one choice per enabled command.
                for j in 0..self.sc.enabled[0].len() {
                    let c = self.sc.enabled[0][j];
                    self.sc.selected.clear();
                    self.sc.selected.push(c);
                    self.choice(a as u32 + 1, dtmc_choices)?;
                }
                continue;
            }
            // Every combination of one enabled command per module: refused
            // before it is enumerated when there are too many.
            let combinations = self.sc.enabled[..m]
                .iter()
                .fold(1u128, |n, e| n.saturating_mul(e.len() as u128));
            if combinations > MAX_CHOICES_PER_STATE as u128 {
                let name = self.prog.actions.get(a).map_or("?", String::as_str);
                return Err(
                    self.too_many_choices(format!("choices for action `{name}`"), combinations)
                );
            }
            let mut odo = std::mem::take(&mut self.sc.odo);
            odo.clear();
            odo.resize(m, 0);
            loop {
                self.sc.selected.clear();
                for (k, &j) in odo.iter().enumerate() {
                    self.sc.selected.push(self.sc.enabled[k][j]);
                }
                self.choice(a as u32 + 1, dtmc_choices)?;
                let mut k = m;
                let mut done = true;
                while k > 0 {
                    k -= 1;
                    odo[k] += 1;
                    if odo[k] < self.sc.enabled[k].len() {
                        done = false;
                        break;
                    }
                    odo[k] = 0;
                }
                if done {
                    break;
                }
            }
            self.sc.odo = odo;
        }
        Ok(())
    }

    /// Builds the distribution of the choice made of `self.sc.selected`
    /// (one command per participating module) and appends it.
    fn choice(&mut self, action: u32, dtmc_choices: &mut usize) -> Result<(), ModelError> {
        if let [c] = self.sc.selected[..] {
            if self.const_probs[c as usize].is_some() {
                return self.single_choice(action, c, dtmc_choices);
            }
        }
        if let Some(&ic) = self
            .sc
            .selected
            .iter()
            .find(|&&c| self.interval_cmds[c as usize])
        {
            return self.interval_choice(action, ic);
        }
        let prog = self.prog;
        let sc = &mut self.sc;
        sc.probs.clear();
        sc.update_writes.clear();
        sc.writes.clear();
        sc.cmd_updates.clear();
        let view = Packed(&self.cur);
        for &c in &sc.selected {
            let cmd = &prog.commands[c as usize];
            sc.cmd_updates.push(sc.probs.len());
            let fixed = self.const_probs[c as usize].as_deref();
            let mut sum = 0.0;
            for (k, u) in cmd.updates.iter().enumerate() {
                let p = match fixed {
                    Some(ps) => ps[k].value(),
                    None => u
                        .prob
                        .eval(&view)
                        .map_err(|e| eval_error(&prog.src, e, state_string(prog, &self.cur)))?,
                };
                if fixed.is_none() && !(p >= 0.0 && p.is_finite()) {
                    return Err(ModelError::BadProbability {
                        message: format!("an update of this command has probability {p}"),
                        state: state_string(prog, &self.cur),
                        src: prog.src.clone(),
                        span: cmd.span.source_span(),
                    });
                }
                sum += p;
                sc.probs.push(p);
                let start = sc.writes.len() as u32;
                if p > 0.0 {
                    for a in self.flat[c as usize].update(k) {
                        let x = a.value(prog, &self.cur)?;
                        sc.writes.push(Write {
                            word: a.word,
                            clear: a.mask << a.shift,
                            set: ((x - a.low) as u64) << a.shift,
                        });
                    }
                }
                sc.update_writes.push((start, sc.writes.len() as u32));
            }
            if fixed.is_none() && !distribution::sums_to_one(sum) {
                return Err(ModelError::BadProbability {
                    message: format!("the probabilities of this command sum to {sum}, not 1"),
                    state: state_string(prog, &self.cur),
                    src: prog.src.clone(),
                    span: cmd.span.source_span(),
                });
            }
        }
        sc.cmd_updates.push(sc.probs.len());

        // Every combination of one update per command.
        let m = sc.selected.len();
        // One command has as many successors as its text has updates; only
        // synchronised commands multiply, so only they are counted (off
        // the single-module hot path).
        if m > 1 {
            let combinations = sc.cmd_updates[..=m]
                .windows(2)
                .fold(1u128, |n, w| n.saturating_mul((w[1] - w[0]) as u128));
            if combinations > MAX_CHOICES_PER_STATE as u128 {
                return Err(self.too_many_choices("successors in one choice".into(), combinations));
            }
        }
        let sc = &mut self.sc;
        sc.odo.clear();
        sc.odo.extend_from_slice(&sc.cmd_updates[..m]);
        let mut trans = std::mem::take(&mut sc.trans);
        trans.clear();
        loop {
            let mut p = 1.0;
            for &u in &sc.odo {
                p *= sc.probs[u];
            }
            if p > 0.0 {
                self.next.copy_from_slice(&self.cur);
                for &u in &sc.odo {
                    let (a, b) = sc.update_writes[u];
                    for w in &sc.writes[a as usize..b as usize] {
                        let x = &mut self.next[w.word as usize];
                        *x = (*x & !w.clear) | w.set;
                    }
                }
                let Ok(t) = lookup(&mut self.store, &mut self.recent, &self.next, self.limit)
                else {
                    self.sc.trans = trans;
                    return Err(self.too_many());
                };
                trans.push((t, p));
            }
            let mut k = m;
            let mut done = true;
            while k > 0 {
                k -= 1;
                sc.odo[k] += 1;
                if sc.odo[k] < sc.cmd_updates[k + 1] {
                    done = false;
                    break;
                }
                sc.odo[k] = sc.cmd_updates[k];
            }
            if done {
                break;
            }
        }
        let result = self.finish_choice(action, &mut trans, dtmc_choices);
        self.sc.trans = trans;
        result
    }

    /// [`Self::choice`] for a choice with the interval command `ic` among
    /// `self.sc.selected`: one interval choice of the model, whose bounds go
    /// to `self.patches`.
    ///
    /// Which products are representable. Alone, the interval command's
    /// set of distributions `{p : lo ≤ p ≤ hi, Σ p = 1}` over its updates
    /// is an interval choice; updates reaching the same state are merged
    /// by adding their bounds, which is exact (any mass in the summed
    /// bounds splits back into the updates' own bounds). Synchronised with
    /// commands of exact probabilities `q` (over their joint updates
    /// `j`), the choice's set is `{p ⊗ q}`. When `q` is a point mass
    /// (every other command has one update of positive probability), the
    /// set is `p` itself moved to the joint successors: exact. Otherwise
    /// the box `lo_i q_j ≤ P_ij ≤ hi_i q_j` that intervals could express is
    /// strictly larger (with `lo = 0`, `hi = 1` and `q = (½, ½)` it holds
    /// `P_11 = P_22 = ½`, which is no product), so the model is refused
    /// rather than silently made more pessimistic; two interval commands
    /// in one product are refused for the same reason.
    fn interval_choice(&mut self, action: u32, ic: u32) -> Result<(), ModelError> {
        let prog = self.prog;
        let cannot = |c: u32, message: String| ModelError::Invalid {
            message: format!("cannot represent this synchronisation as an interval MDP: {message}"),
            src: prog.src.clone(),
            span: prog.commands[c as usize].span.source_span(),
        };
        let selected = std::mem::take(&mut self.sc.selected);
        let result = (|| {
            // The single update of positive probability of each exact command.
            let mut fixed: Vec<(u32, usize)> = Vec::with_capacity(selected.len());
            for &c in &selected {
                if c == ic {
                    continue;
                }
                if self.interval_cmds[c as usize] {
                    return Err(cannot(
                        c,
                        "two synchronising commands have interval probabilities, and the \
                         product of two interval distributions is not an interval distribution"
                            .into(),
                    ));
                }
                let cmd = &prog.commands[c as usize];
                let view = Packed(&self.cur);
                let mut sum = 0.0;
                let mut positive = Vec::new();
                for (k, u) in cmd.updates.iter().enumerate() {
                    let p = u
                        .prob
                        .eval(&view)
                        .map_err(|e| eval_error(&prog.src, e, state_string(prog, &self.cur)))?;
                    if !(p >= 0.0 && p.is_finite()) {
                        return Err(ModelError::BadProbability {
                            message: format!("an update of this command has probability {p}"),
                            state: state_string(prog, &self.cur),
                            src: prog.src.clone(),
                            span: cmd.span.source_span(),
                        });
                    }
                    sum += p;
                    if p > 0.0 {
                        positive.push(k);
                    }
                }
                if !distribution::sums_to_one(sum) {
                    return Err(ModelError::BadProbability {
                        message: format!("the probabilities of this command sum to {sum}, not 1"),
                        state: state_string(prog, &self.cur),
                        src: prog.src.clone(),
                        span: cmd.span.source_span(),
                    });
                }
                match positive[..] {
                    [k] => fixed.push((c, k)),
                    _ => {
                        return Err(cannot(
                            c,
                            format!(
                                "in state {} this command has {} updates of positive probability \
                                 and synchronises with a command with interval probabilities; \
                                 the product of its distribution with an interval distribution \
                                 is not an interval distribution",
                                state_string(prog, &self.cur),
                                positive.len()
                            ),
                        ))
                    }
                }
            }
            let cmd = &prog.commands[ic as usize];
            let mut t: Vec<(u32, f64, f64)> = Vec::with_capacity(cmd.updates.len());
            for (k, u) in cmd.updates.iter().enumerate() {
                let view = Packed(&self.cur);
                let eval = |e: &super::expr::DExpr| {
                    e.eval(&view)
                        .map_err(|e| eval_error(&prog.src, e, state_string(prog, &self.cur)))
                };
                let lo = eval(&u.prob)?;
                let hi = match &u.upper {
                    Some(h) => eval(h)?,
                    None => lo,
                };
                if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 1.0) {
                    return Err(ModelError::BadProbability {
                        message: format!(
                            "update {} of this command has the interval [{lo}, {hi}], not within \
                             0 ≤ lo ≤ hi ≤ 1",
                            k + 1
                        ),
                        state: state_string(prog, &self.cur),
                        src: prog.src.clone(),
                        span: cmd.span.source_span(),
                    });
                }
                if hi == 0.0 {
                    continue;
                }
                self.next.copy_from_slice(&self.cur);
                for &(c, ku) in fixed.iter().chain(std::iter::once(&(ic, k))) {
                    for a in self.flat[c as usize].update(ku) {
                        let x = a.value(prog, &self.cur)?;
                        let w = &mut self.next[a.word as usize];
                        *w = (*w & !(a.mask << a.shift)) | (((x - a.low) as u64) << a.shift);
                    }
                }
                let Ok(succ) = lookup(&mut self.store, &mut self.recent, &self.next, self.limit)
                else {
                    return Err(self.too_many());
                };
                t.push((succ, lo, hi));
            }
            let checked =
                interval::check_choice(t).map_err(|message| ModelError::BadProbability {
                    message,
                    state: state_string(prog, &self.cur),
                    src: prog.src.clone(),
                    span: cmd.span.source_span(),
                })?;
            match checked {
                Choice::Exact(mut trans) => self.push_choice(action, &mut trans),
                Choice::Interval(t) => self.b.interval_choice(action, Choice::Interval(t)),
            }
        })();
        self.sc.selected = selected;
        result
    }

    /// [`Self::choice`] for a choice of one command whose probabilities are
    /// constants (see [`constant_probabilities`]), the common case of
    /// single-module models: each update writes its successor directly, with
    /// no write lists and no odometer over commands. Errors come out in the
    /// same order as in the general path: every update's assignments are
    /// evaluated and checked before any successor is looked up.
    fn single_choice(
        &mut self,
        action: u32,
        c: u32,
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        let prog = self.prog;
        let Some(probs) = self.const_probs[c as usize].as_deref() else {
            return Ok(());
        };
        let small = prog.model_type == ModelType::Mdp && probs.len() <= SMALL_CHOICE;
        if small && prog.words == 1 && self.one_word {
            return self.single_choice_word(action, c);
        }
        let flat = &self.flat[c as usize];
        let cur = &self.cur[..];
        let succ = &mut self.sc.succ_states;
        let slots = &mut self.sc.succ_slots;
        succ.clear();
        slots.clear();
        let mut trans = std::mem::take(&mut self.sc.trans);
        trans.clear();
        for (u, h) in probs.iter().enumerate() {
            let p = h.value();
            if p <= 0.0 {
                continue;
            }
            let at = succ.len();
            push_words(succ, cur);
            let next = &mut succ[at..];
            // The successor's dense slot: each written field changes it by
            // (new - old) * stride. Wrapping arithmetic, because the terms
            // may be negative; the sum is the exact slot of `next`, which is
            // in range (every field was checked against its bounds).
            let mut slot = self.cur_slot;
            for a in flat.update(u) {
                let x = match a.value(prog, cur) {
                    Ok(x) => x,
                    Err(e) => {
                        self.sc.trans = trans;
                        return Err(e);
                    }
                };
                let field = (x - a.low) as u64;
                let word = &mut next[a.word as usize];
                let old = (*word >> a.shift) & a.mask;
                *word = (*word & !(a.mask << a.shift)) | (field << a.shift);
                slot = slot
                    .wrapping_add((field as usize).wrapping_mul(a.stride))
                    .wrapping_sub((old as usize).wrapping_mul(a.stride));
            }
            slots.push(slot);
            // The update's number, for `push_small_choice` (which reads it
            // back as a `usize`).
            trans.push((u as u32, p));
        }
        for &k in &self.sc.succ_slots {
            self.store.touch_slot(k);
        }
        let w = prog.words;
        let (store, recent, limit) = (&mut self.store, &mut self.recent, self.limit);
        let (succ_states, slots) = (&self.sc.succ_states, &self.sc.succ_slots);
        // Successor `k` of the scratch lists, interned.
        let mut intern = |k: usize| {
            let s = &succ_states[k * w..k * w + w];
            intern_successor(store, recent, slots[k], s, limit)
        };
        if small {
            let mut order = [(0u32, 0usize); SMALL_CHOICE];
            let mut full = false;
            for (k, o) in order[..trans.len()].iter_mut().enumerate() {
                let Ok(i) = intern(k) else {
                    full = true;
                    break;
                };
                *o = (i, trans[k].0 as usize);
            }
            let n = trans.len();
            self.sc.trans = trans;
            if full {
                return Err(self.too_many());
            }
            return push_small_choice(&mut self.b, action, &mut order[..n], probs);
        }
        let mut full = false;
        for (k, t) in trans.iter_mut().enumerate() {
            let Ok(i) = intern(k) else {
                full = true;
                break;
            };
            *t = (i, t.1);
        }
        if full {
            self.sc.trans = trans;
            return Err(self.too_many());
        }
        let result = self.finish_choice(action, &mut trans, dtmc_choices);
        self.sc.trans = trans;
        result
    }

    /// [`Self::single_choice`] for one-word states, an MDP and at most
    /// [`SMALL_CHOICE`] updates, the bulk of the work on grid-like models:
    /// the successors, their dense slots and update numbers stay in stack
    /// arrays, so no scratch vector is written. The same errors in the same
    /// order: all assignments first, then the lookups in update order.
    fn single_choice_word(&mut self, action: u32, c: u32) -> Result<(), ModelError> {
        let prog = self.prog;
        let Some(probs) = self.const_probs[c as usize].as_deref() else {
            return Ok(());
        };
        let flat = &self.flat[c as usize];
        let cur = &self.cur[..];
        let mut next = [0u64; SMALL_CHOICE];
        let mut slots = [0usize; SMALL_CHOICE];
        let mut updates = [0usize; SMALL_CHOICE];
        let mut n = 0;
        // `probs.len() <= SMALL_CHOICE` (checked by the caller), so `n`
        // stays in range.
        for (u, h) in probs.iter().enumerate() {
            let p = h.value();
            if p <= 0.0 {
                continue;
            }
            let mut word = cur[0];
            let mut slot = self.cur_slot;
            for a in flat.update(u) {
                let x = a.value(prog, cur)?;
                // As in `single_choice`; one word, so `a.word == 0`.
                let field = (x - a.low) as u64;
                let old = (word >> a.shift) & a.mask;
                word = (word & !(a.mask << a.shift)) | (field << a.shift);
                slot = slot
                    .wrapping_add((field as usize).wrapping_mul(a.stride))
                    .wrapping_sub((old as usize).wrapping_mul(a.stride));
            }
            next[n] = word;
            slots[n] = slot;
            updates[n] = u;
            n += 1;
        }
        for &k in &slots[..n] {
            self.store.touch_slot(k);
        }
        let mut order = [(0u32, 0usize); SMALL_CHOICE];
        for k in 0..n {
            let s = std::slice::from_ref(&next[k]);
            let i = intern_successor(&mut self.store, &mut self.recent, slots[k], s, self.limit);
            let Ok(i) = i else {
                return Err(self.too_many());
            };
            order[k] = (i, updates[k]);
        }
        push_small_choice(&mut self.b, action, &mut order[..n], probs)
    }

    /// Hands the successors of a finished choice on: merged into the
    /// state's single choice (DTMC) or sorted, merged and appended (MDP).
    fn finish_choice(
        &mut self,
        action: u32,
        trans: &mut Vec<(u32, f64)>,
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        if self.prog.model_type == ModelType::Dtmc {
            *dtmc_choices += 1;
            self.sc.dtmc.extend_from_slice(trans);
            Ok(())
        } else {
            merge_sorted(trans);
            self.push_choice(action, trans)
        }
    }

    /// Appends a choice with its (sorted, merged) successors, rescaled to
    /// sum to 1 ([`distribution::renormalise`]; each command's sum was
    /// checked, a product of commands or a merge may still round above 1).
    fn push_choice(&mut self, action: u32, trans: &mut [(u32, f64)]) -> Result<(), ModelError> {
        distribution::renormalise(trans);
        self.b.push_choice(action, trans)
    }
}

/// Whether `prog` is simple (see [`Explorer::simple_groups`]).
fn is_simple(prog: &Program) -> bool {
    let fits = |c: &u32| {
        let cmd = &prog.commands[*c as usize];
        constant_probabilities(cmd).is_some() && Guard::new(&cmd.guard).cannot_fail()
    };
    prog.model_type == ModelType::Mdp
        && prog.sync.iter().all(|mods| mods.len() == 1)
        && prog.unlabelled.iter().all(fits)
        && prog.sync.iter().flatten().flatten().all(fits)
}

/// The update probabilities of `cmd` when they are all constants that
/// [`Explorer::choice`] would accept in every state (so it may skip both
/// their evaluation and their checks); `None` otherwise.
fn constant_probabilities(cmd: &super::compile::CCommand) -> Option<Box<[f64]>> {
    use super::expr::DExpr;
    // Interval commands take `Explorer::interval_choice`, which checks
    // their bounds per state.
    if cmd.updates.iter().any(|u| u.upper.is_some()) {
        return None;
    }
    let ps: Vec<f64> = cmd
        .updates
        .iter()
        .map(|u| match u.prob {
            DExpr::Const(p) if p >= 0.0 && p.is_finite() => Some(p),
            _ => None,
        })
        .collect::<Option<_>>()?;
    // The same summation order as `choice`, so the check is identical.
    let sum: f64 = ps.iter().fold(0.0, |a, &p| a + p);
    if !distribution::sums_to_one(sum) {
        return None;
    }
    // Rescaled once here, so that the choices of this command usually sum
    // to exactly 1 and need no rescaling of their own (`push_choice`).
    let mut ps: Vec<(usize, f64)> = ps.into_iter().enumerate().collect();
    distribution::renormalise(&mut ps);
    Some(ps.into_iter().map(|x| x.1).collect())
}

/// The index of successor `s` (dense slot `slot`), added if new: through
/// the dense index, or the recent successors and the hash table.
#[inline(always)]
fn intern_successor(
    store: &mut StateStore,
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

/// Appends an MDP choice of at most [`SMALL_CHOICE`] successors given as
/// `(successor, update number)` pairs, with the result of
/// `Explorer::finish_choice` on the same successors: sorted stably by
/// successor, duplicates summed in that order, the same size checks. A
/// successor reached by one update appends the update's interned
/// probability (`probs[u]`) without hashing it; a sum is interned.
fn push_small_choice(
    b: &mut MdpBuilder,
    action: u32,
    order: &mut [(u32, usize)],
    probs: &[Interned],
) -> Result<(), ModelError> {
    insertion_sort(order);
    let n = order.len();
    let mut sum = 0.0;
    let mut r = 0;
    while r < n {
        let (s, u) = order[r];
        let mut end = r + 1;
        if end < n && order[end].0 == s {
            let mut p = probs[u].value();
            while end < n && order[end].0 == s {
                p += probs[order[end].1].value();
                end += 1;
            }
            sum += p;
            b.transition(s, p);
        } else {
            sum += probs[u].value();
            b.transition_interned(s, probs[u]);
        }
        r = end;
    }
    // The rare case: the command's rescaled constants still sum to a
    // little off 1, or a merge rounded (as `Explorer::push_choice` does).
    if sum != 1.0 {
        b.renormalise_pending();
    }
    b.close_choice(action)
}

/// Choices up to this many successors are sorted by insertion.
const SMALL_CHOICE: usize = 8;

/// Sorts a few `(successor, payload)` pairs by successor (stable, so
/// duplicates keep their order and their probabilities are summed in the
/// same order on every path; the payload is a probability or an update
/// number).
#[inline]
fn insertion_sort<T: Copy>(t: &mut [(u32, T)]) {
    for i in 1..t.len() {
        let x = t[i];
        let mut j = i;
        while j > 0 && t[j - 1].0 > x.0 {
            t[j] = t[j - 1];
            j -= 1;
        }
        t[j] = x;
    }
}

/// Sorts successors by state and sums the probabilities of duplicates.
fn merge_sorted(t: &mut Vec<(u32, f64)>) {
    if t.len() <= 1 {
        return;
    }
    if t.len() <= SMALL_CHOICE {
        insertion_sort(t);
    } else {
        t.sort_unstable_by_key(|x| x.0);
    }
    let mut w = 0;
    for r in 1..t.len() {
        if t[r].0 == t[w].0 {
            t[w].1 += t[r].1;
        } else {
            w += 1;
            t[w] = t[r];
        }
    }
    t.truncate(w + 1);
}

/// Evaluates a compiled predicate on every state of `mdp` using its
/// valuations (which must be in the program's variable order); the result
/// is a label bit set. Errors point into `src`.
pub(crate) fn predicate_bits(
    src: &crate::model::error::Source,
    pred: &super::expr::BExpr,
    mdp: &Mdp,
    span: Span,
) -> Result<Vec<u64>, ModelError> {
    let Some(vals) = &mdp.valuations else {
        return Err(ModelError::Invalid {
            message: "the model has no variable valuations".into(),
            src: src.clone(),
            span: span.source_span(),
        });
    };
    let nv = vals.names.len();
    let mut bits = vec![0u64; (mdp.num_states as usize).div_ceil(64)];
    for s in 0..mdp.num_states as usize {
        let row = vals.values.get(s * nv..s * nv + nv).unwrap_or(&[]);
        if pred
            .eval(&Unpacked(row))
            .map_err(|e| eval_error(src, e, format!("state {s}")))?
        {
            bits[s / 64] |= 1 << (s % 64);
        }
    }
    Ok(bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two modules (general path), a single-command module with constant
    /// probabilities (fast path), a state-dependent probability and
    /// bounded arithmetic: the dense and the hashed index must give the
    /// same MDP, state numbering included.
    const MODEL: &str = "mdp
const int N = 6;
module a
  x : [0..N] init 0;
  [] x < N -> 0.5 : (x' = min(x + 2, N)) + 0.5 : (x' = max(x - 1, 0));
  [go] true -> (x' = N - x);
endmodule
module b
  y : [-3..3] init 0;
  [go] y < 3 -> x / N : (y' = y + 1) + 1 - x / N : (y' = y - 1 < -3 ? -3 : y - 1);
  [go] y = 3 -> true;
endmodule
label \"top\" = x = N;
";

    #[test]
    fn dense_and_hashed_index_agree() {
        let prog = super::super::compile_str("m.prism", MODEL, &[]).expect("compiles");
        let opts = LoadOptions::default();
        let hashed_paths = Paths {
            dense_max: 0,
            ..Paths::FASTEST
        };
        let dense = explore_with(&prog, &opts, Paths::FASTEST).expect("explores");
        let hashed = explore_with(&prog, &opts, hashed_paths).expect("explores");
        assert!(StateStore::new(&prog, DENSE_MAX_SLOTS).is_dense());
        assert!(!StateStore::new(&prog, 0).is_dense());
        assert!(dense.num_states > 10, "{} states", dense.num_states);
        assert_eq!(dense, hashed);
    }

    #[test]
    fn state_limit_is_reported_with_both_indices() {
        let prog = super::super::compile_str("m.prism", MODEL, &[]).expect("compiles");
        let opts = LoadOptions {
            max_states: Some(5),
            ..LoadOptions::default()
        };
        for dense_max in [DENSE_MAX_SLOTS, 0] {
            let paths = Paths {
                dense_max,
                ..Paths::FASTEST
            };
            let err = explore_with(&prog, &opts, paths).unwrap_err();
            assert!(
                matches!(err, ModelError::TooManyStates { limit: 5, .. }),
                "{err:?}"
            );
        }
    }

    /// A simple program (one command per choice, constant probabilities,
    /// guards of atoms): the simple expansion, the general one, with and
    /// without the one-word path, and both indices give the same MDP, the
    /// same state-limit error and the same
    /// first out-of-range error (in a state reached after others whose
    /// choices were built without error).
    #[test]
    fn simple_expansion_agrees_with_the_general_one() {
        let model = |bound: &str, up: &str| {
            format!(
                "mdp
module m
  x : [0..5] init 0;
  y : [-2..{bound}] init 0;
  b : bool init false;
  [a] x < 5 & !b -> 0.5 : (x' = min(x + 1, 5)) + 0.5 : (y' = max(y - 1, -2)) & (b' = x = 2);
  [c] y >= -1 | x = 5 -> 0.25 : (y' = {up}) + 0.75 : (x' = 0) & (b' = !b);
  [] b -> (b' = false);
endmodule
"
            )
        };
        let ok = super::super::compile_str("m.prism", &model("9", "min(y + 2, 9)"), &[])
            .expect("compiles");
        let bad =
            super::super::compile_str("m.prism", &model("3", "y + 2"), &[]).expect("compiles");
        let limited = LoadOptions {
            max_states: Some(20),
            ..LoadOptions::default()
        };
        for prog in [&ok, &bad] {
            assert!(is_simple(prog), "the program is simple");
            for opts in [LoadOptions::default(), limited.clone()] {
                let mut runs = Vec::new();
                for dense_max in [DENSE_MAX_SLOTS, 0] {
                    for simple in [true, false] {
                        for one_word in [true, false] {
                            let paths = Paths {
                                dense_max,
                                simple,
                                one_word,
                            };
                            runs.push(format!("{:?}", explore_with(prog, &opts, paths)));
                        }
                    }
                }
                assert!(runs.iter().all(|r| *r == runs[0]), "{runs:#?}");
            }
        }
        let full = explore(&ok, &LoadOptions::default()).expect("explores");
        assert!(full.num_states > 20, "{} states", full.num_states);
        let err = explore(&bad, &LoadOptions::default()).unwrap_err();
        assert!(
            matches!(err, ModelError::OutOfBounds { ref var, .. } if var == "y"),
            "{err:?}"
        );
    }
}
