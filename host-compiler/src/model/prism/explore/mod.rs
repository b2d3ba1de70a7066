//! Breadth-first exploration of a compiled PRISM [`Program`] into an
//! explicit [`Mdp`].
//!
//! States are bit-packed into `words` 64-bit words and stored back to back
//! in one vector; an index maps a packed state to its number: a dense
//! vector over the variables' ranges when they are small, a
//! [`word_table`] for one-word states otherwise (key and number side by
//! side, 16 bytes per slot), and a `hashbrown::HashTable<u32>` for longer
//! states (the table holds only numbers, the keys live in the vector).
//! Indices are assigned in discovery order, so processing indices in
//! increasing order *is* the BFS and the CSR arrays can be appended to
//! directly (through
//! the [`MdpBuilder`]). Large frontiers may be expanded in rounds on
//! several threads with the same numbering and rows ([`parallel`]).
//!
//! This module holds the explorer itself (its state, the BFS loop and the
//! initial states); the parts are, by concept:
//!
//! * [`store`]: the packed states and their index (dense or hashed), the
//!   recent-successor cache;
//! * [`word_table`]: the hashed index of one-word states;
//! * [`guards`]: commands in flat form, the guard index and the guard
//!   tables;
//! * [`choices`]: the general choice generation (synchronisation,
//!   products of updates, interval choices, DTMCs);
//! * [`single`]: the fast paths of single commands with constant
//!   probabilities and of certain synchronised choices, and the test for
//!   simple programs;
//! * [`labels`]: labels and valuations of the explored states;
//! * [`parallel`]: the BFS loop, sequential or in parallel rounds
//!   (`SHIELDC_EXPLORE_THREADS=1` forces the sequential one).

mod choices;
mod guards;
mod labels;
mod parallel;
mod single;
mod store;
mod word_table;

pub use choices::MAX_CHOICES_PER_STATE;

use guards::{FlatCommand, GuardIndex, Write};
use labels::annotate;
pub(crate) use labels::predicate_bits;
use single::constant_probabilities;
use store::{copy_words, Interner, RecentSuccessors, StateStore, DENSE_MAX_SLOTS};

use super::compile::{eval_error, InitSpec, Program};
use super::expr::{EvalError, Packed};
use crate::model::builder::MdpBuilder;
use crate::model::error::ModelError;
use crate::model::mdp::{Label, Mdp, Valuations};
use crate::model::probs::Interned;
use crate::model::LoadOptions;

/// Largest number of valuations an `init ... endinit` block is checked on.
const MAX_INIT_CANDIDATES: u128 = 1 << 26;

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

/// The parts of the explorer that every thread reads and none writes:
/// the commands in flat form and their indices.
struct Tables {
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
    /// [`Paths::shortcuts`].
    shortcuts: bool,
}

/// The explorer of one thread: the sequential BFS has one, with the
/// [`StateStore`] itself (`S`); each worker of the parallel BFS has one
/// per block of states, with an [`store::Overlay`] on the store and a
/// fragment builder (see [`parallel`]).
struct Explorer<'p, S = StateStore> {
    prog: &'p Program,
    t: &'p Tables,
    store: S,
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
}

/// Explores `prog` from its initial states.
pub fn explore(prog: &Program, options: &LoadOptions) -> Result<Mdp, ModelError> {
    let threads = parallel::threads();
    explore_with(
        prog,
        options,
        Paths {
            threads,
            ..Paths::FASTEST
        },
    )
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
    /// Guard tables ([`guards::GuardIndex`]) and
    /// [`Explorer::certain_choice`].
    shortcuts: bool,
    /// Threads of the parallel BFS (1: sequential; see [`parallel`]).
    threads: usize,
    /// The smallest frontier expanded in parallel.
    parallel_from: u32,
    /// Whether rounds are timed to choose between the threads and one
    /// thread (`false`: always the threads; see [`parallel`]).
    adaptive: bool,
}

