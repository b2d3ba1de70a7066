//! From the syntax tree to an executable [`Program`]: constants evaluated,
//! formulas expanded, renamed modules instantiated, variables laid out in
//! the packed state, and expressions compiled to typed trees.

use std::collections::{HashMap, HashSet};

use super::ast::*;
use super::expr::{BExpr, Cmp, DExpr, EvalError, EvalErrorKind, IExpr, VarRef};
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
    /// `mdp` or `dtmc`.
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

    /// The value of constant `name`, evaluating its definition on demand.
    fn constant(&mut self, name: &str, span: Span) -> Result<Option<Value>, ModelError> {
        if let Some(v) = self.const_values.get(name) {
            return Ok(Some(*v));
        }
        let Some(decl) = self.const_decls.get(name).copied() else {
            return Ok(None);
        };
        let value = if let Some(v) = self.overrides.get(name) {
            *v
        } else if let Some(e) = &decl.value {
            if self.evaluating.iter().any(|n| n == name) {
                return Err(self.err_invalid(
                    format!("constant `{name}` is defined in terms of itself"),
                    span,
                ));
            }
            self.evaluating.push(name.to_string());
            // Constants see no variables.
            let saved = std::mem::take(&mut self.var_index);
            let t = self.expr(e);
            self.var_index = saved;
            self.evaluating.pop();
            let t = t?;
            match (decl.ty, t) {
                (ConstType::Int, Typed::I(IExpr::Const(v))) => Value::Int(v),
                (ConstType::Double, Typed::I(IExpr::Const(v))) => Value::Double(v as f64),
                (ConstType::Double, Typed::D(DExpr::Const(v))) => Value::Double(v),
                (ConstType::Bool, Typed::B(BExpr::Const(v))) => Value::Bool(v),
                (_, Typed::I(IExpr::Const(_)) | Typed::D(DExpr::Const(_)) | Typed::B(BExpr::Const(_))) => {
                    return Err(self.err_type(
                        format!("constant `{name}` is declared {:?} but defined with a value of another type", decl.ty).to_lowercase(),
                        e.span,
                    ))
                }
                _ => {
                    return Err(self.err_invalid(
                        format!("the definition of constant `{name}` is not constant"),
                        e.span,
                    ))
                }
            }
        } else {
            return Err(ModelError::MissingConstant {
                name: name.to_string(),
                src: self.src.clone(),
                span: decl.span.source_span(),
            });
        };
        self.const_values.insert(name.to_string(), value);
        Ok(Some(value))
    }

    fn fold_i(&self, e: IExpr) -> Result<Typed, ModelError> {
        e.fold().map(Typed::I).map_err(|e| self.eval_err(e))
    }

    fn fold_d(&self, e: DExpr) -> Result<Typed, ModelError> {
        e.fold().map(Typed::D).map_err(|e| self.eval_err(e))
    }

    fn fold_b(&self, e: BExpr) -> Result<Typed, ModelError> {
        e.fold().map(Typed::B).map_err(|e| self.eval_err(e))
    }

    fn as_i(&self, t: Typed, span: Span, what: &str) -> Result<IExpr, ModelError> {
        match t {
            Typed::I(e) => Ok(e),
            t => Err(self.err_type(format!("{what} must be an int, found {}", t.name()), span)),
        }
    }

    fn as_d(&self, t: Typed, span: Span, what: &str) -> Result<DExpr, ModelError> {
        match t {
            Typed::I(IExpr::Const(c)) => Ok(DExpr::Const(c as f64)),
            Typed::I(e) => Ok(DExpr::Int(Box::new(e))),
            Typed::D(e) => Ok(e),
            Typed::B(_) => Err(self.err_type(format!("{what} must be a number, found bool"), span)),
        }
    }

    fn as_b(&self, t: Typed, span: Span, what: &str) -> Result<BExpr, ModelError> {
        match t {
            Typed::B(e) => Ok(e),
            t => Err(self.err_type(format!("{what} must be a bool, found {}", t.name()), span)),
        }
    }

    /// Compiles a boolean expression.
    pub(crate) fn bool_expr(&mut self, e: &Expr, what: &str) -> Result<BExpr, ModelError> {
        let t = self.expr(e)?;
        self.as_b(t, e.span, what)
    }

    fn expr(&mut self, e: &Expr) -> Result<Typed, ModelError> {
        if self.expr_depth == 0 {
            self.expr_nodes = 0;
            self.expr_root = e.span;
        }
        self.expr_nodes += 1;
        if self.expr_nodes > MAX_EXPANDED_NODES {
            let via = self
                .expanding
                .first()
                .map_or(String::new(), |f| format!(" (through formula `{f}`)"));
            return Err(self.err_invalid(
                format!(
                    "this expression expands to more than {MAX_EXPANDED_NODES} nodes once its \
                     formulas are substituted{via}: formulas are copied where they are used, \
                     and a formula that uses another one twice doubles its size"
                ),
                self.expr_root,
            ));
        }
        self.expr_depth += 1;
        let typed = self.expr_node(e);
        self.expr_depth -= 1;
        typed
    }

    /// [`Compiler::expr`] without the size budget.
    fn expr_node(&mut self, e: &Expr) -> Result<Typed, ModelError> {
        match &e.kind {
            ExprKind::Int(i) => Ok(Typed::I(IExpr::Const(*i))),
            ExprKind::Double(d) => Ok(Typed::D(DExpr::Const(*d))),
            ExprKind::Bool(b) => Ok(Typed::B(BExpr::Const(*b))),
            ExprKind::Ident(name) => self.ident(name, e.span),
            ExprKind::Unary(UnOp::Not, a) => {
                let a = self.bool_expr(a, "the operand of `!`")?;
                self.fold_b(BExpr::Not(Box::new(a)))
            }
            ExprKind::Unary(UnOp::Neg, a) => match self.expr(a)? {
                Typed::I(x) => self.fold_i(IExpr::Neg(Box::new(x), e.span)),
                Typed::D(x) => self.fold_d(DExpr::Neg(Box::new(x))),
                Typed::B(_) => Err(self.err_type("cannot negate a bool", a.span)),
            },
            ExprKind::Binary(op, a, b) => self.binary(*op, a, b, e.span),
            ExprKind::Ite(c, a, b) => {
                let c = self.bool_expr(c, "the condition of `? :`")?;
                let (ta, tb) = (self.expr(a)?, self.expr(b)?);
                match (ta, tb) {
                    (Typed::I(x), Typed::I(y)) => {
                        self.fold_i(IExpr::Ite(Box::new(c), Box::new(x), Box::new(y)))
                    }
                    (Typed::B(x), Typed::B(y)) => {
                        self.fold_b(BExpr::Ite(Box::new(c), Box::new(x), Box::new(y)))
                    }
                    (Typed::B(_), _) | (_, Typed::B(_)) => Err(self.err_type(
                        "the branches of `? :` must both be bool or both be numbers",
                        e.span,
                    )),
                    (x, y) => {
                        let x = self.as_d(x, a.span, "a branch")?;
                        let y = self.as_d(y, b.span, "a branch")?;
                        self.fold_d(DExpr::Ite(Box::new(c), Box::new(x), Box::new(y)))
                    }
                }
            }
            ExprKind::Call(f, args) => self.call(*f, args, e.span),
        }
    }

    fn ident(&mut self, name: &str, span: Span) -> Result<Typed, ModelError> {
        if let Some(&i) = self.var_index.get(name) {
            let (v, is_bool) = self.var_refs[i as usize];
            return Ok(if is_bool {
                Typed::B(BExpr::Var(v))
            } else {
                Typed::I(IExpr::Var(v))
            });
        }
        if let Some(v) = self.constant(name, span)? {
            return Ok(match v {
                Value::Int(i) => Typed::I(IExpr::Const(i)),
                Value::Double(d) => Typed::D(DExpr::Const(d)),
                Value::Bool(b) => Typed::B(BExpr::Const(b)),
            });
        }
        if let Some(body) = self.formulas.get(name).cloned() {
            if self.expanding.iter().any(|n| n == name) {
                return Err(self.err_invalid(
                    format!("formula `{name}` is defined in terms of itself"),
                    span,
                ));
            }
            if self.expanding.len() > 64 {
                return Err(self.err_invalid("formulas nested more than 64 deep", span));
            }
            self.expanding.push(name.to_string());
            let t = self.expr(&body);
            self.expanding.pop();
            return t;
        }
        Err(ModelError::Undefined {
            name: name.to_string(),
            src: self.src.clone(),
            span: span.source_span(),
        })
    }

    fn binary(&mut self, op: BinOp, a: &Expr, b: &Expr, span: Span) -> Result<Typed, ModelError> {
        let (ta, tb) = (self.expr(a)?, self.expr(b)?);
        let name = format!("an operand of `{}`", op_text(op));
        match op {
            BinOp::And | BinOp::Or | BinOp::Implies | BinOp::Iff => {
                let x = self.as_b(ta, a.span, &name)?;
                let y = self.as_b(tb, b.span, &name)?;
                self.fold_b(match op {
                    BinOp::And => BExpr::And(vec![x, y]),
                    BinOp::Or => BExpr::Or(vec![x, y]),
                    BinOp::Implies => BExpr::Or(vec![
                        BExpr::Not(Box::new(x))
                            .fold()
                            .map_err(|e| self.eval_err(e))?,
                        y,
                    ]),
                    _ => BExpr::Iff(Box::new(x), Box::new(y)),
                })
            }
            BinOp::Add | BinOp::Sub | BinOp::Mul => match (ta, tb) {
                (Typed::I(x), Typed::I(y)) => {
                    let (x, y) = (Box::new(x), Box::new(y));
                    self.fold_i(match op {
                        BinOp::Add => IExpr::Add(x, y, span),
                        BinOp::Sub => IExpr::Sub(x, y, span),
                        _ => IExpr::Mul(x, y, span),
                    })
                }
                (ta, tb) => {
                    let x = Box::new(self.as_d(ta, a.span, &name)?);
                    let y = Box::new(self.as_d(tb, b.span, &name)?);
                    self.fold_d(match op {
                        BinOp::Add => DExpr::Add(x, y),
                        BinOp::Sub => DExpr::Sub(x, y),
                        _ => DExpr::Mul(x, y),
                    })
                }
            },
            BinOp::Div => {
                let x = Box::new(self.as_d(ta, a.span, &name)?);
                let y = Box::new(self.as_d(tb, b.span, &name)?);
                self.fold_d(DExpr::Div(x, y, b.span))
            }
            BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => {
                let cmp = match op {
                    BinOp::Eq => Cmp::Eq,
                    BinOp::Ne => Cmp::Ne,
                    BinOp::Lt => Cmp::Lt,
                    BinOp::Le => Cmp::Le,
                    BinOp::Gt => Cmp::Gt,
                    _ => Cmp::Ge,
                };
                match (ta, tb) {
                    (Typed::B(x), Typed::B(y)) if matches!(cmp, Cmp::Eq | Cmp::Ne) => {
                        let iff = BExpr::Iff(Box::new(x), Box::new(y));
                        if cmp == Cmp::Eq {
                            self.fold_b(iff)
                        } else {
                            let iff = iff.fold().map_err(|e| self.eval_err(e))?;
                            self.fold_b(BExpr::Not(Box::new(iff)))
                        }
                    }
                    (Typed::I(x), Typed::I(y)) => {
                        self.fold_b(BExpr::ICmp(cmp, Box::new(x), Box::new(y)))
                    }
                    (ta, tb) => {
                        let x = self.as_d(ta, a.span, &name)?;
                        let y = self.as_d(tb, b.span, &name)?;
                        self.fold_b(BExpr::DCmp(cmp, Box::new(x), Box::new(y)))
                    }
                }
            }
        }
    }

    fn call(&mut self, f: Func, args: &[Expr], span: Span) -> Result<Typed, ModelError> {
        let mut ts = Vec::with_capacity(args.len());
        for a in args {
            ts.push(self.expr(a)?);
        }
        let fname = format!("{f:?}").to_lowercase();
        let what = format!("an argument of `{fname}`");
        match f {
            Func::Min | Func::Max => {
                if ts.iter().all(|t| matches!(t, Typed::I(_))) {
                    let xs: Vec<IExpr> = ts
                        .into_iter()
                        .map(|t| match t {
                            Typed::I(e) => e,
                            _ => IExpr::Const(0),
                        })
                        .collect();
                    self.fold_i(if f == Func::Min {
                        IExpr::Min(xs)
                    } else {
                        IExpr::Max(xs)
                    })
                } else {
                    let mut xs = Vec::with_capacity(ts.len());
                    for (t, a) in ts.into_iter().zip(args) {
                        xs.push(self.as_d(t, a.span, &what)?);
                    }
                    self.fold_d(if f == Func::Min {
                        DExpr::Min(xs)
                    } else {
                        DExpr::Max(xs)
                    })
                }
            }
            Func::Floor | Func::Ceil | Func::Round => {
                let t = ts.pop().unwrap_or(Typed::I(IExpr::Const(0)));
                if let Typed::I(e) = t {
                    return Ok(Typed::I(e));
                }
                let x = Box::new(self.as_d(t, args[0].span, &what)?);
                self.fold_i(match f {
                    Func::Floor => IExpr::Floor(x, span),
                    Func::Ceil => IExpr::Ceil(x, span),
                    _ => IExpr::Round(x, span),
                })
            }
            Func::Pow | Func::Mod | Func::Log => {
                let tb = ts.pop().unwrap_or(Typed::I(IExpr::Const(0)));
                let ta = ts.pop().unwrap_or(Typed::I(IExpr::Const(0)));
                match (f, ta, tb) {
                    (Func::Pow, Typed::I(x), Typed::I(y)) => {
                        self.fold_i(IExpr::Pow(Box::new(x), Box::new(y), span))
                    }
                    (Func::Mod, ta, tb) => {
                        let x = self.as_i(ta, args[0].span, &what)?;
                        let y = self.as_i(tb, args[1].span, &what)?;
                        self.fold_i(IExpr::Mod(Box::new(x), Box::new(y), args[1].span))
                    }
                    (f, ta, tb) => {
                        let x = Box::new(self.as_d(ta, args[0].span, &what)?);
                        let y = Box::new(self.as_d(tb, args[1].span, &what)?);
                        self.fold_d(if f == Func::Pow {
                            DExpr::Pow(x, y)
                        } else {
                            DExpr::Log(x, y)
                        })
                    }
                }
            }
        }
    }

    /// Evaluates a constant integer expression (variable bounds).
    fn const_int(&mut self, e: &Expr, what: &str) -> Result<i64, ModelError> {
        let saved = std::mem::take(&mut self.var_index);
        let t = self.expr(e);
        self.var_index = saved;
        match self.as_i(t?, e.span, what)? {
            IExpr::Const(v) => Ok(v),
            _ => Err(self.err_invalid(format!("{what} must be constant"), e.span)),
        }
    }

    fn const_bool(&mut self, e: &Expr, what: &str) -> Result<bool, ModelError> {
        let saved = std::mem::take(&mut self.var_index);
        let t = self.expr(e);
        self.var_index = saved;
        match self.as_b(t?, e.span, what)? {
            BExpr::Const(v) => Ok(v),
            _ => Err(self.err_invalid(format!("{what} must be constant"), e.span)),
        }
    }

    fn program(mut self) -> Result<Program, ModelError> {
        let file = self.file.ok_or(ModelError::TooLarge { what: "files" })?;
        // Every constant must have a value, even if unused (as in PRISM).
        for c in &file.consts {
            self.constant(&c.name.name, c.name.span)?;
        }
        let modules = self.instantiate_modules(file)?;

        // Variables: globals, then module locals.
        let mut decls: Vec<(&VarDecl, Option<u32>)> =
            file.globals.iter().map(|v| (v, None)).collect();
        for (mi, m) in modules.iter().enumerate() {
            for v in &m.vars {
                decls.push((v, Some(mi as u32)));
            }
        }
        let mut seen = HashMap::new();
        for (v, _) in &decls {
            if let Some(prev) = seen.insert(v.name.name.clone(), v.name.span) {
                let _ = prev;
                return Err(self.err_invalid(
                    format!("variable `{}` is declared twice", v.name.name),
                    v.name.span,
                ));
            }
            if self.const_decls.contains_key(&v.name.name)
                || self.formulas.contains_key(&v.name.name)
            {
                return Err(self.err_invalid(
                    format!("`{}` is already a constant or formula", v.name.name),
                    v.name.span,
                ));
            }
        }
        let mut vars = Vec::with_capacity(decls.len());
        let (mut word, mut shift) = (0u32, 0u32);
        for (i, (v, module)) in decls.iter().enumerate() {
            let (low, high, is_bool) = match &v.ty {
                VarType::Bool => (0, 1, true),
                VarType::Int(lo, hi) => {
                    let low = self.const_int(lo, "a variable bound")?;
                    let high = self.const_int(hi, "a variable bound")?;
                    if low > high {
                        return Err(self.err_invalid(
                            format!("the range [{low}..{high}] of `{}` is empty", v.name.name),
                            v.span,
                        ));
                    }
                    if low < i32::MIN as i64 || high > i32::MAX as i64 {
                        return Err(self.err_invalid(
                            format!("the range of `{}` exceeds 32-bit integers", v.name.name),
                            v.span,
                        ));
                    }
                    (low, high, false)
                }
            };
            let width = (high - low) as u64;
            let bits = 64 - width.leading_zeros();
            if shift + bits > 64 {
                word += 1;
                shift = 0;
            }
            let mask = if bits == 0 {
                0
            } else {
                u64::MAX >> (64 - bits)
            };
            let vref = VarRef {
                index: i as u32,
                word,
                shift,
                mask,
                low,
            };
            shift += bits;
            let init = match &v.init {
                Some(e) if file.init.is_some() => return Err(self.err_invalid(
                    "variables cannot have `init` values when an `init ... endinit` block is given",
                    e.span,
                )),
                Some(e) if is_bool => Some(self.const_bool(e, "an initial value")? as i64),
                Some(e) => Some(self.const_int(e, "an initial value")?),
                None if file.init.is_some() => None,
                None => Some(low),
            };
            if let Some(x) = init {
                if x < low || x > high {
                    return Err(self.err_invalid(
                        format!(
                            "initial value {x} of `{}` is outside its range [{low}..{high}]",
                            v.name.name
                        ),
                        v.span,
                    ));
                }
            }
            vars.push(VarInfo {
                name: v.name.name.clone(),
                low,
                high,
                is_bool,
                vref,
                module: *module,
                init,
                span: v.span,
            });
        }
        let words = (word as usize + 1).max(1);
        self.var_index = vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i as u32))
            .collect();
        self.var_refs = vars.iter().map(|v| (v.vref, v.is_bool)).collect();

        // Commands and the action alphabet.
        let mut commands = Vec::new();
        let mut unlabelled = Vec::new();
        let mut actions: Vec<String> = Vec::new();
        let mut action_index: HashMap<String, usize> = HashMap::new();
        let mut sync: Vec<Vec<Vec<u32>>> = Vec::new();
        let mut sync_modules: Vec<Vec<u32>> = Vec::new();
        // (action, variable) -> module that writes it, to refuse two
        // synchronising modules writing the same global variable.
        let mut sync_writes: HashMap<(usize, u32), u32> = HashMap::new();
        for (mi, m) in modules.iter().enumerate() {
            let mi = mi as u32;
            for cmd in &m.commands {
                let ai = cmd
                    .action
                    .as_ref()
                    .map(|act| match action_index.get(&act.name) {
                        Some(&ai) => ai,
                        None => {
                            actions.push(act.name.clone());
                            sync.push(Vec::new());
                            sync_modules.push(Vec::new());
                            action_index.insert(act.name.clone(), actions.len() - 1);
                            actions.len() - 1
                        }
                    });
                let guard = self.bool_expr(&cmd.guard, "a guard")?;
                let mut updates = Vec::with_capacity(cmd.updates.len());
                for u in &cmd.updates {
                    let prob = match &u.prob {
                        Some(p) => {
                            let t = self.expr(p)?;
                            self.as_d(t, p.span, "a probability")?
                        }
                        None => DExpr::Const(1.0),
                    };
                    let upper = match &u.upper {
                        Some(p) => {
                            if file.model_type != ModelType::Mdp {
                                return Err(self.err_invalid(
                                    "interval probabilities need an `mdp` model (robust synthesis is for interval MDPs)",
                                    u.span,
                                ));
                            }
                            let t = self.expr(p)?;
                            Some(self.as_d(t, p.span, "a probability bound")?)
                        }
                        None => None,
                    };
                    let mut assigns = Vec::with_capacity(u.assigns.len());
                    let mut written = HashSet::new();
                    for a in &u.assigns {
                        let Some(&vi) = self.var_index.get(&a.var.name) else {
                            return Err(ModelError::Undefined {
                                name: a.var.name.clone(),
                                src: self.src.clone(),
                                span: a.var.span.source_span(),
                            });
                        };
                        let var = &vars[vi as usize];
                        if var.module.is_some_and(|owner| owner != mi) {
                            return Err(self.err_invalid(
                                format!(
                                    "module `{}` cannot write variable `{}` of module `{}`",
                                    m.name.name,
                                    var.name,
                                    var.module
                                        .map(|o| modules[o as usize].name.name.as_str())
                                        .unwrap_or("")
                                ),
                                a.span,
                            ));
                        }
                        if !written.insert(vi) {
                            return Err(self.err_invalid(
                                format!("`{}` is assigned twice in one update", var.name),
                                a.span,
                            ));
                        }
                        let t = self.expr(&a.value)?;
                        let value = if var.is_bool {
                            AssignValue::Bool(self.as_b(
                                t,
                                a.value.span,
                                "the value of a bool variable",
                            )?)
                        } else {
                            AssignValue::Int(self.as_i(
                                t,
                                a.value.span,
                                "the value of an int variable",
                            )?)
                        };
                        if let (Some(ai), Some(act)) = (ai, &cmd.action) {
                            if var.module.is_none() {
                                let owner = sync_writes.entry((ai, vi)).or_insert(mi);
                                if *owner != mi {
                                    return Err(self.err_invalid(
                                        format!(
                                            "global `{}` is written by two modules synchronising on `{}`",
                                            var.name, act.name
                                        ),
                                        a.span,
                                    ));
                                }
                            }
                        }
                        assigns.push(CAssign {
                            var: vi,
                            value,
                            span: a.span,
                        });
                    }
                    updates.push(CUpdate {
                        prob,
                        upper,
                        assigns,
                    });
                }
                let ci = commands.len() as u32;
                commands.push(CCommand {
                    module: mi,
                    guard,
                    updates,
                    span: cmd.span,
                });
                match ai {
                    None => unlabelled.push(ci),
                    Some(ai) => match sync_modules[ai].iter().position(|&x| x == mi) {
                        Some(k) => sync[ai][k].push(ci),
                        None => {
                            sync_modules[ai].push(mi);
                            sync[ai].push(vec![ci]);
                        }
                    },
                }
            }
        }

        let mut labels = Vec::new();
        let mut label_names = HashSet::new();
        for l in &file.labels {
            if l.name.name == "init" || l.name.name == "deadlock" {
                return Err(self.err_invalid(
                    format!("label \"{}\" is reserved", l.name.name),
                    l.name.span,
                ));
            }
            if !label_names.insert(l.name.name.clone()) {
                return Err(self.err_invalid(
                    format!("label \"{}\" is declared twice", l.name.name),
                    l.name.span,
                ));
            }
            let e = self.bool_expr(&l.expr, "a label")?;
            labels.push((l.name.name.clone(), e));
        }
        let (init, init_span) = match &file.init {
            Some(e) => (
                InitSpec::Predicate(self.bool_expr(e, "the init block")?),
                e.span,
            ),
            None => (InitSpec::Values, file.type_span),
        };
        Ok(Program {
            model_type: file.model_type,
            src: self.src.clone(),
            type_span: file.type_span,
            vars,
            words,
            modules: modules.iter().map(|m| m.name.name.clone()).collect(),
            commands,
            unlabelled,
            actions,
            sync,
            labels,
            init,
            init_span,
            consts: self.const_values.clone(),
            formulas: self.formulas.clone(),
        })
    }

    /// Writes out renamed modules. Formulas are expanded in the base
    /// module before renaming, so the renaming reaches the variables they
    /// mention (PRISM's order).
    fn instantiate_modules(&self, file: &ModelFile) -> Result<Vec<Module>, ModelError> {
        let mut names = HashSet::new();
        let mut out = Vec::new();
        for def in &file.modules {
            let name = match def {
                ModuleDef::Full(m) => &m.name,
                ModuleDef::Renamed(r) => &r.name,
            };
            if !names.insert(name.name.clone()) {
                return Err(self.err_invalid(
                    format!("module `{}` is declared twice", name.name),
                    name.span,
                ));
            }
            match def {
                ModuleDef::Full(m) => out.push(m.clone()),
                ModuleDef::Renamed(r) => {
                    let base = file.modules.iter().find_map(|d| match d {
                        ModuleDef::Full(m) if m.name.name == r.base.name => Some(m),
                        _ => None,
                    });
                    let Some(base) = base else {
                        return Err(ModelError::Undefined {
                            name: r.base.name.clone(),
                            src: self.src.clone(),
                            span: r.base.span.source_span(),
                        });
                    };
                    let mut map = HashMap::new();
                    for (old, new) in &r.renames {
                        if map.insert(old.name.clone(), new.name.clone()).is_some() {
                            return Err(self.err_invalid(
                                format!("`{}` is renamed twice", old.name),
                                old.span,
                            ));
                        }
                    }
                    for v in &base.vars {
                        if !map.contains_key(&v.name.name) {
                            return Err(self.err_invalid(
                                format!(
                                    "renaming must give a new name to variable `{}` of module `{}`",
                                    v.name.name, base.name.name
                                ),
                                r.span,
                            ));
                        }
                    }
                    let mut budget = 1_000_000usize;
                    let mut m = Module {
                        name: r.name.clone(),
                        vars: base.vars.clone(),
                        commands: base.commands.clone(),
                    };
                    let mut fix = |e: &mut Expr| -> Result<(), ModelError> {
                        self.expand_formulas(e, &mut Vec::new(), &mut budget)?;
                        rename_expr(e, &map);
                        Ok(())
                    };
                    for v in &mut m.vars {
                        if let Some(n) = map.get(&v.name.name) {
                            v.name.name = n.clone();
                        }
                        if let VarType::Int(lo, hi) = &mut v.ty {
                            fix(lo)?;
                            fix(hi)?;
                        }
                        if let Some(e) = &mut v.init {
                            fix(e)?;
                        }
                    }
                    for c in &mut m.commands {
                        if let Some(a) = &mut c.action {
                            if let Some(n) = map.get(&a.name) {
                                a.name = n.clone();
                            }
                        }
                        fix(&mut c.guard)?;
                        for u in &mut c.updates {
                            if let Some(p) = &mut u.prob {
                                fix(p)?;
                            }
                            if let Some(p) = &mut u.upper {
                                fix(p)?;
                            }
                            for a in &mut u.assigns {
                                if let Some(n) = map.get(&a.var.name) {
                                    a.var.name = n.clone();
                                }
                                fix(&mut a.value)?;
                            }
                        }
                    }
                    out.push(m);
                }
            }
        }
        Ok(out)
    }

    /// Replaces formula names in `e` by their (expanded) bodies.
    fn expand_formulas(
        &self,
        e: &mut Expr,
        stack: &mut Vec<String>,
        budget: &mut usize,
    ) -> Result<(), ModelError> {
        if *budget == 0 {
            return Err(self.err_invalid("formula expansion is too large", e.span));
        }
        *budget -= 1;
        match &mut e.kind {
            ExprKind::Ident(name) => {
                if let Some(body) = self.formulas.get(name.as_str()) {
                    if stack.iter().any(|n| n == name) || stack.len() > 64 {
                        return Err(self.err_invalid(
                            format!("formula `{name}` is defined in terms of itself"),
                            e.span,
                        ));
                    }
                    stack.push(name.clone());
                    let mut body = body.clone();
                    self.expand_formulas(&mut body, stack, budget)?;
                    stack.pop();
                    e.kind = body.kind;
                }
            }
            ExprKind::Int(_) | ExprKind::Double(_) | ExprKind::Bool(_) => {}
            ExprKind::Unary(_, a) => self.expand_formulas(a, stack, budget)?,
            ExprKind::Binary(_, a, b) => {
                self.expand_formulas(a, stack, budget)?;
                self.expand_formulas(b, stack, budget)?;
            }
            ExprKind::Ite(c, a, b) => {
                self.expand_formulas(c, stack, budget)?;
                self.expand_formulas(a, stack, budget)?;
                self.expand_formulas(b, stack, budget)?;
            }
            ExprKind::Call(_, args) => {
                for a in args {
                    self.expand_formulas(a, stack, budget)?;
                }
            }
        }
        Ok(())
    }
}

