//! Commands in the explorer's flat form: the guard index that picks the
//! commands whose guard may hold in a state, and each command's guard and
//! assignments as flat kernels ([`super::super::kernel`]).

use super::super::ast::Span;
use super::super::compile::eval_error;
use super::super::compile::Program;
use super::super::kernel::{AssignKernel, Field, Guard};
use super::state_string;
use super::store::StateStore;
use crate::model::error::ModelError;

/// Commands of one group (one module's unlabelled commands, or one
/// module's commands of one action) indexed by the value of the variable
/// that most of their guards test with `var = c` at the top level: a state
/// only evaluates the guards of the commands in its bucket. Each bucket
/// keeps the commands in their original order (commands without such a
/// test are in every bucket), so choices come out as without the index.
///
/// When every guard of the group is made of atoms (so none can fail) and
/// they read at most [`MAX_TABLE_BITS`] bits of the state in all, the
/// group also has a [`GuardTable`]: the enabled commands of every
/// valuation of those bits, computed once, so that a state evaluates no
/// guard at all (see [`GuardIndex::enabled`]).
pub(super) struct GuardIndex {
    pub(super) var: Option<super::super::expr::VarRef>,
    pub(super) buckets: Vec<Vec<u32>>,
    table: Option<GuardTable>,
}

/// Largest variable (in bits) a [`GuardIndex`] uses.
pub(super) const MAX_INDEX_BITS: u32 = 12;

/// Most bits of the state a [`GuardTable`] may be keyed by (its size is
/// `2^bits` entries of one to eight bytes, see [`Masks`]: 4 KiB for a group
/// of at most 8 commands, so the tables of a model's groups stay in the
/// first- or second-level cache).
pub(super) const MAX_TABLE_BITS: u32 = 12;

/// The entries of a [`GuardTable`], in the narrowest integers that hold a
/// bit per command: most groups have a few commands, and a table of bytes
/// takes an eighth of the cache that one of `u64`s would.
enum Masks {
    U8(Box<[u8]>),
    U16(Box<[u16]>),
    U32(Box<[u32]>),
    U64(Box<[u64]>),
}

impl Masks {
    /// The entries `masks`, for a group of `n` commands.
    fn new(n: usize, masks: Vec<u64>) -> Self {
        // Each entry has bits below `n` only, so the casts are exact.
        match n {
            0..=8 => Masks::U8(masks.iter().map(|&m| m as u8).collect()),
            9..=16 => Masks::U16(masks.iter().map(|&m| m as u16).collect()),
            17..=32 => Masks::U32(masks.iter().map(|&m| m as u32).collect()),
            _ => Masks::U64(masks.into()),
        }
    }

    #[inline(always)]
    fn get(&self, key: usize) -> u64 {
        match self {
            Masks::U8(m) => u64::from(m[key]),
            Masks::U16(m) => u64::from(m[key]),
            Masks::U32(m) => u64::from(m[key]),
            Masks::U64(m) => m[key],
        }
    }
}

/// The enabled commands of a group (at most 64) for every valuation of the
/// fields its guards read. Exact because those guards read nothing else
/// and cannot fail: entry `key(s)` has bit `j` set iff the guard of
/// `cmds[j]` holds in `s`, for every state `s` (entries of keys beyond a
/// variable's range are never read).
struct GuardTable {
    /// The fields, each with its bit offset in the key.
    fields: Box<[(Field, u32)]>,
    /// Per key, the enabled commands as bits of `cmds`.
    masks: Masks,
    /// The group's commands, in their order.
    cmds: Box<[u32]>,
}

