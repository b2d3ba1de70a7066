//! Hash-consed formulas in negation normal form.
//!
//! Every formula lives once in a [`FormulaArena`] and is named by its
//! [`FId`]. The constructors normalise as they build: `&` and `|` are
//! flattened, sorted by id, deduplicated, absorb `true`/`false`, and a
//! literal next to its complement collapses the operator; temporal
//! operators fold constants (`G true = true`, `a U false = false`, ...).
//! Hence two formulas with the same normal form are the same id, which is
//! what makes the set of progression states finite and lets DFA states be
//! identified syntactically.
//!
//! One file, longer than the others, on purpose: the arena's storage and
//! its normalising constructors keep one invariant together (a node is
//! inserted only in normal form, so equal normal forms are equal ids);
//! split apart, the raw insertion would have to be visible to code that
//! could bypass the normalisation.

use rustc_hash::FxHashMap;

/// The id of a formula in a [`FormulaArena`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FId(pub u32);

/// A formula node in negation normal form; negation only on literals.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Node {
    /// `true`.
    True,
    /// `false`.
    False,
    /// Proposition `ap` (index into the sorted proposition list), or its negation.
    Lit {
        /// Proposition index.
        ap: u32,
        /// `false` for `!ap`.
        positive: bool,
    },
    /// The value at the current position of pure-past formula `index`, or its negation.
    Past {
        /// Index into the past observer's formulas.
        index: u32,
        /// `false` for the negation.
        positive: bool,
    },
    /// Conjunction of at least two formulas, sorted by id.
    And(Box<[FId]>),
    /// Disjunction of at least two formulas, sorted by id.
    Or(Box<[FId]>),
    /// `X^steps φ`, `steps >= 1`.
    Next(u32, FId),
    /// `G φ`.
    Globally(FId),
    /// `F φ`.
    Finally(FId),
    /// `φ U ψ`.
    Until(FId, FId),
    /// `φ W ψ`.
    WeakUntil(FId, FId),
    /// `φ R ψ`.
    Release(FId, FId),
    /// `φ M ψ`.
    StrongRelease(FId, FId),
    /// `G[lo,hi] φ`, `lo < hi`.
    GloballyIn(u32, u32, FId),
    /// `F[lo,hi] φ`, `lo < hi`.
    FinallyIn(u32, u32, FId),
    /// `φ U[lo,hi] ψ`: some `j` in `[lo,hi]` has `ψ`, and `φ` holds on `[lo,j)`.
    UntilIn(u32, u32, FId, FId),
    /// `φ R[lo,hi] ψ`, the dual: every `j` in `[lo,hi]` has `ψ` unless `φ` held on `[lo,j)`.
    ReleaseIn(u32, u32, FId, FId),
}

/// Facts about a node, computed once when it is created.
#[derive(Debug, Clone, Copy, Default)]
pub struct Info {
    /// The node contains an unbounded liveness operator (`F`, `U`, `M`).
    pub live: bool,
    /// Propositions that occur outside any temporal operator (the ones
    /// the current letter decides).
    pub now_aps: u64,
    /// Past observer memory bits that the formula's past atoms read.
    pub past_mask: u64,
    /// The node contains a past atom outside any temporal operator.
    pub now_past: bool,
}

/// The store of hash-consed formulas.
#[derive(Debug, Default)]
pub struct FormulaArena {
    nodes: Vec<Node>,
    info: Vec<Info>,
    ids: FxHashMap<Node, FId>,
    /// `past_masks[i]`: memory bits read by past formula `i` (set by the lowering).
    pub past_masks: Vec<u64>,
    /// Work units spent so far: one per operand normalised by a `&`/`|`
    /// constructor, per node visited by [`FormulaArena::restrict`], per
    /// clause combined or compared by the canonical DNF, and per cube of a
    /// letter split. A deterministic measure of construction effort (unlike
    /// time), so a limit on it gives the same verdict on every machine.
    pub work: u64,
    /// The work the construction may spend (see [`FormulaArena::over_budget`]).
    pub budget: u64,
    /// Canonical forms of `&`/`|` nodes (`None`: too many clauses).
    canon_memo: FxHashMap<FId, Option<FId>>,
}

