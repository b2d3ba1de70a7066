//! A Büchi tableau for formulas of the arena: the exact satisfiability
//! check of progression residuals and the automaton for `¬φ` of the safety
//! decision (see `docs/formula-language.md`, "The safety check").
//!
//! A tableau state is a set of formulas that must all hold at the current
//! position (plus the past observer's memory). Its one-step expansion is a
//! disjunction of *terms*: a letter cube, past atoms that must hold, the set
//! of formulas that must hold at the next position, and *promises*. The
//! expansion of `a U b` is `b | (a & X(a U b) & promise(a U b))` (likewise
//! `F b` and `a M b`); an edge whose term carries the promise of an
//! eventuality postpones it. This is a transition-based generalised Büchi
//! automaton (Couvreur 1999): a run is accepting iff, for every
//! eventuality, infinitely many of its edges do not carry that promise. An
//! infinite word satisfies the formulas of a state iff some accepting run
//! from the state reads it.
//!
//! Non-emptiness is decided on the strongly connected components: a state
//! has an accepting run iff it reaches a non-trivial component in which,
//! for each promise, some internal edge lacks it.
//!
//! About 700 lines of code and its tests in one file: the expansion and
//! the emptiness check share the term representation and are read
//! together against the paper.

use std::rc::Rc;

use rustc_hash::FxHashMap;

use super::classes::{self, Cube};
use super::explore::Exceeded;
use super::formula::{FId, FormulaArena, Node};
use super::lower::Lowered;

/// One disjunct of an expansion.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Term {
    /// The letters allowed now.
    cube: Cube,
    /// Past atoms `(index, positive)` that must hold now, sorted.
    past: Vec<(u32, bool)>,
    /// The formulas that must hold at the next position, sorted, without
    /// `true` and without nested conjunctions.
    next: Vec<FId>,
    /// The eventualities this term postpones, sorted.
    promises: Vec<u32>,
}

impl Term {
    fn top() -> Term {
        Term {
            cube: (0, 0),
            past: Vec::new(),
            next: Vec::new(),
            promises: Vec::new(),
        }
    }

    /// The conjunction of two terms, `None` if contradictory.
    fn and(&self, other: &Term) -> Option<Term> {
        let cube = classes::intersect(self.cube, other.cube)?;
        let past = union(&self.past, &other.past);
        if past.windows(2).any(|w| w[0].0 == w[1].0) {
            return None; // `p` and `!p` of the same past atom
        }
        Some(Term {
            cube,
            past,
            next: union(&self.next, &other.next),
            promises: union(&self.promises, &other.promises),
        })
    }
}

/// The sorted union of two sorted lists.
fn union<T: Ord + Copy>(a: &[T], b: &[T]) -> Vec<T> {
    let mut v: Vec<T> = a.iter().chain(b).copied().collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// A tableau edge: letters of `cube` lead to state `target`; `promises`
/// are the eventualities it postpones.
#[derive(Debug, Clone)]
pub struct TEdge {
    /// The letters of the edge.
    pub cube: Cube,
    /// The successor tableau state.
    pub target: u32,
    /// Postponed eventualities (sorted).
    pub promises: Rc<[u32]>,
}

/// Most terms of one expansion before the construction gives up (the
/// expansion of a conjunction is the product of its operands').
const MAX_TERMS: usize = 1 << 16;

/// The tableau, built lazily: states are created when first reached and
/// their edges computed on demand.
pub struct Tableau<'l> {
    low: &'l mut Lowered,
    expand_memo: FxHashMap<FId, Rc<[Term]>>,
    eventualities: FxHashMap<FId, u32>,
    index: FxHashMap<(Vec<FId>, u64), u32>,
    /// `states[s]`: the formulas (sorted) and the past memory of state `s`.
    pub states: Vec<(Vec<FId>, u64)>,
    edges: Vec<Option<Rc<[TEdge]>>>,
    restrict_memo: FxHashMap<(FId, u32, bool), FId>,
    max_states: usize,
}