impl GuardTable {
    /// The table of the commands `cmds` of `prog`, when it exists.
    fn new(prog: &Program, cmds: &[u32]) -> Option<GuardTable> {
        if cmds.len() > 64 {
            return None;
        }
        let guards: Vec<Guard> = cmds
            .iter()
            .map(|&c| Guard::new(&prog.commands[c as usize].guard))
            .collect();
        let mut fields: Vec<(Field, u32)> = Vec::new();
        let mut bits = 0;
        for g in &guards {
            for f in g.fields()? {
                if fields.iter().all(|(x, _)| *x != f) {
                    fields.push((f, bits));
                    bits += f.bits();
                    if bits > MAX_TABLE_BITS {
                        return None;
                    }
                }
            }
        }
        let mut s = vec![0u64; prog.words];
        let masks: Vec<u64> = (0..1usize << bits)
            .map(|key| {
                for &(f, off) in &fields {
                    f.set(&mut s, (key >> off) as u64);
                }
                guards.iter().enumerate().fold(0u64, |m, (j, g)| {
                    // `fields()` is `Some`: atoms only, which cannot fail.
                    m | u64::from(g.eval(&s) == Ok(true)) << j
                })
            })
            .collect();
        Some(GuardTable {
            fields: fields.into(),
            masks: Masks::new(cmds.len(), masks),
            cmds: cmds.into(),
        })
    }

    /// The enabled commands in state `s`, as bits of `cmds`.
    #[inline(always)]
    fn mask(&self, s: &[u64]) -> u64 {
        let key = self
            .fields
            .iter()
            .fold(0usize, |k, &(f, off)| k | (f.get(s) as usize) << off);
        self.masks.get(key)
    }
}

/// The commands of one [`GuardIndex`] enabled in one state, in order:
/// read from its table, or found by evaluating the guards of its bucket.
/// [`Enabled::next`] takes the state and the flat commands each time, so
/// that the caller may change other parts of the explorer in between.
pub(super) struct Enabled<'g> {
    cmds: &'g [u32],
    /// Table: the enabled commands not yet returned, as bits of `cmds`.
    mask: u64,
    /// Bucket: the next candidate to evaluate; `None` for a table.
    scan: Option<usize>,
}

