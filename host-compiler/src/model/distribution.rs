//! The one rule for successor distributions, shared by every reader and
//! builder (PRISM, DRN, JSON, UMB, multi-agent JSON and PRISM-games `csg`).
//!
//! A distribution is accepted when its probabilities sum to 1 within
//! [`SUM_TOLERANCE`] (1e-6, as Storm and PRISM accept: an export written
//! from `float32` arrays sums to, say, 1.0000000298). Duplicate successors
//! are merged by adding their probabilities, and the merged distribution is
//! divided by its sum, so the model keeps a true distribution: every stored
//! probability is in (0, 1] even where rounding made a merged sum exceed 1
//! (nine updates of 1/9 to one successor sum to 1.0000000000000002). A
//! distribution whose floating-point sum is exactly 1 is stored as given,
//! bit for bit.

/// How far from 1 the probabilities of one distribution may sum.
pub const SUM_TOLERANCE: f64 = 1e-6;

/// Whether `sum` is 1 within [`SUM_TOLERANCE`] (false for NaN).
#[inline]
pub fn sums_to_one(sum: f64) -> bool {
    (sum - 1.0).abs() <= SUM_TOLERANCE
}

/// Sorts `t` by successor (stably, so duplicates are added in their
/// order), merges duplicate successors, drops zero probabilities and
/// rescales with [`renormalise`]. The caller has checked each probability
/// (finite, non-negative) and the sum ([`sums_to_one`]).
pub fn merge_and_renormalise(t: &mut Vec<(u32, f64)>) {
    t.sort_by_key(|x| x.0);
    let mut merged: Vec<(u32, f64)> = Vec::with_capacity(t.len());
    for &(s, p) in t.iter() {
        if p <= 0.0 {
            continue;
        }
        match merged.last_mut() {
            Some(last) if last.0 == s => last.1 += p,
            _ => merged.push((s, p)),
        }
    }
    *t = merged;
    renormalise(t);
}

/// Divides the probabilities of a merged distribution by their sum (taken
/// in order) unless that sum is exactly 1, and caps each at 1 (`p / sum`
/// can round up to just above 1 only when `p` is the whole sum). Positive
/// probabilities stay positive: callers have checked that the sum is
/// within [`SUM_TOLERANCE`] of 1, and dividing by a number that close to 1
/// cannot round a positive `f64` to 0.
pub fn renormalise<T>(t: &mut [(T, f64)]) {
    let sum: f64 = t.iter().fold(0.0, |a, x| a + x.1);
    // `sum <= 0.0` cannot happen after the callers' check; NaN neither.
    if sum == 1.0 || sum.is_nan() || sum <= 0.0 {
        return;
    }
    for x in t.iter_mut() {
        x.1 = (x.1 / sum).min(1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nine_ninths_to_one_successor_become_one() {
        let mut t = vec![(0u32, 1.0 / 9.0); 9];
        let raw: f64 = t.iter().map(|x| x.1).sum();
        assert!(raw > 1.0, "the reproducer's sum exceeds 1: {raw}");
        assert!(sums_to_one(raw));
        merge_and_renormalise(&mut t);
        assert_eq!(t, vec![(0, 1.0)]);
    }

    #[test]
    fn float32_exports_are_rescaled_to_sum_one() {
        // The probabilities of a float32 array, read back as f64.
        let mut t: Vec<(u32, f64)> = [0.1f32, 0.2, 0.7]
            .iter()
            .enumerate()
            .map(|(s, &p)| (s as u32, p as f64))
            .collect();
        let raw: f64 = t.iter().map(|x| x.1).sum();
        assert!((raw - 1.0).abs() > 1e-9 && sums_to_one(raw), "{raw}");
        merge_and_renormalise(&mut t);
        let sum: f64 = t.iter().map(|x| x.1).sum();
        assert!((sum - 1.0).abs() <= 4.0 * f64::EPSILON, "{sum}");
        assert!(t.iter().all(|x| x.1 > 0.0 && x.1 <= 1.0));
    }

    #[test]
    fn exact_distributions_are_kept_bit_for_bit_and_zeros_dropped() {
        let mut t = vec![(2u32, 0.25), (1, 0.5), (2, 0.0), (1, 0.25)];
        merge_and_renormalise(&mut t);
        assert_eq!(t, vec![(1, 0.75), (2, 0.25)]);
    }

    #[test]
    fn the_tolerance_is_one_in_a_million() {
        assert!(sums_to_one(1.0 + 0.9e-6));
        assert!(sums_to_one(1.0 - 0.9e-6));
        assert!(!sums_to_one(1.0 + 1.1e-6));
        assert!(!sums_to_one(0.5));
        assert!(!sums_to_one(f64::NAN));
    }
}
