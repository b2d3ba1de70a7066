//! Interval MDP input and the exact-model guarantee of robust synthesis.
//!
//! * Interval DRN and JSON are read, validated with spans, and written back.
//! * An interval file whose intervals are all points `[p, p]` is the exact
//!   model: the same `Mdp` (no intervals) and byte-identical tables, for
//!   the examples' models and for random models.
//! * Robust values on hand-computed models.

mod synth_support;
use synth_support::Rng;

use host_compiler::emit::EmitOptions;
use host_compiler::ltl::Dfa;
use host_compiler::model::{self, drn, Format, LoadOptions, Mdp, ModelError};
use host_compiler::pipeline::{emit_table, QuotientMode, TableRequest};
use host_compiler::synth::{synthesize, NoProgress, Options, QuantOptions, Threshold};

fn load(format: Format, text: &str) -> Result<Mdp, ModelError> {
    model::load_str(format, "m", text, &LoadOptions::default())
}

/// The table of `m` for `formula` with an ε-shield (and a qualitative
/// one), with a fixed fingerprint input so only the synthesis differs.
fn tables(m: &Mdp, dfa: &Dfa) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for quant in [
        None,
        Some(QuantOptions {
            threshold: Threshold::Absolute(0.1),
            ..Default::default()
        }),
        Some(QuantOptions {
            threshold: Threshold::Relative(0.9),
            ..Default::default()
        }),
    ] {
        let syn = synthesize(
            m,
            dfa,
            &Options {
                quant: quant.clone(),
            },
            &mut NoProgress,
        )
        .unwrap_or_else(|e| panic!("synthesis: {e}"));
        let emit = EmitOptions {
            runtime_values: quant.is_some(),
            ..Default::default()
        };
        let req = TableRequest {
            model_bytes: b"fixed",
            formula: "fixed",
            consts: &[],
            quant: &quant,
            emit: &emit,
            quotient: QuotientMode::Auto,
            quotient_map: false,
            binding: None,
            sign: None,
            security: None,
        };
        out.push(emit_table(m, dfa, &syn, &req).expect("table").bytes);
    }
    out
}

