//! A reader for the subset of PRISM-games `csg` (concurrent stochastic
//! game) models that the multi-agent examples use.
//!
//! Supported: the `csg` keyword; `const int|bool|double N = e;` (values
//! required); `formula f = e;`; `player P  m1, [a], … endplayer` blocks
//! naming the modules and actions a player controls; modules with bounded
//! integer (`x : [lo..hi] init e;`) and boolean variables; commands
//! `[a] g -> p1 : u1 + p2 : u2;` and `[a1, a2] g -> …;` (a command labelled
//! with several actions synchronises on all of them); `label "l" = e;`.
//! Expressions: integer, boolean and real literals, `+ - * /`, comparisons,
//! `! & | => <=>`, `c ? a : b`, `min`, `max`, `floor`, `ceil`, with
//! PRISM's precedence and associativity (see [`Parser::binary`]).
//!
//! Semantics, as in PRISM-games: each player owns the actions of its
//! modules (and those it lists); every action belongs to exactly one
//! player. In a state, a player's enabled actions are those labelling a
//! command whose guard holds; every player must have one. For a joint
//! action, each module executes its command whose labels are all in the
//! joint action and whose guard holds (at most one per module, otherwise
//! the model is refused as non-concurrent), or keeps its variables;
//! the modules' updates are independent, so their distributions multiply.
//! Zero-probability branches are dropped. The reachable state space is
//! explored from the initial values.

use std::collections::{HashMap, VecDeque};

use miette::{NamedSource, SourceSpan};

use super::game::{Agent, Game, GameBuilder, MAX_AGENT_ACTIONS};
use super::MultiError;

/// Why a PRISM-games file was refused.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("{message}")]
#[diagnostic(code(shieldc::multi::csg))]
pub struct CsgError {
    /// What is wrong.
    pub message: String,
    /// The file.
    #[source_code]
    pub src: NamedSource<String>,
    /// Where.
    #[label("here")]
    pub span: SourceSpan,
}

/// Largest number of states explored.
pub const MAX_STATES: usize = 1 << 24;

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Int(i64),
    Real(f64),
    Str(String),
    Sym(&'static str),
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    start: usize,
    end: usize,
}

type Fail = (String, usize, usize);

const SYMS: [&str; 27] = [
    "<=>", "->", "=>", "<=", ">=", "!=", "..", ";", ":", ",", "[", "]", "(", ")", "'", "=", "<",
    ">", "+", "-", "*", "/", "&", "|", "!", "?", "{",
];

fn lex(src: &str) -> Result<Vec<Token>, Fail> {
    let b = src.as_bytes();
    let mut i = 0;
    let mut out = Vec::new();
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() {
            i += 1;
        } else if src[i..].starts_with("//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let s = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            out.push(Token {
                tok: Tok::Ident(src[s..i].to_string()),
                start: s,
                end: i,
            });
        } else if c.is_ascii_digit() {
            let s = i;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            let mut real = false;
            // A '.' followed by a digit is a decimal point ("0.5"), not "..".
            if i + 1 < b.len() && b[i] == b'.' && b[i + 1].is_ascii_digit() {
                real = true;
                i += 1;
                while i < b.len() && b[i].is_ascii_digit() {
                    i += 1;
                }
            }
            let text = &src[s..i];
            let tok = if real {
                Tok::Real(text.parse().map_err(|_| ("bad number".to_string(), s, i))?)
            } else {
                Tok::Int(
                    text.parse()
                        .map_err(|_| ("integer out of range".to_string(), s, i))?,
                )
            };
            out.push(Token {
                tok,
                start: s,
                end: i,
            });
        } else if c == b'"' {
            let s = i;
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += 1;
            }
            if i >= b.len() {
                return Err(("unterminated string".into(), s, i));
            }
            out.push(Token {
                tok: Tok::Str(src[s + 1..i].to_string()),
                start: s,
                end: i + 1,
            });
            i += 1;
        } else if let Some(sym) = SYMS.iter().find(|s| src[i..].starts_with(**s)) {
            out.push(Token {
                tok: Tok::Sym(sym),
                start: i,
                end: i + sym.len(),
            });
            i += sym.len();
        } else {
            let ch = src[i..].chars().next().unwrap_or('?');
            return Err((format!("unexpected character `{ch}`"), i, i + ch.len_utf8()));
        }
    }
    Ok(out)
}

