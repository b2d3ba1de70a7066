//! Recursive-descent parser for the PRISM language subset described in
//! `docs/model-formats.md`.
//!
//! Operator precedence follows PRISM's grammar, lowest first:
//! `? :`, `=>`, `<=>`, `|`, `&`, `!`, `= !=`, `< <= > >=`, `+ -`, `* /`,
//! unary `-`. `? :` and `=>` associate to the right, the others to the left;
//! relational operators do not chain.

use super::ast::*;
use super::lexer::{lex, Tok, Token};

/// A syntax error: a message and where.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// What is wrong.
    pub message: String,
    /// Where.
    pub span: Span,
}

/// Words that cannot be used as identifiers.
const KEYWORDS: &[&str] = &[
    "module",
    "endmodule",
    "const",
    "global",
    "formula",
    "label",
    "init",
    "endinit",
    "rewards",
    "endrewards",
    "system",
    "endsystem",
    "mdp",
    "dtmc",
    "ctmc",
    "pta",
    "smg",
    "pomdp",
    "popta",
    "nondeterministic",
    "probabilistic",
    "stochastic",
    "int",
    "double",
    "bool",
    "true",
    "false",
    "rate",
    "func",
];

/// Deepest nesting of parentheses, unary operators and `? :` accepted, so
/// that hostile inputs cannot overflow the stack of the recursive descent.
const MAX_NESTING: u32 = 100;

/// Deepest syntax tree accepted (nesting plus lengths of operator chains),
/// so that the recursive tree walks after parsing (folding, compiling,
/// dropping) stay within a thread's stack.
const MAX_DEPTH: u32 = 1000;

/// Parses a whole PRISM model file.
pub fn parse_model(src: &str) -> Result<ModelFile, ParseError> {
    let tokens = lex(src).map_err(|e| ParseError {
        message: e.message,
        span: e.span,
    })?;
    Parser {
        tokens,
        pos: 0,
        nesting: 0,
        depth: 0,
    }
    .model()
}

/// Parses a single expression (e.g. an atomic proposition `x=3 & y<2`).
pub fn parse_expression(src: &str) -> Result<Expr, ParseError> {
    let tokens = lex(src).map_err(|e| ParseError {
        message: e.message,
        span: e.span,
    })?;
    let mut p = Parser {
        tokens,
        pos: 0,
        nesting: 0,
        depth: 0,
    };
    let e = p.expr()?;
    if p.peek() != &Tok::Eof {
        return Err(p.unexpected("end of expression"));
    }
    Ok(e)
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
    nesting: u32,
    depth: u32,
}

impl Parser {
    fn peek(&self) -> &Tok {
        &self.tokens[self.pos.min(self.tokens.len() - 1)].tok
    }

    fn peek_at(&self, k: usize) -> &Tok {
        &self.tokens[(self.pos + k).min(self.tokens.len() - 1)].tok
    }

    fn span(&self) -> Span {
        self.tokens[self.pos.min(self.tokens.len() - 1)].span
    }

    fn prev_span(&self) -> Span {
        self.tokens[self.pos.saturating_sub(1)].span
    }

    fn bump(&mut self) -> Token {
        let t = self.tokens[self.pos.min(self.tokens.len() - 1)].clone();
        if self.pos < self.tokens.len() - 1 {
            self.pos += 1;
        }
        t
    }

    fn describe(tok: &Tok) -> String {
        match tok {
            Tok::Ident(s) => format!("`{s}`"),
            Tok::Int(i) => format!("`{i}`"),
            Tok::Double(d) => format!("`{d}`"),
            Tok::Str(s) => format!("\"{s}\""),
            Tok::Prime => "`'`".into(),
            Tok::Punct(p) => format!("`{p}`"),
            Tok::Eof => "end of file".into(),
        }
    }

    fn unexpected(&self, expected: &str) -> ParseError {
        ParseError {
            message: format!("expected {expected}, found {}", Self::describe(self.peek())),
            span: self.span(),
        }
    }

