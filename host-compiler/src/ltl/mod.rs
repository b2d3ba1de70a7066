//! Safety LTL front end: formulas to minimal bad-prefix DFAs.
//!
//! The pipeline, one module per step:
//! [`lexer`] and [`parser`] (Spot-compatible syntax, spans) →
//! [`lower`] (negation normal form in the hash-consed [`formula`] arena,
//! past operators into the [`past`] observer) →
//! [`explore`] (formula progression with symbolic letter splitting) →
//! [`safety`] (bad states by satisfiability, the exact safety decision, on
//! the Büchi [`tableau`]) → [`classes`] (global letter classes) → [`minimize`]
//! (Hopcroft) → [`Dfa`]. [`export`] writes JSON, HOA and DOT;
//! [`reference`] is an independent evaluator used by the tests.
//!
//! The DFA reads the word `L(s0) L(s1) ...`: the formula is evaluated at
//! position 0 of that word, [`Dfa::initial`] is the state before any letter,
//! and a state is bad iff every infinite continuation violates the formula.

pub mod ast;
pub mod classes;
pub mod dfa;
pub mod error;
pub mod explore;
pub mod export;
pub mod formula;
pub mod lexer;
pub mod lower;
pub mod minimize;
pub mod parser;
pub mod past;
pub mod reference;
pub mod safety;
pub mod tableau;

use std::time::{Duration, Instant};

use rustc_hash::FxHashMap;

pub use ast::{Ast, AstKind, Interval, Span};
pub use dfa::{Dfa, LetterClasses};
pub use error::{LassoWord, LtlError};
pub use parser::parse;

use classes::Cube;
use error::source;
use explore::{Exceeded, Explored};

/// Limits of [`compile_with`].
#[derive(Debug, Clone, Copy)]
pub struct CompileOptions {
    /// Most states of the unminimised automaton before giving up.
    pub max_states: usize,
    /// Most nesting levels of the formula.
    pub max_depth: usize,
    /// Most work units of the construction before giving up: formula
    /// operations (operands normalised, restrictions, DNF clauses combined,
    /// letter cubes split; see [`formula::FormulaArena::work`]). The state
    /// limit alone does not bound the time, as one state of a formula with
    /// many interleaved obligations can cost millions of operations.
    pub max_work: u64,
}

/// The default of [`CompileOptions::max_work`]: 2.5·10^8 units, over 10
/// times what the largest benchmark formula needs. A unit's cost depends on
/// the formula: 5·10^6 to 1.5·10^7 units per second were measured on one
/// core of the project's machine, so the default stops a construction after
/// 17 to 50 s (see `docs/formula-language.md`, "Limits").
pub const DEFAULT_MAX_WORK: u64 = 250_000_000;

impl Default for CompileOptions {
    fn default() -> Self {
        CompileOptions {
            max_states: 2_000_000,
            max_depth: parser::DEFAULT_MAX_DEPTH,
            max_work: DEFAULT_MAX_WORK,
        }
    }
}

/// How a formula was shown to be a safety property.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Safety {
    /// After simplification it lies in the syntactic safety fragment.
    Syntactic,
    /// It uses liveness operators, but every word whose prefixes can all be
    /// extended to models satisfies it (the product of the DFA's good part
    /// with the tableau of its negation is empty), so it is safety.
    Semantic,
}

/// What the construction did, for `shieldc monitor` to print.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompileStats {
    /// Atomic propositions.
    pub aps: usize,
    /// States explored by progression (before minimisation).
    pub explored_states: usize,
    /// States of the minimal DFA (including the bad sink if reachable).
    pub states: usize,
    /// Letter classes of the minimal DFA.
    pub classes: usize,
    /// How safety was established.
    pub safety: Safety,
    /// States of the Büchi tableau (satisfiability of the states with
    /// eventualities, and `¬φ`); 0 for syntactic safety.
    pub tableau_states: usize,
    /// States of the product of the DFA's good part with the tableau of
    /// `¬φ`; 0 when not needed.
    pub product_states: usize,
    /// Work units spent (compare with [`CompileOptions::max_work`]).
    pub work: u64,
    /// Wall-clock time of the progression exploration.
    pub explore_time: Duration,
    /// Wall-clock time of the safety decision (bad states and safety).
    pub safety_time: Duration,
    /// Wall-clock time of the whole construction.
    pub elapsed: Duration,
}

