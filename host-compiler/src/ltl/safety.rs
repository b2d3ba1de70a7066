//! The exact safety decision on the explored progression automaton.
//!
//! 1. **Bad states.** A progression state (a residual formula) is bad iff
//!    its formula is unsatisfiable. For a state without unbounded `F`, `U`,
//!    `M` (and all its successors are such states too) that is the case
//!    iff every path from it reaches the `false` state
//!    ([`explore::good_states`]: a path avoiding `false` forever is a model
//!    of a formula without eventualities). For the other states it is
//!    decided on the Büchi [`tableau`](super::tableau) of the formula.
//! 2. **Safety.** `φ` is safety iff every infinite word all of whose
//!    prefixes reach good states satisfies `φ`, i.e. iff the product of
//!    the good part of the DFA with the tableau of `¬φ` has no accepting
//!    run. An accepting lasso of that product is a word that violates `φ`
//!    although each of its prefixes can still be extended to a model: the
//!    counterexample of the diagnostic. A formula whose initial state has
//!    no eventuality left after simplification is syntactic safety and
//!    needs no product.

use rustc_hash::FxHashMap;

use super::classes;
use super::explore::{self, Exceeded, Explored};
use super::formula::{FId, FormulaArena, Node};
use super::lower::Lowered;
use super::tableau::{Graph, Tableau};
use super::Safety;

/// A word that violates the formula although every finite prefix of it can
/// be extended to a model, with the DFA states its loop passes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Counterexample {
    /// The letters before the loop.
    pub prefix: Vec<u64>,
    /// The repeated letters (non-empty).
    pub cycle: Vec<u64>,
    /// The explored (unminimised) DFA states at the start of each loop letter.
    pub loop_states: Vec<u32>,
}

/// The outcome of [`decide`].
#[derive(Debug)]
pub struct Decision {
    /// `good[q]`: whether explored state `q` is satisfiable.
    pub good: Vec<bool>,
    /// `Ok` with how safety was shown, or the counterexample.
    pub verdict: Result<Safety, Counterexample>,
    /// States of the tableau (satisfiability and `¬φ`).
    pub tableau_states: usize,
    /// States of the product of the good DFA part with the tableau of `¬φ`.
    pub product_states: usize,
}

/// Decides the bad states and safety of the explored automaton of `low`
/// (`neg_root` is `¬φ` in negation normal form). At most `max_states`
/// tableau and product states; work is counted in the arena.
pub fn decide(
    ex: &Explored,
    low: &mut Lowered,
    neg_root: FId,
    max_states: usize,
) -> Result<Decision, Exceeded> {
    let mut good = explore::good_states(ex);
    let live: Vec<bool> = ex
        .states
        .iter()
        .map(|&(f, _)| low.arena.info(f).live)
        .collect();
    if !live.iter().any(|&l| l) {
        return Ok(Decision {
            good,
            verdict: Ok(Safety::Syntactic),
            tableau_states: 0,
            product_states: 0,
        });
    }
    // A state that reaches a satisfiable state is satisfiable (a prefix
    // leading there, then a model of that residual). The fragment states
    // are decided already; only the live states that reach no good
    // fragment state need the tableau.
    let mut known = reaches(ex, &good_fragment(&good, &live));
    let mut tab = Tableau::new(low, max_states);
    let mut starts = Vec::new();
    for (q, &(f, mem)) in ex.states.iter().enumerate() {
        if live[q] && !known[q] {
            starts.push((q, tab.state_of(f, mem)?));
        }
    }
    if !starts.is_empty() {
        let roots: Vec<u32> = starts.iter().map(|&(_, s)| s).collect();
        tab.build_from(&roots)?;
        let nonempty = tab.graph().nonempty();
        let mut sat = known.clone();
        for &(q, s) in &starts {
            sat[q] = nonempty[s as usize];
        }
        known = reaches(ex, &sat);
    }
    for ((g, &l), &k) in good.iter_mut().zip(&live).zip(&known) {
        if l {
            *g = k;
        }
    }
    if !live[0] || !good[0] {
        // No eventuality at the root: the syntactic fragment. An
        // unsatisfiable root: the empty language, a safety language.
        let verdict = Ok(if live[0] {
            Safety::Semantic
        } else {
            Safety::Syntactic
        });
        return Ok(Decision {
            good,
            verdict,
            tableau_states: tab.states.len(),
            product_states: 0,
        });
    }

    // The product of the good part of the DFA with the tableau of ¬φ.
    let t0 = tab.state_of(neg_root, 0)?;
    let mut index: FxHashMap<(u32, u32), u32> = FxHashMap::default();
    let mut nodes: Vec<(u32, u32)> = vec![(0, t0)];
    index.insert((0, t0), 0);
    let mut graph = Graph::default();
    let mut head = 0;
    while head < nodes.len() {
        let (q, s) = nodes[head];
        head += 1;
        let mut out = Vec::new();
        let tedges = tab.edges(s)?;
        for te in tedges.iter() {
            for e in &ex.edges[q as usize] {
                tab.add_work(1);
                // A word that enters a good fragment state satisfies the
                // formula if it never reaches a bad state (a path avoiding
                // `false` is a model there): counterexamples stay in the
                // live good states.
                if !good[e.target as usize] || !live[e.target as usize] {
                    continue;
                }
                let Some(cube) = classes::intersect(te.cube, (e.care, e.value)) else {
                    continue;
                };
                let key = (e.target, te.target);
                let id = match index.get(&key) {
                    Some(&id) => id,
                    None => {
                        if nodes.len() >= max_states {
                            return Err(Exceeded::States);
                        }
                        let id = nodes.len() as u32;
                        nodes.push(key);
                        index.insert(key, id);
                        id
                    }
                };
                out.push((id, cube, te.promises.clone()));
            }
        }
        if tab.arena().over_budget() {
            return Err(Exceeded::Work);
        }
        graph.edges.push(out);
    }
    let verdict = match graph.lasso(0) {
        None => Ok(Safety::Semantic),
        Some((stem, cycle)) => {
            let letter = |&(v, i): &(u32, usize)| graph.edges[v as usize][i].1 .1;
            let loop_states = cycle.iter().map(|&(v, _)| nodes[v as usize].0).collect();
            let (prefix, cycle) = shortest_lasso(
                stem.iter().map(letter).collect(),
                cycle.iter().map(letter).collect(),
            );
            Err(Counterexample {
                prefix,
                cycle,
                loop_states,
            })
        }
    };
    Ok(Decision {
        good,
        verdict,
        tableau_states: tab.states.len(),
        product_states: nodes.len(),
    })
}

