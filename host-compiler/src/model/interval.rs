//! Interval MDPs: each transition of a choice has a probability interval
//! `[lo, hi]`, and the choice's distribution is any `P` with
//! `lo ≤ P ≤ hi` and `Σ P = 1` (chosen by nature, step by step).
//!
//! The one rule for an interval choice, shared by the DRN, JSON and UMB readers:
//!
//! * every bound is finite and `0 ≤ lo ≤ hi ≤ 1`;
//! * the set of distributions is not empty: `Σ lo ≤ 1 ≤ Σ hi`, both
//!   within [`SUM_TOLERANCE`](super::distribution::SUM_TOLERANCE);
//! * duplicate successors are merged (their bounds added, `hi` capped at
//!   1), and successors with `hi = 0` dropped: they are impossible;
//! * a choice whose intervals are all points (`lo = hi`), or whose `Σ lo`
//!   or `Σ hi` is 1 within the tolerance (then only one distribution
//!   fits), is an exact distribution and goes through
//!   [`distribution::merge_and_renormalise`] like any other: a model whose
//!   intervals are all points is read as the exact MDP, bit for bit;
//! * otherwise every bound is tightened to what some distribution of the
//!   set attains (`lo ≥ 1 − Σ hi of the others`, `hi ≤ 1 − Σ lo of the
//!   others`), which leaves the set unchanged.
//!
//! [`Mdp::prob`](super::Mdp::prob) of an interval transition holds a
//! nominal distribution of the set with every successor positive
//! ([`nominal`]): what `simulate` samples and what the support-based
//! passes (product, winning region) see. Robust synthesis reads the
//! bounds from [`Intervals`].

use super::distribution;

/// The bounds of every transition of an interval MDP, parallel to
/// [`Mdp::succ`](super::Mdp::succ). Exact transitions have `lo = hi = p`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Intervals {
    /// Lower bound per transition.
    pub lo: Vec<f64>,
    /// Upper bound per transition.
    pub hi: Vec<f64>,
}

/// A checked choice, ready to append to a model.
#[derive(Debug, Clone, PartialEq)]
pub enum Choice {
    /// One distribution: `(successor, probability)`, merged and
    /// renormalised.
    Exact(Vec<(u32, f64)>),
    /// `(successor, lo, hi, nominal)` by successor, `0 < hi`, tightened.
    Interval(Vec<(u32, f64, f64, f64)>),
}

/// Checks and normalises the interval choice `t` of `(successor, lo, hi)`
/// (see the module docs). The error says what is wrong, for the reader to
/// put into a diagnostic with its span.
pub fn check_choice(mut t: Vec<(u32, f64, f64)>) -> Result<Choice, String> {
    for &(s, lo, hi) in &t {
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 1.0) {
            return Err(format!(
                "the interval [{lo}, {hi}] to state {s} is not within 0 ≤ lo ≤ hi ≤ 1"
            ));
        }
    }
    if t.iter().all(|x| x.1 == x.2) {
        let mut p: Vec<(u32, f64)> = t.iter().map(|x| (x.0, x.1)).collect();
        let sum: f64 = p.iter().map(|x| x.1).sum();
        if p.is_empty() || !distribution::sums_to_one(sum) {
            return Err(format!(
                "the probabilities of this choice sum to {sum}, not 1"
            ));
        }
        distribution::merge_and_renormalise(&mut p);
        return Ok(Choice::Exact(p));
    }
    t.sort_by_key(|x| x.0);
    let mut merged: Vec<(u32, f64, f64)> = Vec::with_capacity(t.len());
    for &(s, lo, hi) in &t {
        match merged.last_mut() {
            Some(last) if last.0 == s => {
                last.1 = (last.1 + lo).min(1.0);
                last.2 = (last.2 + hi).min(1.0);
            }
            _ => merged.push((s, lo, hi)),
        }
    }
    merged.retain(|x| x.2 > 0.0);
    let sum_lo: f64 = merged.iter().map(|x| x.1).sum();
    let sum_hi: f64 = merged.iter().map(|x| x.2).sum();
    if sum_lo > 1.0 + distribution::SUM_TOLERANCE {
        return Err(format!(
            "the lower bounds of this choice sum to {sum_lo}, more than 1"
        ));
    }
    if sum_hi < 1.0 - distribution::SUM_TOLERANCE {
        return Err(format!(
            "the upper bounds of this choice sum to {sum_hi}, less than 1"
        ));
    }
    // Only one distribution fits: the lower (upper) bounds themselves.
    if distribution::sums_to_one(sum_lo) || distribution::sums_to_one(sum_hi) {
        let at_lo = distribution::sums_to_one(sum_lo);
        let mut p: Vec<(u32, f64)> = merged
            .iter()
            .map(|x| (x.0, if at_lo { x.1 } else { x.2 }))
            .collect();
        distribution::merge_and_renormalise(&mut p);
        return Ok(Choice::Exact(p));
    }
    // Here Σ lo < 1 < Σ hi: tighten each bound to the attainable range.
    let tightened: Vec<(u32, f64, f64)> = merged
        .iter()
        .map(|&(s, lo, hi)| {
            // Only a tightening beyond rounding moves a bound (a bound off
            // by an ulp from its attainable value is the same set).
            let tight_lo = 1.0 - (sum_hi - hi);
            let tight_hi = 1.0 - (sum_lo - lo);
            let lo2 = if tight_lo > lo + 1e-12 { tight_lo } else { lo };
            let hi2 = if tight_hi < hi - 1e-12 { tight_hi } else { hi };
            (s, lo2.clamp(0.0, 1.0), hi2.clamp(lo2.clamp(0.0, 1.0), 1.0))
        })
        .collect();
    let nominal = nominal(&tightened);
    Ok(Choice::Interval(
        tightened
            .iter()
            .zip(nominal)
            .map(|(&(s, lo, hi), p)| (s, lo, hi, p))
            .collect(),
    ))
}