/// Parses `formula`, checks that it is a safety property and builds its
/// minimal bad-prefix DFA.
///
/// ```
/// let dfa = host_compiler::ltl::compile("G (req -> X grant)").unwrap();
/// // Waiting for nothing, waiting for `grant`, and the bad sink.
/// assert_eq!(dfa.num_states, 3);
/// // `F goal` has no bad prefix: refused, with a lasso that violates it.
/// assert!(host_compiler::ltl::compile("F goal").is_err());
/// ```
pub fn compile(formula: &str) -> Result<Dfa, LtlError> {
    compile_with(formula, &CompileOptions::default()).map(|(dfa, _)| dfa)
}

/// [`compile`] with explicit limits, also returning statistics.
pub fn compile_with(formula: &str, opts: &CompileOptions) -> Result<(Dfa, CompileStats), LtlError> {
    let started = Instant::now();
    let c = explore_checked(formula, opts)?;
    let mut work = c.work;
    let dfa = build_minimal(&c.explored, &c.good, c.aps, &mut work, opts.max_work)
        .map_err(|e| limit_error(e, formula, opts))?;
    let stats = CompileStats {
        aps: dfa.aps.len(),
        explored_states: c.explored.states.len(),
        states: dfa.num_states as usize,
        classes: dfa.num_classes as usize,
        safety: c.safety,
        tableau_states: c.tableau_states,
        product_states: c.product_states,
        work,
        explore_time: c.explore_time,
        safety_time: c.safety_time,
        elapsed: started.elapsed(),
    };
    Ok((dfa, stats))
}

/// The safety check alone: `Ok` with how safety was shown, or the
/// diagnostic (`LtlError::NotSafety`, with a counterexample word).
pub fn check_safety(formula: &str) -> Result<Safety, LtlError> {
    explore_checked(formula, &CompileOptions::default()).map(|c| c.safety)
}

/// The explored automaton with its good states, and what the check did.
struct Checked {
    explored: Explored,
    good: Vec<bool>,
    aps: Vec<String>,
    safety: Safety,
    tableau_states: usize,
    product_states: usize,
    work: u64,
    explore_time: Duration,
    safety_time: Duration,
}

fn explore_checked(formula: &str, opts: &CompileOptions) -> Result<Checked, LtlError> {
    let ast = parser::parse_with_depth(formula, opts.max_depth)?;
    let mut low = lower::lower(&ast, formula)?;
    let limits = explore::Limits {
        max_states: opts.max_states,
        max_work: opts.max_work,
    };
    let started = Instant::now();
    let explored = explore::explore(&mut low, limits).map_err(|e| limit_error(e, formula, opts))?;
    let explore_time = started.elapsed();
    let started = Instant::now();
    let neg_root = low.neg_root;
    let decision = safety::decide(&explored, &mut low, neg_root, opts.max_states)
        .map_err(|e| limit_error(e, formula, opts))?;
    let safety = match decision.verdict {
        Ok(s) => s,
        Err(cex) => return Err(not_safety(&ast, &low, &explored, &cex, formula)),
    };
    Ok(Checked {
        explored,
        good: decision.good,
        aps: low.aps,
        safety,
        tableau_states: decision.tableau_states,
        product_states: decision.product_states,
        work: low.arena.work,
        explore_time,
        safety_time: started.elapsed(),
    })
}

