//! The program: variables laid out in the packed state, commands,
//! updates and labels compiled, the action alphabet and its synchronising
//! commands collected, and renamed modules written out.

use std::collections::{HashMap, HashSet};

use super::{AssignValue, CAssign, CCommand, CUpdate, Compiler, InitSpec, Program, VarInfo};
use crate::model::error::ModelError;
use crate::model::prism::ast::*;
use crate::model::prism::expr::{DExpr, VarRef};

impl Compiler<'_> {
    pub(super) fn program(mut self) -> Result<Program, ModelError> {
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
                let ais: Vec<usize> = cmd
                    .actions
                    .iter()
                    .map(|act| match action_index.get(&act.name) {
                        Some(&ai) => ai,
                        None => {
                            actions.push(act.name.clone());
                            sync.push(Vec::new());
                            sync_modules.push(Vec::new());
                            action_index.insert(act.name.clone(), actions.len() - 1);
                            actions.len() - 1
                        }
                    })
                    .collect();
                // An MDP command has at most one action (several are
                // refused before, in `refuse_game_constructs`).
                let ai = ais.first().copied();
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
                        if let (Some(ai), Some(act)) = (ai, cmd.actions.first()) {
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
                    actions: cmd.actions.clone(),
                    guard,
                    updates,
                    span: cmd.span,
                });
                if ais.is_empty() {
                    unlabelled.push(ci);
                }
                for &ai in &ais {
                    match sync_modules[ai].iter().position(|&x| x == mi) {
                        Some(k) => sync[ai][k].push(ci),
                        None => {
                            sync_modules[ai].push(mi);
                            sync[ai].push(vec![ci]);
                        }
                    }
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
                        for a in &mut c.actions {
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