/// An expression; names are resolved after parsing.
#[derive(Debug, Clone)]
enum Expr {
    Int(i64),
    Bool(bool),
    Real(f64),
    Name(String, usize, usize),
    Var(usize),
    Un(&'static str, Box<Expr>),
    Bin(&'static str, Box<Expr>, Box<Expr>),
    Ite(Box<Expr>, Box<Expr>, Box<Expr>),
    Call(String, Vec<Expr>),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Value {
    Int(i64),
    Bool(bool),
    Real(f64),
}

impl Value {
    fn real(self) -> Result<f64, String> {
        match self {
            Value::Int(i) => Ok(i as f64),
            Value::Real(r) => Ok(r),
            Value::Bool(_) => Err("expected a number, found a boolean".into()),
        }
    }
    fn int(self) -> Result<i64, String> {
        match self {
            Value::Int(i) => Ok(i),
            _ => Err("expected an integer".into()),
        }
    }
    fn bool(self) -> Result<bool, String> {
        match self {
            Value::Bool(b) => Ok(b),
            _ => Err("expected a boolean".into()),
        }
    }
}

fn eval(e: &Expr, state: &[i64]) -> Result<Value, String> {
    Ok(match e {
        Expr::Int(i) => Value::Int(*i),
        Expr::Bool(b) => Value::Bool(*b),
        Expr::Real(r) => Value::Real(*r),
        Expr::Name(n, _, _) => return Err(format!("unresolved name `{n}`")),
        Expr::Var(v) => Value::Int(state[*v]),
        Expr::Un(op, a) => {
            let a = eval(a, state)?;
            match (*op, a) {
                ("!", v) => Value::Bool(!v.bool()?),
                (_, Value::Int(i)) => Value::Int(i.checked_neg().ok_or("overflow")?),
                (_, v) => Value::Real(-v.real()?),
            }
        }
        Expr::Bin(op, a, b) => {
            let (x, y) = (eval(a, state)?, eval(b, state)?);
            match *op {
                "&" => Value::Bool(x.bool()? && y.bool()?),
                "|" => Value::Bool(x.bool()? || y.bool()?),
                "=>" => Value::Bool(!x.bool()? || y.bool()?),
                "<=>" => Value::Bool(x.bool()? == y.bool()?),
                "=" | "!=" => {
                    let eq = match (x, y) {
                        (Value::Bool(p), Value::Bool(q)) => p == q,
                        (Value::Int(p), Value::Int(q)) => p == q,
                        _ => x.real()? == y.real()?,
                    };
                    Value::Bool(eq == (*op == "="))
                }
                "<" | "<=" | ">" | ">=" => {
                    let (p, q) = (x.real()?, y.real()?);
                    Value::Bool(match *op {
                        "<" => p < q,
                        "<=" => p <= q,
                        ">" => p > q,
                        _ => p >= q,
                    })
                }
                "/" => Value::Real(x.real()? / y.real()?),
                _ => match (x, y) {
                    (Value::Int(p), Value::Int(q)) => Value::Int(
                        match *op {
                            "+" => p.checked_add(q),
                            "-" => p.checked_sub(q),
                            _ => p.checked_mul(q),
                        }
                        .ok_or("integer overflow")?,
                    ),
                    _ => {
                        let (p, q) = (x.real()?, y.real()?);
                        Value::Real(match *op {
                            "+" => p + q,
                            "-" => p - q,
                            _ => p * q,
                        })
                    }
                },
            }
        }
        Expr::Ite(c, a, b) => {
            if eval(c, state)?.bool()? {
                eval(a, state)?
            } else {
                eval(b, state)?
            }
        }
        Expr::Call(f, args) => {
            let vals = args
                .iter()
                .map(|a| eval(a, state))
                .collect::<Result<Vec<_>, _>>()?;
            match f.as_str() {
                "floor" | "ceil" => {
                    let r = vals[0].real()?;
                    let r = if f == "floor" { r.floor() } else { r.ceil() };
                    if !r.is_finite() || r.abs() > 9.0e15 {
                        return Err(format!("{f} of a non-finite or huge value"));
                    }
                    Value::Int(r as i64)
                }
                _ => {
                    let ints = vals.iter().all(|v| matches!(v, Value::Int(_)));
                    let is_min = f == "min";
                    if ints {
                        let it = vals.iter().map(|v| v.int().unwrap_or(0));
                        Value::Int(if is_min { it.min() } else { it.max() }.unwrap_or(0))
                    } else {
                        let mut acc = vals[0].real()?;
                        for v in &vals[1..] {
                            let r = v.real()?;
                            acc = if is_min { acc.min(r) } else { acc.max(r) };
                        }
                        Value::Real(acc)
                    }
                }
            }
        }
    })
}

struct VarDecl {
    name: String,
    lo: i64,
    hi: i64,
    init: Expr,
    span: (usize, usize),
}

/// An assignment `name' = expr` with the name's span.
type Assign = (String, Expr, usize, usize);

/// An item of a `player` block: name, whether it is an `[action]`, span.
type PlayerItem = (String, bool, usize, usize);

/// An explored state's enabled masks and the distribution of each joint action.
type Row = (Vec<u32>, Vec<Vec<(u32, f64)>>);

struct Command {
    labels: Vec<String>,
    guard: Expr,
    /// (probability, assignments `var ← expr`).
    updates: Vec<(Expr, Vec<Assign>)>,
    span: (usize, usize),
}

struct Module {
    name: String,
    vars: Vec<VarDecl>,
    commands: Vec<Command>,
}

struct Parser {
    toks: Vec<Token>,
    pos: usize,
    end: usize,
    /// Current expression nesting, bounded so that hostile input cannot
    /// overflow the stack.
    depth: usize,
}

/// Deepest expression nesting accepted.
const MAX_DEPTH: usize = 200;

impl Parser {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos).map(|t| &t.tok)
    }
    fn here(&self) -> (usize, usize) {
        self.toks
            .get(self.pos)
            .map_or((self.end, self.end), |t| (t.start, t.end))
    }
    fn fail<T>(&self, msg: impl Into<String>) -> Result<T, Fail> {
        let (s, e) = self.here();
        Err((msg.into(), s, e))
    }
    fn is_sym(&self, s: &str) -> bool {
        matches!(self.peek(), Some(Tok::Sym(x)) if *x == s)
    }
    fn is_kw(&self, k: &str) -> bool {
        matches!(self.peek(), Some(Tok::Ident(x)) if x == k)
    }
    fn sym(&mut self, s: &str) -> Result<(), Fail> {
        if self.is_sym(s) {
            self.pos += 1;
            Ok(())
        } else {
            self.fail(format!("expected `{s}`"))
        }
    }
    fn kw(&mut self, k: &str) -> Result<(), Fail> {
        if self.is_kw(k) {
            self.pos += 1;
            Ok(())
        } else {
            self.fail(format!("expected `{k}`"))
        }
    }
    fn ident(&mut self) -> Result<(String, usize, usize), Fail> {
        match self.toks.get(self.pos) {
            Some(Token {
                tok: Tok::Ident(s),
                start,
                end,
            }) => {
                let r = (s.clone(), *start, *end);
                self.pos += 1;
                Ok(r)
            }
            _ => self.fail("expected a name"),
        }
    }

    fn expr(&mut self) -> Result<Expr, Fail> {
        let c = self.binary(0)?;
        if self.is_sym("?") {
            self.pos += 1;
            self.depth += 1;
            if self.depth > MAX_DEPTH {
                return self.fail("expression nested too deeply");
            }
            let a = self.expr()?;
            self.sym(":")?;
            let b = self.expr()?;
            self.depth -= 1;
            return Ok(Expr::Ite(Box::new(c), Box::new(a), Box::new(b)));
        }
        Ok(c)
    }

    /// The binary operators and `!` by PRISM's precedence (as in PRISM's
    /// grammar, `ExpressionImplies: Iff (=> Iff)*` and so on), parsed by
    /// precedence climbing: the expression whose operators are all at
    /// level `min` or above. Every binary level is a left-associative
    /// chain (the right operand of a level-`l` operator only takes
    /// operators above `l`); `!` sits between `&` and the equalities (its
    /// operand takes `!` and everything above, so `!a = b` is `!(a = b)`
    /// and `a = !b` does not parse, as in PRISM); unary minus binds
    /// tightest ([`Self::unary`]). One frame per operand and parenthesis
    /// (instead of one per level), so deep nesting stays within the stack.
    fn binary(&mut self, min: usize) -> Result<Expr, Fail> {
        /// The levels, lowest first; `!` is at [`NOT`], between `&` and `=`.
        fn level_of(op: &str) -> Option<usize> {
            Some(match op {
                "=>" => 0,
                "<=>" => 1,
                "|" => 2,
                "&" => 3,
                "=" | "!=" => 5,
                "<" | "<=" | ">" | ">=" => 6,
                "+" | "-" => 7,
                "*" | "/" => 8,
                _ => return None,
            })
        }
        const NOT: usize = 4;
        let mut lhs = if min <= NOT && self.is_sym("!") {
            self.pos += 1;
            self.depth += 1;
            if self.depth > MAX_DEPTH {
                return self.fail("expression nested too deeply");
            }
            let e = self.binary(NOT);
            self.depth -= 1;
            Expr::Un("!", Box::new(e?))
        } else {
            self.unary()?
        };
        // Every operator of a chain deepens the (left-nested) tree by one;
        // count it against the nesting bound so that evaluation, which
        // recurses over the tree, stays shallow too.
        let mut added = 0;
        while let Some((op, level)) = match self.peek() {
            Some(Tok::Sym(s)) => level_of(s).filter(|&l| l >= min).map(|l| (*s, l)),
            _ => None,
        } {
            self.depth += 1;
            added += 1;
            if self.depth > MAX_DEPTH {
                return self.fail("expression nested too deeply");
            }
            self.pos += 1;
            let rhs = self.binary(level + 1)?;
            lhs = Expr::Bin(op, Box::new(lhs), Box::new(rhs));
        }
        self.depth -= added;
        Ok(lhs)
    }

    fn unary(&mut self) -> Result<Expr, Fail> {
        self.depth += 1;
        let r = self.unary_inner();
        self.depth -= 1;
        r
    }

    fn unary_inner(&mut self) -> Result<Expr, Fail> {
        if self.depth > MAX_DEPTH {
            return self.fail("expression nested too deeply");
        }
        if self.is_sym("-") {
            self.pos += 1;
            return Ok(Expr::Un("-", Box::new(self.unary()?)));
        }

        let (s, e) = self.here();
        match self.peek().cloned() {
            Some(Tok::Int(i)) => {
                self.pos += 1;
                Ok(Expr::Int(i))
            }
            Some(Tok::Real(r)) => {
                self.pos += 1;
                Ok(Expr::Real(r))
            }
            Some(Tok::Sym("(")) => {
                self.pos += 1;
                let x = self.expr()?;
                self.sym(")")?;
                Ok(x)
            }
            Some(Tok::Ident(name)) => {
                self.pos += 1;
                match name.as_str() {
                    "true" => Ok(Expr::Bool(true)),
                    "false" => Ok(Expr::Bool(false)),
                    "min" | "max" | "floor" | "ceil" if self.is_sym("(") => {
                        self.pos += 1;
                        let mut args = vec![self.expr()?];
                        while self.is_sym(",") {
                            self.pos += 1;
                            args.push(self.expr()?);
                        }
                        self.sym(")")?;
                        let unary = name == "floor" || name == "ceil";
                        if (unary && args.len() != 1) || (!unary && args.len() < 2) {
                            return Err((format!("wrong number of arguments to `{name}`"), s, e));
                        }
                        Ok(Expr::Call(name, args))
                    }
                    _ => Ok(Expr::Name(name, s, e)),
                }
            }
            _ => self.fail("expected an expression"),
        }
    }
}

struct Model {
    consts: Vec<(String, Expr, (usize, usize))>,
    formulas: Vec<(String, Expr)>,
    players: Vec<(String, Vec<PlayerItem>)>,
    modules: Vec<Module>,
    labels: Vec<(String, Expr)>,
}

fn parse_model(p: &mut Parser) -> Result<Model, Fail> {
    if !p.is_kw("csg") {
        return p
            .fail("expected `csg`: only PRISM-games concurrent stochastic games are read here");
    }
    p.pos += 1;
    let mut m = Model {
        consts: vec![],
        formulas: vec![],
        players: vec![],
        modules: vec![],
        labels: vec![],
    };
    while p.peek().is_some() {
        if p.is_kw("const") {
            p.pos += 1;
            if p.is_kw("int") || p.is_kw("bool") || p.is_kw("double") {
                p.pos += 1;
            }
            let (name, s, e) = p.ident()?;
            if !p.is_sym("=") {
                return Err((format!("constant `{name}` needs a value"), s, e));
            }
            p.pos += 1;
            let x = p.expr()?;
            p.sym(";")?;
            m.consts.push((name, x, (s, e)));
        } else if p.is_kw("formula") {
            p.pos += 1;
            let (name, _, _) = p.ident()?;
            p.sym("=")?;
            let x = p.expr()?;
            p.sym(";")?;
            m.formulas.push((name, x));
        } else if p.is_kw("label") {
            p.pos += 1;
            let name = match p.peek().cloned() {
                Some(Tok::Str(s)) => s,
                _ => return p.fail("expected a quoted label name"),
            };
            p.pos += 1;
            p.sym("=")?;
            let x = p.expr()?;
            p.sym(";")?;
            m.labels.push((name, x));
        } else if p.is_kw("player") {
            p.pos += 1;
            let (name, _, _) = p.ident()?;
            let mut items = vec![];
            loop {
                if p.is_sym("[") {
                    p.pos += 1;
                    let (a, s, e) = p.ident()?;
                    p.sym("]")?;
                    items.push((a, true, s, e));
                } else {
                    let (a, s, e) = p.ident()?;
                    items.push((a, false, s, e));
                }
                if p.is_sym(",") {
                    p.pos += 1;
                } else {
                    break;
                }
            }
            p.kw("endplayer")?;
            m.players.push((name, items));
        } else if p.is_kw("module") {
            p.pos += 1;
            let (name, _, _) = p.ident()?;
            let mut module = Module {
                name,
                vars: vec![],
                commands: vec![],
            };
            while !p.is_kw("endmodule") {
                if p.peek().is_none() {
                    return p.fail("expected `endmodule`");
                }
                if p.is_sym("[") {
                    module.commands.push(parse_command(p)?);
                } else {
                    module.vars.push(parse_var(p)?);
                }
            }
            p.pos += 1;
            m.modules.push(module);
        } else if p.is_kw("rewards") || p.is_kw("init") || p.is_kw("global") || p.is_kw("rename") {
            return p.fail("this construct is outside the supported csg subset");
        } else {
            return p.fail("expected `const`, `formula`, `player`, `module` or `label`");
        }
    }
    Ok(m)
}

fn parse_var(p: &mut Parser) -> Result<VarDecl, Fail> {
    let (name, s, e) = p.ident()?;
    p.sym(":")?;
    let (lo, hi) = if p.is_kw("bool") {
        p.pos += 1;
        (Expr::Int(0), Expr::Int(1))
    } else {
        p.sym("[")?;
        let lo = p.expr()?;
        p.sym("..")?;
        let hi = p.expr()?;
        p.sym("]")?;
        (lo, hi)
    };
    p.kw("init")?;
    let init = p.expr()?;
    p.sym(";")?;
    // Bounds are evaluated after constants are known; stash them as the
    // init's companions through a resolved pass.
    Ok(VarDecl {
        name,
        lo: 0,
        hi: 0,
        init: Expr::Bin(
            ",",
            Box::new(Expr::Bin(",", Box::new(lo), Box::new(hi))),
            Box::new(init),
        ),
        span: (s, e),
    })
}

fn parse_command(p: &mut Parser) -> Result<Command, Fail> {
    let (s, _) = p.here();
    p.sym("[")?;
    let mut labels = vec![];
    while !p.is_sym("]") {
        labels.push(p.ident()?.0);
        if p.is_sym(",") {
            p.pos += 1;
        }
    }
    p.pos += 1;
    let (_, e) = p.here();
    if labels.is_empty() {
        return Err((
            "commands of a csg need an action label (players choose actions)".into(),
            s,
            e,
        ));
    }
    let guard = p.expr()?;
    p.sym("->")?;
    let mut updates = vec![];
    loop {
        // `p : u` or a bare `u` (probability 1).
        let save = p.pos;
        // An assignment starts `( name '`; anything else is a probability.
        let assignment_next = p.is_sym("(")
            && matches!(p.toks.get(p.pos + 1).map(|t| &t.tok), Some(Tok::Ident(_)))
            && matches!(p.toks.get(p.pos + 2).map(|t| &t.tok), Some(Tok::Sym("'")));
        let prob = if assignment_next || p.is_kw("true") {
            Expr::Real(1.0)
        } else {
            let x = p.expr()?;
            if p.is_sym(":") {
                p.pos += 1;
                x
            } else {
                p.pos = save;
                return p.fail("expected `probability : update`");
            }
        };
        let mut assigns = vec![];
        if p.is_kw("true") {
            p.pos += 1;
        } else {
            loop {
                p.sym("(")?;
                let (v, vs, ve) = p.ident()?;
                p.sym("'")?;
                p.sym("=")?;
                let x = p.expr()?;
                p.sym(")")?;
                assigns.push((v, x, vs, ve));
                if p.is_sym("&") {
                    p.pos += 1;
                } else {
                    break;
                }
            }
        }
        updates.push((prob, assigns));
        if p.is_sym("+") {
            p.pos += 1;
        } else {
            break;
        }
    }
    p.sym(";")?;
    Ok(Command {
        labels,
        guard,
        updates,
        span: (s, e),
    })
}

struct Names {
    consts: HashMap<String, Value>,
    formulas: HashMap<String, Expr>,
    vars: HashMap<String, usize>,
}

fn resolve(e: &Expr, names: &Names, depth: usize) -> Result<Expr, Fail> {
    // Formulas are inlined; bounding their nesting (and each expression's
    // nesting by MAX_DEPTH) bounds the evaluator's recursion.
    if depth > 16 {
        return Err(("formulas nest too deeply (cyclic definition?)".into(), 0, 0));
    }
    let r = |x: &Expr| resolve(x, names, depth);
    Ok(match e {
        Expr::Name(n, s, en) => {
            if let Some(v) = names.vars.get(n) {
                Expr::Var(*v)
            } else if let Some(v) = names.consts.get(n) {
                match v {
                    Value::Int(i) => Expr::Int(*i),
                    Value::Bool(b) => Expr::Bool(*b),
                    Value::Real(x) => Expr::Real(*x),
                }
            } else if let Some(f) = names.formulas.get(n) {
                resolve(f, names, depth + 1)?
            } else {
                return Err((format!("undefined name `{n}`"), *s, *en));
            }
        }
        Expr::Un(op, a) => Expr::Un(op, Box::new(r(a)?)),
        Expr::Bin(op, a, b) => Expr::Bin(op, Box::new(r(a)?), Box::new(r(b)?)),
        Expr::Ite(c, a, b) => Expr::Ite(Box::new(r(c)?), Box::new(r(a)?), Box::new(r(b)?)),
        Expr::Call(f, args) => Expr::Call(f.clone(), args.iter().map(r).collect::<Result<_, _>>()?),
        other => other.clone(),
    })
}

/// Parses and explores a PRISM-games `csg` model; `name` is the file name
/// for diagnostics.
pub fn parse(name: &str, text: &str) -> Result<Game, MultiError> {
    parse_with(name, text, MAX_STATES)
}

/// [`parse`] with a state cap (`shieldc multi --max-states`; at most
/// [`MAX_STATES`]).
pub fn parse_with(name: &str, text: &str, max_states: usize) -> Result<Game, MultiError> {
    build(text, max_states.min(MAX_STATES)).map_err(|(message, s, e)| {
        MultiError::Csg(Box::new(CsgError {
            message,
            src: NamedSource::new(name, text.to_string()),
            span: SourceSpan::from((s.min(text.len()), e.saturating_sub(s))),
        }))
    })
}

fn build(text: &str, max_states: usize) -> Result<Game, Fail> {
    let toks = lex(text)?;
    let mut p = Parser {
        toks,
        pos: 0,
        end: text.len(),
        depth: 0,
    };
    let mut m = parse_model(&mut p)?;

    let mut names = Names {
        consts: HashMap::new(),
        formulas: HashMap::new(),
        vars: HashMap::new(),
    };
    for (n, x, (s, e)) in &m.consts {
        let v = eval(&resolve(x, &names, 0)?, &[]).map_err(|msg| (msg, *s, *e))?;
        names.consts.insert(n.clone(), v);
    }
    for (n, x) in &m.formulas {
        names.formulas.insert(n.clone(), x.clone());
    }
    // Variables: bounds and initial values.
    let mut init = vec![];
    let mut var_names = vec![];
    for module in &mut m.modules {
        for v in &mut module.vars {
            let Expr::Bin(_, bounds, ini) = &v.init else {
                return Err(("internal: variable layout".into(), v.span.0, v.span.1));
            };
            let Expr::Bin(_, lo, hi) = bounds.as_ref() else {
                return Err(("internal: variable layout".into(), v.span.0, v.span.1));
            };
            let ev = |x: &Expr| -> Result<i64, Fail> {
                let (s, e) = v.span;
                eval(&resolve(x, &names, 0)?, &[])
                    .and_then(|val| match val {
                        Value::Bool(b) => Ok(b as i64),
                        other => other.int(),
                    })
                    .map_err(|msg| (format!("variable `{}`: {msg}", v.name), s, e))
            };
            v.lo = ev(lo)?;
            v.hi = ev(hi)?;
            let i0 = ev(ini)?;
            if v.lo > v.hi || !(v.lo..=v.hi).contains(&i0) {
                return Err((
                    format!(
                        "variable `{}`: empty range or initial value out of range",
                        v.name
                    ),
                    v.span.0,
                    v.span.1,
                ));
            }
            if names.vars.insert(v.name.clone(), init.len()).is_some() {
                return Err((
                    format!("variable `{}` declared twice", v.name),
                    v.span.0,
                    v.span.1,
                ));
            }
            init.push(i0);
            var_names.push((v.name.clone(), v.lo, v.hi));
        }
    }

    // Players and their actions.
    let mut owner: HashMap<String, usize> = HashMap::new();
    let mut agents: Vec<Agent> = vec![];
    if m.players.is_empty() {
        return Err(("a csg needs `player … endplayer` blocks".into(), 0, 0));
    }
    for (pi, (pname, items)) in m.players.iter().enumerate() {
        let mut actions: Vec<String> = vec![];
        for (item, is_action, s, e) in items {
            let new: Vec<String> = if *is_action {
                vec![item.clone()]
            } else {
                let module = m
                    .modules
                    .iter()
                    .find(|md| &md.name == item)
                    .ok_or_else(|| (format!("`{item}` is not a module"), *s, *e))?;
                let mut acts = vec![];
                for c in &module.commands {
                    for l in &c.labels {
                        if !acts.contains(l) && !owner.contains_key(l) {
                            acts.push(l.clone());
                        }
                    }
                }
                // A module's multi-action commands also name the other
                // players' actions: a player owns its module's actions
                // unless another player lists them explicitly.
                acts.retain(|a| {
                    !m.players.iter().enumerate().any(|(pj, (_, its))| {
                        pj != pi && its.iter().any(|(x, ia, _, _)| *ia && x == a)
                    })
                });
                acts
            };
            for a in new {
                if let Some(&other) = owner.get(&a) {
                    if other != pi {
                        return Err((format!("action `{a}` belongs to two players"), *s, *e));
                    }
                    continue;
                }
                owner.insert(a.clone(), pi);
                actions.push(a);
            }
        }
        if actions.is_empty() || actions.len() > MAX_AGENT_ACTIONS {
            return Err((
                format!(
                    "player `{pname}` has {} actions (1 to {MAX_AGENT_ACTIONS})",
                    actions.len()
                ),
                0,
                0,
            ));
        }
        agents.push(Agent {
            name: pname.clone(),
            actions,
        });
    }

    // Resolve commands: labels to (player, action) pairs.
    struct RCommand {
        module: usize,
        labels: Vec<(usize, u8)>,
        guard: Expr,
        updates: Vec<(Expr, Vec<(usize, Expr)>)>,
        span: (usize, usize),
    }
    let mut commands = vec![];
    for (mi, module) in m.modules.iter().enumerate() {
        for c in &module.commands {
            let mut labels = vec![];
            for l in &c.labels {
                let &pl = owner.get(l).ok_or_else(|| {
                    (
                        format!("action `{l}` belongs to no player"),
                        c.span.0,
                        c.span.1,
                    )
                })?;
                if labels.iter().any(|&(q, _)| q == pl) {
                    return Err((
                        format!(
                            "a command names two actions of player `{}`",
                            agents[pl].name
                        ),
                        c.span.0,
                        c.span.1,
                    ));
                }
                let a = agents[pl].actions.iter().position(|x| x == l).unwrap_or(0) as u8;
                labels.push((pl, a));
            }
            let mut updates = vec![];
            for (prob, assigns) in &c.updates {
                let mut ra = vec![];
                for (v, x, s, e) in assigns {
                    let &vi = names
                        .vars
                        .get(v)
                        .ok_or_else(|| (format!("`{v}` is not a variable"), *s, *e))?;
                    if !module.vars.iter().any(|d| &d.name == v) {
                        return Err((
                            format!("module `{}` cannot assign `{v}`", module.name),
                            *s,
                            *e,
                        ));
                    }
                    ra.push((vi, resolve(x, &names, 0)?));
                }
                updates.push((resolve(prob, &names, 0)?, ra));
            }
            commands.push(RCommand {
                module: mi,
                labels,
                guard: resolve(&c.guard, &names, 0)?,
                updates,
                span: c.span,
            });
        }
    }
    let mut labels = vec![];
    for (n, x) in &m.labels {
        labels.push((n.clone(), resolve(x, &names, 0)?));
    }

    // Explore.
    let n_agents = agents.len();
    let n_modules = m.modules.len();
    let mut index: HashMap<Vec<i64>, u32> = HashMap::new();
    let mut states: Vec<Vec<i64>> = vec![init.clone()];
    index.insert(init, 0);
    let mut rows: Vec<Row> = vec![];
    let mut queue = VecDeque::from([0u32]);
    let err_at = |msg: String, span: (usize, usize)| (msg, span.0, span.1);
    while let Some(si) = queue.pop_front() {
        let st = states[si as usize].clone();
        let mut enabled_cmds = vec![];
        for (ci, c) in commands.iter().enumerate() {
            if eval(&c.guard, &st)
                .and_then(Value::bool)
                .map_err(|e| err_at(e, c.span))?
            {
                enabled_cmds.push(ci);
            }
        }
        let mut enabled = vec![0u32; n_agents];
        for &ci in &enabled_cmds {
            for &(pl, a) in &commands[ci].labels {
                enabled[pl] |= 1 << a;
            }
        }
        if let Some(pl) = enabled.iter().position(|&m| m == 0) {
            return Err((
                format!(
                    "player `{}` has no enabled action in state {}",
                    agents[pl].name,
                    show_state(&var_names, &st)
                ),
                0,
                0,
            ));
        }
        let mut dists = vec![];
        for joint in super::game::joint_actions(&enabled) {
            // The firing command of each module.
            let mut firing: Vec<Option<usize>> = vec![None; n_modules];
            for &ci in &enabled_cmds {
                let c = &commands[ci];
                if c.labels.iter().all(|&(pl, a)| joint[pl] == a) {
                    if firing[c.module].is_some() {
                        return Err(err_at(
                            format!(
                                "module `{}` has two commands for one joint action in state {}",
                                m.modules[c.module].name,
                                show_state(&var_names, &st)
                            ),
                            c.span,
                        ));
                    }
                    firing[c.module] = Some(ci);
                }
            }
            let mut dist: Vec<(Vec<i64>, f64)> = vec![(st.clone(), 1.0)];
            for ci in firing.into_iter().flatten() {
                let c = &commands[ci];
                let mut next = vec![];
                let mut total = 0.0;
                for (prob, assigns) in &c.updates {
                    let pr = eval(prob, &st)
                        .and_then(Value::real)
                        .map_err(|e| err_at(e, c.span))?;
                    if !(0.0..=1.0 + 1e-12).contains(&pr) {
                        return Err(err_at(format!("probability {pr} outside [0, 1]"), c.span));
                    }
                    total += pr;
                    if pr == 0.0 {
                        continue;
                    }
                    let mut vals = vec![];
                    for (vi, x) in assigns {
                        let v = eval(x, &st)
                            .and_then(|v| match v {
                                Value::Bool(b) => Ok(b as i64),
                                o => o.int(),
                            })
                            .map_err(|e| err_at(e, c.span))?;
                        let (vn, lo, hi) = &var_names[*vi];
                        if !(*lo..=*hi).contains(&v) {
                            return Err(err_at(
                                format!(
                                    "`{vn}` would become {v}, outside [{lo}..{hi}], in state {}",
                                    show_state(&var_names, &st)
                                ),
                                c.span,
                            ));
                        }
                        vals.push((*vi, v));
                    }
                    for (base, bp) in &dist {
                        let mut t = base.clone();
                        for &(vi, v) in &vals {
                            t[vi] = v;
                        }
                        next.push((t, bp * pr));
                    }
                }
                if !crate::model::distribution::sums_to_one(total) {
                    return Err(err_at(
                        format!(
                            "probabilities sum to {total} in state {}",
                            show_state(&var_names, &st)
                        ),
                        c.span,
                    ));
                }
                dist = next;
            }
            let mut out = vec![];
            for (t, pr) in dist {
                let id = match index.get(&t) {
                    Some(&id) => id,
                    None => {
                        let id = states.len() as u32;
                        if states.len() >= max_states {
                            return Err((
                                format!(
                                    "more than {max_states} states (raise the cap with \
                                     `--max-states N`, at most {MAX_STATES})"
                                ),
                                0,
                                0,
                            ));
                        }
                        index.insert(t.clone(), id);
                        states.push(t);
                        queue.push_back(id);
                        id
                    }
                };
                out.push((id, pr));
            }
            dists.push(out);
        }
        rows.push((enabled, dists));
    }
    // Rows were produced in BFS order, which is the id order.
    let n = states.len() as u32;
    let mut b = GameBuilder::new(agents, n);
    for (enabled, dists) in &rows {
        let mut it = dists.iter();
        b.state(enabled, |_| Ok(it.next().cloned().unwrap_or_default()))
            .map_err(|e| (e.to_string(), 0, 0))?;
    }
    for (lname, x) in &labels {
        let mut member = vec![false; n as usize];
        for (i, st) in states.iter().enumerate() {
            member[i] = eval(x, st)
                .and_then(Value::bool)
                .map_err(|e| (format!("label \"{lname}\": {e}"), 0, 0))?;
        }
        b.label(lname, |s| member[s as usize]);
    }
    b.initial(vec![0]);
    b.state_names(states.iter().map(|st| show_state(&var_names, st)).collect());
    // The variables a table's encoder reads; a game whose values leave
    // `i32` keeps only the state index.
    let values: Option<Vec<i32>> = states
        .iter()
        .flat_map(|st| st.iter().map(|&x| i32::try_from(x).ok()))
        .collect();
    if let Some(values) = values {
        b.valuations(crate::model::Valuations {
            names: var_names.iter().map(|(n, _, _)| n.clone()).collect(),
            values,
        });
    }
    b.finish().map_err(|e| (e.to_string(), 0, 0))
}

fn show_state(vars: &[(String, i64, i64)], st: &[i64]) -> String {
    let parts: Vec<String> = vars
        .iter()
        .zip(st)
        .map(|((n, _, _), v)| format!("{n}={v}"))
        .collect();
    format!("({})", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    const COORD: &str = r#"
csg
player a  ma endplayer
player b  mb endplayer
module ma
  [aL] true -> true;
  [aR] true -> true;
endmodule
module mb
  [bL] true -> true;
  [bR] true -> true;
endmodule
module road
  s : [0..3] init 0;
  [aL,bL] s=0 -> (s'=1);
  [aR,bR] s=0 -> (s'=2);
  [aL,bR] s=0 -> (s'=3);
  [aR,bL] s=0 -> 0.5:(s'=3) + 0.5:(s'=0);
  [aL] s=1 | s=2 -> (s'=0);
  [aR] s=1 | s=2 -> (s'=0);
endmodule
label "crash" = s=3;
"#;

    #[test]
    fn reads_players_actions_and_joint_commands() {
        let g = parse("coord.prism", COORD).unwrap();
        assert_eq!(g.agents[0].actions, vec!["aL", "aR"]);
        assert_eq!(g.agents[1].actions, vec!["bL", "bR"]);
        assert_eq!(g.num_states, 4);
        let names = g.state_names.clone().unwrap();
        let crash = names.iter().position(|n| n == "(s=3)").unwrap() as u32;
        for s in 0..4 {
            assert_eq!(g.label("crash").unwrap().contains(s), s == crash);
        }
        // (aR, bL) in s=0: crash or back, one half each.
        let c = crate::multi::certificate::find_choice(&g, 0, &[1, 0]).unwrap();
        let mut d: Vec<(u32, f64)> = g.transitions(c).map(|t| (g.succ[t], g.prob[t])).collect();
        d.sort_by_key(|x| x.0);
        assert_eq!(d, vec![(0, 0.5), (crash, 0.5)]);
        g.validate().unwrap();
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        let text = format!(
            "csg\nconst int X = {}1{};",
            "(".repeat(100_000),
            ")".repeat(100_000)
        );
        match parse("deep.prism", &text) {
            Err(MultiError::Csg(e)) => assert!(e.message.contains("too deeply"), "{}", e.message),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn errors_point_at_the_source() {
        let bad = COORD.replace("s : [0..3] init 0;", "s : [0..2] init 0;");
        match parse("coord.prism", &bad) {
            Err(MultiError::Csg(e)) => {
                assert!(e.message.contains("outside [0..2]"), "{}", e.message)
            }
            other => panic!("{other:?}"),
        }
        match parse(
            "x.prism",
            "csg\nplayer p m endplayer\nmodule m x : [0..1] init 0; [a] x=0 -> (y'=1); endmodule",
        ) {
            Err(MultiError::Csg(e)) => {
                assert!(e.message.contains("not a variable"), "{}", e.message)
            }
            other => panic!("{other:?}"),
        }
    }
}