impl Enabled<'_> {
    /// The next enabled command, or the error of the next guard that fails.
    #[inline]
    pub(super) fn next(
        &mut self,
        flat: &[FlatCommand],
        s: &[u64],
    ) -> Option<Result<u32, super::super::expr::EvalError>> {
        let Some(at) = &mut self.scan else {
            if self.mask == 0 {
                return None;
            }
            let j = self.mask.trailing_zeros();
            self.mask &= self.mask - 1;
            return Some(Ok(self.cmds[j as usize]));
        };
        while let Some(&c) = self.cmds.get(*at) {
            *at += 1;
            match flat[c as usize].guard.eval(s) {
                Ok(true) => return Some(Ok(c)),
                Ok(false) => {}
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}

impl GuardIndex {
    /// The index of module `m`'s unlabelled commands.
    pub(super) fn unlabelled(prog: &Program, m: u32, tables: bool) -> Self {
        let cmds: Vec<u32> = prog
            .unlabelled
            .iter()
            .copied()
            .filter(|&c| prog.commands[c as usize].module == m)
            .collect();
        Self::new(prog, &cmds, tables)
    }

    /// The index of the commands `cmds`, with a [`GuardTable`] when
    /// `tables` holds and the group has one.
    pub(super) fn new(prog: &Program, cmds: &[u32], tables: bool) -> Self {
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
        let table = tables.then(|| GuardTable::new(prog, cmds)).flatten();
        let Some((var, _)) = best else {
            return GuardIndex {
                var: None,
                buckets: vec![cmds.to_vec()],
                table,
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
            table,
        }
    }

    /// The commands whose guards hold in state `s`, in order (see
    /// [`Enabled`]).
    #[inline(always)]
    pub(super) fn enabled(&self, s: &[u64]) -> Enabled<'_> {
        match &self.table {
            Some(t) => Enabled {
                cmds: &t.cmds,
                mask: t.mask(s),
                scan: None,
            },
            None => Enabled {
                cmds: self.candidates(s),
                mask: 0,
                scan: Some(0),
            },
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

#[cfg(test)]
mod tests {
    use super::super::store::{StateStore, DENSE_MAX_SLOTS};
    use super::*;

    /// Guards of every kind an atom-only table takes (comparisons, `!b`, a
    /// boolean, disjunctions, `mod`, `true`) over variables with non-zero
    /// low bounds, two groups without a table (a tree part; too many bits),
    /// and a synchronised action.
    const MODEL: &str = "mdp
module a
  x : [-2..5] init 0;
  b : bool init false;
  c : [1..3] init 1;
  [] x < 3 & !b -> (x' = x + 1);
  [] x = 3 | x = -1 -> (b' = !b);
  [] b & c >= 2 -> (c' = 1);
  [] mod(x, 3) = 1 -> (c' = min(c + 1, 3));
  [] true -> (x' = 0);
  [go] c = 2 | c = 3 -> (x' = -2);
  [go] x * c > 4 -> (c' = 1);
endmodule
module z
  w : [0..5000] init 0;
  [go] w < 10 & x > 0 -> (w' = w + 1);
  [go] w = 3 -> (w' = 0);
endmodule
";

    /// On every valuation of the variables, a group's table (where it has
    /// one) gives the same enabled commands, in the same order, as the
    /// evaluation of its guards one by one; the groups that must not have a
    /// table have none.
    #[test]
    fn tables_agree_with_the_guards() {
        let prog = super::super::super::compile_str("m.prism", MODEL, &[]).expect("compiles");
        let store = StateStore::new(&prog, DENSE_MAX_SLOTS);
        let flat: Vec<FlatCommand> = prog
            .commands
            .iter()
            .map(|c| FlatCommand::new(&prog, &store, c))
            .collect();
        let mut groups = vec![GuardIndex::unlabelled(&prog, 0, true)];
        groups.extend(
            prog.sync
                .iter()
                .flatten()
                .map(|c| GuardIndex::new(&prog, c, true)),
        );
        let tabled: Vec<bool> = groups.iter().map(|g| g.table.is_some()).collect();
        // a's unlabelled: atoms only; a's [go]: a tree part (`x * c`); z's
        // [go]: w has 13 bits.
        assert_eq!(tabled, [true, false, false]);
        let ranges: Vec<(i64, i64)> = prog.vars.iter().map(|v| (v.low, v.high)).collect();
        let mut seen = 0u64;
        let mut values: Vec<i64> = ranges.iter().map(|r| r.0).collect();
        loop {
            let mut s = vec![0u64; prog.words];
            for (v, &x) in prog.vars.iter().zip(&values) {
                s[v.vref.word as usize] |= ((x - v.low) as u64) << v.vref.shift;
            }
            for g in &groups {
                let mut got = Vec::new();
                let mut it = g.enabled(&s);
                while let Some(c) = it.next(&flat, &s) {
                    got.push(c.expect("no guard here fails"));
                }
                let cmds = g.table.as_ref().map_or(&g.buckets[0][..], |t| &t.cmds[..]);
                let want: Vec<u32> = cmds
                    .iter()
                    .copied()
                    .filter(|&c| flat[c as usize].guard.eval(&s) == Ok(true))
                    .collect();
                assert_eq!(got, want, "state {values:?}");
                seen |= got.iter().fold(0, |m, &c| m | 1 << c);
            }
            // The next valuation (w only over 0..12, where its guards change).
            let mut k = 0;
            loop {
                if k == values.len() {
                    // Every command was enabled somewhere.
                    assert_eq!(seen.count_ones() as usize, prog.commands.len());
                    return;
                }
                let hi = if prog.vars[k].name == "w" {
                    12
                } else {
                    ranges[k].1
                };
                if values[k] < hi {
                    values[k] += 1;
                    break;
                }
                values[k] = ranges[k].0;
                k += 1;
            }
        }
    }
}