impl<'l> Tableau<'l> {
    /// An empty tableau over the formulas of `low`; at most `max_states`
    /// states, work counted in the arena against its budget.
    pub fn new(low: &'l mut Lowered, max_states: usize) -> Self {
        Tableau {
            low,
            expand_memo: FxHashMap::default(),
            eventualities: FxHashMap::default(),
            index: FxHashMap::default(),
            states: Vec::new(),
            edges: Vec::new(),
            restrict_memo: FxHashMap::default(),
            max_states,
        }
    }

    /// The formulas of the arena (for callers that inspect states).
    pub fn arena(&self) -> &FormulaArena {
        &self.low.arena
    }

    /// Counts `n` work units (of a caller's loop over the tableau).
    pub fn add_work(&mut self, n: u64) {
        self.low.arena.work += n;
    }

    /// The state requiring `f` with past memory `mem`.
    pub fn state_of(&mut self, f: FId, mem: u64) -> Result<u32, Exceeded> {
        let mut set = Vec::new();
        self.flatten_into(f, &mut set);
        set.sort_unstable();
        set.dedup();
        self.state_id(set, mem)
    }

    /// Adds the conjuncts of `f` to `set` (`true` adds nothing).
    fn flatten_into(&self, f: FId, set: &mut Vec<FId>) {
        match self.low.arena.node(f) {
            Node::True => {}
            Node::And(fs) => set.extend(fs.iter().copied()),
            _ => set.push(f),
        }
    }

    fn state_id(&mut self, set: Vec<FId>, mem: u64) -> Result<u32, Exceeded> {
        // Memory bits no formula of the state reads cannot matter later
        // (the masks are transitive), so dropping them keeps states equal.
        let mask = set
            .iter()
            .fold(0u64, |m, &f| m | self.low.arena.info(f).past_mask);
        let key = (set, mem & mask);
        if let Some(&id) = self.index.get(&key) {
            return Ok(id);
        }
        if self.states.len() >= self.max_states {
            return Err(Exceeded::States);
        }
        if self.low.arena.over_budget() {
            return Err(Exceeded::Work);
        }
        let id = self.states.len() as u32;
        self.states.push(key.clone());
        self.edges.push(None);
        self.index.insert(key, id);
        Ok(id)
    }

    /// The number of an eventuality (`F`, `U`, `M` node).
    fn eventuality(&mut self, f: FId) -> u32 {
        let n = self.eventualities.len() as u32;
        *self.eventualities.entry(f).or_insert(n)
    }

    /// The outgoing edges of state `s` (computed once).
    pub fn edges(&mut self, s: u32) -> Result<Rc<[TEdge]>, Exceeded> {
        if let Some(e) = &self.edges[s as usize] {
            return Ok(e.clone());
        }
        let e: Rc<[TEdge]> = self.compute_edges(s)?.into();
        self.edges[s as usize] = Some(e.clone());
        Ok(e)
    }

