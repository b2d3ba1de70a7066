//! The syntax tree of a formula, as written, with source spans.

use std::fmt;

/// A byte range `start..end` in the formula text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Span {
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// The span `start..end`.
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }

    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
}

impl From<Span> for miette::SourceSpan {
    fn from(s: Span) -> Self {
        (s.start, s.end.saturating_sub(s.start)).into()
    }
}

/// A step interval `[lo, hi]` of a bounded operator (both ends inclusive).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Interval {
    /// First step (0 = now).
    pub lo: u32,
    /// Last step, `hi >= lo`.
    pub hi: u32,
}

/// A formula node: what it is, where it is, and where its operator token is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ast {
    /// The operator and operands.
    pub kind: AstKind,
    /// The whole subformula.
    pub span: Span,
    /// The operator token (equal to `span` for atoms).
    pub op: Span,
}

/// The operators of the formula language (see `docs/formula-language.md`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AstKind {
    /// `true`, `1`.
    True,
    /// `false`, `0`.
    False,
    /// An atomic proposition (quotes removed).
    Ap(String),
    /// `! φ`.
    Not(Box<Ast>),
    /// `φ1 & φ2 & ...` (flattened).
    And(Vec<Ast>),
    /// `φ1 | φ2 | ...` (flattened).
    Or(Vec<Ast>),
    /// `φ1 xor φ2 xor ...` (flattened; true iff an odd number hold).
    Xor(Vec<Ast>),
    /// `φ -> ψ`.
    Implies(Box<Ast>, Box<Ast>),
    /// `φ <-> ψ`.
    Equiv(Box<Ast>, Box<Ast>),
    /// `X φ` (`steps == 1`) or `X[n] φ`.
    Next(u32, Box<Ast>),
    /// `G φ` or `G[a,b] φ`.
    Globally(Option<Interval>, Box<Ast>),
    /// `F φ` or `F[a,b] φ`.
    Finally(Option<Interval>, Box<Ast>),
    /// `φ U ψ` or `φ U[a,b] ψ`.
    Until(Option<Interval>, Box<Ast>, Box<Ast>),
    /// `φ W ψ` (weak until).
    WeakUntil(Box<Ast>, Box<Ast>),
    /// `φ R ψ` (release).
    Release(Box<Ast>, Box<Ast>),
    /// `φ M ψ` (strong release).
    StrongRelease(Box<Ast>, Box<Ast>),
    /// `Y φ` (yesterday; false at position 0).
    Yesterday(Box<Ast>),
    /// `O φ` (once).
    Once(Box<Ast>),
    /// `H φ` (historically).
    Historically(Box<Ast>),
    /// `φ S ψ` (since).
    Since(Box<Ast>, Box<Ast>),
}

impl AstKind {
    /// The operands, in order.
    pub fn children(&self) -> Vec<&Ast> {
        use AstKind::*;
        match self {
            True | False | Ap(_) => vec![],
            Not(a)
            | Next(_, a)
            | Globally(_, a)
            | Finally(_, a)
            | Yesterday(a)
            | Once(a)
            | Historically(a) => vec![a],
            And(v) | Or(v) | Xor(v) => v.iter().collect(),
            Implies(a, b)
            | Equiv(a, b)
            | Until(_, a, b)
            | WeakUntil(a, b)
            | Release(a, b)
            | StrongRelease(a, b)
            | Since(a, b) => vec![a, b],
        }
    }

    /// Whether this is a past-time operator.
    pub fn is_past(&self) -> bool {
        matches!(
            self,
            AstKind::Yesterday(_)
                | AstKind::Once(_)
                | AstKind::Historically(_)
                | AstKind::Since(..)
        )
    }

    /// Whether this is a future-time operator.
    pub fn is_future(&self) -> bool {
        use AstKind::*;
        matches!(
            self,
            Next(..)
                | Globally(..)
                | Finally(..)
                | Until(..)
                | WeakUntil(..)
                | Release(..)
                | StrongRelease(..)
        )
    }
}

impl Ast {
    /// The atomic propositions occurring in the formula, sorted and deduplicated.
    pub fn aps(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut stack = vec![self];
        while let Some(a) = stack.pop() {
            if let AstKind::Ap(name) = &a.kind {
                out.push(name.clone());
            }
            stack.extend(a.kind.children());
        }
        out.sort();
        out.dedup();
        out
    }
}

fn fmt_interval(f: &mut fmt::Formatter<'_>, i: &Option<Interval>) -> fmt::Result {
    match i {
        Some(i) => write!(f, "[{},{}]", i.lo, i.hi),
        None => Ok(()),
    }
}

fn fmt_ap(f: &mut fmt::Formatter<'_>, name: &str) -> fmt::Result {
    let plain = name
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_lowercase() || c == '_')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
        && !matches!(name, "true" | "false" | "xor");
    if plain {
        write!(f, "{name}")
    } else {
        write!(f, "\"{}\"", name.replace('\\', "\\\\").replace('"', "\\\""))
    }
}

/// Prints the formula fully parenthesised in the input syntax (it parses
/// back to the same tree, spans aside).
impl fmt::Display for Ast {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        super::parser::grow(|| self.fmt_node(f))
    }
}

impl Ast {
    fn fmt_node(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use AstKind::*;
        let nary = |f: &mut fmt::Formatter<'_>, v: &[Ast], op: &str| {
            write!(f, "(")?;
            for (i, a) in v.iter().enumerate() {
                if i > 0 {
                    write!(f, " {op} ")?;
                }
                write!(f, "{a}")?;
            }
            write!(f, ")")
        };
        match &self.kind {
            True => write!(f, "true"),
            False => write!(f, "false"),
            Ap(n) => fmt_ap(f, n),
            Not(a) => write!(f, "!{a}"),
            And(v) => nary(f, v, "&"),
            Or(v) => nary(f, v, "|"),
            Xor(v) => nary(f, v, "xor"),
            Implies(a, b) => write!(f, "({a} -> {b})"),
            Equiv(a, b) => write!(f, "({a} <-> {b})"),
            Next(1, a) => write!(f, "X {a}"),
            Next(n, a) => write!(f, "X[{n}] {a}"),
            Globally(i, a) => {
                write!(f, "G")?;
                fmt_interval(f, i)?;
                write!(f, " {a}")
            }
            Finally(i, a) => {
                write!(f, "F")?;
                fmt_interval(f, i)?;
                write!(f, " {a}")
            }
            Until(i, a, b) => {
                write!(f, "({a} U")?;
                fmt_interval(f, i)?;
                write!(f, " {b})")
            }
            WeakUntil(a, b) => write!(f, "({a} W {b})"),
            Release(a, b) => write!(f, "({a} R {b})"),
            StrongRelease(a, b) => write!(f, "({a} M {b})"),
            Yesterday(a) => write!(f, "Y {a}"),
            Once(a) => write!(f, "O {a}"),
            Historically(a) => write!(f, "H {a}"),
            Since(a, b) => write!(f, "({a} S {b})"),
        }
    }
}