/// The good states outside the live ones (`good` there is exact).
fn good_fragment(good: &[bool], live: &[bool]) -> Vec<bool> {
    good.iter().zip(live).map(|(&g, &l)| g && !l).collect()
}

/// `r[q]`: whether `q` reaches (in zero or more steps) a state of `target`.
fn reaches(ex: &Explored, target: &[bool]) -> Vec<bool> {
    let n = ex.states.len();
    let mut preds: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (q, es) in ex.edges.iter().enumerate() {
        for e in es {
            preds[e.target as usize].push(q as u32);
        }
    }
    let mut r = target.to_vec();
    let mut stack: Vec<u32> = (0..n as u32).filter(|&q| r[q as usize]).collect();
    while let Some(q) = stack.pop() {
        for &p in &preds[q as usize] {
            if !r[p as usize] {
                r[p as usize] = true;
                stack.push(p);
            }
        }
    }
    r
}

/// The same infinite word `prefix cycle^ω` written as short as possible:
/// a cycle that repeats a shorter block is that block, and the cycle is
/// rolled back into the prefix while the prefix ends with its last letter.
fn shortest_lasso(mut prefix: Vec<u64>, mut cycle: Vec<u64>) -> (Vec<u64>, Vec<u64>) {
    let n = cycle.len();
    if let Some(p) =
        (1..n).find(|&p| n.is_multiple_of(p) && (p..n).all(|i| cycle[i] == cycle[i - p]))
    {
        cycle.truncate(p);
    }
    while !cycle.is_empty() && prefix.last() == cycle.last() {
        prefix.pop();
        cycle.rotate_right(1);
    }
    (prefix, cycle)
}

/// The eventualities (`F`, `U`, `M` nodes) that are pending in every state
/// of `states`: Boolean components (reached through `&` and `|` only) of
/// each state's formula. The counterexample's loop postpones them forever.
pub fn pending_eventualities(ex: &Explored, arena: &FormulaArena, states: &[u32]) -> Vec<FId> {
    let mut common: Option<Vec<FId>> = None;
    for &q in states {
        let mut found = Vec::new();
        let mut stack = vec![ex.states[q as usize].0];
        while let Some(f) = stack.pop() {
            match arena.node(f) {
                Node::And(fs) | Node::Or(fs) => stack.extend(fs.iter().copied()),
                Node::Finally(_) | Node::Until(..) | Node::StrongRelease(..) => found.push(f),
                _ => {}
            }
        }
        found.sort_unstable();
        found.dedup();
        common = Some(match common {
            None => found,
            Some(c) => c
                .into_iter()
                .filter(|f| found.binary_search(f).is_ok())
                .collect(),
        });
    }
    common.unwrap_or_default()
}

