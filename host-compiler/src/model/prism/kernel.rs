//! Flat forms of the guards and assignments the explorer evaluates in
//! every state.
//!
//! The expression trees of [`super::expr`] are general, but most guards of
//! real models are conjunctions of comparisons of one variable with a
//! constant (`s1=2 & x1<lambda`), and most assignments are one of `x' = c`,
//! `x' = y`, `x' = y ± c` and `x' = min(y + c, K)` / `max(y - c, K)`. Walking
//! a tree for those costs a call and a 24-byte `Result` per node; here they
//! are compiled once into
//!
//! * [`Guard`]: a conjunction, in source order, of [`Atom`]s (a masked
//!   field of the packed state compared with a constant), [`ModAtom`]s
//!   (`mod(var, m) op k` for constants `m > 0` and `k`), disjunctions of
//!   atoms, and the remaining sub-expressions as trees (labels use the
//!   same form);
//! * [`AssignKernel`]: the value of an assignment as `clamp(y + a, lo, hi)`
//!   of one variable `y` (or a constant), or a tree.
//!
//! Equivalence with the trees (same values, same errors, in the same
//! order): an atom is a comparison of a variable (or of its `mod` by a
//! positive constant) with a constant, which cannot fail, and a
//! conjunction is still evaluated left to right with short-circuiting, so
//! a failing tree part is reached exactly when the tree walk reaches it. A clamp kernel is only built when every constant and
//! both bounds of `y` are at most [`MAX_MAGNITUDE`] in magnitude and the
//! expression has at most [`MAX_OPS`] operations, so no intermediate value
//! of the tree can leave 64 bits: the tree could never report an overflow,
//! and the kernel, which cannot fail, computes the same value.

use super::compile::AssignValue;
use super::expr::{BExpr, Cmp, EvalError, IExpr, Packed, VarRef};

/// Largest magnitude of a constant or variable bound in a clamp kernel.
/// With at most [`MAX_OPS`] additions, values stay below `2^46`.
const MAX_MAGNITUDE: i64 = 1 << 40;

/// Largest number of operations folded into one clamp kernel.
const MAX_OPS: u32 = 16;

/// The packed field of a variable, which holds `value - low` of its value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    word: u32,
    shift: u32,
    mask: u64,
}

impl Field {
    fn of(v: &VarRef) -> Self {
        Field {
            word: v.word,
            shift: v.shift,
            mask: v.mask,
        }
    }

    #[inline(always)]
    pub(crate) fn get(self, s: &[u64]) -> u64 {
        (s[self.word as usize] >> self.shift) & self.mask
    }

    /// Number of bits of the field.
    pub(crate) fn bits(self) -> u32 {
        self.mask.count_ones()
    }

    /// Writes `x` (masked to the field's bits) into the field of `s`.
    pub(crate) fn set(self, s: &mut [u64], x: u64) {
        let w = &mut s[self.word as usize];
        *w = (*w & !(self.mask << self.shift)) | ((x & self.mask) << self.shift);
    }
}

/// `field op k` on the packed field of one variable: the compiled form of
/// `var op c` with `k = c - low`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Atom {
    field: Field,
    op: Cmp,
    k: i64,
}

impl Atom {
    /// The atom of a boolean expression that is a comparison of one
    /// variable with a constant (or a boolean variable, or its negation);
    /// `None` for anything else.
    fn of(e: &BExpr) -> Option<Atom> {
        let test = |v: &VarRef, op: Cmp, c: i64| {
            Some(Atom {
                field: Field::of(v),
                op,
                k: c.checked_sub(v.low)?,
            })
        };
        match e {
            // A boolean variable holds when its value is not 0.
            BExpr::Var(v) => test(v, Cmp::Ne, 0),
            BExpr::Not(a) => match &**a {
                BExpr::Var(v) => test(v, Cmp::Eq, 0),
                _ => None,
            },
            BExpr::VarEq(v, bits) => Some(Atom {
                field: Field::of(v),
                op: Cmp::Eq,
                k: i64::try_from(*bits).ok()?,
            }),
            BExpr::ICmp(op, a, b) => match (&**a, &**b) {
                (IExpr::Var(v), IExpr::Const(c)) => test(v, *op, *c),
                (IExpr::Const(c), IExpr::Var(v)) => test(v, op.flip(), *c),
                _ => None,
            },
            _ => None,
        }
    }

