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

/// The exploration ran past `max_states` states.
#[derive(Debug, Clone, Copy)]
pub struct TooManyStates;

/// Explores the states reachable from the lowered formula.
pub fn explore(low: &mut Lowered, max_states: usize) -> Result<Explored, TooManyStates> {
    let mut ex = Explorer {
        low,
        index: FxHashMap::default(),
        states: Vec::new(),
        expand_memo: FxHashMap::default(),
        strip_memo: FxHashMap::default(),
        canon_memo: FxHashMap::default(),
        max_states,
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

struct Explorer<'l> {
    low: &'l mut Lowered,
    index: FxHashMap<(FId, u64), u32>,
    states: Vec<(FId, u64)>,
    expand_memo: FxHashMap<FId, FId>,
    strip_memo: FxHashMap<FId, FId>,
    canon_memo: FxHashMap<FId, FId>,
    max_states: usize,
}

/// Largest DNF a state formula is canonicalised into.
const MAX_DNF_CLAUSES: usize = 4096;

impl Explorer<'_> {
    fn state_id(&mut self, (f, mem): (FId, u64)) -> Result<u32, TooManyStates> {
        let f = match self.canon_memo.get(&f) {
            Some(&c) => c,
            None => {
                let c = self.low.arena.canonical(f, MAX_DNF_CLAUSES);
                self.canon_memo.insert(f, c);
                c
            }
        };
        // Memory bits the formula never reads are irrelevant: dropping them
        // keeps equal states equal.
        let key = (f, mem & self.low.arena.info(f).past_mask);
        if let Some(&id) = self.index.get(&key) {
            return Ok(id);
        }
        if self.states.len() >= self.max_states {
            return Err(TooManyStates);
        }
        let id = self.states.len() as u32;
        self.states.push(key);
        self.index.insert(key, id);
        Ok(id)
    }

    fn successors(&mut self, q: u32) -> Result<Vec<Edge>, TooManyStates> {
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
        let mut leaves = Vec::new();
        self.split(now, &updates, 0, 0, &mut leaves);
        let mut edges = Vec::with_capacity(leaves.len());
        for (care, value, succ, new_mem) in leaves {
            let target = self.state_id((succ, new_mem))?;
            edges.push(Edge {
                care,
                value,
                target,
            });
        }
        Ok(edges)
    }

    /// Splits `f` (and the memory updates) on the propositions that matter;
    /// pushes `(care, value, successor, memory)` per cube.
    fn split(
        &mut self,
        f: FId,
        updates: &[(u32, FId)],
        care: u64,
        value: u64,
        out: &mut Vec<(u64, u64, FId, u64)>,
    ) {
        let arena = &mut self.low.arena;
        if f == FormulaArena::FALSE {
            out.push((care, value, FormulaArena::FALSE, 0));
            return;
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
                out.push((care, value, succ, mem));
                return;
            }
        }
        let ap = aps.trailing_zeros();
        let bit = 1u64 << ap;
        for v in [false, true] {
            let arena = &mut self.low.arena;
            let fr = arena.restrict(f, ap, v);
            let ur: Vec<(u32, FId)> = updates
                .iter()
                .map(|&(k, u)| (k, arena.restrict(u, ap, v)))
                .collect();
            self.split(
                fr,
                &ur,
                care | bit,
                if v { value | bit } else { value },
                out,
            );
        }
    }
}

/// `good[q]`: whether some infinite path from `q` avoids the `false`
/// state (a greatest fixed point, computed by removing states without a
/// good successor). For safety formulas this is exactly satisfiability, so
/// the other states are the bad ones.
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

/// Whether a cycle runs through good states whose formulas contain an
/// unbounded liveness operator. Without such a cycle the formula is safety
/// (see `docs/formula-language.md`, "Safety check").
pub fn has_live_cycle(ex: &Explored, good: &[bool], arena: &FormulaArena) -> bool {
    let n = ex.states.len();
    let live: Vec<bool> = (0..n)
        .map(|q| good[q] && arena.info(ex.states[q].0).live)
        .collect();
    // Kahn's algorithm on the subgraph of live states: it is acyclic iff
    // every live state gets removed.
    let mut indeg = vec![0u32; n];
    for q in 0..n {
        if live[q] {
            for e in &ex.edges[q] {
                if live[e.target as usize] {
                    indeg[e.target as usize] += 1;
                }
            }
        }
    }
    let mut stack: Vec<usize> = (0..n).filter(|&q| live[q] && indeg[q] == 0).collect();
    let mut removed = 0;
    let total = live.iter().filter(|&&l| l).count();
    while let Some(q) = stack.pop() {
        removed += 1;
        for e in &ex.edges[q] {
            let t = e.target as usize;
            if live[t] {
                indeg[t] -= 1;
                if indeg[t] == 0 {
                    stack.push(t);
                }
            }
        }
    }
    removed < total
}
