//! Exact binomial tails and Clopper–Pearson bounds.
//!
//! `P(Bin(n, p) ≥ k) = I_p(k, n − k + 1)` and `P(Bin(n, p) ≤ k) =
//! I_{1−p}(n − k, k + 1)`, with `I` the regularised incomplete beta
//! function (continued fraction of Numerical Recipes §6.4, evaluated on the
//! side where it converges, with `ln Γ` by Lanczos' approximation, `g = 7`,
//! relative error about 1e-15). Both tails are monotone in `p`, so the
//! bounds are found by bisection to the last bit and then widened by
//! [`WIDEN`], which covers the functions' rounding with a wide margin.

/// Added below a lower and above an upper bound, to make the floating-point
/// bound conservative (the tails are computed to about 1e-13 relative; a
/// change of `p` by 1e-12 moves the tails by far more at the sample sizes
/// here).
pub const WIDEN: f64 = 1e-12;

/// `ln Γ(x)` for `x > 0` (Lanczos, `g = 7`, 9 coefficients).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The continued fraction of `I_x(a, b)` (modified Lentz), valid for
/// `x < (a + 1) / (a + b + 2)`.
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..=10_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// The regularised incomplete beta function `I_x(a, b)`, `a, b > 0`.
pub fn inc_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front = (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (-x).ln_1p()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

/// `P(Bin(n, p) ≥ k)`.
pub fn upper_tail(n: u64, k: u64, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if k > n {
        return 0.0;
    }
    inc_beta(k as f64, (n - k + 1) as f64, p)
}

/// `P(Bin(n, p) ≤ k)`.
pub fn lower_tail(n: u64, k: u64, p: f64) -> f64 {
    if k >= n {
        return 1.0;
    }
    inc_beta((n - k) as f64, (k + 1) as f64, 1.0 - p)
}

/// The Clopper–Pearson interval of `k` successes in `n > 0` trials with
/// `tail` in each tail: `lo` the `p` with `P(X ≥ k) = tail` (0 when
/// `k = 0`), `hi` the `p` with `P(X ≤ k) = tail` (1 when `k = n`); so
/// `P(p ∉ [lo, hi]) ≤ 2 · tail` for every true `p`. Widened by [`WIDEN`].
pub fn clopper_pearson(n: u64, k: u64, tail: f64) -> (f64, f64) {
    let k = k.min(n);
    let lo = if k == 0 {
        0.0
    } else {
        // upper_tail is increasing in p: the largest p with tail ≤ `tail`.
        let (mut a, mut b) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if upper_tail(n, k, m) <= tail {
                a = m;
            } else {
                b = m;
            }
        }
        (a - WIDEN).max(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        // lower_tail is decreasing in p: the smallest p with tail ≤ `tail`.
        let (mut a, mut b) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if lower_tail(n, k, m) <= tail {
                b = m;
            } else {
                a = m;
            }
        }
        (b + WIDEN).min(1.0)
    };
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `P(Bin(n, p) ≤ k)` by summing the probabilities (small `n`).
    fn direct_lower(n: u64, k: u64, p: f64) -> f64 {
        let mut c = 1.0f64;
        let mut sum = 0.0;
        for i in 0..=n {
            if i <= k {
                sum += c * p.powi(i as i32) * (1.0 - p).powi((n - i) as i32);
            }
            c = c * (n - i) as f64 / (i + 1) as f64;
        }
        sum
    }

    #[test]
    fn tails_match_the_direct_sums() {
        for &(n, k, p) in &[(10, 3, 0.2), (30, 0, 0.05), (30, 29, 0.9), (50, 25, 0.5)] {
            let d = direct_lower(n, k, p);
            assert!((lower_tail(n, k, p) - d).abs() < 1e-12, "{n} {k} {p}");
            let u = 1.0
                - if k == 0 {
                    0.0
                } else {
                    direct_lower(n, k - 1, p)
                };
            assert!((upper_tail(n, k, p) - u).abs() < 1e-12, "{n} {k} {p}");
        }
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
    }

    #[test]
    fn clopper_pearson_known_values() {
        // k = 0: hi = 1 − tail^(1/n); k = n: lo = tail^(1/n).
        let (lo, hi) = clopper_pearson(100, 0, 0.025);
        assert_eq!(lo, 0.0);
        assert!((hi - (1.0 - 0.025f64.powf(0.01))).abs() < 1e-10);
        let (lo, hi) = clopper_pearson(100, 100, 0.025);
        assert!((lo - 0.025f64.powf(0.01)).abs() < 1e-10 && hi == 1.0);
        // n = 10, k = 3, 95%: [0.066739, 0.652453] (standard tables).
        let (lo, hi) = clopper_pearson(10, 3, 0.025);
        assert!((lo - 0.066739).abs() < 1e-5 && (hi - 0.652453).abs() < 1e-5);
        // Tiny tails at large n stay finite and ordered.
        let (lo, hi) = clopper_pearson(100_000, 10_000, 1e-15);
        assert!(0.09 < lo && lo < 0.1 && 0.1 < hi && hi < 0.11);
    }
}