impl FormulaArena {
    /// The constant `true`.
    pub const TRUE: FId = FId(0);
    /// The constant `false`.
    pub const FALSE: FId = FId(1);

    /// An arena holding the two constants.
    pub fn new() -> Self {
        let mut a = FormulaArena {
            budget: u64::MAX,
            ..FormulaArena::default()
        };
        a.intern(Node::True);
        a.intern(Node::False);
        a
    }

    /// Whether more than [`FormulaArena::budget`] work units were spent.
    pub fn over_budget(&self) -> bool {
        self.work > self.budget
    }

    /// Number of distinct formulas created so far.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether only the constants exist.
    pub fn is_empty(&self) -> bool {
        self.nodes.len() <= 2
    }

    /// The node of `f`.
    pub fn node(&self, f: FId) -> &Node {
        &self.nodes[f.0 as usize]
    }

    /// The facts about `f`.
    pub fn info(&self, f: FId) -> Info {
        self.info[f.0 as usize]
    }

    /// The id of `n` if it already exists (never creates).
    fn lookup(&self, n: &Node) -> Option<FId> {
        self.ids.get(n).copied()
    }

    fn intern(&mut self, n: Node) -> FId {
        if let Some(&id) = self.ids.get(&n) {
            return id;
        }
        let info = self.compute_info(&n);
        let id = FId(self.nodes.len() as u32);
        self.nodes.push(n.clone());
        self.info.push(info);
        self.ids.insert(n, id);
        id
    }

    fn compute_info(&self, n: &Node) -> Info {
        let i = |f: &FId| self.info[f.0 as usize];
        let under = |fs: &[FId], live: bool| Info {
            live: live || fs.iter().any(|f| i(f).live),
            now_aps: 0,
            past_mask: fs.iter().fold(0, |m, f| m | i(f).past_mask),
            now_past: false,
        };
        match n {
            Node::True | Node::False => Info::default(),
            Node::Lit { ap, .. } => Info {
                now_aps: 1 << ap,
                ..Info::default()
            },
            Node::Past { index, .. } => Info {
                past_mask: self.past_masks.get(*index as usize).copied().unwrap_or(0),
                now_past: true,
                ..Info::default()
            },
            Node::And(fs) | Node::Or(fs) => fs.iter().fold(Info::default(), |acc, f| {
                let x = i(f);
                Info {
                    live: acc.live || x.live,
                    now_aps: acc.now_aps | x.now_aps,
                    past_mask: acc.past_mask | x.past_mask,
                    now_past: acc.now_past || x.now_past,
                }
            }),
            Node::Next(_, f)
            | Node::Globally(f)
            | Node::GloballyIn(_, _, f)
            | Node::FinallyIn(_, _, f) => under(&[*f], false),
            Node::Finally(f) => under(&[*f], true),
            Node::Until(a, b) | Node::StrongRelease(a, b) => under(&[*a, *b], true),
            Node::WeakUntil(a, b)
            | Node::Release(a, b)
            | Node::UntilIn(_, _, a, b)
            | Node::ReleaseIn(_, _, a, b) => under(&[*a, *b], false),
        }
    }

    /// The literal `ap` or `!ap`.
    pub fn lit(&mut self, ap: u32, positive: bool) -> FId {
        self.intern(Node::Lit { ap, positive })
    }

    /// The past atom `index` or its negation.
    pub fn past(&mut self, index: u32, positive: bool) -> FId {
        self.intern(Node::Past { index, positive })
    }

    /// The complement of a literal or past atom, if `f` is one.
    fn complement(&self, f: FId) -> Option<Node> {
        match *self.node(f) {
            Node::Lit { ap, positive } => Some(Node::Lit {
                ap,
                positive: !positive,
            }),
            Node::Past { index, positive } => Some(Node::Past {
                index,
                positive: !positive,
            }),
            _ => None,
        }
    }