    /// Whether the atom holds in packed state `s`. Fields are below
    /// `2^63` (a variable's range fits in 63 bits), so the cast is exact.
    #[inline(always)]
    fn holds(&self, s: &[u64]) -> bool {
        self.op.apply(self.field.get(s) as i64, self.k)
    }
}

/// `mod(var, m) op k` for constants `m > 0` and `k`: PRISM's `mod`, whose
/// result has the sign of the divisor, is the Euclidean remainder for a
/// positive divisor, and cannot fail (no division by zero, and
/// `i64::MIN % -1` needs a negative divisor).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModAtom {
    field: Field,
    low: i64,
    m: i64,
    op: Cmp,
    k: i64,
}

impl ModAtom {
    /// The atom of `e` when it is such a comparison, else `None`.
    fn of(e: &BExpr) -> Option<ModAtom> {
        let BExpr::ICmp(op, a, b) = e else {
            return None;
        };
        let (op, m, k) = match (&**a, &**b) {
            (m @ IExpr::Mod(..), IExpr::Const(k)) => (*op, m, *k),
            (IExpr::Const(k), m @ IExpr::Mod(..)) => (op.flip(), m, *k),
            _ => return None,
        };
        match m {
            IExpr::Mod(x, d, _) => match (&**x, &**d) {
                (IExpr::Var(v), IExpr::Const(m)) if *m > 0 => Some(ModAtom {
                    field: Field::of(v),
                    low: v.low,
                    m: *m,
                    op,
                    k,
                }),
                _ => None,
            },
            _ => None,
        }
    }

    /// Whether the atom holds in packed state `s`; the value is read as
    /// [`Packed`] reads it.
    #[inline(always)]
    fn holds(&self, s: &[u64]) -> bool {
        let value = self.field.get(s) as i64 + self.low;
        self.op.apply(value.rem_euclid(self.m), self.k)
    }
}

/// One conjunct of a [`Guard`].
#[derive(Debug, Clone, PartialEq)]
enum Conjunct {
    /// A comparison of a variable with a constant.
    Atom(Atom),
    /// A comparison of `mod(var, m)` with a constant.
    Mod(ModAtom),
    /// A disjunction of such comparisons (`b=1 | b=2`).
    Any(Box<[Atom]>),
    /// Anything else, walked as a tree.
    Tree(BExpr),
}

/// A compiled guard: its conjuncts, in source order.
#[derive(Debug, Clone, PartialEq)]
pub struct Guard {
    conjuncts: Box<[Conjunct]>,
}

impl Guard {
    /// The flat form of guard `e`.
    pub fn new(e: &BExpr) -> Self {
        let conjunct = |x: &BExpr| {
            if let Some(a) = Atom::of(x) {
                return Conjunct::Atom(a);
            }
            if let Some(a) = ModAtom::of(x) {
                return Conjunct::Mod(a);
            }
            if let BExpr::Or(ys) = x {
                if let Some(atoms) = ys.iter().map(Atom::of).collect::<Option<Box<[Atom]>>>() {
                    return Conjunct::Any(atoms);
                }
            }
            Conjunct::Tree(x.clone())
        };
        let conjuncts = match e {
            BExpr::Const(true) => Box::default(),
            BExpr::And(xs) => xs.iter().map(conjunct).collect(),
            x => Box::new([conjunct(x)]),
        };
        Guard { conjuncts }
    }

    /// Whether evaluating the guard can never fail (it has no tree parts).
    pub fn cannot_fail(&self) -> bool {
        self.conjuncts
            .iter()
            .all(|c| !matches!(c, Conjunct::Tree(_)))
    }

