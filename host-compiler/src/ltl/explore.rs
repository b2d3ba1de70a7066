//! Formula progression: the reachable states of the (unminimised)
//! automaton, with transitions computed symbolically as cubes.
//!
//! A state is a formula in normal form plus the past observer's memory.
//! Its successors come from the one-step expansion (`G a = a & X G a`, ...):
//! the expansion is split on one proposition at a time (Shannon expansion,
//! restricting and re-normalising), only on the propositions that still
//! matter, until the letter part is decided; stripping one `X` then gives
//! the successor formula. Every path of the split is a cube `(care,
//! value)`, so the number of letters examined is the number of cubes, never
//! `2^|AP|`.

use std::collections::VecDeque;
use std::rc::Rc;

use rustc_hash::FxHashMap;

use super::formula::{FId, FormulaArena};
use super::lower::Lowered;

/// A transition: every letter `l` with `l & care == value` leads to `target`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    /// The propositions the cube constrains.
    pub care: u64,
    /// Their values (a subset of `care`).
    pub value: u64,
    /// The successor state.
    pub target: u32,
}

/// The explored automaton.
#[derive(Debug)]
pub struct Explored {
    /// `states[q]`: the formula and memory of state `q`; state 0 is initial.
    pub states: Vec<(FId, u64)>,
    /// `edges[q]`: disjoint cubes covering all letters.
    pub edges: Vec<Vec<Edge>>,
}

/// Which limit of [`explore`] stopped the exploration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exceeded {
    /// More than `max_states` states.
    States,
    /// More than `max_work` work units (see [`FormulaArena::work`]).
    Work,
}

/// The limits of [`explore`].
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Most states of the unminimised automaton.
    pub max_states: usize,
    /// Most work units (formula operations), see [`FormulaArena::work`].
    pub max_work: u64,
}

/// Explores the states reachable from the lowered formula.
pub fn explore(low: &mut Lowered, limits: Limits) -> Result<Explored, Exceeded> {
    low.arena.budget = limits.max_work;
    let mut ex = Explorer {
        low,
        index: FxHashMap::default(),
        states: Vec::new(),
        expand_memo: FxHashMap::default(),
        strip_memo: FxHashMap::default(),
        restrict_memo: FxHashMap::default(),
        split_memo: FxHashMap::default(),
        max_states: limits.max_states,
    };
    let root = ex.low.root;
    let init = (root, 0);
    ex.state_id(init)?;
    let mut edges = Vec::new();
    let mut queue = VecDeque::from([0u32]);
    while let Some(q) = queue.pop_front() {
        let before = ex.states.len();
        let out = ex.successors(q)?;
        for id in before..ex.states.len() {
            queue.push_back(id as u32);
        }
        if edges.len() <= q as usize {
            edges.resize(q as usize + 1, Vec::new());
        }
        edges[q as usize] = out;
    }
    Ok(Explored {
        states: ex.states,
        edges,
    })
}

/// One cube of a letter split: letters `l` with `l & care == value` lead
/// to formula `succ` (memory bits `mem` set).
#[derive(Debug, Clone, Copy)]
struct Leaf {
    care: u64,
    value: u64,
    succ: FId,
    mem: u64,
}

struct Explorer<'l> {
    low: &'l mut Lowered,
    index: FxHashMap<(FId, u64), u32>,
    states: Vec<(FId, u64)>,
    expand_memo: FxHashMap<FId, FId>,
    strip_memo: FxHashMap<FId, FId>,
    /// `restrict(f, ap, value)`, shared by every split of every state: the
    /// expansions of different states share most of their subformulas.
    restrict_memo: FxHashMap<(FId, u32, bool), FId>,
    /// The split of a formula without memory updates (the common case, no
    /// past operators), as cubes over the propositions the formula still
    /// reads. Sound to share because a restricted formula no longer
    /// mentions the propositions already decided on the path to it, so its
    /// split does not depend on that path.
    split_memo: FxHashMap<FId, Rc<[Leaf]>>,
    max_states: usize,
}

