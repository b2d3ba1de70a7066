//! A reference evaluator, independent of the automaton construction, used
//! by the tests.
//!
//! [`holds_on_lasso`] decides `u v^ω ⊨ φ` exactly by evaluating the syntax
//! tree bottom-up over the positions of the lasso (least fixed points for
//! `F U M`, greatest for `G W R`, direct look-up for bounded operators).
//! Past operators need the history, not just the lasso position, so the
//! lasso is first unrolled until the pair (position, past memory) repeats.
//!
//! [`is_bad_prefix`] is the finite-trace bad-prefix semantics: `u` is bad
//! iff no infinite continuation satisfies `φ`. It searches every lasso
//! continuation `v z^ω` with `|v| + |z| <= bound`; it is exact whenever a
//! satisfying continuation of that size exists if any does (for a safety
//! formula whose minimal DFA has `n` non-bad states, `bound = n` suffices:
//! a satisfying word follows a path of non-bad states, which can be chosen
//! as a simple path into a simple cycle).

use rustc_hash::FxHashMap;

use super::ast::{Ast, AstKind};

/// An infinite word `prefix · cycle^ω` over letters (bit `i` = `aps[i]`).
#[derive(Debug, Clone, Copy)]
pub struct Lasso<'w> {
    /// The finite part.
    pub prefix: &'w [u64],
    /// The repeated part (non-empty).
    pub cycle: &'w [u64],
}

/// Whether `lasso ⊨ φ` at position 0, with letters over `aps` (sorted as in
/// the DFA). Panics only if `lasso.cycle` is empty.
pub fn holds_on_lasso(ast: &Ast, aps: &[String], lasso: Lasso<'_>) -> bool {
    assert!(!lasso.cycle.is_empty(), "a lasso needs a non-empty cycle");
    let index: FxHashMap<&str, usize> = aps
        .iter()
        .enumerate()
        .map(|(i, a)| (a.as_str(), i))
        .collect();
    let mut pasts: Vec<&Ast> = Vec::new();
    collect_past(ast, &mut pasts);
    let ids: FxHashMap<usize, usize> = pasts
        .iter()
        .enumerate()
        .map(|(i, a)| (*a as *const Ast as usize, i))
        .collect();

    // Unroll until (lasso position, past memory) repeats.
    let (p, c) = (lasso.prefix.len(), lasso.cycle.len());
    let letter_at = |i: usize| {
        if i < p {
            lasso.prefix[i]
        } else {
            lasso.cycle[(i - p) % c]
        }
    };
    let lasso_pos = |i: usize| if i < p { i } else { p + (i - p) % c };
    let mut mem: Vec<bool> = pasts.iter().map(|a| initial_memory(a)).collect();
    let mut seen: FxHashMap<(usize, Vec<bool>), usize> = FxHashMap::default();
    let mut letters = Vec::new();
    let mut past_values: Vec<Vec<bool>> = Vec::new();
    let loop_start;
    let mut i = 0;
    loop {
        let key = (lasso_pos(i), mem.clone());
        if let Some(&j) = seen.get(&key) {
            loop_start = j;
            break;
        }
        seen.insert(key, i);
        let letter = letter_at(i);
        let mut values = vec![false; pasts.len()];
        let mut next_mem = mem.clone();
        for (k, a) in pasts.iter().enumerate() {
            let (v, m) = step_past(a, letter, &mem, &ids, &index);
            values[k] = v;
            next_mem[k] = m;
        }
        letters.push(letter);
        past_values.push(values);
        mem = next_mem;
        i += 1;
    }
    let n = letters.len();
    let succ: Vec<usize> = (0..n)
        .map(|i| if i + 1 < n { i + 1 } else { loop_start })
        .collect();
    let ev = Eval {
        letters: &letters,
        succ: &succ,
        past_values: &past_values,
        ids: &ids,
        index: &index,
    };
    ev.eval(ast)[0]
}

