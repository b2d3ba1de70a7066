//! Unit-level tests of the synthesis engine on hand-built models.

mod synth_support;

use host_compiler::emit::{build_body, write_table, EmitOptions};
use host_compiler::synth::explain::{explain, Explanation};
use host_compiler::synth::{
    check::check, quotient, synthesize, NoProgress, Options, QuantOptions, Threshold,
};
use shield_core::{Shield, Table, Verdict};
use synth_support::*;

fn qual() -> Options {
    Options::default()
}

fn quant(threshold: Threshold, horizon: Option<u32>) -> Options {
    Options {
        quant: Some(QuantOptions {
            threshold,
            horizon,
            precision: 1e-9,
            ..Default::default()
        }),
    }
}

/// The seed's four-state example: W = {x0}, W_A(x0) = {stay}.
#[test]
fn four_state_example_winning_region_is_x0_with_stay() {
    let m = four_state();
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &qual(), &mut NoProgress).unwrap();
    let p = &syn.product;
    // All four model states are reachable, each with exactly one DFA state.
    assert_eq!(p.num_states(), 4);
    let winning: Vec<u32> = (0..4)
        .filter(|&i| syn.winning.winning[i as usize])
        .map(|i| p.model_state[i as usize])
        .collect();
    assert_eq!(winning, vec![0]);
    let x0 = p.id(0, 0).unwrap();
    let stay = m.action_names.iter().position(|n| n == "stay").unwrap();
    assert_eq!(syn.winning.allowed[x0 as usize], 1 << stay);
    // x3 is the bad product state (DFA state 1), reached with rank 0.
    let x3 = p.id(3, 1).unwrap();
    assert!(p.bad[x3 as usize]);
    assert_eq!(syn.winning.rank[x3 as usize], 0);
    let s = syn.summary(&m, &d);
    assert_eq!(
        (s.winning_states, s.winning_pairs, s.initial_winning),
        (1, 1, true)
    );
}

#[test]
fn four_state_table_runs_on_shield_core() {
    let m = four_state();
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &qual(), &mut NoProgress).unwrap();
    let body = build_body(&m, &d, &syn, &EmitOptions::default(), None).unwrap();
    let bytes = write_table(&body, 42).unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    assert_eq!(table.header().fingerprint, 42);
    let mut sh = Shield::new(&table);
    sh.observe(0);
    assert_eq!(sh.verdict(), Verdict::Safe);
    let go = table.action_by_name("go").unwrap();
    let stay = table.action_by_name("stay").unwrap();
    let d1 = sh.filter(go as u32);
    assert_eq!((d1.action, d1.intervened), (stay, true));
    assert_eq!(sh.filter(stay as u32).action, stay);
    sh.observe(1);
    assert_eq!(sh.verdict(), Verdict::Violated);
    // Checker accepts the table, including maximality.
    let rep = check(&table, &m, &d, true).unwrap();
    assert!(rep.ok(), "{:?}", rep.violations);
    assert_eq!(rep.allowed_cells, 1);
}

#[test]
fn checker_rejects_table_allowing_go_in_x0() {
    let m = four_state();
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &qual(), &mut NoProgress).unwrap();
    let mut body = build_body(&m, &d, &syn, &EmitOptions::default(), None).unwrap();
    body.masks.push(0b11);
    let id = body.masks.len() as u16 - 1;
    body.product_mask[0] = id; // (x0, q0)
    let bytes = write_table(&body, 0).unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    let rep = check(&table, &m, &d, false).unwrap();
    assert!(!rep.ok());
    assert!(rep
        .violations
        .iter()
        .any(|v| v.state == 0 && v.what.contains("go")));
}

/// Two choices with the same name: the name is allowed only if both are safe.
#[test]
fn shared_action_names_are_resolved_adversarially() {
    let m = mdp(
        &[
            vec![
                ("a", vec![(0, 1.0)]),
                ("a", vec![(1, 1.0)]),
                ("b", vec![(0, 1.0)]),
            ],
            vec![("a", vec![(1, 1.0)])],
        ],
        0,
        &[("bad", &[1])],
    );
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &qual(), &mut NoProgress).unwrap();
    let x0 = syn.product.id(0, 0).unwrap() as usize;
    assert!(syn.winning.winning[x0]);
    assert_eq!(
        syn.winning.allowed[x0], 0b10,
        "only `b` is safe whatever resolves `a`"
    );
    assert!(syn.groups.has_shared_names());
    // The value of `a` is the worse of its two choices: 0.
    let syn = synthesize(&m, &d, &quant(Threshold::None, None), &mut NoProgress).unwrap();
    let q = syn.quant.as_ref().unwrap();
    let (lo, hi) = q
        .action_value(&m, &syn.groups, &syn.product, x0 as u32, 0)
        .unwrap();
    assert!(lo <= 1e-9 && hi <= 1e-9, "{lo} {hi}");
}