/// A distribution within the bounds with every successor positive:
/// `lo + λ (hi − lo)` with `λ = (1 − Σ lo) / (Σ hi − Σ lo)`, which lies
/// in `(0, 1)` when `Σ lo < 1 < Σ hi`. Rescaled to sum to 1 in floating
/// point.
pub fn nominal(t: &[(u32, f64, f64)]) -> Vec<f64> {
    let sum_lo: f64 = t.iter().map(|x| x.1).sum();
    let sum_hi: f64 = t.iter().map(|x| x.2).sum();
    let lambda = ((1.0 - sum_lo) / (sum_hi - sum_lo)).clamp(0.0, 1.0);
    let mut p: Vec<((), f64)> = t
        .iter()
        .map(|&(_, lo, hi)| ((), (lo + lambda * (hi - lo)).max(f64::MIN_POSITIVE)))
        .collect();
    distribution::renormalise(&mut p);
    p.into_iter().map(|x| x.1).collect()
}

/// The worst expectation of `value` over the distributions of one interval
/// choice, for the player who minimises (nature in robust synthesis):
/// every successor gets its `lo`, and the remaining mass `1 − Σ lo` goes to
/// the successors in increasing order of value, each up to its `hi`.
///
/// `scratch` holds `(value, lo, hi)` of the successors on entry (any
/// order); it is sorted in place. The result is rounded like any sum;
/// callers subtract a margin where they need a sound lower bound.
pub fn worst_expectation(scratch: &mut [(f64, f64, f64)]) -> f64 {
    scratch.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let mut rem = 1.0;
    let mut sum = 0.0;
    for &(v, lo, _) in scratch.iter() {
        sum += lo * v;
        rem -= lo;
    }
    for &(v, lo, hi) in scratch.iter() {
        if rem <= 0.0 {
            break;
        }
        let extra = (hi - lo).min(rem);
        sum += extra * v;
        rem -= extra;
    }
    sum
}

/// The smallest expectation of `value` over the *vertices* of one interval
/// choice's distribution set that put positive mass on some successor with
/// `outside[i]` set (`scratch[i] = (value, lo, hi)`, sorted by value as
/// [`worst_expectation`] leaves it), or `None` if no vertex does.
///
/// Every vertex is the greedy fill of [`worst_expectation`] for some order
/// of the successors. For a fixed successor `u`, the expectation as a
/// function of `u`'s mass is convex and piecewise linear with breakpoints
/// at the vertices, which are `u` inserted at position `k` of the sorted
/// others; so the minimum over the vertices with `u` positive is the
/// minimum over those insertions with positive mass for `u`. Cost
/// `O(m³)` for `m` successors; used between sweeps only.
pub fn worst_leaving_vertex(scratch: &[(f64, f64, f64)], outside: &[bool]) -> Option<f64> {
    let m = scratch.len();
    let base_rem = 1.0 - scratch.iter().map(|x| x.1).sum::<f64>();
    let base: f64 = scratch.iter().map(|x| x.1 * x.0).sum();
    let mut best: Option<f64> = None;
    let mut order: Vec<usize> = Vec::with_capacity(m);
    for u in (0..m).filter(|&u| outside[u]) {
        if scratch[u].1 > 0.0 {
            // Every vertex gives `u` mass: the unconstrained minimum is one.
            let mut s = scratch.to_vec();
            let v = worst_expectation(&mut s);
            best = Some(best.map_or(v, |b: f64| b.min(v)));
            continue;
        }
        for k in 0..m {
            order.clear();
            order.extend((0..m).filter(|&i| i != u));
            order.insert(k.min(order.len()), u);
            let (mut rem, mut sum, mut u_mass) = (base_rem, base, 0.0);
            for &i in &order {
                if rem <= 0.0 {
                    break;
                }
                let extra = (scratch[i].2 - scratch[i].1).min(rem);
                sum += extra * scratch[i].0;
                rem -= extra;
                if i == u {
                    u_mass = extra;
                }
            }
            if u_mass > 0.0 {
                best = Some(best.map_or(sum, |b: f64| b.min(sum)));
            } else {
                // Later insertions give `u` no mass either.
                break;
            }
        }
    }
    best
}

