//! From raw signal values to the table's abstract state, in constant time.
//!
//! For a given binding, [`abstract_index`] and [`table_state`] execute the
//! same instruction sequence whatever the signal values: every loop runs
//! over table dimensions (variables, thresholds, affine rows), comparisons
//! become 0/1 integers, and choices are bit-masks. The only data-dependent
//! memory access is the state-map read, whose address but not timing
//! depends on the data on the cache-less Cortex-M parts we target.

use nalgebra::{SMatrix, SVector};

use super::spec::{
    i64_at, BindingSpec, Source, AFFINE_DIM, AFFINE_FRAC, MAX_AFFINE_MAPS, NO_STATE,
};
use super::MAX_SIGNALS;
use crate::bytes::u32_at;

/// Branch-free `a` if `c` else `b` on `i64`.
#[inline(always)]
fn select_i64(c: bool, a: i64, b: i64) -> i64 {
    let m = 0i64.wrapping_sub(c as i64);
    (a & m) | (b & !m)
}

/// Number of thresholds in `thr[first..first + count]` that `raw` passes:
/// `raw >= t`, or `raw <= t` when `descending`. Constant time per `count`.
#[inline(always)]
pub(crate) fn bin_of(
    raw: i64,
    thresholds: &[u8],
    first: usize,
    count: usize,
    descending: bool,
) -> u32 {
    let mut n = 0u32;
    for i in 0..count {
        let t = i64_at(thresholds, first + i);
        let ge = (raw >= t) as u32;
        let le = (raw <= t) as u32;
        let d = descending as u32;
        n += (le & d) | (ge & (1 - d));
    }
    n
}

/// The outputs `y = W · x + b` of every affine map of the binding (rows
/// of maps that do not exist are 0).
#[inline(always)]
fn affine_outputs(
    spec: &BindingSpec<'_>,
    values: &[i64; MAX_SIGNALS],
) -> [[i64; AFFINE_DIM]; MAX_AFFINE_MAPS] {
    let mut out = [[0i64; AFFINE_DIM]; MAX_AFFINE_MAPS];
    for (m, map) in spec.affine.iter().enumerate() {
        let w = SMatrix::<i64, AFFINE_DIM, AFFINE_DIM>::from_fn(|r, c| map.weights[r][c]);
        let x = SVector::<i64, AFFINE_DIM>::from_fn(|j, _| {
            // Unused inputs have zero weights (checked at load), so reading
            // signal 0 for them is harmless.
            values[map.inputs[j] as usize % MAX_SIGNALS]
        });
        let b = SVector::<i64, AFFINE_DIM>::from_row_slice(&map.bias);
        // No overflow: the loader bounds |W|·max|raw| + |b| by i64::MAX.
        let y = w * x + b;
        out[m].copy_from_slice(y.as_slice());
    }
    out
}

/// The digits of the valuation (one per variable, `value - lo`), written
/// into `digits`; returns the mixed-radix index, the first variable the
/// most significant digit.
///
/// Not inlined, so that its instruction count can be measured on its own
/// (the firmware's step-count check).
#[inline(never)]
pub fn abstract_index(
    spec: &BindingSpec<'_>,
    values: &[i64; MAX_SIGNALS],
    digits: &mut [u32; super::MAX_VARIABLES],
) -> u32 {
    let y = affine_outputs(spec, values);
    let mut index = 0u32;
    for (i, v) in spec.variables.iter().enumerate() {
        let radix = BindingSpec::radix(v);
        let digit = match v.source {
            Source::Bins {
                signal,
                first,
                descending,
            } => {
                let raw = values[signal as usize % MAX_SIGNALS];
                bin_of(
                    raw,
                    spec.thresholds,
                    first as usize,
                    (radix - 1) as usize,
                    descending,
                )
            }
            Source::Affine { map, row } => {
                let fixed = y[map as usize % MAX_AFFINE_MAPS][row as usize % AFFINE_DIM];
                // Arithmetic shift right is floor division by 2^FRAC.
                let value = fixed >> AFFINE_FRAC;
                let lo = v.lo as i64;
                let hi = v.hi as i64;
                let clamped = select_i64(value < lo, lo, select_i64(value > hi, hi, value));
                (clamped - lo) as u32
            }
        };
        digits[i] = digit;
        index = index.wrapping_mul(radix).wrapping_add(digit);
    }
    index
}

/// The table's abstract state of mixed-radix index `index`: the state map's
/// entry, or `index` itself when the binding has no map. [`NO_STATE`] for a
/// valuation that is not a model state.
#[inline(always)]
pub fn table_state(spec: &BindingSpec<'_>, index: u32) -> u32 {
    if spec.state_map.is_empty() {
        index
    } else {
        // A map exists: its size is the number of valuations (checked at
        // load) and `index` is below it by construction of the digits.
        let v = u32_at(spec.state_map, index as usize);
        let present = (index as usize) < spec.state_map.len() / 4;
        crate::bytes::select(present as u32, v, NO_STATE)
    }
}