/// Whether `word` is a bad prefix of `φ`, searching continuations
/// `v z^ω` with `|v| + |z| <= bound` over the letters of `aps`.
pub fn is_bad_prefix(ast: &Ast, aps: &[String], word: &[u64], bound: usize) -> bool {
    let letters: Vec<u64> = (0..1u64 << aps.len()).collect();
    for total in 1..=bound.max(1) {
        for cycle_len in 1..=total {
            let v_len = total - cycle_len;
            let mut found = false;
            for_each_word(&letters, v_len + cycle_len, &mut |w| {
                let mut prefix = word.to_vec();
                prefix.extend_from_slice(&w[..v_len]);
                if holds_on_lasso(
                    ast,
                    aps,
                    Lasso {
                        prefix: &prefix,
                        cycle: &w[v_len..],
                    },
                ) {
                    found = true;
                }
                found
            });
            if found {
                return false;
            }
        }
    }
    true
}

/// Calls `f` on every word of length `len`; stops when `f` returns true.
fn for_each_word(letters: &[u64], len: usize, f: &mut dyn FnMut(&[u64]) -> bool) {
    let mut idx = vec![0usize; len];
    let mut w: Vec<u64> = vec![letters[0]; len];
    loop {
        if f(&w) {
            return;
        }
        let mut k = 0;
        loop {
            if k == len {
                return;
            }
            idx[k] += 1;
            if idx[k] < letters.len() {
                w[k] = letters[idx[k]];
                break;
            }
            idx[k] = 0;
            w[k] = letters[0];
            k += 1;
        }
    }
}

fn collect_past<'a>(ast: &'a Ast, out: &mut Vec<&'a Ast>) {
    for c in ast.kind.children() {
        collect_past(c, out);
    }
    if ast.kind.is_past() {
        out.push(ast);
    }
}

/// Memory of a past node before position 0: for `Y` the operand's previous
/// value, for `O`, `H`, `S` their own previous value.
fn initial_memory(a: &Ast) -> bool {
    matches!(a.kind, AstKind::Historically(_))
}

/// The value of past node `a` at the current letter and its new memory.
fn step_past(
    a: &Ast,
    letter: u64,
    mem: &[bool],
    ids: &FxHashMap<usize, usize>,
    index: &FxHashMap<&str, usize>,
) -> (bool, bool) {
    let prev = mem[ids[&(a as *const Ast as usize)]];
    let now = |x: &Ast| eval_now(x, letter, mem, ids, index);
    match &a.kind {
        AstKind::Yesterday(x) => (prev, now(x)),
        AstKind::Once(x) => {
            let v = now(x) || prev;
            (v, v)
        }
        AstKind::Historically(x) => {
            let v = now(x) && prev;
            (v, v)
        }
        AstKind::Since(x, y) => {
            let v = now(y) || (now(x) && prev);
            (v, v)
        }
        _ => (false, false),
    }
}

/// A pure-past formula at the current position.
fn eval_now(
    a: &Ast,
    letter: u64,
    mem: &[bool],
    ids: &FxHashMap<usize, usize>,
    index: &FxHashMap<&str, usize>,
) -> bool {
    let now = |x: &Ast| eval_now(x, letter, mem, ids, index);
    match &a.kind {
        AstKind::True => true,
        AstKind::False => false,
        AstKind::Ap(n) => letter >> index[n.as_str()] & 1 == 1,
        AstKind::Not(x) => !now(x),
        AstKind::And(xs) => xs.iter().all(now),
        AstKind::Or(xs) => xs.iter().any(now),
        AstKind::Xor(xs) => xs.iter().filter(|x| now(x)).count() % 2 == 1,
        AstKind::Implies(x, y) => !now(x) || now(y),
        AstKind::Equiv(x, y) => now(x) == now(y),
        _ if a.kind.is_past() => step_past(a, letter, mem, ids, index).0,
        // Future operators inside past ones are rejected by the compiler.
        _ => false,
    }
}

struct Eval<'e> {
    letters: &'e [u64],
    succ: &'e [usize],
    past_values: &'e [Vec<bool>],
    ids: &'e FxHashMap<usize, usize>,
    index: &'e FxHashMap<&'e str, usize>,
}

