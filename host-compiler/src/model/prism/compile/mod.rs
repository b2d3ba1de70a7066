//! From the syntax tree to an executable [`Program`]: constants evaluated,
//! formulas expanded, renamed modules instantiated, variables laid out in
//! the packed state, and expressions compiled to typed trees.
//!
//! Split by concept: this module holds the compiled forms, the entry points
//! ([`compile`] for MDPs and DTMCs, [`compile_game`] for PRISM-games `csg`
//! models) and the compiler's state; `typing` compiles expressions;
//! `program` lays out variables, compiles commands and labels, and
//! instantiates renamed modules.

mod program;
mod typing;

use std::collections::HashMap;

use super::ast::*;
use super::expr::{BExpr, DExpr, EvalError, EvalErrorKind, IExpr, VarRef};
use crate::model::error::{ModelError, Source};

/// A constant's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// An integer.
    Int(i64),
    /// A real.
    Double(f64),
    /// A boolean.
    Bool(bool),
}

/// A state variable after layout.
#[derive(Debug, Clone)]
pub struct VarInfo {
    /// The variable's name.
    pub name: String,
    /// Low bound (0 for booleans).
    pub low: i64,
    /// High bound (1 for booleans).
    pub high: i64,
    /// Whether it is a boolean.
    pub is_bool: bool,
    /// Where it lives in the packed state.
    pub vref: VarRef,
    /// Owning module (`None` for globals).
    pub module: Option<u32>,
    /// Initial value (`None` when an `init ... endinit` block is used).
    pub init: Option<i64>,
    /// The declaration.
    pub span: Span,
}

/// The value an assignment writes.
#[derive(Debug, Clone)]
pub enum AssignValue {
    /// To an integer variable.
    Int(IExpr),
    /// To a boolean variable.
    Bool(BExpr),
}

/// A compiled assignment `var' = value`.
#[derive(Debug, Clone)]
pub struct CAssign {
    /// Index of the variable written.
    pub var: u32,
    /// The new value.
    pub value: AssignValue,
    /// The assignment in the source.
    pub span: Span,
}

/// A compiled update `prob : assignments` or `[lo, hi] : assignments`.
#[derive(Debug, Clone)]
pub struct CUpdate {
    /// Its probability (the lower bound of an interval update).
    pub prob: DExpr,
    /// The upper bound of an interval update.
    pub upper: Option<DExpr>,
    /// Its assignments.
    pub assigns: Vec<CAssign>,
}

/// A compiled guarded command.
#[derive(Debug, Clone)]
pub struct CCommand {
    /// Index of the module it belongs to.
    pub module: u32,
    /// Its action labels after renaming (none for `[]`; several only in a
    /// `csg`, where the command fires when all of them are chosen).
    pub actions: Vec<Ident>,
    /// Its guard.
    pub guard: BExpr,
    /// Its updates.
    pub updates: Vec<CUpdate>,
    /// The command in the source.
    pub span: Span,
}

/// How the initial states are given.
#[derive(Debug, Clone)]
pub enum InitSpec {
    /// From the variables' `init` values (or their defaults).
    Values,
    /// By an `init ... endinit` predicate.
    Predicate(BExpr),
}

/// A PRISM model ready for exploration.
#[derive(Debug, Clone)]
pub struct Program {
    /// `mdp`, `dtmc` or (from [`compile_game`]) `csg`.
    pub model_type: ModelType,
    /// The source file.
    pub src: Source,
    /// Span of the model type keyword.
    pub type_span: Span,
    /// Variables: globals first, then each module's in order.
    pub vars: Vec<VarInfo>,
    /// 64-bit words per packed state.
    pub words: usize,
    /// Module names in order (after renaming).
    pub modules: Vec<String>,
    /// All commands.
    pub commands: Vec<CCommand>,
    /// Unlabelled commands (each is a choice on its own), in module order.
    pub unlabelled: Vec<u32>,
    /// Names of the synchronising actions, in order of first appearance.
    pub actions: Vec<String>,
    /// Per action: for each module having it in its alphabet, its commands
    /// with that action.
    pub sync: Vec<Vec<Vec<u32>>>,
    /// Labels in declaration order.
    pub labels: Vec<(String, BExpr)>,
    /// How initial states are given.
    pub init: InitSpec,
    /// Span of the `init` block (or the type keyword).
    pub init_span: Span,
    /// The values of all constants (for later predicates).
    pub consts: HashMap<String, Value>,
    /// Formulas (for later predicates).
    pub formulas: HashMap<String, Expr>,
}

/// Typed compiled expression.
enum Typed {
    I(IExpr),
    D(DExpr),
    B(BExpr),
}

impl Typed {
    fn name(&self) -> &'static str {
        match self {
            Typed::I(_) => "int",
            Typed::D(_) => "double",
            Typed::B(_) => "bool",
        }
    }
}

