//! Recursive-descent parser with Spot's precedences.
//!
//! From loosest to tightest: `->` and `<->` (right-associative), `|`, `xor`,
//! `&`, the binary temporal operators `U W R M S` (right-associative), then
//! the prefix operators `! X F G Y O H` (with optional intervals). `&`, `|`
//! and `xor` chains are flattened into one n-ary node, so long chains do not
//! make the tree deep; every other level of nesting counts against
//! `max_depth`, which bounds the recursion of this parser and of every later
//! pass over the tree.

use super::ast::{Ast, AstKind, Interval, Span};
use super::error::{source, LtlError};
use super::lexer::{lex, Tok};

/// The default nesting limit of [`parse`].
pub const DEFAULT_MAX_DEPTH: usize = 128;

/// Parses `text` with the default nesting limit.
pub fn parse(text: &str) -> Result<Ast, LtlError> {
    parse_with_depth(text, DEFAULT_MAX_DEPTH)
}

/// Parses `text`, rejecting formulas nested deeper than `max_depth`.
pub fn parse_with_depth(text: &str, max_depth: usize) -> Result<Ast, LtlError> {
    let toks = lex(text)?;
    if toks.len() == 1 {
        return Err(LtlError::Empty {
            src: source(text),
            span: Span::new(0, text.len()).into(),
        });
    }
    let mut p = Parser {
        text,
        toks,
        pos: 0,
        depth: 0,
        max_depth,
    };
    let ast = p.formula()?;
    let (tok, span) = p.peek();
    match tok {
        Tok::Eof => Ok(ast),
        Tok::RParen => Err(LtlError::UnmatchedParen {
            src: source(text),
            span: span.into(),
        }),
        t => Err(p.unexpected(&t.clone(), span, "an operator or end of input")),
    }
}

struct Parser<'t> {
    text: &'t str,
    toks: Vec<(Tok, Span)>,
    pos: usize,
    depth: usize,
    max_depth: usize,
}

/// Runs a recursive step, growing the stack on the heap when it runs low
/// (debug builds use several KiB per nesting level).
pub(crate) fn grow<R>(f: impl FnOnce() -> R) -> R {
    stacker::maybe_grow(64 * 1024, 1024 * 1024, f)
}

fn node(kind: AstKind, span: Span, op: Span) -> Ast {
    Ast { kind, span, op }
}