/// Applies the renaming `map` to every identifier of `e`.
fn rename_expr(e: &mut Expr, map: &HashMap<String, String>) {
    match &mut e.kind {
        ExprKind::Ident(name) => {
            if let Some(n) = map.get(name.as_str()) {
                *name = n.clone();
            }
        }
        ExprKind::Int(_) | ExprKind::Double(_) | ExprKind::Bool(_) => {}
        ExprKind::Unary(_, a) => rename_expr(a, map),
        ExprKind::Binary(_, a, b) => {
            rename_expr(a, map);
            rename_expr(b, map);
        }
        ExprKind::Ite(c, a, b) => {
            rename_expr(c, map);
            rename_expr(a, map);
            rename_expr(b, map);
        }
        ExprKind::Call(_, args) => {
            for a in args {
                rename_expr(a, map);
            }
        }
    }
}

fn op_text(op: BinOp) -> &'static str {
    match op {
        BinOp::Add => "+",
        BinOp::Sub => "-",
        BinOp::Mul => "*",
        BinOp::Div => "/",
        BinOp::And => "&",
        BinOp::Or => "|",
        BinOp::Implies => "=>",
        BinOp::Iff => "<=>",
        BinOp::Eq => "=",
        BinOp::Ne => "!=",
        BinOp::Lt => "<",
        BinOp::Le => "<=",
        BinOp::Gt => ">",
        BinOp::Ge => ">=",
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