/// The bounds of the interval choices of a model being read: the first
/// transition of each and its `(lo, hi)` per transition.
pub type Patches = Vec<(usize, Vec<(f64, f64)>)>;

/// Appends a checked choice's transitions to `mdp` (successors and
/// nominal probabilities), recording an interval choice's bounds in
/// `patches` for [`assemble`].
pub fn push_choice(mdp: &mut super::Mdp, choice: Choice, patches: &mut Patches) {
    match choice {
        Choice::Exact(t) => {
            for (s, p) in t {
                mdp.succ.push(s);
                mdp.prob.push(p);
            }
        }
        Choice::Interval(t) => {
            patches.push((mdp.succ.len(), t.iter().map(|x| (x.1, x.2)).collect()));
            for (s, _, _, p) in t {
                mdp.succ.push(s);
                mdp.prob.push(p);
            }
        }
    }
}

/// Sets `mdp.intervals` from the interval choices read (`lo = hi = p` for
/// the exact transitions); leaves it `None` when there were none.
pub fn assemble(mdp: &mut super::Mdp, patches: Patches) {
    if patches.is_empty() {
        return;
    }
    let mut lo: Vec<f64> = mdp.prob.iter().collect();
    let mut hi = lo.clone();
    for (start, bounds) in patches {
        for (k, (l, h)) in bounds.into_iter().enumerate() {
            lo[start + k] = l;
            hi[start + k] = h;
        }
    }
    mdp.intervals = Some(Intervals { lo, hi });
}

/// Parses an interval `[lo, hi]` (each bound a decimal or `p/q`).
pub fn parse_interval(s: &str, parse: impl Fn(&str) -> Option<f64>) -> Option<(f64, f64)> {
    let inner = s.trim().strip_prefix('[')?.strip_suffix(']')?;
    let (a, b) = inner.split_once(',')?;
    Some((parse(a.trim())?, parse(b.trim())?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_intervals_are_the_exact_distribution_bit_for_bit() {
        let c = check_choice(vec![(1, 0.5, 0.5), (0, 0.25, 0.25), (1, 0.25, 0.25)]).unwrap();
        assert_eq!(c, Choice::Exact(vec![(0, 0.25), (1, 0.75)]));
    }

    #[test]
    fn bounds_are_validated() {
        assert!(check_choice(vec![(0, 0.6, 0.5)]).is_err());
        assert!(check_choice(vec![(0, -0.1, 0.5), (1, 0.5, 1.0)]).is_err());
        assert!(check_choice(vec![(0, 0.6, 0.7), (1, 0.6, 0.7)])
            .unwrap_err()
            .contains("lower bounds"));
        assert!(check_choice(vec![(0, 0.1, 0.3), (1, 0.1, 0.3)])
            .unwrap_err()
            .contains("upper bounds"));
    }

    #[test]
    fn bounds_are_tightened_and_the_nominal_is_inside() {
        let Choice::Interval(t) = check_choice(vec![(0, 0.0, 1.0), (1, 0.2, 0.3)]).unwrap() else {
            panic!("an interval choice");
        };
        // State 0 gets at least 1 − 0.3 and at most 1 − 0.2.
        assert!((t[0].1 - 0.7).abs() < 1e-15 && (t[0].2 - 0.8).abs() < 1e-15);
        let sum: f64 = t.iter().map(|x| x.3).sum();
        assert!((sum - 1.0).abs() < 1e-15);
        assert!(t.iter().all(|x| x.1 <= x.3 && x.3 <= x.2 && x.3 > 0.0));
    }

    #[test]
    fn nature_fills_the_lowest_values_first() {
        let mut s = vec![(1.0, 0.1, 0.5), (0.0, 0.2, 0.6), (0.5, 0.0, 0.3)];
        // lo: 0.1·1 + 0; the remaining 0.7 goes 0.4 to value 0, 0.3 to 0.5.
        let v = worst_expectation(&mut s);
        assert!((v - (0.1 + 0.15)).abs() < 1e-15, "{v}");
    }

    #[test]
    fn the_worst_leaving_vertex_gives_the_outside_successor_least_damage() {
        // Stay (value 0) in [0.5, 1], leave (value 0.9) in [0, 0.5].
        let mut s = vec![(0.9, 0.0, 0.5), (0.0, 0.5, 1.0)];
        assert_eq!(worst_expectation(&mut s), 0.0);
        let outside: Vec<bool> = s.iter().map(|x| x.0 == 0.9).collect();
        let v = worst_leaving_vertex(&s, &outside).unwrap();
        assert!((v - 0.45).abs() < 1e-15, "{v}");
        assert_eq!(worst_leaving_vertex(&s, &[false, false]), None);
    }
}