/// The diagnostic of a formula that is not safety: the counterexample
/// word, and the operator whose obligation its loop postpones forever
/// (else the first liveness operator of the text).
fn not_safety(
    ast: &Ast,
    low: &lower::Lowered,
    ex: &Explored,
    cex: &safety::Counterexample,
    formula: &str,
) -> LtlError {
    let pending = safety::pending_eventualities(ex, &low.arena, &cex.loop_states);
    let culprit = pending
        .iter()
        .find_map(|&f| lower::operator_of(ast, low, f, formula))
        .map(|c| lower::Culprit {
            what: format!(
                "{}; on that word its obligation stays pending forever",
                c.what
            ),
            ..c
        })
        .or_else(|| lower::liveness_operator(ast, low, formula));
    let word = safety::render_word(&low.aps, &cex.prefix, &cex.cycle);
    let reason = format!(
        "the word `{word}` violates it, but every finite prefix of that word can still be extended to satisfy it, so a monitor can never reject it"
    );
    let (span, what, suggestion) = match culprit {
        Some(c) => (c.span, c.what, c.suggestion),
        None => (
            Span::new(0, formula.len()),
            "this formula".to_string(),
            "bound every eventuality, e.g. `F[0,n] p` instead of `F p`, `p U[0,n] q` instead of `p U q`, or use the weak forms `p W q`, `p R q`".to_string(),
        ),
    };
    LtlError::NotSafety {
        src: source(formula),
        span: span.into(),
        what,
        reason,
        suggestion,
        counterexample: Box::new(LassoWord {
            aps: low.aps.clone(),
            prefix: cex.prefix.clone(),
            cycle: cex.cycle.clone(),
        }),
    }
}

/// The diagnostic of an exceeded limit.
fn limit_error(e: Exceeded, formula: &str, opts: &CompileOptions) -> LtlError {
    let span = Span::new(0, formula.len()).into();
    match e {
        Exceeded::States => LtlError::StateLimit {
            src: source(formula),
            span,
            limit: opts.max_states,
        },
        Exceeded::Work => LtlError::WorkLimit {
            src: source(formula),
            span,
            limit: opts.max_work,
        },
    }
}

/// Most `states x letter classes` entries of the transition table; beyond
/// it the state limit is reported rather than exhausting memory.
const MAX_TABLE_ENTRIES: usize = 1 << 26;