/// A model whose safety probabilities are known in closed form.
///
/// `x0`: `safe` loops with 0.9 and goes bad with 0.1; `risky` goes bad with
/// 0.5 and to the winning `x1` with 0.5. `x1`: `stay` loops. `x2` is bad.
/// Pmax(x0, risky) = 0.5, Pmax(x0, safe) = 0.9 · Pmax(x0) = 0.9 · 0.5 = 0.45.
fn two_risks() -> host_compiler::model::Mdp {
    mdp(
        &[
            vec![
                ("safe", vec![(0, 0.9), (2, 0.1)]),
                ("risky", vec![(2, 0.5), (1, 0.5)]),
            ],
            vec![("stay", vec![(1, 1.0)])],
            vec![("stay", vec![(2, 1.0)])],
        ],
        0,
        &[("bad", &[2])],
    )
}

#[test]
fn interval_iteration_matches_closed_form() {
    let m = two_risks();
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &quant(Threshold::None, None), &mut NoProgress).unwrap();
    let q = syn.quant.as_ref().unwrap();
    let x0 = syn.product.id(0, 0).unwrap();
    let safe = m.action_names.iter().position(|n| n == "safe").unwrap() as u32;
    let risky = m.action_names.iter().position(|n| n == "risky").unwrap() as u32;
    let (l, h) = q
        .action_value(&m, &syn.groups, &syn.product, x0, risky)
        .unwrap();
    assert!(l <= 0.5 && 0.5 <= h && h - l < 1e-8, "{l} {h}");
    let (l, h) = q
        .action_value(&m, &syn.groups, &syn.product, x0, safe)
        .unwrap();
    assert!(l <= 0.45 && 0.45 <= h && h - l < 1e-8, "{l} {h}");
    assert!(q.state_lo[x0 as usize] <= 0.5 && q.state_hi[x0 as usize] >= 0.5);
    // Quantised values round down: floor(0.5 * 65535) = 32767.
    assert_eq!(q.quantised(&m, &syn.groups, &syn.product, x0, risky), 32767);
    assert!(q.quantised(&m, &syn.groups, &syn.product, x0, safe) <= 29490);
}

#[test]
fn thresholds_absolute_and_relative() {
    let m = two_risks();
    let d = globally_not("bad");
    let safe = 1u32 << m.action_names.iter().position(|n| n == "safe").unwrap();
    let risky = 1u32 << m.action_names.iter().position(|n| n == "risky").unwrap();
    let mask = |o: Options| {
        let syn = synthesize(&m, &d, &o, &mut NoProgress).unwrap();
        syn.table_mask(syn.product.id(0, 0).unwrap())
    };
    // Exactly on the boundary (ε = 0.5) the rounding margin blocks: conservative.
    assert_eq!(mask(quant(Threshold::Absolute(0.5), None)), 0);
    assert_eq!(mask(quant(Threshold::Absolute(0.51), None)), risky);
    assert_eq!(mask(quant(Threshold::Absolute(0.56), None)), risky | safe);
    assert_eq!(mask(quant(Threshold::Absolute(0.4), None)), 0);
    assert_eq!(mask(quant(Threshold::Relative(0.95), None)), risky);
    assert_eq!(mask(quant(Threshold::Relative(0.89), None)), risky | safe);
    // ε = 0 gives the qualitative shield (x0 is losing here).
    assert_eq!(mask(quant(Threshold::Absolute(0.0), None)), 0);
}

#[test]
fn finite_horizon_values_are_exact_steps() {
    let m = two_risks();
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &quant(Threshold::None, Some(2)), &mut NoProgress).unwrap();
    let q = syn.quant.as_ref().unwrap();
    let x0 = syn.product.id(0, 0).unwrap();
    let safe = m.action_names.iter().position(|n| n == "safe").unwrap() as u32;
    let risky = m.action_names.iter().position(|n| n == "risky").unwrap() as u32;
    // Two steps: safe then (best of) 0.9·max(0.9, 0.5) = 0.81; risky: 0.5.
    let (l, _) = q
        .action_value(&m, &syn.groups, &syn.product, x0, safe)
        .unwrap();
    assert!((l - 0.81).abs() < 1e-9, "{l}");
    let (l, _) = q
        .action_value(&m, &syn.groups, &syn.product, x0, risky)
        .unwrap();
    assert!((l - 0.5).abs() < 1e-9, "{l}");
}

#[test]
fn runtime_thresholds_from_the_quant_section_are_conservative() {
    let m = two_risks();
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &quant(Threshold::None, None), &mut NoProgress).unwrap();
    let opts = EmitOptions {
        runtime_values: true,
        ..Default::default()
    };
    let body = build_body(&m, &d, &syn, &opts, None).unwrap();
    let bytes = write_table(&body, 0).unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    let risky = table.action_by_name("risky").unwrap();
    let safe = table.action_by_name("safe").unwrap();
    let mut sh = Shield::new(&table);
    sh.observe(0);
    // Exact values 0.5 and 0.45: a threshold of exactly 0.5 must not admit
    // `safe`, and a threshold just above 0.5 must admit nothing.
    let half = (0.5f64 * 65535.0).floor() as u16;
    let a = sh.allowed_at_least(half);
    assert!(a.contains(risky) && !a.contains(safe));
    assert!(sh.allowed_at_least(half + 1).is_empty());
    // Relative: δ = 0.9 exactly admits safe only if 0.45 >= 0.9 * 0.5 (= 0.45);
    // the conservative runtime check may refuse it, but must keep risky.
    let r = sh.allowed_relative((0.9f64 * 65535.0) as u16);
    assert!(r.contains(risky));
    let r = sh.allowed_relative((0.95f64 * 65535.0) as u16);
    assert!(r.contains(risky) && !r.contains(safe));
}