impl Paths {
    /// What [`explore`] uses, on one thread.
    const FASTEST: Paths = Paths {
        dense_max: DENSE_MAX_SLOTS,
        simple: true,
        one_word: true,
        shortcuts: true,
        threads: 1,
        parallel_from: parallel::PARALLEL_FROM,
        adaptive: true,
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
    let tables = Tables {
        interval_cmds,
        shortcuts: paths.shortcuts,
        flat,
        const_probs,
        unlabelled: (0..prog.modules.len() as u32)
            .map(|m| GuardIndex::unlabelled(prog, m, paths.shortcuts))
            .collect(),
        sync: prog
            .sync
            .iter()
            .map(|mods| {
                mods.iter()
                    .map(|cmds| GuardIndex::new(prog, cmds, paths.shortcuts))
                    .collect()
            })
            .collect(),
    };
    let mut ex = Explorer::new(prog, &tables, store, b, limit, paths.one_word);
    let simple = ex.simple_groups().filter(|_| paths.simple);
    ex.initial_states()?;
    parallel::bfs(&mut ex, simple.as_deref(), options, paths)?;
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

impl<'p, S: Interner> Explorer<'p, S> {
    /// An explorer interning into `store` and appending to `b`.
    fn new(
        prog: &'p Program,
        t: &'p Tables,
        store: S,
        b: MdpBuilder,
        limit: u64,
        one_word: bool,
    ) -> Self {
        let mut ex = Explorer {
            prog,
            t,
            store,
            cur_slot: 0,
            limit,
            one_word,
            b,
            initial: Vec::new(),
            sc: Scratch {
                enabled: vec![Vec::new(); prog.modules.len()],
                ..Scratch::default()
            },
            cur: vec![0; prog.words],
            next: vec![0; prog.words],
            recent: RecentSuccessors::default(),
        };
        // A dense lookup is cheaper than the scan of the recent successors.
        ex.recent.enabled = !ex.store.is_dense();
        ex
    }

    /// Appends the choices of the state in `self.cur` (dense slot
    /// `self.cur_slot`) as the builder's next state: through the simple
    /// expansion when `simple` holds the groups of a simple program.
    fn expand(&mut self, simple: Option<&[(u32, GuardIndex)]>) -> Result<(), ModelError> {
        self.recent.clear();
        self.b.begin_state();
        match simple {
            Some(groups) => self.simple_state_choices(groups)?,
            None => self.state_choices()?,
        }
        self.b.end_state()?.map_err(|_| ModelError::Deadlock {
            state: state_string(self.prog, &self.cur),
            src: self.prog.src.clone(),
            span: self.prog.type_span.source_span(),
        })
    }
}

impl Explorer<'_> {
    /// The deadlock error of stored state `i`.
    fn deadlock(&self, i: u32) -> ModelError {
        ModelError::Deadlock {
            state: state_string(self.prog, self.store.state(i)),
            src: self.prog.src.clone(),
            span: self.prog.type_span.source_span(),
        }
    }

    /// [`Self::expand`] of stored state `i`, which must be the builder's
    /// next state.
    fn expand_stored(
        &mut self,
        i: u32,
        simple: Option<&[(u32, GuardIndex)]>,
    ) -> Result<(), ModelError> {
        copy_words(&mut self.cur, self.store.state(i));
        self.cur_slot = self.store.slot(&self.cur);
        self.expand(simple)
    }
}

impl<S: Interner> Explorer<'_, S> {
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
}

impl Explorer<'_> {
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
}

