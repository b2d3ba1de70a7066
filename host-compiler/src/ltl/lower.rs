//! Lowering the syntax tree into the formula arena (negation normal form)
//! and finding the operator to blame when a formula is not safety.

use rustc_hash::FxHashMap;

use super::ast::{Ast, AstKind, Span};
use super::error::{source, LtlError};
use super::formula::{FId, FormulaArena, Node};
use super::past::{PId, PastArena, PastNode, MAX_PAST_BITS};

/// Most atomic propositions per formula (one bit of a `u64` letter each).
pub const MAX_APS: usize = 64;

/// A formula lowered into an arena.
#[derive(Debug)]
pub struct Lowered {
    /// The formula in negation normal form.
    pub root: FId,
    /// Its negation in negation normal form.
    pub neg_root: FId,
    /// The propositions, sorted; proposition `i` is letter bit `i`.
    pub aps: Vec<String>,
    /// The formulas.
    pub arena: FormulaArena,
    /// The pure-past formulas.
    pub past: PastArena,
    /// For each AST node (by address), its positive and negated lowering.
    polarities: FxHashMap<usize, (FId, FId)>,
}

/// Lowers `ast` (parsed from `text`).
pub fn lower(ast: &Ast, text: &str) -> Result<Lowered, LtlError> {
    let aps = ast.aps();
    if aps.len() > MAX_APS {
        let extra = &aps[MAX_APS];
        let span = first_ap_span(ast, extra).unwrap_or(ast.span);
        return Err(LtlError::TooManyAps {
            src: source(text),
            span: span.into(),
            limit: MAX_APS,
        });
    }
    let index = aps
        .iter()
        .enumerate()
        .map(|(i, a)| (a.clone(), i as u32))
        .collect();
    let mut l = Lowerer {
        text,
        index,
        arena: FormulaArena::new(),
        past: PastArena::default(),
        polarities: FxHashMap::default(),
    };
    let (root, neg_root) = l.lower(ast)?;
    Ok(Lowered {
        root,
        neg_root,
        aps,
        arena: l.arena,
        past: l.past,
        polarities: l.polarities,
    })
}

fn first_ap_span(ast: &Ast, name: &str) -> Option<Span> {
    let mut stack = vec![ast];
    while let Some(a) = stack.pop() {
        if matches!(&a.kind, AstKind::Ap(n) if n == name) {
            return Some(a.span);
        }
        stack.extend(a.kind.children().into_iter().rev());
    }
    None
}

struct Lowerer<'t> {
    text: &'t str,
    index: FxHashMap<String, u32>,
    arena: FormulaArena,
    past: PastArena,
    polarities: FxHashMap<usize, (FId, FId)>,
}

