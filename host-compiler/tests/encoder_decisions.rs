//! Tables that know the model's variables: for random models and the
//! examples, the quotient table reached through its encoder
//! (`Shield::observe_valuation`) decides exactly what the table by model
//! states decides through `Shield::observe`, on every reachable state and
//! along random runs.

mod synth_support;

use host_compiler::emit::{self, EmitOptions};
use host_compiler::ltl;
use host_compiler::model::{self, LoadOptions, Mdp, Valuations};
use host_compiler::synth::{self, quotient, NoProgress, Options};
use shield_core::{Shield, Table};
use synth_support::{globally_not, Rng};

/// Writes the table by model states and the quotient table of `mdp`, each
/// with its encoder.
fn both_tables(mdp: &Mdp, dfa: &ltl::Dfa) -> (Vec<u8>, Vec<u8>, u32) {
    let syn = synth::synthesize(mdp, dfa, &Options::default(), &mut NoProgress).unwrap();
    let opts = EmitOptions::default();
    let mut full = emit::build_body(mdp, dfa, &syn, &opts, None).unwrap();
    let rows = quotient::table_rows(mdp, &syn, |s, q| {
        full.product_mask[s as usize * dfa.num_states as usize + q as usize]
    });
    let mut classes = emit::build_body(mdp, dfa, &syn, &opts, Some(&rows)).unwrap();
    emit::attach_encoder(&mut full, mdp, None);
    emit::attach_encoder(&mut classes, mdp, Some(&rows));
    (
        emit::write_table(&full, 0).unwrap(),
        emit::write_table(&classes, 0).unwrap(),
        rows.blocks,
    )
}

/// The values of model state `s` in the order of `table`'s encoder.
fn valuation(table: &Table<'_>, mdp: &Mdp, s: u32) -> Vec<i32> {
    let all = host_compiler::encoder::valuations_for(table.encoder(), mdp).unwrap();
    let v = table.encoder().num_variables();
    all[s as usize * v..(s as usize + 1) * v].to_vec()
}

/// Compares the two tables on every model state and DFA state, then along
/// random runs, and returns the number of decisions compared.
fn compare(mdp: &Mdp, full: &[u8], classes: &[u8], seed: u64) -> u64 {
    let full = Table::from_bytes(full).unwrap();
    let classes = Table::from_bytes(classes).unwrap();
    assert_eq!(full.num_states(), mdp.num_states);
    let mut compared = 0;
    // Every (model state, DFA state) cell: the class row allows exactly
    // what the model state's row allows, and reads the same letter.
    for s in 0..mdp.num_states {
        let v = valuation(&classes, mdp, s);
        let r = classes.row_of(&v).expect("every model state has a row");
        assert_eq!(full.row_of(&valuation(&full, mdp, s)), Some(s));
        for q in 0..full.dfa_states() {
            assert_eq!(
                full.allowed_in(s, q),
                classes.allowed_in(r, q),
                "s={s} q={q}"
            );
            assert_eq!(full.dfa_step(q, s), classes.dfa_step(q, r), "s={s} q={q}");
            assert_eq!(
                full.mask_id(s, q) == shield_core::MASK_UNKNOWN,
                classes.mask_id(r, q) == shield_core::MASK_UNKNOWN
            );
            compared += 1;
        }
    }
    // Random runs: both shields fed the same states, every proposal.
    let mut rng = Rng(seed);
    let k = full.num_actions();
    for _ in 0..20 {
        let mut a = Shield::new(&full);
        let mut b = Shield::new(&classes);
        let mut s = mdp.initial[0];
        for _ in 0..50 {
            a.observe(s);
            b.observe_valuation(&valuation(&classes, mdp, s));
            assert_eq!(a.verdict(), b.verdict());
            assert_eq!(a.allowed(), b.allowed());
            for p in 0..k + 2 {
                assert_eq!(a.filter(p), b.filter(p), "s={s} p={p}");
                compared += 1;
            }
            let choices = mdp.choices(s);
            let c = choices.start + rng.below(choices.len() as u64) as usize;
            let t = mdp.transitions(c);
            s = mdp.succ[t.start + rng.below(t.len() as u64) as usize];
        }
    }
    compared
}

