//! The PRISM language: lexer, parser, compiler and explorer.
//!
//! One front end for every PRISM reader: MDPs and DTMCs go through
//! [`compile::compile`] and [`explore`]; PRISM-games `csg` models are
//! parsed by the same parser into the same tree, compiled by
//! [`compile::compile_game`], and expanded into games by `multi::csg`.
//! [`compile::compile`] refuses the `csg`-only constructs with their spans.
//!
//! `load_str` runs the whole pipeline; [`parse`] and [`Program`] give access
//! to the stages, e.g. to turn an atomic proposition such as `"x=3"` into a
//! state label with [`Program::label`].
//!
//! How choices map to action names: every enabled unlabelled command
//! (`[] ...`) of a module is one choice with action `""` (index 0 of
//! [`Mdp::action_names`]); every combination of one enabled command per
//! module that has action `a` in its alphabet is one choice with action
//! `a`. Several choices of a state can therefore share an action name
//! (two enabled `[]` commands, or two enabled `[a]` commands of one
//! module). A DTMC has one choice per state, named `""`.

pub mod ast;
pub mod compile;
pub mod explore;
pub mod expr;
pub(crate) mod kernel;
pub mod lexer;
pub mod parser;

pub use compile::{Program, Value};

use crate::model::error::{source, ModelError, Source};
use crate::model::mdp::{Label, Mdp};
use crate::model::LoadOptions;

/// Parses PRISM source text; `name` is the file name used in diagnostics.
pub fn parse(name: &str, text: &str) -> Result<(ast::ModelFile, Source), ModelError> {
    let src = source(name, text);
    match parser::parse_model(text) {
        Ok(f) => Ok((f, src)),
        Err(e) => Err(ModelError::Syntax {
            message: e.message,
            src,
            span: e.span.source_span(),
        }),
    }
}

/// Parses and compiles PRISM source text with the `--const` values.
pub fn compile_str(
    name: &str,
    text: &str,
    consts: &[(String, String)],
) -> Result<Program, ModelError> {
    let (file, src) = parse(name, text)?;
    compile::compile(&file, src, consts)
}

/// Reads a PRISM model from source text and explores it.
pub fn load_str(name: &str, text: &str, options: &LoadOptions) -> Result<Mdp, ModelError> {
    let prog = compile_str(name, text, &options.consts)?;
    prog.explore(options)
}

impl Program {
    /// Explores the state space from the initial states.
    pub fn explore(&self, options: &LoadOptions) -> Result<Mdp, ModelError> {
        explore::explore(self, options)
    }

    /// The number of valuations the variables' declared ranges allow (the
    /// product of their sizes), an upper bound of the reachable states.
    pub fn declared_valuations(&self) -> f64 {
        self.vars
            .iter()
            .map(|v| (v.high - v.low + 1) as f64)
            .product()
    }

    /// Evaluates the PRISM boolean expression `expr` (over the model's
    /// variables, constants and formulas) on every state of `mdp`, which
    /// must have been explored from this program, and returns it as a label
    /// called `name`. Errors point into `expr`.
    pub fn label(&self, mdp: &Mdp, name: &str, expr: &str) -> Result<Label, ModelError> {
        let src = source(&format!("<{name}>"), expr);
        let e = parser::parse_expression(expr).map_err(|e| ModelError::Syntax {
            message: e.message,
            src: src.clone(),
            span: e.span.source_span(),
        })?;
        let mut c = compile::Compiler::for_predicates(self, src.clone());
        let pred = c.bool_expr(&e, "a state predicate")?;
        let same_vars = mdp.valuations.as_ref().is_some_and(|v| {
            v.names.len() == self.vars.len()
                && v.names.iter().zip(&self.vars).all(|(a, b)| *a == b.name)
        });
        if !same_vars {
            return Err(ModelError::Invalid {
                message: "the model was not explored from this program (its variables differ)"
                    .into(),
                src,
                span: e.span.source_span(),
            });
        }
        let bits = explore::predicate_bits(&src, &pred, mdp, e.span)?;
        Ok(Label {
            name: name.to_string(),
            bits,
        })
    }
}
