//! Synthesis benchmarks (numbers in `docs/benchmarks/synth.md`).
//!
//! * `end_to_end/grid_1e6`: parse + explore the 10^6-state grid world
//!   (`benches/models/grid.prism`, N = 1000), build the DFA of `G !"bad"`,
//!   the product, the winning region and the table.
//! * `winning_region/<transitions>`: the winning-region phase alone (reverse
//!   CSR + worklist) on generated lava grids of 10^4 to 10^7 product
//!   transitions; criterion reports transitions per second, so a flat
//!   throughput over the sizes is the linear-time scaling curve.
//!
//! Run: `cargo bench -p host-compiler --bench synth`. Set
//! `SYNTH_BENCH_QUICK=1` to skip the end-to-end case.

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use host_compiler::emit::{build_body, write_table, EmitOptions};
use host_compiler::ltl::dfa::{Dfa, LetterClasses};
use host_compiler::model::{Label, LoadOptions, Mdp};
use host_compiler::synth::{
    letters, synthesize, ActionGroups, NoProgress, Options, Product, Winning,
};

/// A `side × side` grid with four slippery moves (like grid.prism) and lava
/// on a quarter of the columns' stripes, so that the worklist has work.
fn lava_grid(side: u32) -> Mdp {
    let n = side * side;
    let mut m = Mdp {
        num_states: n,
        initial: vec![0],
        state_choices: Vec::with_capacity(n as usize + 1),
        choice_trans: vec![0],
        action_names: ["north", "south", "east", "west"]
            .map(String::from)
            .to_vec(),
        ..Default::default()
    };
    m.state_choices.push(0);
    let id = |x: u32, y: u32| y * side + x;
    let mut bad = vec![0u64; (n as usize).div_ceil(64)];
    for y in 0..side {
        for x in 0..side {
            let s = id(x, y);
            if x % 8 == 5 && y % 8 >= 2 {
                bad[s as usize / 64] |= 1 << (s % 64);
            }
            let (xm, xp) = (x.saturating_sub(1), (x + 1).min(side - 1));
            let (ym, yp) = (y.saturating_sub(1), (y + 1).min(side - 1));
            let moves = [
                (id(x, yp), id(xm, y), id(xp, y)),
                (id(x, ym), id(xm, y), id(xp, y)),
                (id(xp, y), id(x, ym), id(x, yp)),
                (id(xm, y), id(x, ym), id(x, yp)),
            ];
            for (a, (main, s1, s2)) in moves.into_iter().enumerate() {
                m.choice_action.push(a as u32);
                for (t, p) in [(main, 0.8), (s1, 0.1), (s2, 0.1)] {
                    m.succ.push(t);
                    m.prob.push(p);
                }
                m.choice_trans.push(m.succ.len() as u32);
            }
            m.state_choices.push(m.choice_action.len() as u32);
        }
    }
    m.labels.push(Label {
        name: "bad".into(),
        bits: bad,
    });
    m
}

fn globally_not_bad() -> Dfa {
    Dfa {
        aps: vec!["bad".into()],
        num_states: 2,
        initial: 0,
        bad: vec![false, true],
        num_classes: 2,
        delta: vec![0, 1, 1, 1],
        classes: LetterClasses {
            cubes: vec![vec![(1, 0)], vec![(1, 1)]],
        },
    }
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
    let dfa = globally_not_bad();
    let mut g = c.benchmark_group("winning_region");
    g.sample_size(10);
    // Sides giving about 10^4, 10^5, 10^6 and 10^7 product transitions.
    for side in [29u32, 92, 289, 913] {
        let mdp = lava_grid(side);
        let classes = letters::state_classes(&mdp, &dfa).unwrap();
        let groups = ActionGroups::new(&mdp);
        let product = Product::explore(&mdp, &dfa, &classes, &mut NoProgress).unwrap();
        let t = product.num_transitions() as u64;
        g.throughput(Throughput::Elements(t));
        g.bench_with_input(BenchmarkId::from_parameter(t), &product, |b, p| {
            b.iter(|| {
                Winning::compute(&mdp, &groups, p, &mut NoProgress)
                    .unwrap()
                    .groups_killed
            })
        });
    }
    g.finish();
}

criterion_group!(benches, end_to_end, winning_region);
criterion_main!(benches);