    fn compute_edges(&mut self, s: u32) -> Result<Vec<TEdge>, Exceeded> {
        let (set, mem) = self.states[s as usize].clone();
        let mut terms = vec![Term::top()];
        for &f in &set {
            let ef = self.expand(f)?;
            terms = self.product(&terms, &ef)?;
            if terms.is_empty() {
                return Ok(Vec::new());
            }
        }
        // The past atoms and memory updates are Boolean functions of the
        // current letter given `mem`: split the letters into cubes on
        // which all of them are constant.
        let mut past_atoms: Vec<u32> = terms
            .iter()
            .flat_map(|t| t.past.iter().map(|&(i, _)| i))
            .collect();
        past_atoms.sort_unstable();
        past_atoms.dedup();
        let next_mask = terms.iter().fold(0u64, |m, t| {
            t.next
                .iter()
                .fold(m, |m, &f| m | self.low.arena.info(f).past_mask)
        });
        let mut memo = FxHashMap::default();
        let mut formulas = Vec::new();
        for &i in &past_atoms {
            formulas.push(self.low.past.value(i, mem, &mut self.low.arena, &mut memo));
        }
        let mut bits = Vec::new();
        let mut rest = next_mask;
        while rest != 0 {
            let k = rest.trailing_zeros();
            rest &= rest - 1;
            bits.push(k);
            formulas.push(self.low.past.update(k, mem, &mut self.low.arena, &mut memo));
        }
        let mut splits = Vec::new();
        self.split_letters(&formulas, (0, 0), &mut splits)?;

        let mut out = Vec::new();
        for (cube, values) in &splits {
            let new_mem = bits
                .iter()
                .enumerate()
                .filter(|&(j, _)| values[past_atoms.len() + j])
                .fold(0u64, |m, (_, &k)| m | 1 << k);
            for t in &terms {
                let holds = t.past.iter().all(|&(i, positive)| {
                    let j = past_atoms.binary_search(&i).unwrap_or(0);
                    values[j] == positive
                });
                let Some(c) = classes::intersect(*cube, t.cube) else {
                    continue;
                };
                if !holds {
                    continue;
                }
                let target = self.state_id(t.next.clone(), new_mem)?;
                out.push(TEdge {
                    cube: c,
                    target,
                    promises: t.promises.clone().into(),
                });
            }
        }
        Ok(out)
    }

    /// Shannon-splits the letters until every formula of `fs` (Boolean
    /// formulas over the current letter) is constant; pushes each cube
    /// with the formulas' values.
    fn split_letters(
        &mut self,
        fs: &[FId],
        cube: Cube,
        out: &mut Vec<(Cube, Vec<bool>)>,
    ) -> Result<(), Exceeded> {
        let arena = &mut self.low.arena;
        arena.work += 1 + fs.len() as u64;
        if arena.over_budget() {
            return Err(Exceeded::Work);
        }
        let aps = fs.iter().fold(0u64, |m, &f| m | arena.info(f).now_aps);
        if aps == 0 {
            out.push((cube, fs.iter().map(|&f| f == FormulaArena::TRUE).collect()));
            return Ok(());
        }
        let ap = aps.trailing_zeros();
        let bit = 1u64 << ap;
        for v in [false, true] {
            let restricted: Vec<FId> = fs
                .iter()
                .map(|&f| self.low.arena.restrict(f, ap, v, &mut self.restrict_memo))
                .collect();
            let c = (cube.0 | bit, if v { cube.1 | bit } else { cube.1 });
            self.split_letters(&restricted, c, out)?;
        }
        Ok(())
    }

    /// The conjunction of two expansions (every pair of terms).
    fn product(&mut self, a: &[Term], b: &[Term]) -> Result<Vec<Term>, Exceeded> {
        let arena = &mut self.low.arena;
        arena.work += (a.len() * b.len()) as u64;
        if arena.over_budget() {
            return Err(Exceeded::Work);
        }
        let mut out = Vec::with_capacity(a.len() * b.len());
        for x in a {
            for y in b {
                if let Some(t) = x.and(y) {
                    out.push(t);
                }
            }
        }
        out.sort_unstable_by(|x, y| {
            (x.cube, &x.past, &x.next, &x.promises).cmp(&(y.cube, &y.past, &y.next, &y.promises))
        });
        out.dedup();
        if out.len() > MAX_TERMS {
            return Err(Exceeded::Work);
        }
        Ok(out)
    }

    /// The term `X f` (with `f` flattened into the next set).
    fn next_term(&self, f: FId, promise: Option<u32>) -> Vec<Term> {
        if f == FormulaArena::FALSE {
            return Vec::new();
        }
        let mut next = Vec::new();
        self.flatten_into(f, &mut next);
        next.sort_unstable();
        next.dedup();
        vec![Term {
            next,
            promises: promise.into_iter().collect(),
            ..Term::top()
        }]
    }

