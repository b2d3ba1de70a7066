//! Host-side cost of the shield: one step (`observe` + `filter`), the
//! pre-emptive query (`observe` + `allowed`) and loading a table
//! (`Table::from_bytes`, which validates everything once).
//!
//! `cargo bench -p shield-core --bench step`. On the target the step is
//! measured exactly, in instructions (`docs/benchmarks/runtime.md`); this
//! bench gives the host figure the issue asks for and the load time, which
//! grows with the table (it recomputes the derived arrays).
// `criterion_group!` defines public functions without docs.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use shield_core::writer::{default_fallback_order, OwnedBody, Provenance};
use shield_core::{Shield, Table};

/// A deterministic pseudo-random generator (xorshift64*), so that every run
/// measures the same tables and inputs.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: u32) -> u32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 32) % n as u64) as u32
    }
}

/// A valid random table with `s` abstract states, `q` DFA states (the last
/// one bad and a sink), `c` letter classes, `k` actions and `m` winning masks.
fn random_table(s: u32, q: u32, c: u32, k: usize, m: u32) -> Vec<u8> {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ (s as u64) << 20 ^ q as u64);
    let bad = q - 1;
    let delta = (0..q * c)
        .map(|i| {
            if i / c == bad {
                bad as u16
            } else {
                rng.below(q) as u16
            }
        })
        .collect();
    let all = if k == 32 { u32::MAX } else { (1u32 << k) - 1 };
    let mut masks = vec![0, 0];
    masks.extend((0..m).map(|_| (rng.below(u32::MAX) & all).max(1)));
    let product_mask = (0..s * q)
        .map(|i| {
            if i % q == bad {
                1
            } else {
                2 + rng.below(m) as u16
            }
        })
        .collect();
    let body = OwnedBody {
        num_states: s,
        num_classes: c,
        dfa_states: q,
        dfa_initial: 0,
        fail_safe: 0,
        state_class: (0..s).map(|_| rng.below(c) as u16).collect(),
        delta,
        dfa_bad: (0..q).map(|i| i == bad).collect(),
        product_mask,
        masks,
        fallback_order: (0..k).map(|p| default_fallback_order(k, p)).collect(),
        action_names: (0..k).map(|a| format!("a{a}")).collect(),
        ..Default::default()
    };
    body.to_bytes(Provenance::default())
        .expect("the random table is valid")
}

/// The tables of the benchmark: (name, bytes).
fn tables() -> Vec<(&'static str, Vec<u8>)> {
    vec![
        ("example_S2_Q2_K2", shield_core::example_table()),
        ("random_S1000_Q8_K8", random_table(1000, 8, 4, 8, 40)),
        (
            "random_S100000_Q4_K32",
            random_table(100_000, 4, 8, 32, 500),
        ),
    ]
}

fn step(c: &mut Criterion) {
    let mut g = c.benchmark_group("shield_step");
    for (name, bytes) in tables() {
        let table = Table::from_bytes(&bytes).expect("valid");
        let s_n = table.num_states();
        let k = table.num_actions();
        // 4096 pseudo-random (state, proposal) pairs, some out of range.
        let mut rng = Rng(42);
        let inputs: Vec<(u32, u32)> = (0..4096)
            .map(|_| (rng.below(s_n + 1), rng.below(k + 1)))
            .collect();
        g.bench_function(BenchmarkId::new("observe_filter", name), |b| {
            let mut shield = Shield::new(&table);
            let mut i = 0usize;
            b.iter(|| {
                let (s, p) = inputs[i & 4095];
                i = i.wrapping_add(1);
                // Reset now and then so the shield does not stay lost after
                // an out-of-range state (reset is cheap and not measured
                // separately).
                if s == s_n {
                    shield.reset();
                }
                shield.observe(black_box(s));
                black_box(shield.filter(black_box(p)))
            })
        });
        g.bench_function(BenchmarkId::new("observe_allowed", name), |b| {
            let mut shield = Shield::new(&table);
            let mut i = 0usize;
            b.iter(|| {
                let (s, _) = inputs[i & 4095];
                i = i.wrapping_add(1);
                shield.observe(black_box(s.min(s_n - 1)));
                black_box(shield.allowed())
            })
        });
    }
    g.finish();
}

fn load(c: &mut Criterion) {
    let mut g = c.benchmark_group("table_load");
    for (name, bytes) in tables() {
        g.bench_function(
            BenchmarkId::new("from_bytes", format!("{name}_{}B", bytes.len())),
            |b| b.iter(|| Table::from_bytes(black_box(&bytes)).map(|t| t.num_states())),
        );
    }
    g.finish();
}

criterion_group!(benches, step, load);
criterion_main!(benches);
