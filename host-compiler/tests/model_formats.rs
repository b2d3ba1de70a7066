//! The three formats give the same `Mdp`: PRISM models explored here,
//! written to DRN and JSON and read back; Storm's own DRN exports; the
//! semantics of synchronisation, renaming, globals, init blocks and DTMCs.

use std::path::Path;

use host_compiler::model::{self, drn, json, prism, Format, LoadOptions, Mdp};

fn data(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/models")
        .join(name)
}

fn with_consts(c: &str) -> LoadOptions {
    LoadOptions {
        consts: LoadOptions::parse_consts(c).unwrap(),
        ..LoadOptions::default()
    }
}

fn counts(m: &Mdp) -> (u32, usize, usize) {
    (m.num_states, m.num_choices(), m.num_transitions())
}

/// Same structure, action names per choice and labels (by name).
fn assert_same(a: &Mdp, b: &Mdp) {
    assert_eq!(counts(a), counts(b));
    assert_eq!(a.initial, b.initial);
    assert_eq!(a.state_choices, b.state_choices);
    assert_eq!(a.choice_trans, b.choice_trans);
    assert_eq!(a.succ, b.succ);
    assert_eq!(a.prob, b.prob);
    for c in 0..a.num_choices() {
        assert_eq!(
            a.action_names[a.choice_action[c] as usize],
            b.action_names[b.choice_action[c] as usize]
        );
    }
    for l in &a.labels {
        let other = b
            .label(&l.name)
            .unwrap_or_else(|| panic!("label {}", l.name));
        assert_eq!(l.bits, other.bits, "label {}", l.name);
    }
}

#[test]
fn features_model_matches_storm() {
    // Counts from stormpy 2.0 on the same file with N=3.
    let m = model::load(&data("features.prism"), &with_consts("N=3")).unwrap();
    assert_eq!(counts(&m), (512, 800, 1440));
    assert_eq!(m.initial, vec![0, 1]);
    assert_eq!(m.label("full").unwrap().count(), 32);
    assert_eq!(m.label("flipped").unwrap().count(), 384);
    assert_eq!(m.label("init").unwrap().count(), 2);
    // Storm's export of the same model reads back to the same sizes.
    let s = model::load(&data("features.storm.drn"), &LoadOptions::default()).unwrap();
    assert_eq!(counts(&s), (512, 800, 1440));
    assert_eq!(s.label("full").unwrap().count(), 32);
    assert_eq!(s.label("init").unwrap().count(), 2);
    let v = m.valuations.as_ref().unwrap();
    assert_eq!(v.names, ["turn", "c1", "f1", "c2", "f2", "r"]);
    assert_eq!(v.values.len(), 512 * 6);
}

#[test]
fn dtmc_die() {
    let m = model::load(&data("die.prism"), &LoadOptions::default()).unwrap();
    assert_eq!(counts(&m), (13, 13, 20));
    assert_eq!(m.action_names[m.choice_action[0] as usize], "");
    let s = model::load(&data("die.storm.drn"), &LoadOptions::default()).unwrap();
    assert_eq!(counts(&s), (13, 13, 20));
    assert_eq!(s.label("six").unwrap().count(), 1);
    assert_eq!(s.label("done").unwrap().count(), 6);
}

#[test]
fn dtmc_resolves_nondeterminism_uniformly() {
    let src = "dtmc\nmodule m\n  x : [0..2];\n  [] x=0 -> (x'=1);\n  [] x=0 -> 0.5 : (x'=1) + 0.5 : (x'=2);\n  [] x>0 -> true;\nendmodule\n";
    let m = prism::load_str("d.prism", src, &LoadOptions::default()).unwrap();
    assert_eq!(counts(&m), (3, 3, 4));
    let t = m.transitions(0);
    assert_eq!(m.prob.range(t).collect::<Vec<_>>(), [0.75, 0.25]);
}