    /// The one-step expansion of `f` as terms (memoised).
    fn expand(&mut self, f: FId) -> Result<Rc<[Term]>, Exceeded> {
        if let Some(e) = self.expand_memo.get(&f) {
            return Ok(e.clone());
        }
        let e: Rc<[Term]> = super::parser::grow(|| self.expand_node(f))?.into();
        self.expand_memo.insert(f, e.clone());
        Ok(e)
    }

    fn expand_node(&mut self, f: FId) -> Result<Vec<Term>, Exceeded> {
        self.low.arena.work += 1;
        let node = self.low.arena.node(f).clone();
        Ok(match node {
            Node::True => vec![Term::top()],
            Node::False => Vec::new(),
            Node::Lit { ap, positive } => {
                let bit = 1u64 << ap;
                vec![Term {
                    cube: (bit, if positive { bit } else { 0 }),
                    ..Term::top()
                }]
            }
            Node::Past { index, positive } => vec![Term {
                past: vec![(index, positive)],
                ..Term::top()
            }],
            Node::And(fs) => {
                let mut acc = vec![Term::top()];
                for g in fs.iter() {
                    let eg = self.expand(*g)?;
                    acc = self.product(&acc, &eg)?;
                }
                acc
            }
            Node::Or(fs) => {
                let mut acc = Vec::new();
                for g in fs.iter() {
                    acc.extend(self.expand(*g)?.iter().cloned());
                }
                acc
            }
            Node::Next(k, g) => {
                let rest = self.low.arena.next(k - 1, g);
                self.next_term(rest, None)
            }
            Node::Globally(a) => {
                let ea = self.expand(a)?;
                let x = self.next_term(f, None);
                self.product(&ea, &x)?
            }
            Node::Finally(b) => {
                let p = self.eventuality(f);
                let mut out = self.expand(b)?.to_vec();
                out.extend(self.next_term(f, Some(p)));
                out
            }
            Node::Until(a, b) | Node::WeakUntil(a, b) => {
                let p = matches!(node, Node::Until(..)).then(|| self.eventuality(f));
                let mut out = self.expand(b)?.to_vec();
                let ea = self.expand(a)?;
                let x = self.next_term(f, p);
                out.extend(self.product(&ea, &x)?);
                out
            }
            Node::Release(a, b) | Node::StrongRelease(a, b) => {
                let p = matches!(node, Node::StrongRelease(..)).then(|| self.eventuality(f));
                let (ea, eb) = (self.expand(a)?, self.expand(b)?);
                let mut out = self.product(&eb, &ea)?;
                let x = self.next_term(f, p);
                out.extend(self.product(&eb, &x)?);
                out
            }
            Node::GloballyIn(lo, hi, a) => {
                if lo > 0 {
                    let s = self.low.arena.globally_in(lo - 1, hi - 1, a);
                    self.next_term(s, None)
                } else {
                    let ea = self.expand(a)?;
                    let rest = self.low.arena.globally_in(0, hi - 1, a);
                    let x = self.next_term(rest, None);
                    self.product(&ea, &x)?
                }
            }
            Node::FinallyIn(lo, hi, b) => {
                if lo > 0 {
                    let s = self.low.arena.finally_in(lo - 1, hi - 1, b);
                    self.next_term(s, None)
                } else {
                    let mut out = self.expand(b)?.to_vec();
                    let rest = self.low.arena.finally_in(0, hi - 1, b);
                    out.extend(self.next_term(rest, None));
                    out
                }
            }
            Node::UntilIn(lo, hi, a, b) => {
                if lo > 0 {
                    let s = self.low.arena.until_in(lo - 1, hi - 1, a, b);
                    self.next_term(s, None)
                } else {
                    let mut out = self.expand(b)?.to_vec();
                    let ea = self.expand(a)?;
                    let rest = self.low.arena.until_in(0, hi - 1, a, b);
                    let x = self.next_term(rest, None);
                    out.extend(self.product(&ea, &x)?);
                    out
                }
            }
            Node::ReleaseIn(lo, hi, a, b) => {
                if lo > 0 {
                    let s = self.low.arena.release_in(lo - 1, hi - 1, a, b);
                    self.next_term(s, None)
                } else {
                    let (ea, eb) = (self.expand(a)?, self.expand(b)?);
                    let mut out = self.product(&eb, &ea)?;
                    let rest = self.low.arena.release_in(0, hi - 1, a, b);
                    let x = self.next_term(rest, None);
                    out.extend(self.product(&eb, &x)?);
                    out
                }
            }
        })
    }