/// The DRN text of `m` with every probability written as a point interval.
fn as_point_intervals(text: &str) -> String {
    text.lines()
        .map(|l| match l.split_once(" : ") {
            Some((t, p)) if !l.trim_start().starts_with('@') => format!("{t} : [{p}, {p}]"),
            _ if l.starts_with("@value_type") => "@value_type: double-interval".to_string(),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn assert_point_intervals_are_exact(m: &Mdp, dfa: &Dfa, what: &str) {
    let text = drn::write(m);
    let exact = load(Format::Drn, &text).unwrap();
    let points = load(Format::Drn, &as_point_intervals(&text)).unwrap();
    assert!(
        points.intervals.is_none(),
        "{what}: point intervals are exact"
    );
    assert_eq!(exact, points, "{what}: the same model");
    assert_eq!(
        tables(&exact, dfa),
        tables(&points, dfa),
        "{what}: the same tables"
    );
}

#[test]
fn point_intervals_give_the_exact_tables_of_the_examples() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let cases = [
        ("drone/drone.prism", "drone/formula.ltl"),
        ("minipacman/minipacman.prism", "minipacman/formula.ltl"),
        ("acc/acc.prism", "acc/formula.ltl"),
        ("seed/four_state.json", "seed/four_state.ltl"),
    ];
    for (model_path, formula_path) in cases {
        let m = model::load(&root.join(model_path), &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{model_path}: {e:?}"));
        let formula = std::fs::read_to_string(root.join(formula_path)).unwrap();
        let formula: String = formula
            .lines()
            .filter(|l| !l.trim_start().starts_with("//") && !l.trim_start().starts_with('#'))
            .collect::<Vec<_>>()
            .join(" ");
        let dfa = host_compiler::ltl::compile(formula.trim())
            .unwrap_or_else(|e| panic!("{formula_path}: {e:?}"));
        // The examples' PRISM models go through DRN (valuations are not
        // part of DRN; both sides lose them alike).
        assert_point_intervals_are_exact(&m, &dfa, model_path);
    }
}

#[test]
fn point_intervals_give_the_exact_tables_of_random_models() {
    let mut rng = Rng(0x009a_110f_be11);
    let dfa = host_compiler::ltl::compile("G !\"bad\"").unwrap();
    for i in 0..30 {
        let n = 3 + rng.below(12) as u32;
        let mut text = format!(
            "@type: MDP\n@value_type: double\n@parameters\n\n@reward_models\n\n@nr_states\n{n}\n@model\n"
        );
        for s in 0..n {
            text.push_str(&format!(
                "state {s}{}\n",
                match (s, rng.below(5)) {
                    (0, _) => " init",
                    (_, 0) => " bad",
                    _ if s == n - 1 => " bad",
                    _ => "",
                }
            ));
            for a in 0..1 + rng.below(3) {
                text.push_str(&format!("\taction a{a}\n"));
                let k = 1 + rng.below(4);
                let w: Vec<u64> = (0..k).map(|_| 1 + rng.below(7)).collect();
                let total: u64 = w.iter().sum();
                for wi in w {
                    // Fractions whose decimal sums are off 1 by rounding.
                    text.push_str(&format!(
                        "\t\t{} : {:?}\n",
                        rng.below(n as u64),
                        wi as f64 / total as f64
                    ));
                }
            }
        }
        let m = load(Format::Drn, &text).unwrap_or_else(|e| panic!("random {i}: {e:?}"));
        assert_point_intervals_are_exact(&m, &dfa, &format!("random model {i}"));
    }
}

const INTERVAL_DRN: &str = "@type: MDP
@value_type: double-interval
@parameters

@nr_states
4
@nr_choices
5
@model
state 0 init
\taction stay
\t\t0 : [0.5, 1]
\t\t1 : [0, 0.5]
\taction risky
\t\t0 : [0.2, 0.6]
\t\t2 : [0.4, 0.8]
state 1
\taction go
\t\t3 : [1/2, 0.9]
\t\t2 : [0.1, 0.5]
state 2 bad
\taction go
\t\t2 : 1
state 3
\taction go
\t\t3 : 1
";

#[test]
fn interval_drn_is_read_solved_robustly_and_written_back() {
    let m = load(Format::Drn, INTERVAL_DRN).unwrap();
    let iv = m.intervals.as_ref().expect("an interval model");
    assert_eq!(iv.lo.len(), m.succ.len());
    // Nominal probabilities lie within the bounds.
    for t in 0..m.succ.len() {
        assert!(iv.lo[t] <= m.prob[t] && m.prob[t] <= iv.hi[t] && m.prob[t] > 0.0);
    }
    let back = load(Format::Drn, &drn::write(&m)).unwrap();
    assert_eq!(back.intervals, m.intervals);
    let json = load(Format::Json, &model::json::write(&m)).unwrap();
    assert_eq!(json.intervals, m.intervals);
    assert_eq!(json.succ, m.succ);

    let dfa = host_compiler::ltl::compile("G !\"bad\"").unwrap();
    let syn = synthesize(
        &m,
        &dfa,
        &Options {
            quant: Some(QuantOptions {
                precision: 1e-9,
                threshold: Threshold::Absolute(0.6),
                ..Default::default()
            }),
        },
        &mut NoProgress,
    )
    .unwrap();
    let q = syn.quant.as_ref().unwrap();
    let p0 = syn.product.initial[0];
    // State 1: nature sends 0.5 to bad, so 0.5. State 0, `stay`: nature
    // would rather leave to state 1 as soon as it can (staying forever is
    // safe): x = 0.5 x + 0.5 · 0.5, so 0.5; `risky`: 0.2 · x(0) = 0.1.
    let stay = q
        .action_value(&m, &syn.groups, &syn.product, p0, 0)
        .unwrap();
    let risky = q
        .action_value(&m, &syn.groups, &syn.product, p0, 1)
        .unwrap();
    assert!(
        (stay.0 - 0.5).abs() < 1e-8 && (stay.1 - 0.5).abs() < 1e-8,
        "{stay:?}"
    );
    assert!(
        (risky.0 - 0.1).abs() < 1e-8 && (risky.1 - 0.1).abs() < 1e-8,
        "{risky:?}"
    );
    // ε = 0.6: `stay` (0.5 ≥ 0.4) is allowed, `risky` is not.
    assert_eq!(q.masks.as_ref().unwrap()[p0 as usize], 0b01);
    // The qualitative region treats the [0, 0.5] successor as possible.
    assert!(!syn.winning.winning[p0 as usize]);
}

#[test]
fn interval_json_is_read() {
    let text = r#"{"states": 3, "initial": [0], "actions": ["go"], "labels": {"bad": [2]},
      "transitions": [[[[1, [0.5, 0.9]], [2, [0.1, 0.5]]]], [[[1, 1.0]]], [[[2, 1.0]]]]}"#;
    let m = load(Format::Json, text).unwrap();
    let iv = m.intervals.as_ref().unwrap();
    assert_eq!((iv.lo[0], iv.hi[0]), (0.5, 0.9));
    assert_eq!((iv.lo[1], iv.hi[1]), (0.1, 0.5));
}

/// The error, its message and the 1-based line of its span.
fn error_line(format: Format, text: &str) -> (String, usize) {
    let e = load(format, text).expect_err("rejected");
    let (_, line, _) = e.location().expect("a span");
    (e.to_string(), line)
}

#[test]
fn bad_intervals_are_rejected_with_spans() {
    let bad_bound = INTERVAL_DRN.replace("0 : [0.2, 0.6]", "0 : [0.7, 0.6]");
    let (msg, line) = error_line(Format::Drn, &bad_bound);
    assert!(msg.contains("lo ≤ hi"), "{msg}");
    assert_eq!(line, 15);
    let low_sum = INTERVAL_DRN.replace("2 : [0.4, 0.8]", "2 : [0.9, 0.95]");
    let (msg, line) = error_line(Format::Drn, &low_sum);
    assert!(
        msg.contains("lower bounds of this choice sum to 1.1"),
        "{msg}"
    );
    assert_eq!(line, 14, "the choice's span starts at its action");
    let high_sum = INTERVAL_DRN
        .replace("1 : [0, 0.5]", "1 : [0, 0.2]")
        .replace("0 : [0.5, 1]", "0 : [0.5, 0.7]");
    let (msg, _) = error_line(Format::Drn, &high_sum);
    assert!(
        msg.contains("upper bounds of this choice sum to 0.89"),
        "{msg}"
    );
    let syntax = INTERVAL_DRN.replace("[0.4, 0.8]", "[0.4; 0.8]");
    let (msg, line) = error_line(Format::Drn, &syntax);
    assert!(msg.contains("interval [lo, hi]"), "{msg}");
    assert_eq!(line, 16);
    let json = r#"{"states": 2, "initial": [0], "actions": ["go"],
      "transitions": [[[[1, [0.5, 1.5]], [0, [0, 0.5]]]], [[[1, 1.0]]]]}"#;
    let (msg, line) = error_line(Format::Json, json);
    assert!(msg.contains("lo ≤ hi ≤ 1"), "{msg}");
    assert_eq!(line, 2);
}
