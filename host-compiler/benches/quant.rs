//! Probabilistic solve benchmarks: interval iteration for
//! `Pmax[G ¬bad]` per product state and action (synth::quant), on the
//! repository's slippery grid world and on the drone example.
//!
//! * `quant/grid/N=<n>`: `benches/models/grid.prism` with `G !"bad"`,
//!   unbounded, precision 1e-6: explore and qualitative synthesis happen
//!   outside the measured loop, so the time is the probabilistic phase
//!   plus the (small) qualitative part `synthesize` always runs.
//! * `quant/drone`: `examples/drone`, `G !outside & G(low_battery ->
//!   F[0,20] landed)`, ε = 0.01 (what `shieldc compile
//!   examples/drone/shield.toml` computes).
//!
//! Run: `cargo bench -p host-compiler --bench quant`.
// `criterion_group!` defines public functions without docs.
#![allow(missing_docs)]

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use host_compiler::ltl::dfa::Dfa;
use host_compiler::model::{LoadOptions, Mdp};
use host_compiler::synth::{synthesize, NoProgress, Options, QuantOptions, Threshold};

/// Synthesis with the settings of `shieldc compile --risk 0.01` (the
/// measured unit of every case).
fn solve(mdp: &Mdp, dfa: &Dfa) -> bool {
    let options = Options {
        quant: Some(QuantOptions {
            threshold: Threshold::Absolute(0.01),
            ..QuantOptions::default()
        }),
    };
    synthesize(mdp, dfa, &options, &mut NoProgress)
        .expect("the model solves")
        .quant
        .is_some()
}

fn grid(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/models/grid.prism");
    let dfa = host_compiler::ltl::compile("G !\"bad\"").expect("formula compiles");
    let mut g = c.benchmark_group("quant");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for n in [30u32, 100, 300] {
        let opts = LoadOptions {
            consts: vec![("N".into(), n.to_string())],
            ..Default::default()
        };
        let mdp = host_compiler::model::load(&path, &opts).expect("grid loads");
        g.throughput(Throughput::Elements(mdp.succ.len() as u64));
        g.bench_function(BenchmarkId::new("grid", format!("N={n}")), |b| {
            b.iter(|| solve(&mdp, &dfa))
        });
    }
    g.finish();
}

fn drone(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/drone");
    let mdp = host_compiler::model::load(&root.join("drone.prism"), &LoadOptions::default())
        .expect("drone loads");
    let dfa = host_compiler::ltl::compile("G !outside & G(low_battery -> F[0,20] landed)")
        .expect("formula compiles");
    let mut g = c.benchmark_group("quant");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("drone", |b| b.iter(|| solve(&mdp, &dfa)));
    g.finish();
}

criterion_group!(benches, grid, drone);
criterion_main!(benches);
