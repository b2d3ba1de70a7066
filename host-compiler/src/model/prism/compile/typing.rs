//! Expressions to typed trees: names resolved (variables, constants
//! evaluated on demand, formulas expanded within [`MAX_EXPANDED_NODES`]),
//! operands type-checked with PRISM's int-to-double promotion, and
//! constant sub-expressions folded.

use super::{Compiler, Typed, Value, MAX_EXPANDED_NODES};
use crate::model::error::ModelError;
use crate::model::prism::ast::*;
use crate::model::prism::expr::{BExpr, Cmp, DExpr, IExpr};

impl Compiler<'_> {
    /// The value of constant `name`, evaluating its definition on demand.
    pub(super) fn constant(&mut self, name: &str, span: Span) -> Result<Option<Value>, ModelError> {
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

    pub(super) fn fold_i(&self, e: IExpr) -> Result<Typed, ModelError> {
        e.fold().map(Typed::I).map_err(|e| self.eval_err(e))
    }

    pub(super) fn fold_d(&self, e: DExpr) -> Result<Typed, ModelError> {
        e.fold().map(Typed::D).map_err(|e| self.eval_err(e))
    }

    pub(super) fn fold_b(&self, e: BExpr) -> Result<Typed, ModelError> {
        e.fold().map(Typed::B).map_err(|e| self.eval_err(e))
    }

    pub(super) fn as_i(&self, t: Typed, span: Span, what: &str) -> Result<IExpr, ModelError> {
        match t {
            Typed::I(e) => Ok(e),
            t => Err(self.err_type(format!("{what} must be an int, found {}", t.name()), span)),
        }
    }

    pub(super) fn as_d(&self, t: Typed, span: Span, what: &str) -> Result<DExpr, ModelError> {
        match t {
            Typed::I(IExpr::Const(c)) => Ok(DExpr::Const(c as f64)),
            Typed::I(e) => Ok(DExpr::Int(Box::new(e))),
            Typed::D(e) => Ok(e),
            Typed::B(_) => Err(self.err_type(format!("{what} must be a number, found bool"), span)),
        }
    }

    pub(super) fn as_b(&self, t: Typed, span: Span, what: &str) -> Result<BExpr, ModelError> {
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

    pub(super) fn expr(&mut self, e: &Expr) -> Result<Typed, ModelError> {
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
    pub(super) fn const_int(&mut self, e: &Expr, what: &str) -> Result<i64, ModelError> {
        let saved = std::mem::take(&mut self.var_index);
        let t = self.expr(e);
        self.var_index = saved;
        match self.as_i(t?, e.span, what)? {
            IExpr::Const(v) => Ok(v),
            _ => Err(self.err_invalid(format!("{what} must be constant"), e.span)),
        }
    }

    pub(super) fn const_bool(&mut self, e: &Expr, what: &str) -> Result<bool, ModelError> {
        let saved = std::mem::take(&mut self.var_index);
        let t = self.expr(e);
        self.var_index = saved;
        match self.as_b(t?, e.span, what)? {
            BExpr::Const(v) => Ok(v),
            _ => Err(self.err_invalid(format!("{what} must be constant"), e.span)),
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
