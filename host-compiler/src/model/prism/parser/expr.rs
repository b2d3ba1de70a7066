//! Expressions, by PRISM's precedence (see the parent module), with the
//! nesting and depth bounds that keep hostile input off the stack limit.

use super::{ParseError, Parser, MAX_DEPTH, MAX_NESTING};
use crate::model::prism::ast::*;
use crate::model::prism::lexer::Tok;

impl Parser {
    /// Parses an expression (entry point: `? :`).
    pub fn expr(&mut self) -> Result<Expr, ParseError> {
        self.nested(Self::ite)
    }

    /// Counts `n` more levels of syntax-tree depth (operator chains).
    fn deeper(&mut self, n: u32) -> Result<(), ParseError> {
        self.depth += n;
        if self.depth > MAX_DEPTH {
            return Err(ParseError {
                message: format!("expression deeper than {MAX_DEPTH} levels"),
                span: self.span(),
            });
        }
        Ok(())
    }

    fn ite(&mut self) -> Result<Expr, ParseError> {
        let c = self.implies()?;
        if self.eat_punct("?") {
            let a = self.expr()?;
            self.expect_punct(":")?;
            let b = self.expr()?;
            let span = c.span.to(b.span);
            return Ok(Expr {
                kind: ExprKind::Ite(Box::new(c), Box::new(a), Box::new(b)),
                span,
            });
        }
        Ok(c)
    }

    // The binary levels follow PRISM's grammar (`PrismParser.jj`), lowest
    // precedence first: `=>`, `<=>`, `|`, `&`, `!` (prefix), `= !=`,
    // `< <= > >=`, `+ -`, `* /`, unary `-`. Every binary level is a
    // left-associative chain, `=>` included (`ExpressionImplies: Iff (=>
    // Iff)*`, so `a => b => c` is `(a => b) => c`); `? :` is right
    // associative (its `else` branch is a whole expression).

    fn implies(&mut self) -> Result<Expr, ParseError> {
        self.chain(Self::iff, |t| {
            (t == &Tok::Punct("=>")).then_some(BinOp::Implies)
        })
    }

    /// Runs `f` one nesting level deeper (right recursion and parentheses).
    fn nested(&mut self, f: fn(&mut Self) -> Result<Expr, ParseError>) -> Result<Expr, ParseError> {
        self.nesting += 1;
        if self.nesting > MAX_NESTING {
            return Err(ParseError {
                message: format!("expression nested deeper than {MAX_NESTING} levels"),
                span: self.span(),
            });
        }
        let saved = self.depth;
        let r = self.deeper(1).and_then(|()| f(self));
        self.depth = saved;
        self.nesting -= 1;
        r
    }

    fn iff(&mut self) -> Result<Expr, ParseError> {
        self.chain(Self::or, |t| {
            (t == &Tok::Punct("<=>")).then_some(BinOp::Iff)
        })
    }

    fn or(&mut self) -> Result<Expr, ParseError> {
        self.chain(Self::and, |t| (t == &Tok::Punct("|")).then_some(BinOp::Or))
    }

    fn and(&mut self) -> Result<Expr, ParseError> {
        self.chain(Self::not, |t| (t == &Tok::Punct("&")).then_some(BinOp::And))
    }

    /// A left-associative chain `operand (op operand)*`; every link counts
    /// one level of tree depth.
    fn chain(
        &mut self,
        operand: fn(&mut Self) -> Result<Expr, ParseError>,
        op_of: fn(&Tok) -> Option<BinOp>,
    ) -> Result<Expr, ParseError> {
        let saved = self.depth;
        let mut a = operand(self)?;
        while let Some(op) = op_of(self.peek()) {
            self.bump();
            self.deeper(1)?;
            let b = operand(self)?;
            a = bin(op, a, b);
        }
        self.depth = saved;
        Ok(a)
    }

    fn not(&mut self) -> Result<Expr, ParseError> {
        if self.is_punct("!") {
            let start = self.bump().span;
            let e = self.nested(Self::not)?;
            let span = start.to(e.span);
            return Ok(Expr {
                kind: ExprKind::Unary(UnOp::Not, Box::new(e)),
                span,
            });
        }
        self.equality()
    }

    fn equality(&mut self) -> Result<Expr, ParseError> {
        self.chain(Self::relational, |t| match t {
            Tok::Punct("=") => Some(BinOp::Eq),
            Tok::Punct("!=") => Some(BinOp::Ne),
            _ => None,
        })
    }