    /// The normalised conjunction of `fs`.
    pub fn and(&mut self, fs: impl IntoIterator<Item = FId>) -> FId {
        self.junction(fs, true)
    }

    /// The normalised disjunction of `fs`.
    pub fn or(&mut self, fs: impl IntoIterator<Item = FId>) -> FId {
        self.junction(fs, false)
    }

    /// `and` (`conj == true`) or `or`: flatten, drop the neutral element,
    /// stop at the absorbing one, sort, deduplicate, detect complements.
    fn junction(&mut self, fs: impl IntoIterator<Item = FId>, conj: bool) -> FId {
        let (neutral, absorbing) = if conj {
            (Self::TRUE, Self::FALSE)
        } else {
            (Self::FALSE, Self::TRUE)
        };
        let mut items: Vec<FId> = Vec::new();
        for f in fs {
            self.work += 1;
            if f == absorbing {
                return absorbing;
            }
            if f == neutral {
                continue;
            }
            match (self.node(f), conj) {
                (Node::And(cs), true) | (Node::Or(cs), false) => items.extend(cs.iter()),
                _ => items.push(f),
            }
        }
        items.sort_unstable();
        items.dedup();
        for &f in &items {
            if let Some(c) = self.complement(f) {
                if let Some(cid) = self.lookup(&c) {
                    if items.binary_search(&cid).is_ok() {
                        return absorbing;
                    }
                }
            }
        }
        if !conj {
            self.merge_weak_until(&mut items);
        }
        self.drop_implied_intervals(&mut items, conj);
        match items.len() {
            0 => neutral,
            1 => items[0],
            _ => {
                let items = items.into_boxed_slice();
                self.intern(if conj {
                    Node::And(items)
                } else {
                    Node::Or(items)
                })
            }
        }
    }

    /// Bounded operators over the same operand imply each other when their
    /// intervals nest: `F[a,b] p` implies `F[c,d] p` and `G[c,d] p` implies
    /// `G[a,b] p` for `[a,b] ⊆ [c,d]`. A conjunction keeps only the
    /// stronger, a disjunction only the weaker. Without this, pending
    /// bounded obligations (`G(r -> F[0,n] g)`) would be tracked one per
    /// request, `2^n` states instead of `n`.
    fn drop_implied_intervals(&self, items: &mut Vec<FId>, conj: bool) {
        // (is_finally, lo, hi, arg) of every bounded F/G; X[n] p is F[n,n] p.
        let bounded = |n: &Node| match *n {
            Node::FinallyIn(lo, hi, a) => Some((true, lo, hi, a)),
            Node::GloballyIn(lo, hi, a) => Some((false, lo, hi, a)),
            _ => None,
        };
        let infos: Vec<Option<(bool, u32, u32, FId)>> =
            items.iter().map(|&f| bounded(self.node(f))).collect();
        if infos.iter().filter(|i| i.is_some()).count() < 2 {
            return;
        }
        let mut keep = vec![true; items.len()];
        for i in 0..items.len() {
            let Some((fi, lo, hi, a)) = infos[i] else {
                continue;
            };
            for j in 0..items.len() {
                if i == j || !keep[j] {
                    continue;
                }
                let Some((fj, lo2, hi2, b)) = infos[j] else {
                    continue;
                };
                if fi != fj || a != b {
                    continue;
                }
                // Does item j imply item i (so i is redundant in a conjunction)?
                let j_implies_i = if fi {
                    lo <= lo2 && hi2 <= hi
                } else {
                    lo2 <= lo && hi <= hi2
                };
                let redundant = if conj {
                    j_implies_i
                } else {
                    // In a disjunction, i is redundant if it implies j.
                    if fi {
                        lo2 <= lo && hi <= hi2
                    } else {
                        lo <= lo2 && hi2 <= hi
                    }
                };
                if redundant {
                    keep[i] = false;
                    break;
                }
            }
        }
        let mut k = 0;
        items.retain(|_| {
            k += 1;
            keep[k - 1]
        });
    }