    /// Builds every state reachable from `starts` (so that [`Graph`] can
    /// be read off it).
    pub fn build_from(&mut self, starts: &[u32]) -> Result<(), Exceeded> {
        let mut stack: Vec<u32> = starts.to_vec();
        let mut seen = vec![false; self.states.len()];
        while let Some(s) = stack.pop() {
            if seen.len() < self.states.len() {
                seen.resize(self.states.len(), false);
            }
            if std::mem::replace(&mut seen[s as usize], true) {
                continue;
            }
            for e in self.edges(s)?.iter() {
                stack.push(e.target);
            }
        }
        Ok(())
    }

    /// The explicit graph of the states built so far (edges of states
    /// never expanded are taken as none: call [`Tableau::build_from`]
    /// first for the states of interest).
    pub fn graph(&self) -> Graph {
        Graph {
            edges: self
                .edges
                .iter()
                .map(|e| {
                    e.as_ref().map_or_else(Vec::new, |es| {
                        es.iter()
                            .map(|e| (e.target, e.cube, e.promises.clone()))
                            .collect()
                    })
                })
                .collect(),
        }
    }
}

/// A path as the edges it takes: `(node, index into edges[node])`.
pub type EdgePath = Vec<(u32, usize)>;

/// One edge of the tableau graph: `(target node, letter cube, promises)`.
pub type Edge = (u32, Cube, Rc<[u32]>);

/// An explicit generalised Büchi graph: `edges[v]` lists `(target, cube,
/// promises)`; an edge is accepting for every eventuality not among its
/// promises.
#[derive(Debug, Clone, Default)]
pub struct Graph {
    /// The edges of every node.
    pub edges: Vec<Vec<Edge>>,
}

impl Graph {
    /// The strongly connected components (Tarjan, iterative): `comp[v]`.
    pub fn sccs(&self) -> Vec<u32> {
        let n = self.edges.len();
        const NONE: u32 = u32::MAX;
        let mut index = vec![NONE; n];
        let mut low = vec![0u32; n];
        let mut on_stack = vec![false; n];
        let mut comp = vec![NONE; n];
        let mut stack: Vec<u32> = Vec::new();
        let mut next_index = 0u32;
        let mut next_comp = 0u32;
        for root in 0..n {
            if index[root] != NONE {
                continue;
            }
            // Frames: (node, next edge to look at).
            let mut frames: Vec<(usize, usize)> = vec![(root, 0)];
            index[root] = next_index;
            low[root] = next_index;
            next_index += 1;
            stack.push(root as u32);
            on_stack[root] = true;
            while let Some(&mut (v, ref mut i)) = frames.last_mut() {
                if *i < self.edges[v].len() {
                    let w = self.edges[v][*i].0 as usize;
                    *i += 1;
                    if index[w] == NONE {
                        index[w] = next_index;
                        low[w] = next_index;
                        next_index += 1;
                        stack.push(w as u32);
                        on_stack[w] = true;
                        frames.push((w, 0));
                    } else if on_stack[w] {
                        low[v] = low[v].min(index[w]);
                    }
                } else {
                    frames.pop();
                    if let Some(&(u, _)) = frames.last() {
                        low[u] = low[u].min(low[v]);
                    }
                    if low[v] == index[v] {
                        loop {
                            let w = stack.pop().unwrap_or(v as u32) as usize;
                            on_stack[w] = false;
                            comp[w] = next_comp;
                            if w == v {
                                break;
                            }
                        }
                        next_comp += 1;
                    }
                }
            }
        }
        comp
    }

