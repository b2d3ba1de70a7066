//! Commands in the explorer's flat form: the guard index that picks the
//! commands whose guard may hold in a state, and each command's guard and
//! assignments as flat kernels ([`super::super::kernel`]).

use super::super::ast::Span;
use super::super::compile::eval_error;
use super::super::compile::Program;
use super::super::kernel::{AssignKernel, Guard};
use super::state_string;
use super::store::StateStore;
use crate::model::error::ModelError;

/// Commands of one group (one module's unlabelled commands, or one
/// module's commands of one action) indexed by the value of the variable
/// that most of their guards test with `var = c` at the top level: a state
/// only evaluates the guards of the commands in its bucket. Each bucket
/// keeps the commands in their original order (commands without such a
/// test are in every bucket), so choices come out as without the index.
pub(super) struct GuardIndex {
    pub(super) var: Option<super::super::expr::VarRef>,
    pub(super) buckets: Vec<Vec<u32>>,
}

/// Largest variable (in bits) a [`GuardIndex`] uses.
pub(super) const MAX_INDEX_BITS: u32 = 12;

impl GuardIndex {
    /// The index of module `m`'s unlabelled commands.
    pub(super) fn unlabelled(prog: &Program, m: u32) -> Self {
        let cmds: Vec<u32> = prog
            .unlabelled
            .iter()
            .copied()
            .filter(|&c| prog.commands[c as usize].module == m)
            .collect();
        Self::new(prog, &cmds)
    }

    pub(super) fn new(prog: &Program, cmds: &[u32]) -> Self {
        use super::super::expr::BExpr;
        let atoms = |c: u32| -> Vec<(super::super::expr::VarRef, u64)> {
            match &prog.commands[c as usize].guard {
                BExpr::VarEq(v, b) => vec![(*v, *b)],
                BExpr::And(xs) => xs
                    .iter()
                    .filter_map(|x| match x {
                        BExpr::VarEq(v, b) => Some((*v, *b)),
                        _ => None,
                    })
                    .collect(),
                _ => Vec::new(),
            }
        };
        let mut counts: Vec<(super::super::expr::VarRef, usize)> = Vec::new();
        for &c in cmds {
            for (v, _) in atoms(c) {
                match counts.iter_mut().find(|(u, _)| u.index == v.index) {
                    Some(e) => e.1 += 1,
                    None => counts.push((v, 1)),
                }
            }
        }
        let best = counts
            .into_iter()
            .filter(|(v, n)| *n >= 2 && v.mask.count_ones() <= MAX_INDEX_BITS)
            .max_by_key(|(_, n)| *n);
        let Some((var, _)) = best else {
            return GuardIndex {
                var: None,
                buckets: vec![cmds.to_vec()],
            };
        };
        let mut buckets = vec![Vec::new(); var.mask as usize + 1];
        for &c in cmds {
            match atoms(c).into_iter().find(|(v, _)| v.index == var.index) {
                Some((_, b)) => buckets[b as usize].push(c),
                None => buckets.iter_mut().for_each(|bk| bk.push(c)),
            }
        }
        GuardIndex {
            var: Some(var),
            buckets,
        }
    }

    /// The bucket of the commands whose guards can hold in state `s`.
    #[inline]
    pub(super) fn bucket(&self, s: &[u64]) -> usize {
        match &self.var {
            None => 0,
            Some(v) => ((s[v.word as usize] >> v.shift) & v.mask) as usize,
        }
    }

    /// The commands whose guards can hold in state `s`.
    #[inline]
    pub(super) fn candidates(&self, s: &[u64]) -> &[u32] {
        self.buckets
            .get(self.bucket(s))
            .map_or(&[], |x| x.as_slice())
    }
}

/// An assignment in the form the explorer evaluates: its value as an
/// [`AssignKernel`] and where the value goes.
pub(super) struct FlatAssign {
    pub(super) kernel: AssignKernel,
    /// Index of the variable written.
    pub(super) var: u32,
    /// Its field in the packed state.
    pub(super) word: u32,
    pub(super) shift: u32,
    pub(super) mask: u64,
    /// Its bounds.
    pub(super) low: i64,
    pub(super) high: i64,
    /// The stride of its digit in a dense index (see [`StateStore::stride`]).
    pub(super) stride: usize,
    /// The assignment in the source.
    pub(super) span: Span,
}

/// A command in the form the explorer evaluates (see [`super::kernel`]).
pub(super) struct FlatCommand {
    pub(super) guard: Guard,
    /// The assignments of all updates, update after update.
    pub(super) assigns: Vec<FlatAssign>,
    /// Per update, its range in `assigns`.
    pub(super) updates: Vec<(u32, u32)>,
}

impl FlatCommand {
    pub(super) fn new(
        prog: &Program,
        store: &StateStore,
        cmd: &super::super::compile::CCommand,
    ) -> Self {
        let mut assigns = Vec::new();
        let mut updates = Vec::with_capacity(cmd.updates.len());
        for u in &cmd.updates {
            let start = assigns.len() as u32;
            for a in &u.assigns {
                let v = &prog.vars[a.var as usize];
                assigns.push(FlatAssign {
                    kernel: AssignKernel::new(&a.value),
                    var: a.var,
                    word: v.vref.word,
                    shift: v.vref.shift,
                    mask: v.vref.mask,
                    low: v.low,
                    high: v.high,
                    stride: store.stride(a.var),
                    span: a.span,
                });
            }
            updates.push((start, assigns.len() as u32));
        }
        FlatCommand {
            guard: Guard::new(&cmd.guard),
            assigns,
            updates,
        }
    }

    /// The assignments of update `u`.
    #[inline]
    pub(super) fn update(&self, u: usize) -> &[FlatAssign] {
        let (a, b) = self.updates[u];
        &self.assigns[a as usize..b as usize]
    }
}

impl FlatAssign {
    /// The value written in state `cur`, checked against the variable's
    /// bounds: the error of the tree walk, or the out-of-bounds error.
    #[inline(always)]
    pub(super) fn value(&self, prog: &Program, cur: &[u64]) -> Result<i64, ModelError> {
        match self.kernel.eval(cur) {
            Ok(x) if x >= self.low && x <= self.high => Ok(x),
            Ok(x) => {
                let var = &prog.vars[self.var as usize];
                Err(ModelError::OutOfBounds {
                    var: var.name.clone(),
                    value: x,
                    low: var.low,
                    high: var.high,
                    state: state_string(prog, cur),
                    src: prog.src.clone(),
                    span: self.span.source_span(),
                })
            }
            Err(e) => Err(eval_error(&prog.src, e, state_string(prog, cur))),
        }
    }
}

/// One precomputed write of an update: `word = (word & !clear) | set`.
#[derive(Clone, Copy)]
pub(super) struct Write {
    pub(super) word: u32,
    pub(super) clear: u64,
    pub(super) set: u64,
}
