//! Recursive-descent parser for the PRISM language subset described in
//! `docs/model-formats.md`, and the PRISM-games `csg` additions described
//! in `docs/multi-agent.md` (the `csg` model type, `player … endplayer`
//! blocks and commands labelled with several actions `[a1, a2]`).
//!
//! One parser for every PRISM reader: the MDP/DTMC compiler
//! ([`super::compile::compile`]) refuses the `csg`-only constructs with a
//! spanned diagnostic, the game reader (`multi::csg`) accepts them.
//!
//! The grammar is split by concept: this module holds the token cursor
//! shared by both halves, `decl` the declarations (constants, formulas,
//! labels, players, modules, commands, updates, rewards) and `expr` the
//! expressions. Operator precedence follows PRISM's grammar, lowest first:
//! `? :`, `=>`, `<=>`, `|`, `&`, `!`, `= !=`, `< <= > >=`, `+ -`, `* /`,
//! unary `-`. `? :` associates to the right, the others to the left.

mod decl;
mod expr;

use super::ast::*;
use super::lexer::{is_keyword, lex, Tok, Token};

/// A syntax error: a message and where.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// What is wrong.
    pub message: String,
    /// Where.
    pub span: Span,
}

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
            Tok::Ident(name) if !is_keyword(&name) => {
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
    fn csg_players_and_multi_action_labels() {
        let src = "csg\nplayer p1 m1, [c] endplayer\nplayer p2 m2 endplayer\n\
                   module m1 x : bool init false; [a, b] !x -> (x' = true); [] x -> true; endmodule\n\
                   rewards \"r\" [a, b] true : 1; endrewards\n";
        let m = parse_model(src).unwrap();
        assert_eq!(m.model_type, ModelType::Csg);
        assert_eq!(
            &src[m.type_span.start as usize..m.type_span.end as usize],
            "csg"
        );
        assert_eq!(m.players.len(), 2);
        let p = &m.players[0];
        assert_eq!(p.name.name, "p1");
        assert!(matches!(&p.items[0], PlayerItem::Module(i) if i.name == "m1"));
        assert!(matches!(&p.items[1], PlayerItem::Action(i) if i.name == "c"));
        assert!(src[p.span.start as usize..p.span.end as usize].ends_with("endplayer"));
        let ModuleDef::Full(m1) = &m.modules[0] else {
            panic!()
        };
        let names: Vec<&str> = m1.commands[0]
            .actions
            .iter()
            .map(|a| a.name.as_str())
            .collect();
        assert_eq!(names, ["a", "b"]);
        let l = m1.commands[0].label_span;
        assert_eq!(&src[l.start as usize..l.end as usize], "[a, b]");
        assert!(m1.commands[1].actions.is_empty());
        // The csg words are keywords; a player block needs a module or an action.
        assert!(parse_model("mdp module m csg : bool; endmodule").is_err());
        assert!(parse_model("csg player p endplayer").is_err());
        assert!(parse_model("csg module m [a,] true -> true; endmodule").is_err());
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