/// Merges the bad states into one absorbing sink, computes the letter
/// classes, minimises, and numbers the states in BFS order from the initial
/// state. The letter-class refinement adds to `work` and fails with
/// [`Exceeded::Work`] past `budget`.
fn build_minimal(
    ex: &Explored,
    good: &[bool],
    aps: Vec<String>,
    work: &mut u64,
    budget: u64,
) -> Result<Dfa, Exceeded> {
    let n = ex.states.len();
    // Compact numbering: good states first, then one sink for all bad ones.
    let mut compact = vec![u32::MAX; n];
    let mut goods = Vec::new();
    for q in 0..n {
        if good[q] {
            compact[q] = goods.len() as u32;
            goods.push(q);
        }
    }
    let sink = goods.len() as u32;
    for c in compact.iter_mut() {
        if *c == u32::MAX {
            *c = sink;
        }
    }
    let m = goods.len() + 1;

    // Each good state's letter partition: cubes grouped by target.
    let partitions: Vec<Vec<Vec<Cube>>> = goods
        .iter()
        .map(|&q| {
            let mut by_target: FxHashMap<u32, Vec<Cube>> = FxHashMap::default();
            for e in &ex.edges[q] {
                by_target
                    .entry(compact[e.target as usize])
                    .or_default()
                    .push((e.care, e.value));
            }
            let mut blocks: Vec<Vec<Cube>> = by_target
                .into_values()
                .map(|mut b| {
                    classes::merge_cubes(&mut b);
                    b
                })
                .collect();
            blocks.sort_unstable();
            blocks
        })
        .collect();
    let letter_classes = classes::refine(&partitions, work, budget).ok_or(Exceeded::Work)?;
    let k = letter_classes.len();
    if m.saturating_mul(k) > MAX_TABLE_ENTRIES {
        return Err(Exceeded::States);
    }
    // Filling the table and Hopcroft's `O(k m log m)` are work as well.
    let entries = (m * k) as u64;
    *work = work.saturating_add(entries.saturating_mul(1 + u64::from(m.ilog2())));
    if *work > budget {
        return Err(Exceeded::Work);
    }

    let mut delta = vec![sink; m * k];
    for (i, &q) in goods.iter().enumerate() {
        for (c, cubes) in letter_classes.iter().enumerate() {
            let letter = cubes[0].1;
            let target = ex.edges[q]
                .iter()
                .find(|e| letter & e.care == e.value)
                .map_or(sink, |e| compact[e.target as usize]);
            delta[i * k + c] = target;
        }
    }
    let mut bad = vec![false; m];
    bad[sink as usize] = true;
    let (block_of, _) = minimize::hopcroft(m, k, &delta, &bad);

    // BFS over blocks from the initial state's block.
    let init_block = block_of[compact[0] as usize];
    let mut rep: FxHashMap<u32, u32> = FxHashMap::default(); // block -> a member
    for (q, &b) in block_of.iter().enumerate() {
        rep.entry(b).or_insert(q as u32);
    }
    let mut number: FxHashMap<u32, u32> = FxHashMap::default();
    let mut order = vec![init_block];
    number.insert(init_block, 0);
    let mut head = 0;
    while head < order.len() {
        let b = order[head];
        head += 1;
        let q = rep[&b] as usize;
        for c in 0..k {
            let tb = block_of[delta[q * k + c] as usize];
            if let std::collections::hash_map::Entry::Vacant(v) = number.entry(tb) {
                v.insert(order.len() as u32);
                order.push(tb);
            }
        }
    }
    let num_states = order.len();
    let mut min_delta = vec![0u32; num_states * k];
    let mut min_bad = vec![false; num_states];
    for (i, &b) in order.iter().enumerate() {
        let q = rep[&b] as usize;
        min_bad[i] = bad[q];
        for c in 0..k {
            min_delta[i * k + c] = number[&block_of[delta[q * k + c] as usize]];
        }
    }

    // Coarsen: classes with identical columns in the minimal DFA merge.
    let mut column_class: FxHashMap<Vec<u32>, usize> = FxHashMap::default();
    let mut merged: Vec<Vec<Cube>> = Vec::new();
    let mut old_to_new = vec![0usize; k];
    for (c, cubes) in letter_classes.into_iter().enumerate() {
        let column: Vec<u32> = (0..num_states).map(|i| min_delta[i * k + c]).collect();
        let next = merged.len();
        let id = *column_class.entry(column).or_insert(next);
        if id == next {
            merged.push(cubes);
        } else {
            merged[id].extend(cubes);
        }
        old_to_new[c] = id;
    }
    for cubes in merged.iter_mut() {
        classes::merge_cubes(cubes);
    }
    let nk = merged.len();
    let mut final_delta = vec![0u32; num_states * nk];
    for i in 0..num_states {
        for c in 0..k {
            final_delta[i * nk + old_to_new[c]] = min_delta[i * k + c];
        }
    }
    Ok(Dfa {
        aps,
        num_states: num_states as u32,
        initial: 0,
        bad: min_bad,
        num_classes: nk as u32,
        delta: final_delta,
        classes: LetterClasses { cubes: merged },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn states(f: &str) -> u32 {
        compile(f).unwrap().num_states
    }

    #[test]
    fn small_monitors_have_the_expected_size() {
        assert_eq!(states("G a"), 2);
        assert_eq!(states("true"), 1);
        assert_eq!(states("false"), 1);
        assert_eq!(states("G(a -> X b)"), 3);
        assert_eq!(states("a W b"), 3);
        assert_eq!(states("X X a"), 5);
        assert_eq!(states("X a & X !a"), 1);
        assert_eq!(states("G(a -> X[3] b)"), 9);
    }

    #[test]
    fn verdicts_of_simple_formulas() {
        let d = compile("G(a -> X b)").unwrap();
        let (a, b) = (1u64, 2u64);
        assert!(!d.is_bad_prefix(&[a, b, 0]));
        assert!(d.is_bad_prefix(&[a, 0]));
        assert!(!d.is_bad_prefix(&[a]));
        let f = compile("false").unwrap();
        assert!(f.is_bad_prefix(&[]));
    }

    #[test]
    fn bad_sink_is_absorbing_and_dfa_complete() {
        let d = compile("G(a -> X[2] b) & G !c").unwrap();
        assert_eq!(d.delta.len(), (d.num_states * d.num_classes) as usize);
        for q in 0..d.num_states {
            if d.bad[q as usize] {
                for c in 0..d.num_classes {
                    assert_eq!(d.delta[(q * d.num_classes + c) as usize], q);
                }
            }
        }
        assert_eq!(d.bad.iter().filter(|&&b| b).count(), 1);
    }

    #[test]
    fn liveness_is_rejected_with_the_operator_span() {
        for (f, at) in [
            ("F a", 0),
            ("G F a", 2),
            ("a U b", 2),
            ("G(a -> F b)", 7),
            ("!G a", 1),
        ] {
            match check_safety(f) {
                Err(LtlError::NotSafety { span, .. }) => assert_eq!(span.offset(), at, "{f}"),
                other => panic!("{f}: {other:?}"),
            }
        }
    }

    #[test]
    fn semantic_safety_is_accepted() {
        assert_eq!(check_safety("G(a | F false)").unwrap(), Safety::Syntactic);
        assert_eq!(check_safety("(G a) | (G b)").unwrap(), Safety::Syntactic);
        assert_eq!(check_safety("(a U b) | G a").unwrap(), Safety::Syntactic);
        assert_eq!(
            check_safety("X(F a) & X !a & X X false").unwrap(),
            Safety::Syntactic
        );
        assert_eq!(check_safety("a U X b").map_err(|_| ()), Err(()));
        // The `F` is resolved within two steps: a finite union of safety languages.
        assert_eq!(
            check_safety("(F a & X X (G b & G !b)) | G c").unwrap(),
            Safety::Semantic
        );
    }

    #[test]
    fn sixteen_propositions_do_not_enumerate_letters() {
        let mut f = (1..8)
            .map(|i| format!("G(p{i} -> q{i})"))
            .collect::<Vec<_>>()
            .join(" & ");
        f.push_str(" & G(p0 -> X[2] q0)");
        let (d, stats) = compile_with(&f, &CompileOptions::default()).unwrap();
        assert_eq!(d.aps.len(), 16);
        // Pending obligations at +1 and +2: four good states, plus the sink.
        assert_eq!(stats.states, 5);
        let all = (1u64 << 16) - 1;
        assert!(!d.is_bad_prefix(&[all, all, all]));
        // p1 without q1 (bits: p0..p7 are 0..7, q0..q7 are 8..15).
        assert!(d.is_bad_prefix(&[0b10]));
    }

    #[test]
    fn work_limit_is_an_error_and_work_is_reported() {
        let f = "G(a -> X[6] b) & G(c -> X[4] d)";
        let (_, stats) = compile_with(f, &CompileOptions::default()).unwrap();
        assert!(stats.work > 100, "{}", stats.work);
        let tight = CompileOptions {
            max_work: stats.work / 2,
            ..CompileOptions::default()
        };
        match compile_with(f, &tight) {
            Err(e @ LtlError::WorkLimit { limit, .. }) => {
                assert_eq!(limit, stats.work / 2);
                assert!(e.to_string().contains("work budget"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        // The budget is a deterministic count: the same formula always
        // spends the same work.
        let again = compile_with(f, &CompileOptions::default()).unwrap().1;
        assert_eq!(again.work, stats.work);
    }

    #[test]
    fn state_limit_is_an_error() {
        let opts = CompileOptions {
            max_states: 10,
            ..CompileOptions::default()
        };
        assert!(matches!(
            compile_with("G(a -> X[20] b)", &opts),
            Err(LtlError::StateLimit { .. })
        ));
    }
}