impl Lowerer<'_> {
    /// Returns `(φ, !φ)`, both in negation normal form.
    fn lower(&mut self, ast: &Ast) -> Result<(FId, FId), LtlError> {
        super::parser::grow(|| self.lower_node(ast))
    }

    fn lower_node(&mut self, ast: &Ast) -> Result<(FId, FId), LtlError> {
        use AstKind::*;
        let a = &mut self.arena;
        let r = match &ast.kind {
            True => (FormulaArena::TRUE, FormulaArena::FALSE),
            False => (FormulaArena::FALSE, FormulaArena::TRUE),
            Ap(name) => {
                let i = self.index[name];
                (a.lit(i, true), a.lit(i, false))
            }
            Not(x) => {
                let (p, n) = self.lower(x)?;
                (n, p)
            }
            And(xs) | Or(xs) => {
                let mut ps = Vec::with_capacity(xs.len());
                let mut ns = Vec::with_capacity(xs.len());
                for x in xs {
                    let (p, n) = self.lower(x)?;
                    ps.push(p);
                    ns.push(n);
                }
                let a = &mut self.arena;
                if matches!(ast.kind, And(_)) {
                    (a.and(ps), a.or(ns))
                } else {
                    (a.or(ps), a.and(ns))
                }
            }
            Xor(xs) => {
                let (mut p, mut n) = self.lower(&xs[0])?;
                for x in &xs[1..] {
                    let (xp, xn) = self.lower(x)?;
                    (p, n) = self.xor(p, n, xp, xn);
                }
                (p, n)
            }
            Equiv(x, y) => {
                let (xp, xn) = self.lower(x)?;
                let (yp, yn) = self.lower(y)?;
                let (p, n) = self.xor(xp, xn, yp, yn);
                (n, p)
            }
            Implies(x, y) => {
                let (xp, xn) = self.lower(x)?;
                let (yp, yn) = self.lower(y)?;
                let a = &mut self.arena;
                (a.or([xn, yp]), a.and([xp, yn]))
            }
            Next(k, x) => {
                let (p, n) = self.lower(x)?;
                let a = &mut self.arena;
                (a.next(*k, p), a.next(*k, n))
            }
            Globally(i, x) | Finally(i, x) => {
                let (p, n) = self.lower(x)?;
                let a = &mut self.arena;
                let g = matches!(ast.kind, Globally(..));
                match (i, g) {
                    (None, true) => (a.globally(p), a.finally(n)),
                    (None, false) => (a.finally(p), a.globally(n)),
                    (Some(i), true) => (a.globally_in(i.lo, i.hi, p), a.finally_in(i.lo, i.hi, n)),
                    (Some(i), false) => (a.finally_in(i.lo, i.hi, p), a.globally_in(i.lo, i.hi, n)),
                }
            }
            Until(i, x, y) => {
                let (xp, xn) = self.lower(x)?;
                let (yp, yn) = self.lower(y)?;
                let a = &mut self.arena;
                match i {
                    None => (a.until(xp, yp), a.release(xn, yn)),
                    Some(i) => (
                        a.until_in(i.lo, i.hi, xp, yp),
                        a.release_in(i.lo, i.hi, xn, yn),
                    ),
                }
            }
            WeakUntil(x, y) | Release(x, y) | StrongRelease(x, y) => {
                let (xp, xn) = self.lower(x)?;
                let (yp, yn) = self.lower(y)?;
                let a = &mut self.arena;
                match &ast.kind {
                    WeakUntil(..) => (a.weak_until(xp, yp), a.strong_release(xn, yn)),
                    Release(..) => (a.release(xp, yp), a.until(xn, yn)),
                    _ => (a.strong_release(xp, yp), a.weak_until(xn, yn)),
                }
            }
            Yesterday(_) | Once(_) | Historically(_) | Since(..) => {
                let pid = self.lower_past(ast, ast)?;
                let masks = &mut self.arena.past_masks;
                while masks.len() < self.past.len() {
                    let id = masks.len() as PId;
                    masks.push(self.past.mask(id));
                }
                let a = &mut self.arena;
                (a.past(pid, true), a.past(pid, false))
            }
        };
        self.polarities.insert(ast as *const Ast as usize, r);
        Ok(r)
    }

    /// `x xor y` and its negation, from both polarities of each side.
    fn xor(&mut self, xp: FId, xn: FId, yp: FId, yn: FId) -> (FId, FId) {
        let a = &mut self.arena;
        let l = a.and([xp, yn]);
        let r = a.and([xn, yp]);
        let p = a.or([l, r]);
        let s = a.and([xp, yp]);
        let t = a.and([xn, yn]);
        let n = a.or([s, t]);
        (p, n)
    }

    /// Lowers a pure-past formula; `outer` is the enclosing past operator.
    fn lower_past(&mut self, ast: &Ast, outer: &Ast) -> Result<PId, LtlError> {
        super::parser::grow(|| self.lower_past_node(ast, outer))
    }

    fn lower_past_node(&mut self, ast: &Ast, outer: &Ast) -> Result<PId, LtlError> {
        use AstKind::*;
        let outer = if ast.kind.is_past() { ast } else { outer };
        if ast.kind.is_future() {
            return Err(LtlError::FutureInPast {
                src: source(self.text),
                span: ast.op.into(),
                past_span: outer.op.into(),
                op: self.text[ast.op.start..ast.op.end].to_string(),
                past: self.text[outer.op.start..outer.op.end].to_string(),
            });
        }
        let too_many = |text: &str| LtlError::TooManyPast {
            src: source(text),
            span: ast.op.into(),
            limit: MAX_PAST_BITS,
        };
        let sub = |s: &mut Self, x: &Ast| s.lower_past(x, outer);
        let node = match &ast.kind {
            True => PastNode::True,
            False => PastNode::False,
            Ap(name) => PastNode::Ap(self.index[name]),
            Not(x) => PastNode::Not(sub(self, x)?),
            And(xs) | Or(xs) => {
                let mut v = Vec::with_capacity(xs.len());
                for x in xs {
                    v.push(sub(self, x)?);
                }
                if matches!(ast.kind, And(_)) {
                    PastNode::And(v)
                } else {
                    PastNode::Or(v)
                }
            }
            Xor(xs) => {
                let mut acc = sub(self, &xs[0])?;
                for x in &xs[1..] {
                    let y = sub(self, x)?;
                    acc = self.past_xor(acc, y);
                }
                return Ok(acc);
            }
            Equiv(x, y) => {
                let (px, py) = (sub(self, x)?, sub(self, y)?);
                let x = self.past_xor(px, py);
                PastNode::Not(x)
            }
            Implies(x, y) => {
                let (px, py) = (sub(self, x)?, sub(self, y)?);
                let nx = self.intern_past(PastNode::Not(px));
                PastNode::Or(vec![nx, py])
            }
            Yesterday(x) => {
                let px = sub(self, x)?;
                return self.past.yesterday(px).ok_or_else(|| too_many(self.text));
            }
            Once(x) => {
                let px = sub(self, x)?;
                let t = self.intern_past(PastNode::True);
                return self.past.since(t, px).ok_or_else(|| too_many(self.text));
            }
            Historically(x) => {
                let px = sub(self, x)?;
                let t = self.intern_past(PastNode::True);
                let nx = self.intern_past(PastNode::Not(px));
                let o = self.past.since(t, nx).ok_or_else(|| too_many(self.text))?;
                PastNode::Not(o)
            }
            Since(x, y) => {
                let (px, py) = (sub(self, x)?, sub(self, y)?);
                return self.past.since(px, py).ok_or_else(|| too_many(self.text));
            }
            // Future operators were rejected above.
            _ => PastNode::False,
        };
        Ok(self.intern_past(node))
    }

    fn intern_past(&mut self, n: PastNode) -> PId {
        // Non-temporal nodes never need a memory bit, so interning succeeds.
        self.past.intern(n).unwrap_or(0)
    }

    fn past_xor(&mut self, x: PId, y: PId) -> PId {
        let nx = self.intern_past(PastNode::Not(x));
        let ny = self.intern_past(PastNode::Not(y));
        let l = self.intern_past(PastNode::And(vec![x, ny]));
        let r = self.intern_past(PastNode::And(vec![nx, y]));
        self.intern_past(PastNode::Or(vec![l, r]))
    }
}