    fn is_punct(&self, p: &str) -> bool {
        matches!(self.peek(), Tok::Punct(q) if *q == p)
    }

    fn is_kw(&self, kw: &str) -> bool {
        matches!(self.peek(), Tok::Ident(s) if s == kw)
    }

    fn eat_punct(&mut self, p: &str) -> bool {
        if self.is_punct(p) {
            self.bump();
            true
        } else {
            false
        }
    }

    fn eat_kw(&mut self, kw: &str) -> bool {
        if self.is_kw(kw) {
            self.bump();
            true
        } else {
            false
        }
    }

    fn expect_punct(&mut self, p: &str) -> Result<Span, ParseError> {
        if self.is_punct(p) {
            Ok(self.bump().span)
        } else {
            Err(self.unexpected(&format!("`{p}`")))
        }
    }

    fn expect_kw(&mut self, kw: &str) -> Result<Span, ParseError> {
        if self.is_kw(kw) {
            Ok(self.bump().span)
        } else {
            Err(self.unexpected(&format!("`{kw}`")))
        }
    }

    fn ident(&mut self) -> Result<Ident, ParseError> {
        match self.peek().clone() {
            Tok::Ident(name) if !KEYWORDS.contains(&name.as_str()) => {
                let span = self.bump().span;
                Ok(Ident { name, span })
            }
            Tok::Ident(name) => Err(ParseError {
                message: format!("`{name}` is a keyword and cannot be used as a name"),
                span: self.span(),
            }),
            _ => Err(self.unexpected("an identifier")),
        }
    }

    fn model(mut self) -> Result<ModelFile, ParseError> {
        let type_span = self.span();
        let model_type = match self.peek() {
            Tok::Ident(s) => match s.as_str() {
                "mdp" | "nondeterministic" => {
                    self.bump();
                    ModelType::Mdp
                }
                "dtmc" | "probabilistic" => {
                    self.bump();
                    ModelType::Dtmc
                }
                "ctmc" | "stochastic" | "pta" | "smg" | "pomdp" | "popta" | "ctmdp" | "ma" => {
                    return Err(ParseError {
                        message: format!(
                            "model type `{s}` is not supported (only `mdp` and `dtmc`)"
                        ),
                        span: type_span,
                    })
                }
                // PRISM's default when no type is given.
                _ => ModelType::Mdp,
            },
            _ => ModelType::Mdp,
        };
        let type_span = if self.pos == 0 {
            Span::new(0, 0)
        } else {
            type_span
        };
        let mut file = ModelFile {
            model_type,
            type_span,
            consts: Vec::new(),
            globals: Vec::new(),
            formulas: Vec::new(),
            labels: Vec::new(),
            modules: Vec::new(),
            init: None,
            rewards: Vec::new(),
        };
        loop {
            let Tok::Ident(kw) = self.peek().clone() else {
                if self.peek() == &Tok::Eof {
                    break;
                }
                return Err(self.unexpected("a declaration"));
            };
            match kw.as_str() {
                "const" => {
                    let c = self.const_decl()?;
                    file.consts.push(c);
                }
                "global" => {
                    self.bump();
                    let v = self.var_decl()?;
                    file.globals.push(v);
                }
                "formula" => {
                    self.bump();
                    let name = self.ident()?;
                    self.expect_punct("=")?;
                    let body = self.expr()?;
                    self.expect_punct(";")?;
                    file.formulas.push(FormulaDecl { name, body });
                }
                "label" => {
                    self.bump();
                    let name = match self.peek().clone() {
                        Tok::Str(s) => Ident {
                            name: s,
                            span: self.bump().span,
                        },
                        _ => return Err(self.unexpected("a quoted label name")),
                    };
                    self.expect_punct("=")?;
                    let expr = self.expr()?;
                    self.expect_punct(";")?;
                    file.labels.push(LabelDecl { name, expr });
                }
                "module" => {
                    let m = self.module()?;
                    file.modules.push(m);
                }
                "rewards" => {
                    let s = self.rewards()?;
                    file.rewards.push(s);
                }
                "init" => {
                    let start = self.bump().span;
                    let e = self.expr()?;
                    self.expect_kw("endinit")?;
                    if file.init.is_some() {
                        return Err(ParseError {
                            message: "duplicate `init ... endinit` block".into(),
                            span: start.to(self.prev_span()),
                        });
                    }
                    file.init = Some(e);
                }
                "system" => {
                    return Err(ParseError {
                        message: "`system ... endsystem` is not supported; the full \
                                  parallel composition of all modules is used"
                            .into(),
                        span: self.span(),
                    })
                }
                _ => return Err(self.unexpected("a declaration")),
            }
        }
        Ok(file)
    }

