//! Labels and valuations of the explored states: the model's own labels
//! evaluated on every state (in parallel blocks) and the variable values;
//! and label predicates evaluated on a model's valuations.

use super::super::ast::Span;
use super::super::compile::{eval_error, Program};
use super::super::expr::{Packed, Unpacked};
use super::super::kernel::Guard;
use super::state_string;
use super::store::StateStore;
use crate::model::error::ModelError;
use crate::model::mdp::Mdp;

/// Below this many states, labels and valuations are computed on the
/// calling thread (spawning costs more than it saves).
pub(super) const PARALLEL_MIN_STATES: u32 = 1 << 16;

/// The model's own labels (bit sets, in declaration order) and the
/// valuations (`n * vars` values) of the explored states.
///
/// Both are independent per state, so the states are cut into one block
/// per core (block boundaries at multiples of 64, so every block owns whole
/// label words) and the blocks run on scoped threads, each writing its own
/// part of the final vectors (no per-block copies). The reported error is
/// the one a sequential pass (labels outer, states inner) would report
/// first: the smallest (label, state) pair over all blocks.
pub(super) fn annotate(
    prog: &Program,
    store: &StateStore,
    n: u32,
) -> Result<(Vec<Vec<u64>>, Vec<i32>), ModelError> {
    type Failure = (usize, u32, ModelError);
    let nv = prog.vars.len();
    let words = (n as usize).div_ceil(64);
    let mut labels = vec![vec![0u64; words]; prog.labels.len()];
    let mut values = vec![0i32; n as usize * nv];
    // The labels in flat form: the same values and errors as the trees.
    let label_guards: Vec<Guard> = prog.labels.iter().map(|(_, e)| Guard::new(e)).collect();
    // States `lo..hi` into their label words (one slice per label) and
    // valuation rows.
    let block =
        |lo: u32, hi: u32, bits: Vec<&mut [u64]>, vals: &mut [i32]| -> Result<(), Failure> {
            for (l, (e, bits)) in label_guards.iter().zip(bits).enumerate() {
                for s in lo..hi {
                    let st = store.state(s);
                    let holds = e.eval(st).map_err(|err| {
                        (l, s, eval_error(&prog.src, err, state_string(prog, st)))
                    })?;
                    let k = (s - lo) as usize;
                    bits[k / 64] |= u64::from(holds) << (k % 64);
                }
            }
            if nv > 0 {
                for (row, s) in vals.chunks_exact_mut(nv).zip(lo..hi) {
                    let view = Packed(store.state(s));
                    for (x, v) in row.iter_mut().zip(&prog.vars) {
                        *x = super::super::expr::StateView::get(&view, &v.vref) as i32;
                    }
                }
            }
            Ok(())
        };
    let threads = if n < PARALLEL_MIN_STATES {
        1
    } else {
        std::thread::available_parallelism().map_or(1, |t| t.get().min(8)) as u32
    };
    // States per block: a multiple of 64, so blocks own whole label words.
    let per = (n.div_ceil(threads).div_ceil(64) * 64).max(64);
    let bounds: Vec<(u32, u32)> = (0..n.div_ceil(per))
        .map(|b| (b * per, ((b + 1) * per).min(n)))
        .collect();
    let mut parts: Vec<(Vec<&mut [u64]>, &mut [i32])> = bounds
        .iter()
        .map(|_| (Vec::with_capacity(labels.len()), Default::default()))
        .collect();
    for bits in labels.iter_mut() {
        for (part, chunk) in parts.iter_mut().zip(bits.chunks_mut(per as usize / 64)) {
            part.0.push(chunk);
        }
    }
    if nv > 0 {
        for (part, chunk) in parts.iter_mut().zip(values.chunks_mut(per as usize * nv)) {
            part.1 = chunk;
        }
    }
    let results: Vec<Result<(), Failure>> = if bounds.len() <= 1 {
        bounds
            .iter()
            .zip(parts)
            .map(|(&(lo, hi), (bits, vals))| block(lo, hi, bits, vals))
            .collect()
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = bounds
                .iter()
                .zip(parts)
                .map(|(&(lo, hi), (bits, vals))| {
                    let block = &block;
                    scope.spawn(move || block(lo, hi, bits, vals))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                .collect()
        })
    };
    let mut first_error: Option<Failure> = None;
    for e in results.into_iter().filter_map(Result::err) {
        if first_error.as_ref().is_none_or(|f| (e.0, e.1) < (f.0, f.1)) {
            first_error = Some(e);
        }
    }
    match first_error {
        Some((_, _, e)) => Err(e),
        None => Ok((labels, values)),
    }
}

/// Evaluates a compiled predicate on every state of `mdp` using its
/// valuations (which must be in the program's variable order); the result
/// is a label bit set. Errors point into `src`.
pub(crate) fn predicate_bits(
    src: &crate::model::error::Source,
    pred: &super::super::expr::BExpr,
    mdp: &Mdp,
    span: Span,
) -> Result<Vec<u64>, ModelError> {
    let Some(vals) = &mdp.valuations else {
        return Err(ModelError::Invalid {
            message: "the model has no variable valuations".into(),
            src: src.clone(),
            span: span.source_span(),
        });
    };
    let nv = vals.names.len();
    let mut bits = vec![0u64; (mdp.num_states as usize).div_ceil(64)];
    for s in 0..mdp.num_states as usize {
        let row = vals.values.get(s * nv..s * nv + nv).unwrap_or(&[]);
        if pred
            .eval(&Unpacked(row))
            .map_err(|e| eval_error(src, e, format!("state {s}")))?
        {
            bits[s / 64] |= 1 << (s % 64);
        }
    }
    Ok(bits)
}