#[cfg(test)]
mod tests {
    use super::single::is_simple;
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
        assert!(is_simple(&ok) && is_simple(&bad), "the programs are simple");
        let mut variants = Vec::new();
        for dense_max in [DENSE_MAX_SLOTS, 0] {
            for simple in [true, false] {
                for one_word in [true, false] {
                    variants.push(Paths {
                        dense_max,
                        simple,
                        one_word,
                        ..Paths::FASTEST
                    });
                }
            }
        }
        assert_paths_agree(&ok, &bad, 20, &variants);
    }

    /// `ok` and `bad` explored with every one of `variants`, with the
    /// default options and with a limit of `limit` states: the same result
    /// (MDP or error) for every variant. `ok` has more than `limit`
    /// states, and `bad` fails with `y` out of its bounds.
    fn assert_paths_agree(ok: &Program, bad: &Program, limit: u64, variants: &[Paths]) {
        let limited = LoadOptions {
            max_states: Some(limit),
            ..LoadOptions::default()
        };
        for prog in [ok, bad] {
            for opts in [LoadOptions::default(), limited.clone()] {
                let runs: Vec<String> = variants
                    .iter()
                    .map(|&paths| format!("{:?}", explore_with(prog, &opts, paths)))
                    .collect();
                assert!(runs.iter().all(|r| *r == runs[0]), "{runs:#?}");
            }
        }
        let full = explore(ok, &LoadOptions::default()).expect("explores");
        assert!(full.num_states as u64 > limit, "{} states", full.num_states);
        let err = explore(bad, &LoadOptions::default()).unwrap_err();
        assert!(
            matches!(err, ModelError::OutOfBounds { ref var, .. } if var == "y"),
            "{err:?}"
        );
    }

    /// Guard tables and certain choices (`Paths::shortcuts`) change
    /// nothing: on synchronised modules whose commands have one certain
    /// update (the shortcut; one reads the other module's variable, which
    /// the same choice writes), several updates, or guards with tree parts
    /// (no table), the same MDP with and without them, with the dense and
    /// the hashed index; and the same first error, for an assignment out
    /// of bounds in the second module of a certain choice and for a state
    /// limit.
    #[test]
    fn shortcuts_change_nothing() {
        let model = |bound: &str| {
            format!(
                "mdp
module a
  x : [0..4] init 0;
  b : bool init false;
  [go] x < 4 & !b -> (x' = x + 1);
  [go] x = 4 | b -> (b' = !b) & (x' = 0);
  [tick] true -> 0.5 : (x' = max(x - 1, 0)) + 0.5 : (b' = true);
  [] x * 2 = 6 -> (b' = false);
endmodule
module c
  y : [0..{bound}] init 0;
  [go] y < 3 -> (y' = y + 2);
  [go] y >= 2 -> (y' = min(x, y - 2));
  [tick] y = 0 | y = 3 -> (y' = 1);
  [tick] mod(y, 2) = 1 -> (y' = 0);
endmodule
"
            )
        };
        let ok = super::super::compile_str("m.prism", &model("4"), &[]).expect("compiles");
        // `y' = y + 2` from y = 2 leaves [0..3] on a certain `go` choice.
        let bad = super::super::compile_str("m.prism", &model("3"), &[]).expect("compiles");
        let mut variants = Vec::new();
        for dense_max in [DENSE_MAX_SLOTS, 0] {
            for shortcuts in [true, false] {
                variants.push(Paths {
                    dense_max,
                    shortcuts,
                    ..Paths::FASTEST
                });
            }
        }
        assert_paths_agree(&ok, &bad, 7, &variants);
    }

    /// The sequential BFS and the parallel one on 2 and 3 threads (and
    /// on 2 with timed rounds), with
    /// rounds from a frontier of `from` states on: the same MDP (rows,
    /// probability bits, labels, valuations) and the same UMB bytes, or
    /// the same error. Returns the sequential result and the counts of
    /// [`parallel::COUNTS`] of the parallel runs.
    fn compare_parallel(
        prog: &Program,
        opts: &LoadOptions,
        from: u32,
    ) -> (Result<Mdp, ModelError>, [u64; 3]) {
        // A cap, so that a model that grows without bound fails the test.
        let opts = &LoadOptions {
            max_states: opts.max_states.or(Some(1 << 20)),
            ..opts.clone()
        };
        let seq = explore_with(prog, opts, Paths::FASTEST);
        parallel::COUNTS.with(|c| c.set([0; 3]));
        for dense_max in [DENSE_MAX_SLOTS, 0] {
            let one = Paths {
                dense_max,
                ..Paths::FASTEST
            };
            let seq = explore_with(prog, opts, one);
            // Always in rounds on 2 and 3 threads, and rounds timed to
            // choose between the threads and one (modes mixed in one run).
            for (threads, adaptive) in [(2, false), (3, false), (2, true)] {
                let paths = Paths {
                    threads,
                    parallel_from: from,
                    adaptive,
                    ..one
                };
                let par = explore_with(prog, opts, paths);
                match (&seq, &par) {
                    (Ok(a), Ok(b)) => {
                        assert_eq!(a, b, "{threads} threads, dense_max {dense_max}");
                        assert_eq!(a.prob.distinct(), b.prob.distinct());
                        assert!(
                            crate::model::umb::write(a) == crate::model::umb::write(b),
                            "UMB bytes differ ({threads} threads)"
                        );
                    }
                    _ => assert_eq!(
                        format!("{seq:?}"),
                        format!("{par:?}"),
                        "{threads} threads, dense_max {dense_max}"
                    ),
                }
            }
        }
        let counts = parallel::COUNTS.with(|c| c.get());
        (seq, counts)
    }

    /// A model whose frontier grows past the parallel threshold: two
    /// modules (general path), a state-dependent probability, a DTMC-free
    /// MDP with duplicate successors at the walls, and a two-word state
    /// (two 31-bit and a 30-bit variable).
    fn big_model(kind: &str, n: u32) -> String {
        format!(
            "{kind}
const int N = {n};
module a
  x : [0..N] init 0;
  big : [0..2000000000] init 0;
  v : [0..2000000000] init 5;
  [] x < N -> 0.5 : (x' = min(x + 2, N)) + 0.25 : (x' = max(x - 1, 0)) + 0.25 : (big' = min(big + 1000000000, 2000000000));
  [go] true -> 0.5 : (x' = N - x) + 0.5 : (x' = x);
endmodule
module b
  y : [-3..N] init 0;
  w : [0..1000000000] init 0;
  [go] y < N -> x / N : (y' = y + 1) + 1 - x / N : (y' = y - 1 < -3 ? -3 : y - 1);
  [go] y = N -> true;
  [] y > 0 -> 0.5 : (w' = 1000000000 - w) + 0.5 : (y' = y - 1);
endmodule
label \"top\" = x = N;
"
        )
    }

    /// The grid world of the benchmarks (simple program, one-word states,
    /// dense index) at side `n`.
    fn grid(n: u32) -> Program {
        let text = include_str!("../../../../benches/models/grid.prism");
        let consts = LoadOptions::parse_consts(&format!("N={n}")).expect("constants");
        super::super::compile_str("grid.prism", text, &consts).expect("compiles")
    }

    #[test]
    fn parallel_bfs_agrees_with_the_sequential_one() {
        let small = super::super::compile_str("m.prism", MODEL, &[]).expect("compiles");
        let (seq, _) = compare_parallel(&small, &LoadOptions::default(), 2);
        assert!(seq.is_ok());
        let g = grid(60);
        let (seq, counts) = compare_parallel(&g, &LoadOptions::default(), 2);
        assert_eq!(seq.expect("explores").num_states, 3600);
        assert!(counts[0] > 10 && counts[1] > 3000, "{counts:?}");
        // Small frontiers cut into small blocks: some states are expanded
        // again after renumbering (the fallback is exercised).
        let (seq, counts) = compare_parallel(&g, &LoadOptions::default(), 8);
        assert!(seq.is_ok());
        assert!(counts[0] > 0, "{counts:?}");
        for kind in ["mdp", "dtmc"] {
            let text = big_model(kind, 40);
            let prog = super::super::compile_str("big.prism", &text, &[]).expect("compiles");
            assert!(prog.words > 1, "two-word states");
            let (seq, counts) = compare_parallel(&prog, &LoadOptions::default(), 4);
            let mdp = seq.expect("explores");
            assert!(mdp.num_states > 2000, "{kind}: {} states", mdp.num_states);
            assert!(counts[1] > 1000, "{kind}: {counts:?}");
            assert!(counts[2] > 0, "{kind}: no state expanded again: {counts:?}");
        }
        // With the default threshold, the grid's thin frontier (one
        // diagonal) stays on one thread.
        let (seq, counts) =
            compare_parallel(&grid(400), &LoadOptions::default(), parallel::PARALLEL_FROM);
        assert_eq!(seq.expect("explores").num_states, 160_000);
        assert_eq!(counts[0], 0, "{counts:?}");
    }

    /// Errors found by a worker are the sequential run's first error: the
    /// state limit at several values (inside a round, at a block
    /// boundary), an out-of-range value reached late, and a deadlock, with
    /// and without `fix_deadlocks`.
    #[test]
    fn parallel_bfs_reports_the_sequential_errors() {
        let g = grid(60);
        for limit in [1, 100, 1000, 1234, 2000, 3599, 3600] {
            let opts = LoadOptions {
                max_states: Some(limit),
                ..LoadOptions::default()
            };
            let (seq, counts) = compare_parallel(&g, &opts, 2);
            assert_eq!(seq.is_ok(), limit >= 3600, "limit {limit}");
            assert!(limit < 100 || counts[0] > 0, "{counts:?}");
        }
        // `x` leaves its range only in the far corner, after many rounds.
        let text = include_str!("../../../../benches/models/grid.prism").replace(
            "(x'=min(x+1,N-1))",
            "(x'=x+(y=N-1?1:0)+(x<N-1?1:0)-(x=N-1&y<N-1?1:0))",
        );
        let consts = LoadOptions::parse_consts("N=60").expect("constants");
        let bad = super::super::compile_str("grid.prism", &text, &consts).expect("compiles");
        let (seq, counts) = compare_parallel(&bad, &LoadOptions::default(), 2);
        assert!(
            matches!(seq, Err(ModelError::OutOfBounds { ref var, .. }) if var == "x"),
            "{seq:?}"
        );
        assert!(counts[0] > 0, "{counts:?}");
        // Deadlocks: the states with `x = N` have no choice.
        let dead = big_model("mdp", 40)
            .replace("[go] true ->", "[go] x < N ->")
            .replace("[] x < N ->", "[] x < N - 1 ->");
        let prog = super::super::compile_str("dead.prism", &dead, &[]).expect("compiles");
        let (seq, _) = compare_parallel(&prog, &LoadOptions::default(), 4);
        assert!(matches!(seq, Err(ModelError::Deadlock { .. })), "{seq:?}");
        let fixed = LoadOptions {
            fix_deadlocks: true,
            ..LoadOptions::default()
        };
        let (seq, counts) = compare_parallel(&prog, &fixed, 4);
        let mdp = seq.expect("explores");
        assert!(mdp.label("deadlock").is_some_and(|l| l.count() > 0));
        assert!(counts[0] > 0, "{counts:?}");
    }

    /// The QComp models beside the checkout (skipped visibly without them).
    #[test]
    fn parallel_bfs_agrees_on_the_benchmark_models() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/prism");
        let models = [
            ("consensus/consensus.2.prism", "K=2"),
            ("consensus/consensus.4.prism", "K=2"),
            ("csma/csma.2-2.prism", ""),
            ("csma/csma.3-2.prism", ""),
            ("firewire/firewire.false.prism", "delay=3,deadline=200"),
        ];
        for (file, consts) in models {
            let path = dir.join(file);
            let Ok(text) = std::fs::read_to_string(&path) else {
                println!("SKIP: {} is not present", path.display());
                continue;
            };
            let consts = LoadOptions::parse_consts(consts).expect("constants");
            let prog = super::super::compile_str(file, &text, &consts).expect("compiles");
            let (seq, counts) = compare_parallel(&prog, &LoadOptions::default(), 16);
            let mdp = seq.expect("explores");
            assert!(counts[0] > 0, "{file}: {counts:?}");
            println!("{file}: {} states, {counts:?}", mdp.num_states);
        }
    }
}