    fn const_decl(&mut self) -> Result<ConstDecl, ParseError> {
        let start = self.expect_kw("const")?;
        let ty = if self.eat_kw("int") {
            ConstType::Int
        } else if self.eat_kw("double") {
            ConstType::Double
        } else if self.eat_kw("bool") {
            ConstType::Bool
        } else {
            ConstType::Int
        };
        let name = self.ident()?;
        let value = if self.eat_punct("=") {
            Some(self.expr()?)
        } else {
            None
        };
        let end = self.expect_punct(";")?;
        Ok(ConstDecl {
            name,
            ty,
            value,
            span: start.to(end),
        })
    }

    fn var_decl(&mut self) -> Result<VarDecl, ParseError> {
        let name = self.ident()?;
        self.expect_punct(":")?;
        let ty = if self.eat_kw("bool") {
            VarType::Bool
        } else if self.eat_punct("[") {
            let lo = self.expr()?;
            self.expect_punct("..")?;
            let hi = self.expr()?;
            self.expect_punct("]")?;
            VarType::Int(lo, hi)
        } else if self.is_kw("int") {
            return Err(ParseError {
                message: "unbounded `int` variables are not supported; give a range [low..high]"
                    .into(),
                span: self.span(),
            });
        } else {
            return Err(self.unexpected("a range `[low..high]` or `bool`"));
        };
        let init = if self.eat_kw("init") {
            Some(self.expr()?)
        } else {
            None
        };
        let end = self.expect_punct(";")?;
        Ok(VarDecl {
            span: name.span.to(end),
            name,
            ty,
            init,
        })
    }

    fn module(&mut self) -> Result<ModuleDef, ParseError> {
        let start = self.expect_kw("module")?;
        let name = self.ident()?;
        if self.eat_punct("=") {
            let base = self.ident()?;
            self.expect_punct("[")?;
            let mut renames = Vec::new();
            loop {
                let old = self.ident()?;
                self.expect_punct("=")?;
                let new = self.ident()?;
                renames.push((old, new));
                if !self.eat_punct(",") {
                    break;
                }
            }
            self.expect_punct("]")?;
            let end = self.expect_kw("endmodule")?;
            return Ok(ModuleDef::Renamed(Renamed {
                name,
                base,
                renames,
                span: start.to(end),
            }));
        }
        let mut vars = Vec::new();
        let mut commands = Vec::new();
        loop {
            if self.eat_kw("endmodule") {
                break;
            }
            if self.is_punct("[") {
                commands.push(self.command()?);
            } else if matches!(self.peek(), Tok::Ident(_)) && self.peek_at(1) == &Tok::Punct(":") {
                vars.push(self.var_decl()?);
            } else {
                return Err(self.unexpected("a variable declaration, a command or `endmodule`"));
            }
        }
        Ok(ModuleDef::Full(Module {
            name,
            vars,
            commands,
        }))
    }

    fn command(&mut self) -> Result<Command, ParseError> {
        let start = self.expect_punct("[")?;
        let action = if self.is_punct("]") {
            None
        } else {
            Some(self.ident()?)
        };
        self.expect_punct("]")?;
        let guard = self.expr()?;
        self.expect_punct("->")?;
        let mut updates = vec![self.update()?];
        while self.eat_punct("+") {
            updates.push(self.update()?);
        }
        let end = self.expect_punct(";")?;
        Ok(Command {
            action,
            guard,
            updates,
            span: start.to(end),
        })
    }