    fn relational(&mut self) -> Result<Expr, ParseError> {
        // A chain as in PRISM; `a < b < c` then fails type checking (a
        // boolean compared with a number), with the span of the whole.
        self.chain(Self::additive, |t| match t {
            Tok::Punct("<") => Some(BinOp::Lt),
            Tok::Punct("<=") => Some(BinOp::Le),
            Tok::Punct(">") => Some(BinOp::Gt),
            Tok::Punct(">=") => Some(BinOp::Ge),
            _ => None,
        })
    }

    fn additive(&mut self) -> Result<Expr, ParseError> {
        self.chain(Self::multiplicative, |t| match t {
            Tok::Punct("+") => Some(BinOp::Add),
            Tok::Punct("-") => Some(BinOp::Sub),
            _ => None,
        })
    }

    fn multiplicative(&mut self) -> Result<Expr, ParseError> {
        self.chain(Self::unary, |t| match t {
            Tok::Punct("*") => Some(BinOp::Mul),
            Tok::Punct("/") => Some(BinOp::Div),
            _ => None,
        })
    }

    fn unary(&mut self) -> Result<Expr, ParseError> {
        if self.is_punct("-") {
            let start = self.bump().span;
            let e = self.nested(Self::unary)?;
            let span = start.to(e.span);
            return Ok(Expr {
                kind: ExprKind::Unary(UnOp::Neg, Box::new(e)),
                span,
            });
        }
        self.atom()
    }

    fn atom(&mut self) -> Result<Expr, ParseError> {
        let span = self.span();
        match self.peek().clone() {
            Tok::Int(i) => {
                self.bump();
                Ok(Expr {
                    kind: ExprKind::Int(i),
                    span,
                })
            }
            Tok::Double(d) => {
                self.bump();
                Ok(Expr {
                    kind: ExprKind::Double(d),
                    span,
                })
            }
            Tok::Punct("(") => {
                self.bump();
                let mut e = self.expr()?;
                let end = self.expect_punct(")")?;
                e.span = span.to(end);
                Ok(e)
            }
            Tok::Ident(name) if name == "true" || name == "false" => {
                self.bump();
                Ok(Expr {
                    kind: ExprKind::Bool(name == "true"),
                    span,
                })
            }
            Tok::Ident(name) if name == "func" && self.peek_at(1) == &Tok::Punct("(") => {
                // Old PRISM syntax: func(min, a, b).
                self.bump();
                self.bump();
                let fname = self.ident_or_keyword()?;
                let Some(f) = Func::from_name(&fname.name) else {
                    return Err(ParseError {
                        message: format!("unknown function `{}`", fname.name),
                        span: fname.span,
                    });
                };
                let mut args = Vec::new();
                while self.eat_punct(",") {
                    args.push(self.expr()?);
                }
                let end = self.expect_punct(")")?;
                self.call(f, args, span.to(end))
            }
            Tok::Ident(name) if self.peek_at(1) == &Tok::Punct("(") => {
                let Some(f) = Func::from_name(&name) else {
                    return Err(ParseError {
                        message: format!("unknown function `{name}`"),
                        span,
                    });
                };
                self.bump();
                self.bump();
                let mut args = vec![self.expr()?];
                while self.eat_punct(",") {
                    args.push(self.expr()?);
                }
                let end = self.expect_punct(")")?;
                self.call(f, args, span.to(end))
            }
            Tok::Ident(_) => {
                let id = self.ident()?;
                Ok(Expr {
                    kind: ExprKind::Ident(id.name),
                    span: id.span,
                })
            }
            _ => Err(self.unexpected("an expression")),
        }
    }

    fn ident_or_keyword(&mut self) -> Result<Ident, ParseError> {
        match self.peek().clone() {
            Tok::Ident(name) => Ok(Ident {
                name,
                span: self.bump().span,
            }),
            _ => Err(self.unexpected("a function name")),
        }
    }

    fn call(&self, f: Func, args: Vec<Expr>, span: Span) -> Result<Expr, ParseError> {
        let (lo, hi) = f.arity();
        if args.len() < lo || args.len() > hi {
            return Err(ParseError {
                message: format!(
                    "{f:?} takes {} argument(s), {} given",
                    if lo == hi {
                        lo.to_string()
                    } else {
                        format!("at least {lo}")
                    },
                    args.len()
                )
                .to_lowercase(),
                span,
            });
        }
        Ok(Expr {
            kind: ExprKind::Call(f, args),
            span,
        })
    }
}

fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    let span = a.span.to(b.span);
    Expr {
        kind: ExprKind::Binary(op, Box::new(a), Box::new(b)),
        span,
    }
}