    /// For each component, whether it is accepting: it has an internal
    /// edge, and for every promise of its internal edges some internal
    /// edge lacks it (so a cycle through all those edges fulfils every
    /// eventuality infinitely often).
    pub fn accepting(&self, comp: &[u32]) -> Vec<bool> {
        let k = comp.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
        let mut internal = vec![0usize; k];
        let mut promised: Vec<FxHashMap<u32, usize>> = vec![FxHashMap::default(); k];
        for (v, es) in self.edges.iter().enumerate() {
            let c = comp[v] as usize;
            for (t, _, ps) in es {
                if comp[*t as usize] as usize == c {
                    internal[c] += 1;
                    for &p in ps.iter() {
                        *promised[c].entry(p).or_default() += 1;
                    }
                }
            }
        }
        (0..k)
            .map(|c| internal[c] > 0 && promised[c].values().all(|&n| n < internal[c]))
            .collect()
    }

    /// `live[v]`: whether an accepting run starts at `v` (it reaches an
    /// accepting component).
    pub fn nonempty(&self) -> Vec<bool> {
        let comp = self.sccs();
        let acc = self.accepting(&comp);
        let n = self.edges.len();
        let mut preds: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (v, es) in self.edges.iter().enumerate() {
            for (t, _, _) in es {
                preds[*t as usize].push(v as u32);
            }
        }
        let mut live: Vec<bool> = (0..n).map(|v| acc[comp[v] as usize]).collect();
        let mut stack: Vec<u32> = (0..n as u32).filter(|&v| live[v as usize]).collect();
        while let Some(v) = stack.pop() {
            for &p in &preds[v as usize] {
                if !live[p as usize] {
                    live[p as usize] = true;
                    stack.push(p);
                }
            }
        }
        live
    }

    /// An accepting lasso from `start`: the edge indices `(node, edge)` of
    /// a path to a node of an accepting component, then of a cycle back to
    /// it that passes, for every promise of the component, an internal
    /// edge without it. `None` if no accepting run starts at `start`.
    pub fn lasso(&self, start: u32) -> Option<(EdgePath, EdgePath)> {
        let comp = self.sccs();
        let acc = self.accepting(&comp);
        // Shortest path to any node of an accepting component.
        let goal = |v: u32| acc[comp[v as usize] as usize];
        let stem = self.path(start, &goal, |_| true)?;
        let entry = stem
            .last()
            .map_or(start, |&(v, i)| self.edges[v as usize][i].0);
        let c = comp[entry as usize];
        let inside = |v: u32| comp[v as usize] == c;
        // The internal edges that must be on the cycle: one without each
        // promise, or any internal edge if nothing is promised.
        let mut promises: Vec<u32> = Vec::new();
        let mut internal: Vec<(u32, usize)> = Vec::new();
        for (v, es) in self.edges.iter().enumerate() {
            if comp[v] != c {
                continue;
            }
            for (i, (t, _, ps)) in es.iter().enumerate() {
                if comp[*t as usize] == c {
                    internal.push((v as u32, i));
                    promises.extend(ps.iter().copied());
                }
            }
        }
        promises.sort_unstable();
        promises.dedup();
        let mut required: Vec<(u32, usize)> = promises
            .iter()
            .filter_map(|&p| {
                internal
                    .iter()
                    .copied()
                    .find(|&(v, i)| !self.edges[v as usize][i].2.contains(&p))
            })
            .collect();
        if required.is_empty() {
            required.push(*internal.first()?);
        }
        required.dedup();
        let mut cycle = Vec::new();
        let mut at = entry;
        for (v, i) in required {
            cycle.extend(self.path(at, &|x| x == v, inside)?);
            cycle.push((v, i));
            at = self.edges[v as usize][i].0;
        }
        cycle.extend(self.path(at, &|x| x == entry, inside)?);
        Some((stem, cycle))
    }