    /// The distinct fields the guard reads, in order of first use; `None`
    /// when it has a tree part (which may read anything, and may fail).
    pub fn fields(&self) -> Option<Vec<Field>> {
        let mut out: Vec<Field> = Vec::new();
        let mut add = |f: Field| {
            if !out.contains(&f) {
                out.push(f);
            }
        };
        for c in self.conjuncts.iter() {
            match c {
                Conjunct::Atom(a) => add(a.field),
                Conjunct::Mod(a) => add(a.field),
                Conjunct::Any(xs) => xs.iter().for_each(|a| add(a.field)),
                Conjunct::Tree(_) => return None,
            }
        }
        Some(out)
    }

    /// Whether the guard holds in packed state `s`; the error is the one the
    /// tree walk of the whole guard would report.
    #[inline]
    pub fn eval(&self, s: &[u64]) -> Result<bool, EvalError> {
        for c in self.conjuncts.iter() {
            let holds = match c {
                Conjunct::Atom(a) => a.holds(s),
                Conjunct::Mod(a) => a.holds(s),
                Conjunct::Any(xs) => xs.iter().any(|a| a.holds(s)),
                Conjunct::Tree(e) => e.eval(&Packed(s))?,
            };
            if !holds {
                return Ok(false);
            }
        }
        Ok(true)
    }
}

/// How the value of an assignment is computed.
#[derive(Debug, Clone)]
pub enum AssignKernel {
    /// `min(max(field(y) + add, lo), hi)` (`add` includes `y`'s low
    /// bound), or `min(max(add, lo), hi)` without a variable. Cannot fail.
    Clamp {
        /// The variable read, if any.
        src: Option<Field>,
        /// Added to the field.
        add: i64,
        /// Lower clamp (`i64::MIN` for none).
        lo: i64,
        /// Upper clamp (`i64::MAX` for none).
        hi: i64,
    },
    /// A boolean value that is an [`Atom`] (`b' = !b`, `b' = x = 3`).
    Test(Atom),
    /// Anything else, walked as a tree.
    Tree(AssignValue),
}

impl AssignKernel {
    /// The flat form of assignment value `v`.
    pub fn new(v: &AssignValue) -> Self {
        match v {
            AssignValue::Int(e) => clamp_of(e, 0),
            AssignValue::Bool(BExpr::Const(b)) => AssignKernel::Clamp {
                src: None,
                add: i64::from(*b),
                lo: i64::MIN,
                hi: i64::MAX,
            },
            AssignValue::Bool(e) => match Atom::of(e) {
                Some(a) => AssignKernel::Test(a),
                None => AssignKernel::Tree(v.clone()),
            },
        }
    }

    /// The assigned value in packed state `s` (booleans as 0/1).
    #[inline(always)]
    pub fn eval(&self, s: &[u64]) -> Result<i64, EvalError> {
        match self {
            AssignKernel::Clamp { src, add, lo, hi } => {
                let y = src.map_or(0, |f| f.get(s) as i64);
                Ok((y + add).max(*lo).min(*hi))
            }
            AssignKernel::Test(a) => Ok(i64::from(a.holds(s))),
            AssignKernel::Tree(AssignValue::Int(e)) => e.eval(&Packed(s)),
            AssignKernel::Tree(AssignValue::Bool(e)) => e.eval(&Packed(s)).map(i64::from),
        }
    }
}

/// Whether `c` is small enough for a clamp kernel.
fn small(c: i64) -> bool {
    (-MAX_MAGNITUDE..=MAX_MAGNITUDE).contains(&c)
}