/// Largest DNF a state formula is canonicalised into.
const MAX_DNF_CLAUSES: usize = 4096;

impl Explorer<'_> {
    fn state_id(&mut self, (f, mem): (FId, u64)) -> Result<u32, Exceeded> {
        let f = self.low.arena.canonical(f, MAX_DNF_CLAUSES);
        // Memory bits the formula never reads are irrelevant: dropping them
        // keeps equal states equal.
        let key = (f, mem & self.low.arena.info(f).past_mask);
        if let Some(&id) = self.index.get(&key) {
            return Ok(id);
        }
        if self.low.arena.over_budget() {
            return Err(Exceeded::Work);
        }
        if self.states.len() >= self.max_states {
            return Err(Exceeded::States);
        }
        let id = self.states.len() as u32;
        self.states.push(key);
        self.index.insert(key, id);
        Ok(id)
    }

    fn successors(&mut self, q: u32) -> Result<Vec<Edge>, Exceeded> {
        let (f, mem) = self.states[q as usize];
        let arena = &mut self.low.arena;
        let expansion = arena.expand(f, &mut self.expand_memo);
        let mut past_memo = FxHashMap::default();
        let past = &self.low.past;
        let now = arena.substitute_past(expansion, &mut |a, index| {
            past.value(index, mem, a, &mut past_memo)
        });
        let mask = arena.info(f).past_mask;
        let mut updates = Vec::new();
        let mut bits = mask;
        while bits != 0 {
            let k = bits.trailing_zeros();
            bits &= bits - 1;
            updates.push((k, past.update(k, mem, arena, &mut past_memo)));
        }
        let leaves = if updates.is_empty() {
            self.split_pure(now)?
        } else {
            let mut leaves = Vec::new();
            self.split(now, &updates, 0, 0, &mut leaves)?;
            leaves.into()
        };
        let mut edges = Vec::with_capacity(leaves.len());
        for leaf in leaves.iter() {
            let target = self.state_id((leaf.succ, leaf.mem))?;
            edges.push(Edge {
                care: leaf.care,
                value: leaf.value,
                target,
            });
        }
        Ok(edges)
    }

    fn restrict(&mut self, f: FId, ap: u32, v: bool) -> FId {
        self.low.arena.restrict(f, ap, v, &mut self.restrict_memo)
    }

    /// The split of `f` when no memory bit is updated, memoised: the cubes
    /// constrain only the propositions `f` still reads, so they hold
    /// whatever path led to `f`.
    fn split_pure(&mut self, f: FId) -> Result<Rc<[Leaf]>, Exceeded> {
        if let Some(leaves) = self.split_memo.get(&f) {
            return Ok(leaves.clone());
        }
        let arena = &mut self.low.arena;
        if arena.over_budget() {
            return Err(Exceeded::Work);
        }
        arena.work += 1;
        let aps = arena.info(f).now_aps;
        let leaves: Rc<[Leaf]> = if f == FormulaArena::FALSE || aps == 0 {
            let succ = if f == FormulaArena::FALSE {
                f
            } else {
                arena.strip_next(f, &mut self.strip_memo)
            };
            Rc::from([Leaf {
                care: 0,
                value: 0,
                succ,
                mem: 0,
            }])
        } else {
            let ap = aps.trailing_zeros();
            let bit = 1u64 << ap;
            let low = self.restrict(f, ap, false);
            let high = self.restrict(f, ap, true);
            let (l, h) = (self.split_pure(low)?, self.split_pure(high)?);
            self.low.arena.work += (l.len() + h.len()) as u64;
            join_halves(bit, &l, &h).into()
        };
        self.split_memo.insert(f, leaves.clone());
        Ok(leaves)
    }

    /// Splits `f` (and the memory updates) on the propositions that matter;
    /// pushes one leaf per cube.
    fn split(
        &mut self,
        f: FId,
        updates: &[(u32, FId)],
        care: u64,
        value: u64,
        out: &mut Vec<Leaf>,
    ) -> Result<(), Exceeded> {
        let arena = &mut self.low.arena;
        if arena.over_budget() {
            return Err(Exceeded::Work);
        }
        arena.work += 1 + updates.len() as u64;
        if f == FormulaArena::FALSE {
            out.push(Leaf {
                care,
                value,
                succ: FormulaArena::FALSE,
                mem: 0,
            });
            return Ok(());
        }
        let mut aps = arena.info(f).now_aps;
        let mut updates = updates.to_vec();
        if aps == 0 {
            // The letter part of `f` is decided: only the memory bits the
            // successor reads still depend on the letter.
            let succ = arena.strip_next(f, &mut self.strip_memo);
            let needed = arena.info(succ).past_mask;
            updates.retain(|(k, _)| needed >> k & 1 == 1);
            for (_, u) in &updates {
                aps |= arena.info(*u).now_aps;
            }
            if aps == 0 {
                let mem = updates
                    .iter()
                    .filter(|(_, u)| *u == FormulaArena::TRUE)
                    .fold(0u64, |m, (k, _)| m | 1 << k);
                out.push(Leaf {
                    care,
                    value,
                    succ,
                    mem,
                });
                return Ok(());
            }
        }
        let ap = aps.trailing_zeros();
        let bit = 1u64 << ap;
        for v in [false, true] {
            let fr = self.restrict(f, ap, v);
            let ur: Vec<(u32, FId)> = updates
                .iter()
                .map(|&(k, u)| (k, self.restrict(u, ap, v)))
                .collect();
            self.split(
                fr,
                &ur,
                care | bit,
                if v { value | bit } else { value },
                out,
            )?;
        }
        Ok(())
    }
}