    /// In a disjunction, `(a U b) | G a` is `a W b` and `(a M b) | G b` is
    /// `a R b`; this keeps such semantically safe disjunctions in the
    /// syntactic safety fragment.
    fn merge_weak_until(&mut self, items: &mut Vec<FId>) {
        let mut changed = false;
        for k in 0..items.len() {
            let (weak, g) = match *self.node(items[k]) {
                Node::Until(a, b) => (Node::WeakUntil(a, b), Node::Globally(a)),
                Node::StrongRelease(a, b) => (Node::Release(a, b), Node::Globally(b)),
                _ => continue,
            };
            let Some(gid) = self.lookup(&g) else { continue };
            if let Ok(pos) = items.binary_search(&gid) {
                let w = self.intern(weak);
                items[k] = w;
                // `G a` is implied by the weak form only together with the
                // strong one, but `(a U b) | G a == a W b` exactly, so the
                // `G a` disjunct is absorbed.
                items[pos] = w;
                changed = true;
            }
        }
        if changed {
            items.sort_unstable();
            items.dedup();
        }
    }

    /// `X^steps f`.
    pub fn next(&mut self, steps: u32, f: FId) -> FId {
        if steps == 0 || f == Self::TRUE || f == Self::FALSE {
            return f;
        }
        if let Node::Next(k, g) = *self.node(f) {
            return self.intern(Node::Next(steps.saturating_add(k), g));
        }
        self.intern(Node::Next(steps, f))
    }

    /// `G f`.
    pub fn globally(&mut self, f: FId) -> FId {
        match self.node(f) {
            Node::True | Node::False | Node::Globally(_) => f,
            _ => self.intern(Node::Globally(f)),
        }
    }

    /// `F f`.
    pub fn finally(&mut self, f: FId) -> FId {
        match self.node(f) {
            Node::True | Node::False | Node::Finally(_) => f,
            _ => self.intern(Node::Finally(f)),
        }
    }

    /// `a U b`.
    pub fn until(&mut self, a: FId, b: FId) -> FId {
        if b == Self::TRUE || b == Self::FALSE || a == Self::FALSE || a == b {
            return b;
        }
        if a == Self::TRUE {
            return self.finally(b);
        }
        self.intern(Node::Until(a, b))
    }

    /// `a W b`.
    pub fn weak_until(&mut self, a: FId, b: FId) -> FId {
        if b == Self::TRUE || a == Self::TRUE || a == Self::FALSE || a == b {
            return if a == Self::TRUE { Self::TRUE } else { b };
        }
        if b == Self::FALSE {
            return self.globally(a);
        }
        self.intern(Node::WeakUntil(a, b))
    }

    /// `a R b`.
    pub fn release(&mut self, a: FId, b: FId) -> FId {
        if b == Self::TRUE || b == Self::FALSE || a == Self::TRUE || a == b {
            return b;
        }
        if a == Self::FALSE {
            return self.globally(b);
        }
        self.intern(Node::Release(a, b))
    }

    /// `a M b`.
    pub fn strong_release(&mut self, a: FId, b: FId) -> FId {
        if b == Self::FALSE || a == Self::FALSE {
            return Self::FALSE;
        }
        if a == Self::TRUE || a == b {
            return b;
        }
        if b == Self::TRUE {
            return self.finally(a);
        }
        self.intern(Node::StrongRelease(a, b))
    }

    /// `G[lo,hi] f`.
    pub fn globally_in(&mut self, lo: u32, hi: u32, f: FId) -> FId {
        if lo == hi || f == Self::TRUE || f == Self::FALSE {
            return self.next(lo, f);
        }
        self.intern(Node::GloballyIn(lo, hi, f))
    }

    /// `F[lo,hi] f`.
    pub fn finally_in(&mut self, lo: u32, hi: u32, f: FId) -> FId {
        if lo == hi || f == Self::TRUE || f == Self::FALSE {
            return self.next(lo, f);
        }
        self.intern(Node::FinallyIn(lo, hi, f))
    }