impl Parser<'_> {
    fn peek(&self) -> (&Tok, Span) {
        let (t, s) = &self.toks[self.pos.min(self.toks.len() - 1)];
        (t, *s)
    }

    fn bump(&mut self) -> (Tok, Span) {
        let (t, s) = self.toks[self.pos.min(self.toks.len() - 1)].clone();
        if self.pos < self.toks.len() - 1 {
            self.pos += 1;
        }
        (t, s)
    }

    fn unexpected(&self, found: &Tok, span: Span, expected: &str) -> LtlError {
        LtlError::Unexpected {
            src: source(self.text),
            span: span.into(),
            expected: expected.to_string(),
            found: found.describe(),
        }
    }

    /// Enters one nesting level; `at` is the operator responsible.
    fn enter(&mut self, at: Span) -> Result<(), LtlError> {
        self.depth += 1;
        if self.depth > self.max_depth {
            return Err(LtlError::TooDeep {
                src: source(self.text),
                span: at.into(),
                limit: self.max_depth,
            });
        }
        Ok(())
    }

    fn leave(&mut self) {
        self.depth -= 1;
    }

    /// `formula := or (('->' | '<->') formula)?`
    fn formula(&mut self) -> Result<Ast, LtlError> {
        let lhs = self.or()?;
        let (tok, op) = self.peek();
        let make: fn(Box<Ast>, Box<Ast>) -> AstKind = match tok {
            Tok::Implies => AstKind::Implies,
            Tok::Equiv => AstKind::Equiv,
            _ => return Ok(lhs),
        };
        self.bump();
        self.enter(op)?;
        let rhs = grow(|| self.formula())?;
        self.leave();
        let span = lhs.span.to(rhs.span);
        Ok(node(make(Box::new(lhs), Box::new(rhs)), span, op))
    }

    fn nary(
        &mut self,
        sep: Tok,
        make: fn(Vec<Ast>) -> AstKind,
        next: fn(&mut Self) -> Result<Ast, LtlError>,
    ) -> Result<Ast, LtlError> {
        let first = next(self)?;
        let (_, op) = self.peek();
        if *self.peek().0 != sep {
            return Ok(first);
        }
        let mut items = vec![first];
        while *self.peek().0 == sep {
            self.bump();
            items.push(next(self)?);
        }
        let span = items[0].span.to(items[items.len() - 1].span);
        Ok(node(make(items), span, op))
    }

    fn or(&mut self) -> Result<Ast, LtlError> {
        self.nary(Tok::Or, AstKind::Or, Self::xor)
    }

    fn xor(&mut self) -> Result<Ast, LtlError> {
        self.nary(Tok::Xor, AstKind::Xor, Self::and)
    }

    fn and(&mut self) -> Result<Ast, LtlError> {
        self.nary(Tok::And, AstKind::And, Self::binary_temporal)
    }

    /// `binary := unary (('U' interval? | 'W' | 'R' | 'M' | 'S') binary)?`
    fn binary_temporal(&mut self) -> Result<Ast, LtlError> {
        let lhs = self.unary()?;
        let (tok, op) = self.peek();
        let tok = tok.clone();
        if !matches!(
            tok,
            Tok::Until | Tok::WeakUntil | Tok::Release | Tok::StrongRelease | Tok::Since
        ) {
            return Ok(lhs);
        }
        self.bump();
        let interval = if tok == Tok::Until {
            self.interval()?
        } else {
            None
        };
        self.enter(op)?;
        let rhs = grow(|| self.binary_temporal())?;
        self.leave();
        let span = lhs.span.to(rhs.span);
        let (l, r) = (Box::new(lhs), Box::new(rhs));
        let kind = match tok {
            Tok::Until => AstKind::Until(interval, l, r),
            Tok::WeakUntil => AstKind::WeakUntil(l, r),
            Tok::Release => AstKind::Release(l, r),
            Tok::StrongRelease => AstKind::StrongRelease(l, r),
            _ => AstKind::Since(l, r),
        };
        Ok(node(kind, span, op))
    }

    /// An optional `[a,b]` right after an operator.
    fn interval(&mut self) -> Result<Option<Interval>, LtlError> {
        if *self.peek().0 != Tok::LBracket {
            return Ok(None);
        }
        let (_, open) = self.bump();
        let lo = self.number(open)?;
        let (sep, sep_span) = self.bump();
        if sep != Tok::Sep {
            return Err(self.unexpected(&sep, sep_span, "`,` (or `..`, `:`) in an interval"));
        }
        let hi = self.number(open)?;
        let close = self.close_bracket()?;
        let span = open.to(close);
        if lo > hi {
            return Err(LtlError::BadInterval {
                src: source(self.text),
                span: span.into(),
                reason: format!("lower bound {lo} exceeds upper bound {hi}"),
            });
        }
        Ok(Some(Interval { lo, hi }))
    }

    fn close_bracket(&mut self) -> Result<Span, LtlError> {
        let (t, s) = self.bump();
        if t != Tok::RBracket {
            return Err(self.unexpected(&t, s, "`]`"));
        }
        Ok(s)
    }

    fn number(&mut self, open: Span) -> Result<u32, LtlError> {
        let (t, s) = self.bump();
        match t {
            Tok::Num(n) if n < (1 << 31) => Ok(n as u32),
            Tok::Num(n) => Err(LtlError::BadInterval {
                src: source(self.text),
                span: open.to(s).into(),
                reason: format!("bound {n} is too large"),
            }),
            t => Err(self.unexpected(&t, s, "a number")),
        }
    }

    /// `unary := ('!' | 'X' ('[' n ']')? | ('F' | 'G') interval? | 'Y' | 'O' | 'H') unary | atom`
    fn unary(&mut self) -> Result<Ast, LtlError> {
        let (tok, op) = self.peek();
        let tok = tok.clone();
        if !matches!(
            tok,
            Tok::Not
                | Tok::Next
                | Tok::Finally
                | Tok::Globally
                | Tok::Yesterday
                | Tok::Once
                | Tok::Historically
        ) {
            return self.atom();
        }
        self.bump();
        let mut steps = 1;
        let mut interval = None;
        let mut op_span = op;
        if tok == Tok::Next && *self.peek().0 == Tok::LBracket {
            let (_, open) = self.bump();
            let n = self.number(open)?;
            steps = n;
            op_span = op.to(self.close_bracket()?);
        } else if matches!(tok, Tok::Finally | Tok::Globally) {
            interval = self.interval()?;
            if interval.is_some() {
                op_span = op.to(self.toks[self.pos - 1].1);
            }
        }
        self.enter(op)?;
        let arg = grow(|| self.unary())?;
        self.leave();
        let span = op.to(arg.span);
        let a = Box::new(arg);
        let kind = match tok {
            Tok::Not => AstKind::Not(a),
            Tok::Next => AstKind::Next(steps, a),
            Tok::Finally => AstKind::Finally(interval, a),
            Tok::Globally => AstKind::Globally(interval, a),
            Tok::Yesterday => AstKind::Yesterday(a),
            Tok::Once => AstKind::Once(a),
            _ => AstKind::Historically(a),
        };
        Ok(node(kind, span, op_span))
    }

    /// `atom := 'true' | 'false' | '1' | '0' | AP | '(' formula ')'`
    fn atom(&mut self) -> Result<Ast, LtlError> {
        let (tok, span) = self.bump();
        let kind = match tok {
            Tok::True | Tok::Num(1) => AstKind::True,
            Tok::False | Tok::Num(0) => AstKind::False,
            Tok::Ap(name) => AstKind::Ap(name),
            Tok::LParen => {
                self.enter(span)?;
                let inner = grow(|| self.formula())?;
                self.leave();
                let (close, cspan) = self.peek();
                if *close != Tok::RParen {
                    let close = close.clone();
                    if close == Tok::Eof {
                        return Err(LtlError::UnclosedParen {
                            src: source(self.text),
                            open: span.into(),
                            at: cspan.into(),
                        });
                    }
                    return Err(self.unexpected(&close, cspan, "`)` or an operator"));
                }
                self.bump();
                return Ok(Ast {
                    span: span.to(cspan),
                    ..inner
                });
            }
            Tok::RParen => {
                return Err(LtlError::UnmatchedParen {
                    src: source(self.text),
                    span: span.into(),
                })
            }
            t => return Err(self.unexpected(&t, span, "a formula")),
        };
        Ok(node(kind, span, span))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> String {
        parse(s).unwrap().to_string()
    }

    #[test]
    fn precedence_matches_spot() {
        assert_eq!(p("p0 xor p1 & p2"), "(p0 xor (p1 & p2))");
        assert_eq!(p("a -> b -> c"), "(a -> (b -> c))");
        assert_eq!(p("a <-> b -> c"), "(a <-> (b -> c))");
        assert_eq!(p("a U b U c"), "(a U (b U c))");
        assert_eq!(p("a U b & c"), "((a U b) & c)");
        assert_eq!(p("F a U b"), "(F a U b)");
        assert_eq!(p("!a U b"), "(!a U b)");
        assert_eq!(p("a xor b | c"), "((a xor b) | c)");
        assert_eq!(p("a W b M c"), "(a W (b M c))");
        assert_eq!(p("GFa"), "G F a");
        assert_eq!(
            p("G(obstacle -> F[0,3] brake)"),
            "G (obstacle -> F[0,3] brake)"
        );
        assert_eq!(p("X[3] a U[1..2] b"), "(X[3] a U[1,2] b)");
        assert_eq!(p("H(a -> Y b) S c"), "(H (a -> Y b) S c)");
        assert_eq!(p("1 & 0"), "(true & false)");
    }

    #[test]
    fn display_round_trips() {
        for s in ["G(a -> X[2]\"B c\")", "(a U[0,3] b) | !O c", "\"Go\" & Go"] {
            let once = p(s);
            assert_eq!(p(&once), once);
        }
    }

    #[test]
    fn bad_input_is_diagnosed() {
        assert!(matches!(parse(""), Err(LtlError::Empty { .. })));
        assert!(matches!(parse("   "), Err(LtlError::Empty { .. })));
        assert!(matches!(
            parse("(a & b"),
            Err(LtlError::UnclosedParen { .. })
        ));
        assert!(matches!(
            parse("a & b)"),
            Err(LtlError::UnmatchedParen { .. })
        ));
        assert!(matches!(parse("a &"), Err(LtlError::Unexpected { .. })));
        assert!(matches!(
            parse("F[3,1] a"),
            Err(LtlError::BadInterval { .. })
        ));
        assert!(matches!(parse("a b"), Err(LtlError::Unexpected { .. })));
        let deep = format!("{}a", "X ".repeat(100_000));
        assert!(matches!(parse(&deep), Err(LtlError::TooDeep { .. })));
        let parens = format!("{}a{}", "(".repeat(100_000), ")".repeat(100_000));
        assert!(matches!(parse(&parens), Err(LtlError::TooDeep { .. })));
        let chain = vec!["a"; 100_000].join(" & ");
        assert!(parse(&chain).is_ok());
    }
}

#[cfg(test)]
mod depth_tests {
    use super::*;

    /// The nesting limit keeps every recursive pass well inside a small
    /// stack, even in debug builds: parse, lower and evaluate the deepest
    /// accepted formulas on a 512 KiB thread.
    #[test]
    fn deepest_accepted_formulas_fit_a_small_stack() {
        let run = || {
            let d = DEFAULT_MAX_DEPTH - 1;
            for f in [
                format!("{}a{}", "(".repeat(d), ")".repeat(d)),
                format!("{}a", "X ".repeat(d)),
                format!("{}a", "a U ".repeat(d)),
                format!("{}a{}", "G(a -> ".repeat(d / 3), ")".repeat(d / 3)),
            ] {
                let ast = parse(&f).expect("within the limit");
                let dfa = crate::ltl::compile(&f);
                let _ = (ast.to_string(), dfa.is_ok() || dfa.is_err());
            }
        };
        std::thread::Builder::new()
            .stack_size(512 * 1024)
            .spawn(run)
            .unwrap()
            .join()
            .unwrap();
    }
}
