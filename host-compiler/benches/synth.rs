//! Synthesis benchmarks (numbers in `docs/benchmarks/synth.md`).
//!
//! * `end_to_end/grid_1e6`: parse + explore the 10^6-state grid world
//!   (`benches/models/grid.prism`, N = 1000), build the DFA of `G !"bad"`,
//!   the product, the winning region and the table.
//! * `winning_region/<transitions>`: the winning-region phase alone (reverse
//!   CSR + worklist) on generated lava grids of 10^4 to 10^7 product
//!   transitions (10^8 with `SYNTH_BENCH_1E8=1`), states numbered in the
//!   explorer's breadth-first order; criterion reports transitions per
//!   second, so a flat throughput over the sizes is the linear-time scaling
//!   curve. `winning_region_row_major/<transitions>`: the 10^7 case with
//!   row-major state numbers.
//!
//! Run: `cargo bench -p host-compiler --bench synth`. Set
//! `SYNTH_BENCH_QUICK=1` to skip the end-to-end case.
// `criterion_group!` defines public functions without docs.
#![allow(missing_docs)]

use std::path::Path;
use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{
    criterion_group, criterion_main, BenchmarkGroup, BenchmarkId, Criterion, Throughput,
};

use host_compiler::emit::{build_body, write_table, EmitOptions};
use host_compiler::ltl::dfa::Dfa;
use host_compiler::model::{Label, LoadOptions, Mdp};
use host_compiler::synth::{
    letters, synthesize, ActionGroups, NoProgress, Options, Product, Winning,
};

/// A `side × side` grid with four slippery moves (like grid.prism) and lava
/// on a quarter of the columns' stripes, so that the worklist has work.
///
/// States are numbered in breadth-first order from the corner `(0, 0)`,
/// following the choices in order, which is the numbering the PRISM
/// explorer gives `grid.prism` (its BFS assigns indices on discovery). With
/// `row_major` they are numbered `y * side + x` instead, which scatters the
/// model-side lookups of the breadth-first product (the numbers of the
/// first measurement, kept for comparison).
fn lava_grid(side: u32, row_major: bool) -> Mdp {
    let n = side * side;
    let cell = |x: u32, y: u32| y * side + x;
    let moves = |x: u32, y: u32| {
        let (xm, xp) = (x.saturating_sub(1), (x + 1).min(side - 1));
        let (ym, yp) = (y.saturating_sub(1), (y + 1).min(side - 1));
        [
            [(x, yp), (xm, y), (xp, y)],
            [(x, ym), (xm, y), (xp, y)],
            [(xp, y), (x, ym), (x, yp)],
            [(xm, y), (x, ym), (x, yp)],
        ]
    };
    // id[cell] and its inverse, the cell of each id.
    let (id, cells): (Vec<u32>, Vec<u32>) = if row_major {
        ((0..n).collect(), (0..n).collect())
    } else {
        let mut id = vec![u32::MAX; n as usize];
        let mut cells = Vec::with_capacity(n as usize);
        id[0] = 0;
        cells.push(0u32);
        let mut head = 0;
        while head < cells.len() {
            let c = cells[head];
            head += 1;
            for (x, y) in moves(c % side, c / side).into_iter().flatten() {
                let d = cell(x, y) as usize;
                if id[d] == u32::MAX {
                    id[d] = cells.len() as u32;
                    cells.push(d as u32);
                }
            }
        }
        (id, cells)
    };
    let mut m = Mdp {
        num_states: n,
        initial: vec![0],
        state_choices: Vec::with_capacity(n as usize + 1),
        choice_action: Vec::with_capacity(4 * n as usize),
        choice_trans: Vec::with_capacity(4 * n as usize + 1),
        succ: Vec::with_capacity(12 * n as usize),
        prob: host_compiler::model::Probabilities::with_capacity(12 * n as usize),
        action_names: ["north", "south", "east", "west"]
            .map(String::from)
            .to_vec(),
        ..Default::default()
    };
    m.state_choices.push(0);
    m.choice_trans.push(0);
    let mut bad = vec![0u64; (n as usize).div_ceil(64)];
    for (s, &c) in cells.iter().enumerate() {
        let (x, y) = (c % side, c / side);
        if x % 8 == 5 && y % 8 >= 2 {
            bad[s / 64] |= 1 << (s % 64);
        }
        for (a, succ) in moves(x, y).into_iter().enumerate() {
            m.choice_action.push(a as u32);
            for ((tx, ty), p) in succ.into_iter().zip([0.8, 0.1, 0.1]) {
                m.succ.push(id[cell(tx, ty) as usize]);
                m.prob.push(p);
            }
            m.choice_trans.push(m.succ.len() as u32);
        }
        m.state_choices.push(m.choice_action.len() as u32);
    }
    m.labels.push(Label {
        name: "bad".into(),
        bits: bad,
    });
    m
}

fn end_to_end(c: &mut Criterion) {
    if std::env::var_os("SYNTH_BENCH_QUICK").is_some() {
        return;
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/models/grid.prism");
    let opts = LoadOptions {
        consts: vec![("N".into(), "1000".into())],
        ..Default::default()
    };
    let mut g = c.benchmark_group("end_to_end");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("grid_1e6", |b| {
        b.iter(|| {
            let mdp = host_compiler::model::load(&path, &opts).expect("grid loads");
            let dfa = host_compiler::ltl::compile("G !\"bad\"").expect("formula compiles");
            let syn = synthesize(&mdp, &dfa, &Options::default(), &mut NoProgress).unwrap();
            let body = build_body(&mdp, &dfa, &syn, &EmitOptions::default(), None).unwrap();
            write_table(&body, 0).unwrap().len()
        })
    });
    g.finish();
}

fn winning_region(c: &mut Criterion) {
    let dfa = Dfa::avoid("bad");
    let mut g = c.benchmark_group("winning_region");
    g.sample_size(10);
    // Sides giving about 10^4, 10^5, 10^6 and 10^7 product transitions, and
    // 10^8 with `SYNTH_BENCH_1E8=1` (about 3 GB of memory).
    let mut sides = vec![29u32, 92, 289, 913];
    if std::env::var_os("SYNTH_BENCH_1E8").is_some() {
        sides.push(2887);
    }
    for side in sides {
        bench_winning(&mut g, &lava_grid(side, false), &dfa);
    }
    g.finish();
    // The same 10^7 case with row-major state numbers (not the explorer's
    // order): what the scattered model-side lookups cost.
    let mut g = c.benchmark_group("winning_region_row_major");
    g.sample_size(10);
    bench_winning(&mut g, &lava_grid(913, true), &dfa);
    g.finish();
}

/// Adds the winning-region phase on `mdp` ⊗ `dfa` to `g`, named and
/// measured by its number of product transitions.
fn bench_winning(g: &mut BenchmarkGroup<'_, WallTime>, mdp: &Mdp, dfa: &Dfa) {
    let classes = letters::state_classes(mdp, dfa).unwrap();
    let groups = ActionGroups::new(mdp);
    let product = Product::explore(mdp, dfa, &classes, &mut NoProgress).unwrap();
    let t = product.num_transitions() as u64;
    g.throughput(Throughput::Elements(t));
    g.bench_with_input(BenchmarkId::from_parameter(t), &product, |b, p| {
        b.iter(|| {
            Winning::compute(mdp, &groups, p, &mut NoProgress)
                .unwrap()
                .groups_killed
        })
    });
}

criterion_group!(benches, end_to_end, winning_region);
criterion_main!(benches);