    /// `a U[lo,hi] b`.
    pub fn until_in(&mut self, lo: u32, hi: u32, a: FId, b: FId) -> FId {
        if lo == hi || b == Self::FALSE || a == Self::FALSE {
            return self.next(lo, b);
        }
        if a == Self::TRUE {
            return self.finally_in(lo, hi, b);
        }
        self.intern(Node::UntilIn(lo, hi, a, b))
    }

    /// `a R[lo,hi] b`.
    pub fn release_in(&mut self, lo: u32, hi: u32, a: FId, b: FId) -> FId {
        if lo == hi || b == Self::TRUE || a == Self::TRUE {
            return self.next(lo, b);
        }
        if a == Self::FALSE {
            return self.globally_in(lo, hi, b);
        }
        self.intern(Node::ReleaseIn(lo, hi, a, b))
    }

    /// The one-step expansion of `f`: a Boolean combination of literals,
    /// past atoms and `X` formulas equivalent to `f` (`G a = a & X G a`, ...).
    /// Memoised in `memo`; recursion depth is bounded by the formula depth.
    pub fn expand(&mut self, f: FId, memo: &mut FxHashMap<FId, FId>) -> FId {
        if let Some(&e) = memo.get(&f) {
            return e;
        }
        super::parser::grow(|| self.expand_node(f, memo))
    }

    fn expand_node(&mut self, f: FId, memo: &mut FxHashMap<FId, FId>) -> FId {
        let e = match self.node(f).clone() {
            Node::True | Node::False | Node::Lit { .. } | Node::Past { .. } | Node::Next(..) => f,
            Node::And(fs) => {
                let es: Vec<FId> = fs.iter().map(|&g| self.expand(g, memo)).collect();
                self.and(es)
            }
            Node::Or(fs) => {
                let es: Vec<FId> = fs.iter().map(|&g| self.expand(g, memo)).collect();
                self.or(es)
            }
            Node::Globally(a) => {
                let ea = self.expand(a, memo);
                let x = self.next(1, f);
                self.and([ea, x])
            }
            Node::Finally(a) => {
                let ea = self.expand(a, memo);
                let x = self.next(1, f);
                self.or([ea, x])
            }
            Node::Until(a, b) | Node::WeakUntil(a, b) => {
                let (ea, eb) = (self.expand(a, memo), self.expand(b, memo));
                let x = self.next(1, f);
                let stay = self.and([ea, x]);
                self.or([eb, stay])
            }
            Node::Release(a, b) | Node::StrongRelease(a, b) => {
                let (ea, eb) = (self.expand(a, memo), self.expand(b, memo));
                let x = self.next(1, f);
                let stay = self.or([ea, x]);
                self.and([eb, stay])
            }
            Node::GloballyIn(lo, hi, a) => {
                if lo > 0 {
                    f_shift(self, f)
                } else {
                    let ea = self.expand(a, memo);
                    let rest = self.globally_in(0, hi - 1, a);
                    let x = self.next(1, rest);
                    self.and([ea, x])
                }
            }
            Node::FinallyIn(lo, hi, a) => {
                if lo > 0 {
                    f_shift(self, f)
                } else {
                    let ea = self.expand(a, memo);
                    let rest = self.finally_in(0, hi - 1, a);
                    let x = self.next(1, rest);
                    self.or([ea, x])
                }
            }
            Node::UntilIn(lo, hi, a, b) => {
                if lo > 0 {
                    f_shift(self, f)
                } else {
                    let (ea, eb) = (self.expand(a, memo), self.expand(b, memo));
                    let rest = self.until_in(0, hi - 1, a, b);
                    let x = self.next(1, rest);
                    let stay = self.and([ea, x]);
                    self.or([eb, stay])
                }
            }
            Node::ReleaseIn(lo, hi, a, b) => {
                if lo > 0 {
                    f_shift(self, f)
                } else {
                    let (ea, eb) = (self.expand(a, memo), self.expand(b, memo));
                    let rest = self.release_in(0, hi - 1, a, b);
                    let x = self.next(1, rest);
                    let stay = self.or([ea, x]);
                    self.and([eb, stay])
                }
            }
        };
        memo.insert(f, e);
        e
    }