/// A random MDP over two variables `x ∈ [0, 7]`, `y ∈ [-2, 5]` (distinct
/// valuations), labels `bad` on a random subset.
fn random_model(rng: &mut Rng) -> Mdp {
    let n = 2 + rng.below(30) as u32;
    let mut cells: Vec<(i32, i32)> = (0..8).flat_map(|x| (-2..6).map(move |y| (x, y))).collect();
    for i in (1..cells.len()).rev() {
        cells.swap(i, rng.below(i as u64 + 1) as usize);
    }
    let names = ["go", "stay", "jump"];
    let mut states = Vec::new();
    for _ in 0..n {
        let mut choices = Vec::new();
        for name in names.iter().take(1 + rng.below(3) as usize) {
            let succ: Vec<(u32, f64)> = (0..1 + rng.below(3))
                .map(|_| (rng.below(n as u64) as u32, 1.0))
                .collect();
            let p = 1.0 / succ.len() as f64;
            choices.push((*name, succ.into_iter().map(|(s, _)| (s, p)).collect()));
        }
        states.push(choices);
    }
    let bad: Vec<u32> = (1..n).filter(|_| rng.below(4) == 0).collect();
    let mut m = synth_support::mdp(&states, 0, &[("bad", &bad)]);
    m.valuations = Some(Valuations {
        names: vec!["x".into(), "y".into()],
        values: cells[..n as usize]
            .iter()
            .flat_map(|&(x, y)| [x, y])
            .collect(),
    });
    m
}

#[test]
fn random_models_decide_alike_through_the_encoder() {
    let mut rng = Rng(0x5eed_1234);
    let mut quotiented = 0;
    for i in 0..60 {
        let mut m = random_model(&mut rng);
        if i % 3 == 0 {
            // Also without valuations: the one variable is the state index.
            m.valuations = None;
        }
        let (full, classes, blocks) = both_tables(&m, &globally_not("bad"));
        quotiented += (blocks < m.num_states) as u32;
        assert!(compare(&m, &full, &classes, i + 1) > 0);
    }
    assert!(
        quotiented > 10,
        "only {quotiented} models had fewer classes"
    );
}

/// An example: model path, formula file, constants.
type Example<'a> = (&'a str, &'a str, &'a [(&'a str, &'a str)]);

#[test]
fn examples_decide_alike_through_the_encoder() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let cases: [Example<'_>; 4] = [
        (
            "examples/seed/four_state.json",
            "examples/seed/four_state.ltl",
            &[],
        ),
        (
            "examples/minipacman/minipacman.prism",
            "examples/minipacman/formula.ltl",
            &[],
        ),
        (
            "examples/drone/drone.prism",
            "examples/drone/formula.ltl",
            &[],
        ),
        (
            "host-compiler/benches/models/grid.prism",
            "",
            &[("N", "30")],
        ),
    ];
    for (model_path, formula_path, consts) in cases {
        let opts = LoadOptions {
            consts: consts
                .iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect(),
            ..Default::default()
        };
        let m = model::load(std::path::Path::new(&format!("{root}/{model_path}")), &opts).unwrap();
        let formula = if formula_path.is_empty() {
            "G !\"bad\"".to_string()
        } else {
            std::fs::read_to_string(format!("{root}/{formula_path}")).unwrap()
        };
        let (dfa, _) = ltl::compile_with(formula.trim(), &ltl::CompileOptions::default()).unwrap();
        let (full, classes, blocks) = both_tables(&m, &dfa);
        println!(
            "{model_path}: {} states, {blocks} classes, {} -> {} bytes",
            m.num_states,
            full.len(),
            classes.len()
        );
        assert!(compare(&m, &full, &classes, 7) > 0);
    }
}