#[test]
fn synchronisation_is_the_product_of_updates() {
    // a: both modules have it, so it moves both (2 x 2 outcomes); b: only
    // module p has it and q does not block it.
    let src = "mdp
module p
  x : [0..1];
  [a] x=0 -> 0.5 : (x'=1) + 0.5 : true;
  [b] x=1 -> (x'=0);
endmodule
module q
  y : [0..1];
  [a] y=0 -> 0.5 : (y'=1) + 0.5 : true;
  [a] y=0 -> (y'=1);
  [] y=1 -> (y'=0);
endmodule
";
    let m = prism::load_str("s.prism", src, &LoadOptions::default()).unwrap();
    // Initial state (0,0): two [a] choices: 4 and 2 successors.
    let c0 = m.choices(0);
    assert_eq!(c0.len(), 2);
    let sizes: Vec<usize> = c0.clone().map(|c| m.transitions(c).len()).collect();
    assert_eq!(sizes, [4, 2]);
    for c in c0 {
        assert_eq!(m.action_names[m.choice_action[c] as usize], "a");
        let sum: f64 = m.prob.range(m.transitions(c)).sum();
        assert!((sum - 1.0).abs() < 1e-12);
    }
    assert_eq!(m.num_states, 4);
}

#[test]
fn state_predicates_over_explored_states() {
    let text = std::fs::read_to_string(data("features.prism")).unwrap();
    let prog = prism::compile_str("features.prism", &text, &with_consts("N=3").consts).unwrap();
    let m = prog.explore(&LoadOptions::default()).unwrap();
    let l = prog.label(&m, "c1_is_3", "c1=3 & turn=2").unwrap();
    let v = m.valuations.as_ref().unwrap();
    for s in 0..m.num_states {
        let row = &v.values[s as usize * 6..s as usize * 6 + 6];
        assert_eq!(l.contains(s), row[1] == 3 && row[0] == 2);
    }
    assert!(l.count() > 0);
    // Formulas and constants are visible; errors point into the predicate.
    assert_eq!(prog.label(&m, "f", "both_full").unwrap().count(), 32);
    let e = prog.label(&m, "bad", "c1 = = 3").unwrap_err();
    assert_eq!(e.location(), Some(("<bad>".to_string(), 1, 6)));
    assert!(prog.label(&m, "bad", "zz > 1").is_err());
}

#[test]
fn drn_round_trip() {
    for (file, consts) in [("features.prism", "N=3"), ("die.prism", "")] {
        let m = model::load(&data(file), &with_consts(consts)).unwrap();
        let text = drn::write(&m);
        let back = model::load_str(Format::Drn, "rt.drn", &text, &LoadOptions::default()).unwrap();
        assert_same(&m, &back);
    }
}

#[test]
fn json_round_trip() {
    for (file, consts) in [("features.prism", "N=3"), ("die.prism", "")] {
        let m = model::load(&data(file), &with_consts(consts)).unwrap();
        let text = json::write(&m);
        let back =
            model::load_str(Format::Json, "rt.json", &text, &LoadOptions::default()).unwrap();
        assert_same(&m, &back);
        assert_eq!(m.valuations, back.valuations);
    }
}

#[test]
fn json_documented_example() {
    let text = r#"{
      "states": 3,
      "initial": [0],
      "actions": ["left", "right"],
      "labels": {"bad": [2]},
      "transitions": [
        [[[0, 1.0]], [[1, 0.9], [2, 0.1]]],
        [null, [[2, 1.0]]],
        [[[2, 1.0]], [[[2, 0.5], [1, 0.5]], [[0, 1.0]]]]
      ]
    }"#;
    let m = model::load_str(Format::Json, "ex.json", text, &LoadOptions::default()).unwrap();
    assert_eq!(counts(&m), (3, 6, 8));
    assert_eq!(m.label("bad").unwrap().count(), 1);
    // State 2 has two "right" choices.
    let names: Vec<&str> = m
        .choices(2)
        .map(|c| m.action_names[m.choice_action[c] as usize].as_str())
        .collect();
    assert_eq!(names, ["left", "right", "right"]);
    // Successors are sorted by state.
    let c = m.choices(2).start + 1;
    assert_eq!(m.succ[m.transitions(c)], [1, 2]);
}

#[test]
fn max_states_applies_to_explicit_formats() {
    let m = model::load(&data("die.prism"), &LoadOptions::default()).unwrap();
    let text = drn::write(&m);
    let limited = LoadOptions {
        max_states: Some(5),
        ..LoadOptions::default()
    };
    assert!(model::load_str(Format::Drn, "d.drn", &text, &limited).is_err());
    assert!(model::load_str(Format::Json, "d.json", &json::write(&m), &limited).is_err());
}

/// A DRN file with more distinct probabilities than the table holds
/// (70 000 states, two transitions each with `p` and `1 - p`): the
/// probabilities switch to one value per transition and every value reads
/// back exactly as written, as with a table; a DRN round trip keeps them.
#[test]
fn many_distinct_probabilities_are_kept_exactly() {
    use std::fmt::Write;
    let n = 70_000u32;
    let p = |i: u32| f64::from(i + 1) / f64::from(n + 3);
    let mut text = format!(
        "@type: MDP\n@value_type: double\n@parameters\n\n@reward_models\n\n@nr_states\n{n}\n@nr_choices\n{n}\n@model\n"
    );
    for i in 0..n {
        let init = if i == 0 { " init" } else { "" };
        let _ = write!(
            text,
            "state {i}{init}\n\taction a\n\t\t{} : {:?}\n\t\t{} : {:?}\n",
            i,
            p(i),
            (i + 1) % n,
            1.0 - p(i)
        );
    }
    let m = model::load_str(Format::Drn, "many.drn", &text, &LoadOptions::default()).unwrap();
    assert_eq!(counts(&m), (n, n as usize, 2 * n as usize));
    assert_eq!(m.prob.distinct(), None, "more than 65 536 distinct values");
    for i in [0, 1, 40_000, n - 2] {
        let t = m.transitions(m.choices(i).start);
        assert_eq!(m.succ[t.clone()], [i, i + 1]);
        assert_eq!(
            m.prob.range(t).collect::<Vec<_>>(),
            [p(i), 1.0 - p(i)],
            "state {i}"
        );
    }
    // The last state's successor 0 sorts first.
    let t = m.transitions(m.choices(n - 1).start);
    assert_eq!(m.succ[t.clone()], [0, n - 1]);
    assert_eq!(
        m.prob.range(t).collect::<Vec<_>>(),
        [1.0 - p(n - 1), p(n - 1)]
    );
    let again = model::load_str(
        Format::Drn,
        "again.drn",
        &drn::write(&m),
        &LoadOptions::default(),
    )
    .unwrap();
    assert_eq!(again.prob, m.prob);
    // A model with few values keeps its table.
    let die = model::load(&data("die.prism"), &LoadOptions::default()).unwrap();
    assert_eq!(die.prob.distinct(), Some(2));
}