    /// Whether the tokens ahead start an assignment list rather than a
    /// probability: `(x' = ...`, or `true` followed by `+` / `;`.
    fn at_assignments(&self) -> bool {
        (self.is_punct("(")
            && matches!(self.peek_at(1), Tok::Ident(_))
            && self.peek_at(2) == &Tok::Prime)
            || (self.is_kw("true") && matches!(self.peek_at(1), Tok::Punct("+") | Tok::Punct(";")))
    }

    fn update(&mut self) -> Result<Update, ParseError> {
        let start = self.span();
        let (prob, upper) = if self.at_assignments() {
            (None, None)
        } else if self.eat_punct("[") {
            // Storm's interval update `[lo, hi] : ...` (no expression
            // starts with `[`, so this is not ambiguous).
            let lo = self.expr()?;
            self.expect_punct(",")?;
            let hi = self.expr()?;
            self.expect_punct("]")?;
            self.expect_punct(":")?;
            (Some(lo), Some(hi))
        } else {
            let p = self.expr()?;
            self.expect_punct(":")?;
            (Some(p), None)
        };
        let mut assigns = Vec::new();
        if !self.eat_kw("true") {
            loop {
                let a_start = self.expect_punct("(")?;
                let var = self.ident()?;
                if self.bump().tok != Tok::Prime {
                    return Err(ParseError {
                        message: format!("expected `'` after `{}` in an assignment", var.name),
                        span: self.prev_span(),
                    });
                }
                self.expect_punct("=")?;
                let value = self.expr()?;
                let end = self.expect_punct(")")?;
                assigns.push(Assign {
                    var,
                    value,
                    span: a_start.to(end),
                });
                if !self.eat_punct("&") {
                    break;
                }
            }
        }
        Ok(Update {
            prob,
            upper,
            assigns,
            span: start.to(self.prev_span()),
        })
    }

    fn rewards(&mut self) -> Result<Span, ParseError> {
        let start = self.expect_kw("rewards")?;
        if let Tok::Str(_) = self.peek() {
            self.bump();
        }
        loop {
            if self.eat_kw("endrewards") {
                return Ok(start.to(self.prev_span()));
            }
            if self.eat_punct("[") {
                if !self.is_punct("]") {
                    self.ident()?;
                }
                self.expect_punct("]")?;
            }
            self.expr()?;
            self.expect_punct(":")?;
            self.expr()?;
            self.expect_punct(";")?;
        }
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precedence() {
        let e = parse_expression("a | b & !c = 1 + 2 * 3").unwrap();
        let ExprKind::Binary(BinOp::Or, _, rhs) = e.kind else {
            panic!("{e:?}")
        };
        let ExprKind::Binary(BinOp::And, _, rhs) = rhs.kind else {
            panic!()
        };
        assert!(matches!(rhs.kind, ExprKind::Unary(UnOp::Not, _)));
    }

    #[test]
    fn updates_with_and_without_probabilities() {
        let m = parse_model(
            "mdp module m x : [0..2] init 0; [a] x=0 -> 0.5 : (x'=1) + 0.5 : true; [] x>0 -> (x'=0); endmodule",
        )
        .unwrap();
        let ModuleDef::Full(m) = &m.modules[0] else {
            panic!()
        };
        assert_eq!(m.commands[0].updates.len(), 2);
        assert!(m.commands[0].updates[1].assigns.is_empty());
        assert!(m.commands[1].updates[0].prob.is_none());
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_crash() {
        let src = "(".repeat(100_000);
        assert!(parse_expression(&src).is_err());
        let src = "!".repeat(100_000) + "true";
        assert!(parse_expression(&src).is_err());
        let src = "-".repeat(100_000) + "1";
        assert!(parse_expression(&src).is_err());
        let src = vec!["x"; 100_000].join("+");
        assert!(parse_expression(&src).is_err());
        let src = vec!["x=1"; 500].join("|");
        assert!(parse_expression(&src).is_ok());
    }
}
