//! PRISM commands with interval probabilities (Storm's syntax
//! `[lo, hi] : (x'=1) + ...`): what is read, what is refused, and a
//! differential test against Storm, which parses the same files.
//!
//! The Storm test checks our PRISM semantics twice: Storm's robust `Pmax`
//! of the initial state of the PRISM file (Storm's own explorer) must lie
//! in our bounds, and Storm's value of every state of the DRN file we write
//! from the explored model must too (per-state, since the DRN keeps our
//! numbering). Prints `SKIP:` and passes when Python or stormpy is missing.

mod synth_support;
use synth_support::Rng;

use std::path::{Path, PathBuf};
use std::process::Command;

use host_compiler::model::{self, drn, Format, LoadOptions, Mdp};
use host_compiler::synth::{synthesize, NoProgress, Options, QuantOptions, Synthesis, Threshold};
use serde_json::Value;

const PRECISION: f64 = 1e-8;
/// Storm's robust value iteration is not sound (relative precision 1e-6).
const STORM_TOLERANCE: f64 = 1e-5;

fn load(text: &str) -> Result<Mdp, model::ModelError> {
    model::load_str(Format::Prism, "m.prism", text, &LoadOptions::default())
}

fn synth(m: &Mdp) -> Synthesis {
    let dfa = host_compiler::ltl::compile("G !\"bad\"").expect("formula");
    let opts = Options {
        quant: Some(QuantOptions {
            precision: PRECISION,
            threshold: Threshold::None,
            ..Default::default()
        }),
    };
    synthesize(m, &dfa, &opts, &mut NoProgress).unwrap_or_else(|e| panic!("synthesis: {e}"))
}

/// Our robust `[pmax, pmax_upper]` of the model's initial state.
fn initial_bounds(m: &Mdp) -> (f64, f64) {
    let syn = synth(m);
    let q = syn.quant.as_ref().expect("quantitative");
    let p = &syn.product;
    let k = (0..p.num_states() as usize)
        .find(|&k| p.model_state[k] == m.initial[0])
        .expect("initial product state");
    if p.bad[k] {
        return (0.0, 0.0);
    }
    (q.state_lo[k], q.state_hi[k])
}