/// Compiles a parsed file with the `--const` values `consts`.
pub fn compile(
    file: &ModelFile,
    src: Source,
    consts: &[(String, String)],
) -> Result<Program, ModelError> {
    if file.modules.is_empty() {
        // An empty file would otherwise be one state without choices, and
        // with `--fix-deadlocks` a "model" that compiles to a shield of
        // nothing.
        return Err(ModelError::Invalid {
            message: "the model has no module: a PRISM model needs at least one \
                      `module … endmodule`"
                .into(),
            src,
            span: file.type_span.source_span(),
        });
    }
    refuse_game_constructs(file, &src)?;
    compile_checked(file, src, consts)
}

/// Compiles a parsed PRISM-games `csg` file with the `--const` values
/// `consts`: as [`compile`], with `player` blocks and commands labelled
/// with several actions allowed, and refusing what the game semantics of
/// `multi::csg` does not define (unlabelled commands, global variables,
/// `init … endinit`). The players are left to the game reader, which
/// reads them from `file`.
pub fn compile_game(
    file: &ModelFile,
    src: Source,
    consts: &[(String, String)],
) -> Result<Program, ModelError> {
    let invalid = |message: &str, span: Span| ModelError::Invalid {
        message: message.to_string(),
        src: src.clone(),
        span: span.source_span(),
    };
    if file.model_type != ModelType::Csg {
        return Err(invalid(
            "expected `csg`: only PRISM-games concurrent stochastic games are read here",
            file.type_span,
        ));
    }
    if let Some(g) = file.globals.first() {
        return Err(invalid(
            "global variables are not supported in a `csg` (each variable belongs to a module)",
            g.span,
        ));
    }
    if let Some(e) = &file.init {
        return Err(invalid(
            "`init … endinit` is not supported in a `csg` (the game starts from the variables' initial values)",
            e.span,
        ));
    }
    for def in &file.modules {
        if let ModuleDef::Full(m) = def {
            if let Some(c) = m.commands.iter().find(|c| c.actions.is_empty()) {
                return Err(invalid(
                    "commands of a csg need an action label (players choose actions)",
                    c.label_span,
                ));
            }
        }
    }
    compile_checked(file, src, consts)
}

/// Refuses, with their spans, the PRISM-games constructs an MDP or DTMC
/// cannot mean: the `csg` type, `player` blocks and commands labelled
/// with several actions.
fn refuse_game_constructs(file: &ModelFile, src: &Source) -> Result<(), ModelError> {
    let invalid = |message: String, span: Span| ModelError::Invalid {
        message,
        src: src.clone(),
        span: span.source_span(),
    };
    if file.model_type == ModelType::Csg {
        return Err(invalid(
            "this is a PRISM-games `csg` (a concurrent stochastic game): read it with \
             `shieldc multi compile` / `multi check`"
                .into(),
            file.type_span,
        ));
    }
    if let Some(p) = file.players.first() {
        return Err(invalid(
            format!(
                "`player {} … endplayer` blocks belong to PRISM-games `csg` models, not to an MDP or DTMC",
                p.name.name
            ),
            p.span,
        ));
    }
    for def in &file.modules {
        if let ModuleDef::Full(m) = def {
            if let Some(c) = m.commands.iter().find(|c| c.actions.len() > 1) {
                return Err(invalid(
                    "a command labelled with several actions `[a1, a2]` needs a PRISM-games \
                     `csg` model"
                        .into(),
                    c.label_span,
                ));
            }
        }
    }
    Ok(())
}

/// The compilation shared by [`compile`] and [`compile_game`].
fn compile_checked(
    file: &ModelFile,
    src: Source,
    consts: &[(String, String)],
) -> Result<Program, ModelError> {
    let mut c = Compiler::new(file, src);
    c.set_command_line_constants(consts)?;
    c.check_unique_names()?;
    c.program()
}

/// At most this many nodes in one expression once the formulas it names
/// are substituted. Formulas are expanded by copying, so a chain of
/// formulas that each use the previous one twice doubles the size at every
/// step (`formula g1 = g0 + g0; formula g2 = g1 + g1; …`): 24 steps make one
/// guard of 1.7·10^7 nodes, which would take minutes and gigabytes to build
/// and evaluate. Past this budget the model is refused (exit 2) with the
/// expression's span.
pub const MAX_EXPANDED_NODES: u64 = 1 << 20;

/// Expression compiler state.
pub(crate) struct Compiler<'a> {
    file: Option<&'a ModelFile>,
    pub(crate) src: Source,
    const_decls: HashMap<String, &'a ConstDecl>,
    overrides: HashMap<String, Value>,
    pub(crate) const_values: HashMap<String, Value>,
    evaluating: Vec<String>,
    pub(crate) formulas: HashMap<String, Expr>,
    expanding: Vec<String>,
    /// Nesting depth of [`Compiler::expr`] calls (0: outside an expression).
    expr_depth: u32,
    /// Nodes of the current top-level expression visited so far, formulas
    /// expanded ([`MAX_EXPANDED_NODES`]).
    expr_nodes: u64,
    /// The span of the current top-level expression.
    expr_root: Span,
    /// Variables in scope (name → index), with their refs.
    pub(crate) var_index: HashMap<String, u32>,
    pub(crate) var_refs: Vec<(VarRef, bool)>,
}