/// The leaves of `f` from those of `f[ap := 0]` (`low`) and `f[ap := 1]`
/// (`high`), each a partition of the letters over the other propositions.
/// A cube with the same successor on both sides does not depend on `ap`
/// and is kept once without it (fewer edges for every later stage). The
/// result is again a partition: a merged cube is disjoint from the other
/// cubes of both halves, and the others are separated by `ap`.
fn join_halves(bit: u64, low: &[Leaf], high: &[Leaf]) -> Vec<Leaf> {
    let key = |x: &Leaf| (x.care, x.value, x.succ, x.mem);
    let in_high: FxHashMap<(u64, u64, FId, u64), usize> =
        high.iter().enumerate().map(|(i, x)| (key(x), i)).collect();
    let mut merged = vec![false; high.len()];
    let mut out = Vec::with_capacity(low.len() + high.len());
    for x in low {
        match in_high.get(&key(x)) {
            Some(&i) => {
                merged[i] = true;
                out.push(*x);
            }
            None => out.push(Leaf {
                care: x.care | bit,
                ..*x
            }),
        }
    }
    for (x, m) in high.iter().zip(merged) {
        if !m {
            out.push(Leaf {
                care: x.care | bit,
                value: x.value | bit,
                ..*x
            });
        }
    }
    out
}

/// `good[q]`: whether some infinite path from `q` avoids the `false`
/// state (a greatest fixed point, computed by removing states without a
/// good successor). For a state without unbounded eventualities this is
/// exactly satisfiability; [`super::safety`] decides the other states.
pub fn good_states(ex: &Explored) -> Vec<bool> {
    let n = ex.states.len();
    let mut preds: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut alive = vec![0u32; n];
    for (q, es) in ex.edges.iter().enumerate() {
        for e in es {
            preds[e.target as usize].push(q as u32);
            alive[q] += 1;
        }
    }
    let mut good = vec![true; n];
    let mut stack: Vec<u32> = (0..n as u32)
        .filter(|&q| ex.states[q as usize].0 == FormulaArena::FALSE)
        .collect();
    for &q in &stack {
        good[q as usize] = false;
    }
    while let Some(t) = stack.pop() {
        for &p in &preds[t as usize] {
            let p = p as usize;
            if !good[p] {
                continue;
            }
            alive[p] -= 1;
            if alive[p] == 0 {
                good[p] = false;
                stack.push(p as u32);
            }
        }
    }
    good
}