const ONE_INTERVAL: &str = r#"mdp
module m
  x : [0..2] init 0;
  [a] x=0 -> [0.2, 0.5] : (x'=1) + [0.5, 0.8] : (x'=2);
  [b] x=0 -> 1 : (x'=2);
  [] x>0 -> 1 : (x'=x);
endmodule
label "bad" = x=1;
"#;

#[test]
fn an_interval_command_gives_an_interval_choice() {
    let m = load(ONE_INTERVAL).unwrap_or_else(|e| panic!("{e:?}"));
    assert!(m.is_interval());
    let iv = m.intervals.as_ref().unwrap();
    // State 0, action `a`: successors x=1 and x=2 with their bounds.
    let a = m.action_names.iter().position(|n| n == "a").unwrap() as u32;
    let c = (0..m.choice_action.len())
        .find(|&c| m.choice_action[c] == a)
        .unwrap();
    let range = m.choice_trans[c] as usize..m.choice_trans[c + 1] as usize;
    let mut bounds: Vec<(f64, f64)> = range.map(|t| (iv.lo[t], iv.hi[t])).collect();
    bounds.sort_by(|x, y| x.0.total_cmp(&y.0));
    assert_eq!(bounds, vec![(0.2, 0.5), (0.5, 0.8)]);
    // Nature puts 0.5 on x=1 under `a`; `b` is safe: robust Pmax 1.
    let (lo, hi) = initial_bounds(&m);
    assert!(lo > 1.0 - 1e-9 && hi <= 1.0 + 1e-12, "[{lo}, {hi}]");
}

#[test]
fn point_intervals_give_the_exact_model() {
    let exact = ONE_INTERVAL.replace("[0.2, 0.5] : (x'=1) + [0.5, 0.8]", "0.25 : (x'=1) + 0.75");
    let points = ONE_INTERVAL.replace(
        "[0.2, 0.5] : (x'=1) + [0.5, 0.8]",
        "[0.25, 0.25] : (x'=1) + [0.75, 0.75]",
    );
    let a = load(&exact).unwrap();
    let b = load(&points).unwrap();
    assert!(!b.is_interval());
    assert_eq!(drn::write(&a), drn::write(&b));
}

#[test]
fn bounds_may_be_expressions_and_agree_with_the_drn_equivalent() {
    let text = r#"mdp
const double d = 0.1;
module m
  x : [0..3] init 0;
  [go] x<3 -> [0.5 - d, 0.5 + d] : (x'=x+1) + [0.5 - d, 0.5 + d] : (x'=0);
  [stay] x=3 -> true;
endmodule
label "bad" = x=3;
"#;
    let m = load(text).unwrap();
    assert!(m.is_interval());
    let back = model::load_str(
        Format::Drn,
        "m.drn",
        &drn::write(&m),
        &LoadOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e:?}"));
    assert!(back.is_interval());
    let (lo, hi) = initial_bounds(&m);
    let (lo2, hi2) = initial_bounds(&back);
    assert!((lo - lo2).abs() < 1e-12 && (hi - hi2).abs() < 1e-12);
    // Nature sends every step forward with 0.6: reaching x=3 happens
    // almost surely, so the value is 0.
    assert!(hi < 1e-6, "[{lo}, {hi}]");
}

#[test]
fn synchronising_with_a_deterministic_command_is_exact() {
    let text = r#"mdp
module m
  x : [0..2] init 0;
  [a] x=0 -> [0.3, 0.6] : (x'=1) + [0.4, 0.7] : (x'=2);
  [] x>0 -> true;
endmodule
module n
  y : [0..1] init 0;
  [a] true -> 1 : (y'=1-y);
endmodule
label "bad" = x=1 & y=1;
"#;
    let m = load(text).unwrap_or_else(|e| panic!("{e:?}"));
    assert!(m.is_interval());
    let (lo, hi) = initial_bounds(&m);
    assert!(
        (lo - 0.4).abs() < 1e-7 && (hi - 0.4).abs() < 1e-7,
        "[{lo}, {hi}]"
    );
}

fn refusal(text: &str) -> String {
    match load(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => format!("{e:?}"),
    }
}

#[test]
fn unrepresentable_products_are_refused_with_a_span() {
    let two = r#"mdp
module m
  x : [0..1] init 0;
  [a] x=0 -> [0.3, 0.6] : (x'=1) + [0.4, 0.7] : (x'=0);
endmodule
module n
  y : [0..1] init 0;
  [a] y=0 -> [0.3, 0.6] : (y'=1) + [0.4, 0.7] : (y'=0);
endmodule
"#;
    let e = refusal(two);
    assert!(e.contains("cannot represent"), "{e}");
    assert!(e.contains("two synchronising commands"), "{e}");
    assert!(e.contains("span"), "{e}");

    let random_partner = r#"mdp
module m
  x : [0..1] init 0;
  [a] x=0 -> [0.3, 0.6] : (x'=1) + [0.4, 0.7] : (x'=0);
endmodule
module n
  y : [0..1] init 0;
  [a] y=0 -> 0.5 : (y'=1) + 0.5 : (y'=0);
endmodule
"#;
    let e = refusal(random_partner);
    assert!(e.contains("cannot represent"), "{e}");
    assert!(e.contains("2 updates of positive probability"), "{e}");
}

#[test]
fn bad_bounds_and_dtmcs_are_refused() {
    let e = refusal(&ONE_INTERVAL.replace("[0.2, 0.5]", "[0.6, 0.5]"));
    assert!(e.contains("0 ≤ lo ≤ hi ≤ 1"), "{e}");
    let e = refusal(&ONE_INTERVAL.replace("[0.2, 0.5]", "[0.0, 0.1]"));
    assert!(e.contains("upper bounds of this choice sum to"), "{e}");
    let e = refusal(&ONE_INTERVAL.replace("[0.5, 0.8]", "[0.85, 0.9]"));
    assert!(e.contains("lower bounds of this choice sum to"), "{e}");
    let dtmc = r#"dtmc
module m
  x : [0..1] init 0;
  [] x=0 -> [0.3, 0.6] : (x'=1) + [0.4, 0.7] : (x'=0);
  [] x=1 -> true;
endmodule
"#;
    let e = refusal(dtmc);
    assert!(e.contains("need an `mdp` model"), "{e}");
}

fn oracle() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/oracles/storm_robust.py")
}

fn storm_available() -> bool {
    let ok = Command::new("python3")
        .args([
            "-c",
            "import stormpy; stormpy.Interval; stormpy.UncertaintyResolutionMode.ROBUST",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        println!("SKIP: python3 with stormpy (interval models) is not available; PRISM interval Storm test not run");
    }
    ok
}

/// An interval in thousandths around `p` (thousandths), so that the bounds
/// written with three decimals keep `Σ lo ≤ 1 ≤ Σ hi` exactly.
fn around(rng: &mut Rng, p: u64) -> (u64, u64) {
    if rng.below(4) == 0 {
        return (p, p);
    }
    let lo = p - rng.below(p / 2 + 1);
    let hi = (p + rng.below(200)).min(1000);
    (lo, hi)
}

/// A random PRISM model: `x : [0..5]` with interval commands `a`, `b`
/// (`a` synchronises with a deterministic toggle of `y`), a safe sink
/// `x=5` and `bad` at `x=4`, so that values lie strictly between 0 and 1.
fn random_prism(rng: &mut Rng) -> String {
    let mut s = String::from("mdp\nmodule m\n  x : [0..5] init 0;\n");
    s += "  [a] x=5 -> (x'=5);\n  [b] x=5 -> (x'=5);\n";
    for k in 0..5 {
        for act in ["a", "b"] {
            let n = 1 + rng.below(3) as usize;
            let mut cuts: Vec<u64> = (0..n - 1).map(|_| 1 + rng.below(999)).collect();
            cuts.sort_unstable();
            cuts.insert(0, 0);
            cuts.push(1000);
            let ups: Vec<String> = (0..n)
                .map(|i| {
                    let (lo, hi) = around(rng, cuts[i + 1] - cuts[i]);
                    // Forward only: every run ends in the sink or at `x=4`.
                    let to = k + 1 + rng.below(5 - k);
                    format!(
                        "[{:.3}, {:.3}] : (x'={to})",
                        lo as f64 / 1000.0,
                        hi as f64 / 1000.0
                    )
                })
                .collect();
            s += &format!("  [{act}] x={k} -> {};\n", ups.join(" + "));
        }
    }
    s += "endmodule\nmodule n\n  y : [0..1] init 0;\n  [a] true -> (y'=1-y);\nendmodule\n";
    // `x=5` is a safe sink, `x=4` bad (with either value of `y`, or one).
    let bad = match rng.below(3) {
        0 => "x=4".to_string(),
        k => format!("x=4 & y={}", k - 1),
    };
    s += &format!("label \"bad\" = {bad};\n");
    s
}

#[test]
fn random_interval_prism_models_agree_with_storm() {
    if !storm_available() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("robust_prism_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut models = Vec::new();
    let mut paths = Vec::new();
    for i in 0..30 {
        let text = random_prism(&mut rng);
        let m = load(&text).unwrap_or_else(|e| panic!("model {i}: {e:?}\n{text}"));
        let prism = dir.join(format!("m{i}.prism"));
        let drn_path = dir.join(format!("m{i}.drn"));
        std::fs::write(&prism, &text).unwrap();
        std::fs::write(&drn_path, drn::write(&m)).unwrap();
        paths.push(prism.to_string_lossy().into_owned());
        paths.push(drn_path.to_string_lossy().into_owned());
        models.push(m);
    }
    let out = Command::new("python3")
        .arg(oracle())
        .args(["--bad", "bad"])
        .args(&paths)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "oracle failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let storm: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).expect("JSON lines"))
        .collect();
    assert_eq!(storm.len(), 2 * models.len());
    let (mut interval_models, mut strict, mut states) = (0, 0, 0);
    for (i, m) in models.iter().enumerate() {
        interval_models += m.is_interval() as usize;
        let from_prism = storm[2 * i]["init"].as_f64().unwrap();
        let from_drn: Vec<f64> = storm[2 * i + 1]["pmax"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(
            from_drn.len(),
            m.num_states as usize,
            "model {i}: state count"
        );
        let syn = synth(m);
        let q = syn.quant.as_ref().unwrap();
        let p = &syn.product;
        let (lo, hi) = initial_bounds(m);
        assert!(
            lo - STORM_TOLERANCE <= from_prism && from_prism <= hi + STORM_TOLERANCE,
            "model {i}: Storm's PRISM value {from_prism} outside our [{lo}, {hi}]\n{}",
            std::fs::read_to_string(&paths[2 * i]).unwrap()
        );
        for k in 0..p.num_states() as usize {
            let s = p.model_state[k] as usize;
            let v = from_drn[s];
            let (lo, hi) = if p.bad[k] {
                (0.0, 0.0)
            } else {
                (q.state_lo[k], q.state_hi[k])
            };
            assert!(
                lo - STORM_TOLERANCE <= v && v <= hi + STORM_TOLERANCE,
                "model {i} state {s}: Storm's DRN value {v} outside our [{lo}, {hi}]"
            );
            strict += (v > 1e-6 && v < 1.0 - 1e-6) as usize;
            states += 1;
        }
    }
    println!(
        "{} models ({interval_models} with intervals), {states} states compared, {strict} of them strictly between 0 and 1",
        models.len()
    );
    assert!(
        interval_models >= 25 && strict >= 20,
        "the random models are too easy"
    );
}