/// An operator of the formula text to blame for a liveness verdict.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Culprit {
    /// The operator's span.
    pub span: Span,
    /// What the operator is, e.g. "`F` (eventually) is a liveness operator".
    pub what: String,
    /// A bounded or weak form to use instead.
    pub suggestion: String,
}

/// The first operator in pre-order that is `F`, `U` or `M` in positive
/// position (or `G`, `R`, `W` under negation) and whose lowering is still
/// a liveness operator after simplification.
pub fn liveness_operator(ast: &Ast, lowered: &Lowered, text: &str) -> Option<Culprit> {
    let mut stack: Vec<(&Ast, bool, bool)> = vec![(ast, true, false)];
    while let Some((a, pos, neg)) = stack.pop() {
        let (lp, ln) = lowered
            .polarities
            .get(&(a as *const Ast as usize))
            .copied()
            .unwrap_or((FormulaArena::TRUE, FormulaArena::TRUE));
        let is_live = |f: FId| {
            matches!(
                lowered.arena.node(f),
                Node::Finally(_) | Node::Until(..) | Node::StrongRelease(..)
            )
        };
        if (pos && is_live(lp)) || (neg && is_live(ln)) {
            if let Some(c) = describe(a, pos && is_live(lp), text) {
                return Some(c);
            }
        }
        use AstKind::*;
        let children: Vec<(&Ast, bool, bool)> = match &a.kind {
            Not(x) => vec![(x, neg, pos)],
            Implies(x, y) => vec![(x, neg, pos), (y, pos, neg)],
            Equiv(_, _) | Xor(_) => a
                .kind
                .children()
                .into_iter()
                .map(|x| (x, pos || neg, pos || neg))
                .collect(),
            _ => a
                .kind
                .children()
                .into_iter()
                .map(|x| (x, pos, neg))
                .collect(),
        };
        stack.extend(children.into_iter().rev());
    }
    None
}

/// The first operator in pre-order whose lowering (positive, or negated
/// for `G`, `R`, `W`) is the eventuality `f`.
pub fn operator_of(ast: &Ast, lowered: &Lowered, f: FId, text: &str) -> Option<Culprit> {
    let mut stack = vec![ast];
    while let Some(a) = stack.pop() {
        if let Some(&(lp, ln)) = lowered.polarities.get(&(a as *const Ast as usize)) {
            for (lowering, positive) in [(lp, true), (ln, false)] {
                if lowering == f {
                    if let Some(c) = describe(a, positive, text) {
                        return Some(c);
                    }
                }
            }
        }
        stack.extend(a.kind.children().into_iter().rev());
    }
    None
}

/// What a liveness operator is and what to use instead; `None` if `a`
/// is not one in this polarity.
fn describe(a: &Ast, positive: bool, text: &str) -> Option<Culprit> {
    use AstKind::*;
    let op = &text[a.op.start..a.op.end];
    let (what, suggestion) = match (&a.kind, positive) {
        (Finally(None, x), true) => (
            format!("`{op}` (eventually) is a liveness operator"),
            format!("bound it: `F[0,n] {x}` (within n steps)"),
        ),
        (Until(None, x, y), true) => (
            format!("`{op}` (until) requires its right side to happen eventually"),
            format!("bound it: `{x} U[0,n] {y}`, or use the weak until `{x} W {y}`"),
        ),
        (StrongRelease(x, y), true) => (
            format!("`{op}` (strong release) requires its left side to happen eventually"),
            format!("use the weak form `{x} R {y}`"),
        ),
        (Globally(None, x), false) => (
            format!("`{op}` under negation is `F !…` (eventually), a liveness operator"),
            format!("bound it: `G[0,n] {x}` under the negation"),
        ),
        (Release(x, y), false) => (
            format!("`{op}` under negation is an until, a liveness operator"),
            format!("bound it with `U[0,n]`, or negate the strong form `{x} M {y}`"),
        ),
        (WeakUntil(x, y), false) => (
            format!("`{op}` under negation is a strong release, a liveness operator"),
            format!("negate the strong form `{x} U {y}`, or bound it"),
        ),
        _ => return None,
    };
    Some(Culprit {
        span: a.op,
        what,
        suggestion,
    })
}