impl<'a> Compiler<'a> {
    fn new(file: &'a ModelFile, src: Source) -> Self {
        Compiler {
            file: Some(file),
            src,
            const_decls: file
                .consts
                .iter()
                .map(|c| (c.name.name.clone(), c))
                .collect(),
            overrides: HashMap::new(),
            const_values: HashMap::new(),
            evaluating: Vec::new(),
            formulas: file
                .formulas
                .iter()
                .map(|f| (f.name.name.clone(), f.body.clone()))
                .collect(),
            expanding: Vec::new(),
            expr_depth: 0,
            expr_nodes: 0,
            expr_root: Span::default(),
            var_index: HashMap::new(),
            var_refs: Vec::new(),
        }
    }

    /// A compiler for predicates over an already compiled program.
    pub(crate) fn for_predicates(prog: &Program, src: Source) -> Compiler<'static> {
        Compiler {
            file: None,
            src,
            const_decls: HashMap::new(),
            overrides: HashMap::new(),
            const_values: prog.consts.clone(),
            evaluating: Vec::new(),
            formulas: prog.formulas.clone(),
            expanding: Vec::new(),
            expr_depth: 0,
            expr_nodes: 0,
            expr_root: Span::default(),
            var_index: prog
                .vars
                .iter()
                .enumerate()
                .map(|(i, v)| (v.name.clone(), i as u32))
                .collect(),
            var_refs: prog.vars.iter().map(|v| (v.vref, v.is_bool)).collect(),
        }
    }

    fn err_invalid(&self, message: impl Into<String>, span: Span) -> ModelError {
        ModelError::Invalid {
            message: message.into(),
            src: self.src.clone(),
            span: span.source_span(),
        }
    }

    fn err_type(&self, message: impl Into<String>, span: Span) -> ModelError {
        ModelError::Type {
            message: message.into(),
            src: self.src.clone(),
            span: span.source_span(),
        }
    }

    fn eval_err(&self, e: EvalError) -> ModelError {
        eval_error(&self.src, e, String::from("(constant expression)"))
    }

    fn set_command_line_constants(
        &mut self,
        consts: &[(String, String)],
    ) -> Result<(), ModelError> {
        for (name, text) in consts {
            let Some(decl) = self.const_decls.get(name.as_str()) else {
                return Err(ModelError::UnknownConstant { name: name.clone() });
            };
            let bad = |message: &str| ModelError::BadConstantValue {
                name: name.clone(),
                value: text.clone(),
                message: message.to_string(),
                src: self.src.clone(),
                span: decl.span.source_span(),
            };
            if decl.value.is_some() {
                return Err(bad("the constant is already defined in the model"));
            }
            let t = text.trim();
            let v = match decl.ty {
                ConstType::Int => Value::Int(t.parse().map_err(|_| bad("expected an integer"))?),
                ConstType::Double => {
                    let d: f64 = t.parse().map_err(|_| bad("expected a number"))?;
                    if !d.is_finite() {
                        return Err(bad("expected a finite number"));
                    }
                    Value::Double(d)
                }
                ConstType::Bool => match t {
                    "true" => Value::Bool(true),
                    "false" => Value::Bool(false),
                    _ => return Err(bad("expected true or false")),
                },
            };
            self.overrides.insert(name.clone(), v);
        }
        Ok(())
    }

    fn check_unique_names(&self) -> Result<(), ModelError> {
        let Some(file) = self.file else { return Ok(()) };
        let mut seen: HashMap<&str, Span> = HashMap::new();
        let mut check = |id: &'a Ident| -> Result<(), ModelError> {
            if Func::from_name(&id.name).is_some() {
                return Err(self.err_invalid(
                    format!("`{}` is the name of a built-in function", id.name),
                    id.span,
                ));
            }
            if seen.insert(id.name.as_str(), id.span).is_some() {
                return Err(self.err_invalid(format!("`{}` is declared twice", id.name), id.span));
            }
            Ok(())
        };
        for c in &file.consts {
            check(&c.name)?;
        }
        for f in &file.formulas {
            check(&f.name)?;
        }
        for g in &file.globals {
            check(&g.name)?;
        }
        for m in &file.modules {
            if let ModuleDef::Full(m) = m {
                for v in &m.vars {
                    check(&v.name)?;
                }
            }
        }
        Ok(())
    }
}

/// Turns an evaluation failure into a diagnostic for state `state`.
pub fn eval_error(src: &Source, e: EvalError, state: String) -> ModelError {
    let span = e.span.source_span();
    match e.kind {
        EvalErrorKind::DivisionByZero => ModelError::DivisionByZero {
            state,
            src: src.clone(),
            span,
        },
        kind => ModelError::Evaluation {
            message: match kind {
                EvalErrorKind::Overflow => "integer overflow".into(),
                EvalErrorKind::NegativeExponent => "negative exponent in an integer `pow`".into(),
                _ => "a value that is not a finite number".into(),
            },
            state,
            src: src.clone(),
            span,
        },
    }
}