/// The clamp kernel of `e` (see [`AssignKernel::Clamp`]), built from the
/// inside out: `x + c` adds `c` to `add` and to finite clamps, `min(_, c)`
/// lowers both clamps to at most `c`, `max(_, c)` raises both to at least
/// `c` (the composition of such maps is again one). `ops` counts the
/// operations so far; a tree when the shape or the sizes do not fit.
fn clamp_of(e: &IExpr, ops: u32) -> AssignKernel {
    let tree = || AssignKernel::Tree(AssignValue::Int(e.clone()));
    if ops > MAX_OPS {
        return tree();
    }
    let shift = |b: i64, c: i64| {
        if b == i64::MIN || b == i64::MAX {
            b
        } else {
            b + c
        }
    };
    match e {
        IExpr::Const(c) if small(*c) => AssignKernel::Clamp {
            src: None,
            add: *c,
            lo: i64::MIN,
            hi: i64::MAX,
        },
        IExpr::Var(v) => {
            let high = v.mask as i128 + v.low as i128;
            if !small(v.low) || high > MAX_MAGNITUDE as i128 {
                return tree();
            }
            AssignKernel::Clamp {
                src: Some(Field::of(v)),
                add: v.low,
                lo: i64::MIN,
                hi: i64::MAX,
            }
        }
        IExpr::AddConst(a, c, _) | IExpr::MinConst(a, c) | IExpr::MaxConst(a, c) if small(*c) => {
            let AssignKernel::Clamp { src, add, lo, hi } = clamp_of(a, ops + 1) else {
                return tree();
            };
            let (add, lo, hi) = match e {
                IExpr::AddConst(..) => (add + c, shift(lo, *c), shift(hi, *c)),
                IExpr::MinConst(..) => (add, lo.min(*c), hi.min(*c)),
                _ => (add, lo.max(*c), hi.max(*c)),
            };
            AssignKernel::Clamp { src, add, lo, hi }
        }
        _ => tree(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::prism::ast::Span;
    use crate::model::prism::expr::StateView;

    fn var(word: u32, shift: u32, bits: u32, low: i64) -> VarRef {
        VarRef {
            index: 0,
            word,
            shift,
            mask: (1u64 << bits) - 1,
            low,
        }
    }

    /// Every packed state of two 4-bit variables `x` (low -3) and `y`
    /// (low 2), in one word.
    fn states() -> impl Iterator<Item = [u64; 1]> {
        (0..256u64).map(|w| [w])
    }

    #[test]
    fn clamp_kernels_equal_the_tree() {
        let x = var(0, 0, 4, -3);
        let y = var(0, 4, 4, 2);
        let sp = Span::default();
        let v = |r| Box::new(IExpr::Var(r));
        let exprs = [
            IExpr::Const(7),
            IExpr::Var(y),
            IExpr::AddConst(v(x), 5, sp),
            IExpr::MinConst(Box::new(IExpr::AddConst(v(x), 1, sp)), 4),
            IExpr::MaxConst(Box::new(IExpr::AddConst(v(y), -2, sp)), 3),
            // min(max(y - 9, 0) + 4, 6) - 1: nested clamps and shifts.
            IExpr::AddConst(
                Box::new(IExpr::MinConst(
                    Box::new(IExpr::AddConst(
                        Box::new(IExpr::MaxConst(Box::new(IExpr::AddConst(v(y), -9, sp)), 0)),
                        4,
                        sp,
                    )),
                    6,
                )),
                -1,
                sp,
            ),
            // min(x, 2) with a clamp below every value: constant 2 ... -3.
            IExpr::MaxConst(Box::new(IExpr::MinConst(v(x), -10)), -20),
        ];
        for e in exprs {
            let k = AssignKernel::new(&AssignValue::Int(e.clone()));
            assert!(matches!(k, AssignKernel::Clamp { .. }), "{e:?} -> {k:?}");
            for s in states() {
                assert_eq!(k.eval(&s), e.eval(&Packed(&s)), "{e:?} in {s:?}");
            }
        }
    }

    #[test]
    fn large_constants_and_other_shapes_stay_trees() {
        let x = var(0, 0, 4, 0);
        let sp = Span::default();
        let big = IExpr::AddConst(Box::new(IExpr::Var(x)), i64::MAX, sp);
        let k = AssignKernel::new(&AssignValue::Int(big.clone()));
        assert!(matches!(k, AssignKernel::Tree(_)));
        // The tree still reports the overflow, through the kernel.
        assert_eq!(k.eval(&[1]), big.eval(&Packed(&[1])));
        assert!(k.eval(&[1]).is_err());
        let prod = IExpr::Mul(Box::new(IExpr::Var(x)), Box::new(IExpr::Var(x)), sp);
        let k = AssignKernel::new(&AssignValue::Int(prod.clone()));
        assert!(matches!(k, AssignKernel::Tree(_)));
        assert_eq!(k.eval(&[3]), Ok(9));
    }

    #[test]
    fn boolean_kernels_equal_the_tree() {
        let b = var(0, 0, 1, 0);
        let x = var(0, 1, 3, 1);
        let exprs = [
            BExpr::Const(true),
            BExpr::Const(false),
            BExpr::Var(b),
            BExpr::Not(Box::new(BExpr::Var(b))),
            BExpr::ICmp(Cmp::Lt, Box::new(IExpr::Var(x)), Box::new(IExpr::Const(4))),
            BExpr::ICmp(Cmp::Ge, Box::new(IExpr::Const(4)), Box::new(IExpr::Var(x))),
        ];
        for e in exprs {
            let k = AssignKernel::new(&AssignValue::Bool(e.clone()));
            assert!(!matches!(k, AssignKernel::Tree(_)), "{e:?}");
            for s in (0..16u64).map(|w| [w]) {
                assert_eq!(k.eval(&s), e.eval(&Packed(&s)).map(i64::from), "{e:?}");
            }
        }
    }

    #[test]
    fn guards_equal_the_tree_including_errors() {
        let x = var(0, 0, 4, -3);
        let y = var(0, 4, 4, 2);
        let sp = Span { start: 3, end: 9 };
        let cmp = |op, r, c| BExpr::ICmp(op, Box::new(IExpr::Var(r)), Box::new(IExpr::Const(c)));
        let modc = |op, r, m, c| {
            BExpr::ICmp(
                op,
                Box::new(IExpr::Mod(
                    Box::new(IExpr::Var(r)),
                    Box::new(IExpr::Const(m)),
                    sp,
                )),
                Box::new(IExpr::Const(c)),
            )
        };
        // `10 / (x + 3)` fails where x = -3: a tree conjunct that can fail.
        let div = BExpr::DCmp(
            Cmp::Gt,
            Box::new(super::super::expr::DExpr::Div(
                Box::new(super::super::expr::DExpr::Const(10.0)),
                Box::new(super::super::expr::DExpr::Int(Box::new(IExpr::AddConst(
                    Box::new(IExpr::Var(x)),
                    3,
                    sp,
                )))),
                sp,
            )),
            Box::new(super::super::expr::DExpr::Const(2.0)),
        );
        let guards = [
            BExpr::Const(true),
            cmp(Cmp::Le, x, 4),
            BExpr::And(vec![
                cmp(Cmp::Gt, y, 5),
                BExpr::Or(vec![cmp(Cmp::Eq, x, 0), cmp(Cmp::Ne, x, 7)]),
            ]),
            // The grid's "bad": `mod` comparisons on both sides, a
            // negative low bound, and a divisor that is not constant.
            BExpr::And(vec![
                modc(Cmp::Eq, x, 3, 2),
                BExpr::ICmp(
                    Cmp::Le,
                    Box::new(IExpr::Const(1)),
                    Box::new(IExpr::Mod(
                        Box::new(IExpr::Var(y)),
                        Box::new(IExpr::Const(4)),
                        sp,
                    )),
                ),
                modc(Cmp::Ne, y, 5, 0),
                BExpr::ICmp(
                    Cmp::Gt,
                    Box::new(IExpr::Mod(
                        Box::new(IExpr::Var(y)),
                        Box::new(IExpr::Var(x)),
                        sp,
                    )),
                    Box::new(IExpr::Const(0)),
                ),
            ]),
            // The failing conjunct after one that is often false, and
            // before one that is often false: errors only when reached.
            BExpr::And(vec![cmp(Cmp::Lt, y, 9), div.clone(), cmp(Cmp::Ge, x, 1)]),
            BExpr::Or(vec![cmp(Cmp::Eq, y, 3), div]),
        ];
        let mods = Guard::new(&guards[3]);
        assert_eq!(
            mods.conjuncts
                .iter()
                .filter(|c| matches!(c, Conjunct::Mod(_)))
                .count(),
            3,
            "{mods:?}"
        );
        for g in guards {
            let flat = Guard::new(&g);
            for s in states() {
                assert_eq!(flat.eval(&s), g.eval(&Packed(&s)), "{g:?} in {s:?}");
            }
        }
        // The atoms read the right fields.
        assert_eq!(Packed(&[0x52]).get(&x), -1);
        assert_eq!(Packed(&[0x52]).get(&y), 7);
    }
}