    /// Substitutes `value` for proposition `ap` in an expansion (a Boolean
    /// combination of literals, past atoms and `X` formulas). Memoised in
    /// `memo`: the expansion is a DAG, and without sharing a restriction
    /// would visit shared subformulas once per path to them.
    pub fn restrict(
        &mut self,
        f: FId,
        ap: u32,
        value: bool,
        memo: &mut FxHashMap<(FId, u32, bool), FId>,
    ) -> FId {
        if self.info(f).now_aps & (1 << ap) == 0 {
            return f;
        }
        if let Some(&r) = memo.get(&(f, ap, value)) {
            return r;
        }
        self.work += 1;
        let r = match self.node(f).clone() {
            Node::Lit { ap: a, positive } if a == ap => {
                if positive == value {
                    Self::TRUE
                } else {
                    Self::FALSE
                }
            }
            Node::And(fs) => {
                let rs: Vec<FId> = fs
                    .iter()
                    .map(|&g| self.restrict(g, ap, value, memo))
                    .collect();
                self.and(rs)
            }
            Node::Or(fs) => {
                let rs: Vec<FId> = fs
                    .iter()
                    .map(|&g| self.restrict(g, ap, value, memo))
                    .collect();
                self.or(rs)
            }
            _ => f,
        };
        memo.insert((f, ap, value), r);
        r
    }

    /// Replaces the past atoms outside temporal operators by `value(index)`
    /// (a formula over literals).
    pub fn substitute_past(&mut self, f: FId, value: &mut dyn FnMut(&mut Self, u32) -> FId) -> FId {
        if !self.info(f).now_past {
            return f;
        }
        match self.node(f).clone() {
            Node::Past { index, positive } => {
                let v = value(self, index);
                if positive {
                    v
                } else {
                    self.negate_boolean(v)
                }
            }
            Node::And(fs) => {
                let rs: Vec<FId> = fs.iter().map(|&g| self.substitute_past(g, value)).collect();
                self.and(rs)
            }
            Node::Or(fs) => {
                let rs: Vec<FId> = fs.iter().map(|&g| self.substitute_past(g, value)).collect();
                self.or(rs)
            }
            _ => f,
        }
    }

    /// The negation of a Boolean combination of literals.
    pub fn negate_boolean(&mut self, f: FId) -> FId {
        match self.node(f).clone() {
            Node::True => Self::FALSE,
            Node::False => Self::TRUE,
            Node::Lit { ap, positive } => self.lit(ap, !positive),
            Node::Past { index, positive } => self.past(index, !positive),
            Node::And(fs) => {
                let ns: Vec<FId> = fs.iter().map(|&g| self.negate_boolean(g)).collect();
                self.or(ns)
            }
            Node::Or(fs) => {
                let ns: Vec<FId> = fs.iter().map(|&g| self.negate_boolean(g)).collect();
                self.and(ns)
            }
            // Only called on Boolean formulas over literals.
            _ => f,
        }
    }

    /// The successor of an expansion whose letter part is fully decided:
    /// every `X^k φ` becomes `X^(k-1) φ`.
    pub fn strip_next(&mut self, f: FId, memo: &mut FxHashMap<FId, FId>) -> FId {
        if let Some(&s) = memo.get(&f) {
            return s;
        }
        let s = match self.node(f).clone() {
            Node::Next(k, g) => self.next(k - 1, g),
            Node::And(fs) => {
                let ss: Vec<FId> = fs.iter().map(|&g| self.strip_next(g, memo)).collect();
                self.and(ss)
            }
            Node::Or(fs) => {
                let ss: Vec<FId> = fs.iter().map(|&g| self.strip_next(g, memo)).collect();
                self.or(ss)
            }
            _ => f,
        };
        memo.insert(f, s);
        s
    }
}

