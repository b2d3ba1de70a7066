//! Declarations: the model type, constants, formulas, labels, players,
//! modules (written out or renamed), commands, updates and reward
//! structures.

use super::{ParseError, Parser};
use crate::model::prism::ast::*;
use crate::model::prism::lexer::Tok;

impl Parser {
    pub(super) fn model(mut self) -> Result<ModelFile, ParseError> {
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
                "csg" => {
                    self.bump();
                    ModelType::Csg
                }
                "ctmc" | "stochastic" | "pta" | "smg" | "pomdp" | "popta" | "ctmdp" | "ma" => {
                    return Err(ParseError {
                        message: format!(
                            "model type `{s}` is not supported (only `mdp`, `dtmc` and, \
                             for `shieldc multi`, `csg`)"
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
            players: Vec::new(),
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
                "player" => {
                    let p = self.player()?;
                    file.players.push(p);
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

    /// `player name item, … endplayer`; an item is a module name or an
    /// action `[a]`.
    fn player(&mut self) -> Result<PlayerDecl, ParseError> {
        let start = self.expect_kw("player")?;
        let name = self.ident()?;
        let mut items = Vec::new();
        loop {
            if self.eat_punct("[") {
                items.push(PlayerItem::Action(self.ident()?));
                self.expect_punct("]")?;
            } else {
                items.push(PlayerItem::Module(self.ident()?));
            }
            if !self.eat_punct(",") {
                break;
            }
        }
        let end = self.expect_kw("endplayer")?;
        Ok(PlayerDecl {
            name,
            items,
            span: start.to(end),
        })
    }

    /// An action label `[]`, `[a]` or `[a1, a2, …]` (the last only means
    /// something in a `csg`), with its span.
    fn action_label(&mut self) -> Result<(Vec<Ident>, Span), ParseError> {
        let start = self.expect_punct("[")?;
        let mut actions = Vec::new();
        if !self.is_punct("]") {
            actions.push(self.ident()?);
            while self.eat_punct(",") {
                actions.push(self.ident()?);
            }
        }
        let end = self.expect_punct("]")?;
        Ok((actions, start.to(end)))
    }

    fn command(&mut self) -> Result<Command, ParseError> {
        let start = self.span();
        let (actions, label_span) = self.action_label()?;
        let guard = self.expr()?;
        self.expect_punct("->")?;
        let mut updates = vec![self.update()?];
        while self.eat_punct("+") {
            updates.push(self.update()?);
        }
        let end = self.expect_punct(";")?;
        Ok(Command {
            actions,
            label_span,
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
            if self.is_punct("[") {
                self.action_label()?;
            }
            self.expr()?;
            self.expect_punct(":")?;
            self.expr()?;
            self.expect_punct(";")?;
        }
    }
}