/// The word `prefix (cycle)^ω` with each letter written as the set of its
/// true propositions, e.g. `{a} ({} {a, b})^ω`; a one-letter loop is `{a}^ω`.
pub fn render_word(aps: &[String], prefix: &[u64], cycle: &[u64]) -> String {
    let letter = |l: u64| {
        let names: Vec<&str> = aps
            .iter()
            .enumerate()
            .filter(|&(i, _)| l >> i & 1 == 1)
            .map(|(_, a)| a.as_str())
            .collect();
        format!("{{{}}}", names.join(", "))
    };
    let mut parts: Vec<String> = prefix.iter().map(|&l| letter(l)).collect();
    let lp: Vec<String> = cycle.iter().map(|&l| letter(l)).collect();
    parts.push(if lp.len() == 1 {
        format!("{}^ω", lp[0])
    } else {
        format!("({})^ω", lp.join(" "))
    });
    parts.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::{parser, reference, LtlError};

    /// The counterexample of a formula that is not safety.
    fn counterexample(f: &str) -> crate::ltl::LassoWord {
        match crate::ltl::check_safety(f) {
            Err(LtlError::NotSafety { counterexample, .. }) => *counterexample,
            other => panic!("{f}: expected a liveness verdict, got {other:?}"),
        }
    }

    #[test]
    fn lassos_are_written_shortest() {
        assert_eq!(shortest_lasso(vec![0, 0], vec![0]), (vec![], vec![0]));
        assert_eq!(
            shortest_lasso(vec![2], vec![1, 2, 1, 2]),
            (vec![], vec![2, 1])
        );
        assert_eq!(shortest_lasso(vec![1, 3], vec![2]), (vec![1, 3], vec![2]));
    }

    #[test]
    fn until_is_violated_by_postponing_forever() {
        let w = counterexample("a U b");
        assert!(w.prefix.is_empty());
        assert_eq!(w.cycle, vec![1]); // {a}^ω
        assert_eq!(render_word(&w.aps, &w.prefix, &w.cycle), "{a}^ω");
    }

    /// The lasso violates the formula (reference evaluator) and none of its
    /// prefixes is bad (reference bad-prefix search).
    #[test]
    fn counterexamples_violate_without_a_bad_prefix() {
        for f in [
            "F a",
            "G F a",
            "a U b",
            "G(a -> F b)",
            "!G a",
            "G(b | (!b M (b U a))) & F c",
            "(a U b) | X G c",
            "G(a -> X F b) & G(c -> (d U e))",
            "F G a",
            "G(a -> O b) & F a",
            "(G F a -> G F b) & G(c -> X c)",
        ] {
            let w = counterexample(f);
            let ast = parser::parse(f).unwrap();
            let lasso = reference::Lasso {
                prefix: &w.prefix,
                cycle: &w.cycle,
            };
            assert!(
                !reference::holds_on_lasso(&ast, &w.aps, lasso),
                "{f}: {w:?} satisfies it"
            );
            // Unroll the loop twice: every prefix can still be extended.
            let mut word = w.prefix.clone();
            for _ in 0..2 {
                word.extend(&w.cycle);
            }
            for n in 0..=word.len() {
                assert!(
                    !reference::is_bad_prefix(&ast, &w.aps, &word[..n], 6),
                    "{f}: prefix {:?} of {w:?} is bad",
                    &word[..n]
                );
            }
        }
    }

    #[test]
    fn semantic_safety_outside_the_fragment_is_accepted() {
        use crate::ltl::{check_safety, Safety};
        for f in [
            "G(b | (!b M (b U a)))",
            "F a & G !a",
            "G F a & F G !a",
            "(F a & X X (G b & G !b)) | G c",
            "a U (b & G false)",
            "G(a | F(b & !b))",
            "(a U b) | (G a)",
            "(F a) | G !a | X b",
        ] {
            assert!(
                matches!(check_safety(f), Ok(Safety::Semantic | Safety::Syntactic)),
                "{f}: {:?}",
                check_safety(f)
            );
        }
        assert_eq!(
            check_safety("G(b | (!b M (b U a)))").ok(),
            Some(Safety::Semantic)
        );
    }
}