impl FormulaArena {
    /// The canonical form of a progression state: its Boolean structure
    /// over temporal atoms rewritten as a disjunction of conjunctions with
    /// absorption (no clause contains another, none contains a literal and
    /// its complement). For a positive Boolean function this irredundant
    /// DNF (the set of prime implicants) is unique, so states that differ
    /// only in how their obligations are nested become the same id; and as
    /// the atoms are finitely many, so are the states. When the DNF would
    /// exceed `max_clauses` clauses the formula is kept as it is (still
    /// correct, only possibly less shared).
    pub fn canonical(&mut self, f: FId, max_clauses: usize) -> FId {
        self.canonical_junction(f, max_clauses).unwrap_or(f)
    }

    /// The canonical form of an `&`/`|` node (`None`: larger than `max`
    /// clauses, or over budget), memoised per node. The DNF of a node is
    /// read off the canonical forms of its operands, so the many successor
    /// formulas that share operands share that work.
    fn canonical_junction(&mut self, f: FId, max: usize) -> Option<FId> {
        if !matches!(self.node(f), Node::And(_) | Node::Or(_)) {
            return Some(f);
        }
        if let Some(&c) = self.canon_memo.get(&f) {
            return c;
        }
        let c = self.dnf(f, max).map(|clauses| {
            let terms: Vec<FId> = clauses.into_iter().map(|c| self.and(c)).collect();
            self.or(terms)
        });
        // Over budget is not a property of `f`: leave it unmemoised (the
        // construction stops anyway).
        if c.is_some() || !self.over_budget() {
            self.canon_memo.insert(f, c);
        }
        c
    }

    /// The clauses of `f`: of its canonical form if it is an `&`/`|` node.
    fn clauses(&mut self, f: FId, max: usize) -> Option<Vec<Vec<FId>>> {
        let c = self.canonical_junction(f, max)?;
        Some(match self.node(c) {
            Node::True => vec![vec![]],
            Node::False => vec![],
            // A canonical `|` has clauses (`&` of atoms) and atoms as operands.
            Node::Or(cs) => cs
                .iter()
                .map(|&x| match self.node(x) {
                    Node::And(atoms) => atoms.to_vec(),
                    _ => vec![x],
                })
                .collect(),
            Node::And(atoms) => vec![atoms.to_vec()],
            _ => vec![vec![c]],
        })
    }

    /// The irredundant DNF of an `&`/`|` node from its operands' clauses.
    fn dnf(&mut self, f: FId, max: usize) -> Option<Vec<Vec<FId>>> {
        match self.node(f).clone() {
            Node::Or(fs) => {
                let mut all = Vec::new();
                for g in fs.iter() {
                    all.extend(self.clauses(*g, max)?);
                    if all.len() > max {
                        return None;
                    }
                }
                self.absorb(all)
            }
            Node::And(fs) => {
                let mut acc: Vec<Vec<FId>> = vec![vec![]];
                for g in fs.iter() {
                    let d = self.clauses(*g, max)?;
                    self.work += (acc.len() * d.len()) as u64;
                    if self.over_budget() {
                        return None;
                    }
                    let mut next = Vec::with_capacity(acc.len() * d.len());
                    for a in &acc {
                        for b in &d {
                            let mut c: Vec<FId> = a.iter().chain(b.iter()).copied().collect();
                            c.sort_unstable();
                            c.dedup();
                            if !self.has_complementary(&c) {
                                next.push(c);
                            }
                        }
                    }
                    if next.len() > max {
                        return None;
                    }
                    acc = self.absorb(next)?;
                }
                Some(acc)
            }
            _ => self.clauses(f, max),
        }
    }

    fn has_complementary(&self, sorted: &[FId]) -> bool {
        sorted.iter().any(|&x| {
            self.complement(x)
                .and_then(|c| self.lookup(&c))
                .is_some_and(|cid| sorted.binary_search(&cid).is_ok())
        })
    }