#[test]
fn explain_gives_shortest_forced_path() {
    let m = four_state();
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &qual(), &mut NoProgress).unwrap();
    let x0 = syn.product.id(0, 0).unwrap();
    let go = m.action_names.iter().position(|n| n == "go").unwrap() as u32;
    let stay = m.action_names.iter().position(|n| n == "stay").unwrap() as u32;
    assert_eq!(
        explain(&m, &syn.groups, &syn.product, &syn.winning, x0, stay),
        Explanation::Allowed
    );
    match explain(&m, &syn.groups, &syn.product, &syn.winning, x0, go) {
        Explanation::Blocked {
            path,
            probability,
            ends_in_deadlock,
            state_losing,
        } => {
            // `go` reaches x1 (rank 1: every action there can hit x3) or
            // x2 (rank 2); the shortest forced path is x0 -go-> x1 -> x3,
            // and at x1 `stay` (0.1) is the controller's best effort.
            let states: Vec<u32> = path.iter().map(|s| s.state).collect();
            assert_eq!(states, vec![0, 1, 3], "{path:?}");
            assert!((probability - 0.05).abs() < 1e-12, "{probability}");
            let stay_name = m.action_names.iter().position(|n| n == "stay").unwrap() as u32;
            assert_eq!(path[1].action, Some(stay_name));
            assert!(!ends_in_deadlock && !state_losing);
        }
        other => panic!("expected a blocked explanation, got {other:?}"),
    }
}

#[test]
fn unknown_proposition_is_an_error_listing_labels() {
    let m = four_state();
    let d = globally_not("crash");
    let err = synthesize(&m, &d, &qual(), &mut NoProgress).unwrap_err();
    let text = format!("{err}");
    assert!(text.contains("crash"), "{text}");
    let help = miette::Diagnostic::help(&err).unwrap().to_string();
    assert!(help.contains("\"bad\""), "{help}");
}

/// A DFA with memory: "never two consecutive bad states" (one bad is fine).
#[test]
fn product_tracks_dfa_memory() {
    // q0 -bad-> q1 -bad-> q2 (sink, bad); q1 -!bad-> q0.
    let d = dfa_one_ap("bad", 0, vec![false, false, true], vec![0, 1, 0, 2, 2, 2]);
    // x0 -> x1 (bad) -> x1 or x0 by choice.
    let m = mdp(
        &[
            vec![("go", vec![(1, 1.0)])],
            vec![("back", vec![(0, 1.0)]), ("stay", vec![(1, 1.0)])],
        ],
        0,
        &[("bad", &[1])],
    );
    let syn = synthesize(&m, &d, &qual(), &mut NoProgress).unwrap();
    let x1 = syn.product.id(1, 1).unwrap() as usize;
    let back = m.action_names.iter().position(|n| n == "back").unwrap();
    assert!(syn.winning.winning[x1]);
    assert_eq!(syn.winning.allowed[x1], 1 << back);
    assert!(
        syn.product.id(1, 2).is_some(),
        "x1 after two bad steps is reachable"
    );
}

#[test]
fn quotient_merges_indistinguishable_states() {
    // Two identical safe loops x1, x2 reachable from x0.
    let m = mdp(
        &[
            vec![("l", vec![(1, 0.5), (2, 0.5)])],
            vec![("l", vec![(1, 1.0)])],
            vec![("l", vec![(2, 1.0)])],
        ],
        0,
        &[("bad", &[])],
    );
    let d = globally_not("bad");
    let syn = synthesize(&m, &d, &qual(), &mut NoProgress).unwrap();
    let bis = quotient::bisimulation(&m, &syn.groups, &syn);
    assert_eq!(bis.blocks, 1, "all states are winning with mask {{l}}");
    let body = build_body(&m, &d, &syn, &EmitOptions::default(), None).unwrap();
    let rows = quotient::table_rows(&m, &syn, |s, q| body.product_mask[(s * 2 + q) as usize]);
    // x0 differs: it is the only state... no, every row is (class 0, [id, 0]).
    assert_eq!(rows.blocks, 1);
    let small = build_body(&m, &d, &syn, &EmitOptions::default(), Some(&rows)).unwrap();
    assert_eq!(small.num_states, 1);
    assert!(write_table(&small, 0).unwrap().len() < write_table(&body, 0).unwrap().len());
}