impl Eval<'_> {
    fn n(&self) -> usize {
        self.letters.len()
    }

    fn shift(&self, mut i: usize, k: u32) -> usize {
        for _ in 0..k {
            i = self.succ[i];
        }
        i
    }

    /// `v[i] = f(i, v[succ i])` from all-`init`, iterated to the fixed point.
    fn fixpoint(&self, init: bool, f: impl Fn(usize, bool) -> bool) -> Vec<bool> {
        let mut v = vec![init; self.n()];
        loop {
            let mut changed = false;
            for i in (0..self.n()).rev() {
                let x = f(i, v[self.succ[i]]);
                if x != v[i] {
                    v[i] = x;
                    changed = true;
                }
            }
            if !changed {
                return v;
            }
        }
    }

    fn eval(&self, a: &Ast) -> Vec<bool> {
        super::parser::grow(|| self.eval_node(a))
    }

    fn eval_node(&self, a: &Ast) -> Vec<bool> {
        use AstKind::*;
        let n = self.n();
        match &a.kind {
            True => vec![true; n],
            False => vec![false; n],
            Ap(name) => {
                let b = self.index[name.as_str()];
                self.letters.iter().map(|l| l >> b & 1 == 1).collect()
            }
            Not(x) => self.eval(x).into_iter().map(|b| !b).collect(),
            And(xs) | Or(xs) | Xor(xs) => {
                let vs: Vec<Vec<bool>> = xs.iter().map(|x| self.eval(x)).collect();
                (0..n)
                    .map(|i| match &a.kind {
                        And(_) => vs.iter().all(|v| v[i]),
                        Or(_) => vs.iter().any(|v| v[i]),
                        _ => vs.iter().filter(|v| v[i]).count() % 2 == 1,
                    })
                    .collect()
            }
            Implies(x, y) | Equiv(x, y) => {
                let (vx, vy) = (self.eval(x), self.eval(y));
                (0..n)
                    .map(|i| {
                        if matches!(a.kind, Implies(..)) {
                            !vx[i] || vy[i]
                        } else {
                            vx[i] == vy[i]
                        }
                    })
                    .collect()
            }
            Next(k, x) => {
                let v = self.eval(x);
                (0..n).map(|i| v[self.shift(i, *k)]).collect()
            }
            Globally(None, x) => {
                let v = self.eval(x);
                self.fixpoint(true, |i, nx| v[i] && nx)
            }
            Finally(None, x) => {
                let v = self.eval(x);
                self.fixpoint(false, |i, nx| v[i] || nx)
            }
            Globally(Some(iv), x) | Finally(Some(iv), x) => {
                let v = self.eval(x);
                let all = matches!(a.kind, Globally(..));
                (0..n)
                    .map(|i| {
                        let mut hits = (iv.lo..=iv.hi).map(|k| v[self.shift(i, k)]);
                        if all {
                            hits.all(|b| b)
                        } else {
                            hits.any(|b| b)
                        }
                    })
                    .collect()
            }
            Until(None, x, y) | WeakUntil(x, y) => {
                let (vx, vy) = (self.eval(x), self.eval(y));
                let weak = matches!(a.kind, WeakUntil(..));
                self.fixpoint(weak, |i, nx| vy[i] || (vx[i] && nx))
            }
            Release(x, y) | StrongRelease(x, y) => {
                let (vx, vy) = (self.eval(x), self.eval(y));
                let weak = matches!(a.kind, Release(..));
                self.fixpoint(weak, |i, nx| vy[i] && (vx[i] || nx))
            }
            Until(Some(iv), x, y) => {
                let (vx, vy) = (self.eval(x), self.eval(y));
                (0..n)
                    .map(|i| {
                        (iv.lo..=iv.hi).any(|j| {
                            vy[self.shift(i, j)] && (iv.lo..j).all(|k| vx[self.shift(i, k)])
                        })
                    })
                    .collect()
            }
            Yesterday(_) | Once(_) | Historically(_) | Since(..) => {
                let k = self.ids[&(a as *const Ast as usize)];
                (0..n).map(|i| self.past_values[i][k]).collect()
            }
        }
    }
}