    /// Removes duplicate clauses and clauses that contain another clause
    /// (quadratic in the clauses, so counted as work; `None` over budget).
    fn absorb(&mut self, mut clauses: Vec<Vec<FId>>) -> Option<Vec<Vec<FId>>> {
        clauses.sort_unstable_by(|a, b| a.len().cmp(&b.len()).then_with(|| a.cmp(b)));
        clauses.dedup();
        let mut kept: Vec<Vec<FId>> = Vec::with_capacity(clauses.len());
        for c in clauses {
            self.work += kept.len() as u64 + 1;
            if self.over_budget() {
                return None;
            }
            let subsumed = kept.iter().any(|k| is_subset(k, &c));
            if !subsumed {
                kept.push(c);
            }
        }
        kept.sort_unstable();
        Some(kept)
    }
}

/// Whether sorted `a` is a subset of sorted `b`.
fn is_subset(a: &[FId], b: &[FId]) -> bool {
    let mut j = 0;
    for &x in a {
        while j < b.len() && b[j] < x {
            j += 1;
        }
        if j == b.len() || b[j] != x {
            return false;
        }
        j += 1;
    }
    true
}

/// `Op[lo,hi] ... = X Op[lo-1,hi-1] ...` for `lo > 0`.
fn f_shift(arena: &mut FormulaArena, f: FId) -> FId {
    let shifted = match arena.node(f).clone() {
        Node::GloballyIn(lo, hi, a) => arena.globally_in(lo - 1, hi - 1, a),
        Node::FinallyIn(lo, hi, a) => arena.finally_in(lo - 1, hi - 1, a),
        Node::UntilIn(lo, hi, a, b) => arena.until_in(lo - 1, hi - 1, a, b),
        Node::ReleaseIn(lo, hi, a, b) => arena.release_in(lo - 1, hi - 1, a, b),
        _ => f,
    };
    arena.next(1, shifted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boolean_normalisation_is_syntactic_identity() {
        let mut a = FormulaArena::new();
        let (p, q, r) = (a.lit(0, true), a.lit(1, true), a.lit(2, true));
        let x = a.and([p, q]);
        let left = a.and([x, r]);
        let y = a.and([r, q]);
        let right = a.and([y, p, p]);
        assert_eq!(left, right);
        let np = a.lit(0, false);
        assert_eq!(a.and([p, q, np]), FormulaArena::FALSE);
        assert_eq!(a.or([p, np]), FormulaArena::TRUE);
        assert_eq!(a.or([p, FormulaArena::TRUE]), FormulaArena::TRUE);
        assert_eq!(a.and([p, FormulaArena::TRUE]), p);
    }

    #[test]
    fn constants_fold_in_temporal_operators() {
        let mut a = FormulaArena::new();
        let p = a.lit(0, true);
        assert_eq!(a.finally(FormulaArena::FALSE), FormulaArena::FALSE);
        assert_eq!(a.until(p, FormulaArena::FALSE), FormulaArena::FALSE);
        let gp = a.globally(p);
        assert_eq!(a.weak_until(p, FormulaArena::FALSE), gp);
        let x2 = a.next(2, p);
        assert_eq!(a.next(1, x2), a.next(3, p));
        assert_eq!(a.globally_in(2, 2, p), x2);
    }

    #[test]
    fn nested_intervals_keep_the_stronger_obligation() {
        let mut a = FormulaArena::new();
        let p = a.lit(0, true);
        let (f3, f5) = (a.finally_in(0, 3, p), a.finally_in(0, 5, p));
        assert_eq!(a.and([f3, f5]), f3);
        assert_eq!(a.or([f3, f5]), f5);
        let (g3, g5) = (a.globally_in(0, 3, p), a.globally_in(1, 5, p));
        assert_ne!(a.and([g3, g5]), g5);
        let g15 = a.globally_in(0, 5, p);
        assert_eq!(a.and([g3, g15]), g15);
        assert_eq!(a.or([g3, g15]), g3);
    }

    #[test]
    fn until_or_globally_becomes_weak_until() {
        let mut a = FormulaArena::new();
        let (p, q) = (a.lit(0, true), a.lit(1, true));
        let u = a.until(p, q);
        let g = a.globally(p);
        let w = a.weak_until(p, q);
        assert_eq!(a.or([u, g]), w);
        assert!(!a.info(w).live);
    }
}
