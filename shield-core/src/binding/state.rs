//! From raw signal values to the values of the model's variables, in
//! constant time; the table's state encoder then maps them to a row
//! (`Table::row_of`, constant time as well).
//!
//! For a given binding, [`variable_values`] executes the same instruction
//! sequence whatever the signal values: every loop runs over table
//! dimensions (variables, thresholds, affine rows), comparisons become 0/1
//! integers, and choices are bit-masks.

use nalgebra::{SMatrix, SVector};

use super::spec::{i64_at, BindingSpec, Source, AFFINE_DIM, AFFINE_FRAC, MAX_AFFINE_MAPS};
use super::{MAX_SIGNALS, MAX_VARIABLES};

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

/// The value of every variable (`lo + digit`, in the binding's order, which
/// is the table encoder's), written into `values[..V]`; the entries past
/// the binding's variables are left as they are.
///
/// Not inlined, so that its instruction count can be measured on its own
/// (the firmware's step-count check).
#[inline(never)]
pub fn variable_values(
    spec: &BindingSpec<'_>,
    signals: &[i64; MAX_SIGNALS],
    values: &mut [i32; MAX_VARIABLES],
) {
    let y = affine_outputs(spec, signals);
    for (i, v) in spec.variables.iter().enumerate() {
        let radix = BindingSpec::radix(v);
        let digit = match v.source {
            Source::Bins {
                signal,
                first,
                descending,
            } => {
                let raw = signals[signal as usize % MAX_SIGNALS];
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
        // `digit <= hi - lo` (bins: at most `hi - lo` thresholds passed;
        // affine: clamped), so the value is in `lo..=hi`.
        if let Some(x) = values.get_mut(i) {
            *x = v.lo.wrapping_add(digit as i32);
        }
    }
}
