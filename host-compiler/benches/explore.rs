//! Exploration speed of the PRISM front end (criterion).
//!
//! `cargo bench -p host-compiler --bench explore`. The grid world of
//! `benches/models/grid.prism` (N*N states, 4 actions, 3 successors each)
//! is the reference for the "states per second" figure in
//! `docs/benchmarks/explore.md`; the QVBS models run when
//! `../shared/data/prism` is present.
// `criterion_group!` defines public functions without docs.
#![allow(missing_docs)]

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use host_compiler::model::{prism, LoadOptions};

fn consts(c: &str) -> Vec<(String, String)> {
    LoadOptions::parse_consts(c).expect("valid constants")
}

fn bench_model(c: &mut Criterion, group: &str, path: &Path, sets: &[&str]) {
    let Ok(text) = std::fs::read_to_string(path) else {
        println!("SKIP: {} is not present", path.display());
        return;
    };
    let mut g = c.benchmark_group(group);
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for set in sets {
        let prog = prism::compile_str(&path.display().to_string(), &text, &consts(set))
            .expect("the model compiles");
        let options = LoadOptions::default();
        let states = prog
            .explore(&options)
            .expect("the model explores")
            .num_states;
        g.throughput(Throughput::Elements(u64::from(states)));
        g.bench_with_input(BenchmarkId::from_parameter(set), &prog, |b, prog| {
            b.iter(|| prog.explore(&options).expect("the model explores"))
        });
    }
    g.finish();
}

fn grid(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/models/grid.prism");
    bench_model(c, "explore/grid", &path, &["N=300", "N=1000"]);
}

/// The grid world without its labels: the breadth-first search itself
/// (plus the valuations, which are a copy of the packed states), for the
/// single-threaded states-per-second figure.
fn grid_bfs(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/models/grid.prism");
    let text = std::fs::read_to_string(&path).expect("the grid model is in the repository");
    let unlabelled: String = text
        .lines()
        .filter(|l| !l.starts_with("label"))
        .map(|l| format!("{l}\n"))
        .collect();
    let prog = prism::compile_str("grid.prism", &unlabelled, &consts("N=1000"))
        .expect("the model compiles");
    assert!(prog.labels.is_empty(), "the labels are removed");
    let options = LoadOptions::default();
    let mut g = c.benchmark_group("explore/grid-bfs");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.throughput(Throughput::Elements(1_000_000));
    g.bench_function("N=1000", |b| {
        b.iter(|| prog.explore(&options).expect("the model explores"))
    });
    g.finish();
}

fn qvbs(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/prism");
    bench_model(
        c,
        "explore/consensus4",
        &dir.join("consensus/consensus.4.prism"),
        &["K=4"],
    );
    bench_model(
        c,
        "explore/csma3-2",
        &dir.join("csma/csma.3-2.prism"),
        &[""],
    );
    bench_model(
        c,
        "explore/firewire-false",
        &dir.join("firewire/firewire.false.prism"),
        &["delay=36,deadline=800"],
    );
}

fn parse(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/prism");
    let Ok(text) = std::fs::read_to_string(dir.join("firewire/firewire.true.prism")) else {
        return;
    };
    c.bench_function("compile/firewire.true", |b| {
        b.iter(|| {
            prism::compile_str(
                "firewire.true.prism",
                &text,
                &consts("delay=3,deadline=200"),
            )
            .expect("compiles")
        })
    });
}

criterion_group!(benches, grid, grid_bfs, qvbs, parse);
criterion_main!(benches);