    /// A shortest path (BFS) from `from` to a node satisfying `goal`,
    /// through nodes satisfying `allowed`; empty if `from` is a goal.
    fn path(
        &self,
        from: u32,
        goal: &dyn Fn(u32) -> bool,
        allowed: impl Fn(u32) -> bool,
    ) -> Option<EdgePath> {
        if goal(from) {
            return Some(Vec::new());
        }
        let mut parent: FxHashMap<u32, (u32, usize)> = FxHashMap::default();
        let mut queue = std::collections::VecDeque::from([from]);
        parent.insert(from, (u32::MAX, 0));
        while let Some(v) = queue.pop_front() {
            for (i, (t, _, _)) in self.edges[v as usize].iter().enumerate() {
                if parent.contains_key(t) || !allowed(*t) {
                    continue;
                }
                parent.insert(*t, (v, i));
                if goal(*t) {
                    let mut path = Vec::new();
                    let mut x = *t;
                    while x != from {
                        let (p, i) = parent[&x];
                        path.push((p, i));
                        x = p;
                    }
                    path.reverse();
                    return Some(path);
                }
                queue.push_back(*t);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::{lower, parser};

    /// Whether `text` is satisfiable according to the tableau.
    fn satisfiable(text: &str) -> bool {
        let ast = parser::parse(text).unwrap();
        let mut low = lower::lower(&ast, text).unwrap();
        let root = low.root;
        let mut tab = Tableau::new(&mut low, 100_000);
        let s = tab.state_of(root, 0).unwrap();
        tab.build_from(&[s]).unwrap();
        tab.graph().nonempty()[s as usize]
    }

    #[test]
    fn satisfiability_of_eventualities() {
        for f in [
            "F a",
            "G F a & G F !a",
            "a U b",
            "G(a -> F b) & G a",
            "F G a",
            "G(b -> X F b) & b",
            "(a M b) & F !a",
            "G(a | F b) & X G !b & a",
            "F a & G[0,3] !a",
            "O a & F !a",
            "G(a -> Y b) & F a & !a",
        ] {
            assert!(satisfiable(f), "{f} is satisfiable");
        }
        for f in [
            "F a & G !a",
            "G F a & F G !a",
            "a U b & G !b",
            "(a M b) & G !a",
            "G(a -> F b) & F(a & G !b)",
            "F(a & !a)",
            "F G a & G F !a",
            "X F b & G !b",
            "F[0,2] a & G !a",
            "F(a & Y a) & G(a -> X !a)",
            "F a & G(a -> Y false)",
        ] {
            assert!(!satisfiable(f), "{f} is unsatisfiable");
        }
    }

    #[test]
    fn lasso_fulfils_every_promise_of_its_component() {
        // Two eventualities that alternate: the cycle must pass both.
        let text = "G F a & G F b & G !(a & b)";
        let ast = parser::parse(text).unwrap();
        let mut low = lower::lower(&ast, text).unwrap();
        let root = low.root;
        let mut tab = Tableau::new(&mut low, 100_000);
        let s = tab.state_of(root, 0).unwrap();
        tab.build_from(&[s]).unwrap();
        let g = tab.graph();
        let (stem, cycle) = g.lasso(s).expect("satisfiable");
        let letter = |&(v, i): &(u32, usize)| g.edges[v as usize][i].1 .1;
        let prefix: Vec<u64> = stem.iter().map(letter).collect();
        let lp: Vec<u64> = cycle.iter().map(letter).collect();
        let aps = vec!["a".to_string(), "b".to_string()];
        let lasso = crate::ltl::reference::Lasso {
            prefix: &prefix,
            cycle: &lp,
        };
        assert!(crate::ltl::reference::holds_on_lasso(&ast, &aps, lasso));
        // The cycle returns to where it started.
        let end = cycle.last().map(|&(v, i)| g.edges[v as usize][i].0);
        let entry = stem.last().map_or(s, |&(v, i)| g.edges[v as usize][i].0);
        assert_eq!(end, Some(entry));
    }
}
