//! Breadth-first exploration of a compiled PRISM [`Program`] into an
//! explicit [`Mdp`].
//!
//! States are bit-packed into `words` 64-bit words and stored back to back
//! in one vector; a `hashbrown::HashTable<u32>` maps a packed state to its
//! index (the table holds only indices, the keys live in the vector), so a
//! state costs `8 * words + ~5` bytes during exploration. Indices are
//! assigned in discovery order, so processing indices in increasing order
//! *is* the BFS and the CSR arrays can be appended to directly (through
//! the [`MdpBuilder`]).
//!
//! This module holds the explorer itself (its state, the BFS loop and the
//! initial states); the parts are, by concept:
//!
//! * [`store`]: the packed states and their index (dense or hashed), the
//!   recent-successor cache;
//! * [`guards`]: commands in flat form and the guard index;
//! * [`choices`]: the general choice generation (synchronisation,
//!   products of updates, interval choices, DTMCs);
//! * [`single`]: the fast path of single commands with constant
//!   probabilities and the test for simple programs;
//! * [`labels`]: labels and valuations of the explored states.

mod choices;
mod guards;
mod labels;
mod single;
mod store;

pub use choices::MAX_CHOICES_PER_STATE;

use guards::{FlatCommand, GuardIndex, Write};
use labels::annotate;
pub(crate) use labels::predicate_bits;
use single::constant_probabilities;
use store::{copy_words, RecentSuccessors, StateStore, DENSE_MAX_SLOTS};

use super::compile::{eval_error, InitSpec, Program};
use super::expr::{EvalError, Packed};
use crate::model::builder::MdpBuilder;
use crate::model::error::ModelError;
use crate::model::mdp::{Label, Mdp, Valuations};
use crate::model::probs::Interned;
use crate::model::{ExploreProgress, LoadOptions, ProgressHook};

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
            .map(|m| GuardIndex::unlabelled(prog, m))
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
