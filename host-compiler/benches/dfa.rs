//! DFA construction time on formula families that grow.
//!
//! Run: `cargo bench -p host-compiler --bench dfa`. Results are recorded in
//! `docs/benchmarks/ltl.md`.
// `criterion_group!` defines public functions without docs.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use host_compiler::ltl::{compile_with, CompileOptions};

fn bench_family(c: &mut Criterion, name: &str, sizes: &[usize], make: fn(usize) -> String) {
    let mut g = c.benchmark_group(name);
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(3));
    for &n in sizes {
        let f = make(n);
        let (_, stats) = compile_with(&f, &CompileOptions::default()).expect("benchmark formula");
        println!(
            "{name}/{n}: {} states ({} explored), {} classes, {} APs",
            stats.states, stats.explored_states, stats.classes, stats.aps
        );
        g.bench_with_input(BenchmarkId::from_parameter(n), &f, |b, f| {
            b.iter(|| compile_with(black_box(f), &CompileOptions::default()).unwrap())
        });
    }
    g.finish();
}

/// `G(a -> X^n b)`: the DFA remembers the last `n` letters' `a` (2^n + 1 states).
fn response_after_n(n: usize) -> String {
    format!("G(a -> {}b)", "X ".repeat(n))
}

/// `G(p1 -> q1) & ... & G(pn -> qn)`: 2n propositions, 2 states (the
/// transitions are split into 2^n cubes: the cost grows as 2^n).
fn invariants(n: usize) -> String {
    (0..n)
        .map(|i| format!("G(p{i} -> q{i})"))
        .collect::<Vec<_>>()
        .join(" & ")
}

/// `G(p1 -> X q1) & ... & G(pn -> X qn)`: 2^n + 1 states, 4^n letter classes.
fn next_invariants(n: usize) -> String {
    (0..n)
        .map(|i| format!("G(p{i} -> X q{i})"))
        .collect::<Vec<_>>()
        .join(" & ")
}

/// `G(req -> F[0,n] grant)`: bounded response, n + 2 states.
fn bounded_response(n: usize) -> String {
    format!("G(req -> F[0,{n}] grant)")
}

fn benches(c: &mut Criterion) {
    bench_family(
        c,
        "G(a -> X^n b)",
        &[4, 8, 12, 14, 16, 17],
        response_after_n,
    );
    bench_family(c, "n invariants", &[4, 8, 12, 16], invariants);
    bench_family(c, "n next-invariants", &[2, 4, 6], next_invariants);
    bench_family(
        c,
        "G(req -> F[0,n] grant)",
        &[10, 100, 1000, 10000],
        bounded_response,
    );
}

criterion_group!(dfa, benches);
criterion_main!(dfa);
