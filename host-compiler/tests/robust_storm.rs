//! Differential tests of robust synthesis against Storm's robust value
//! iteration (via `tests/oracles/storm_robust.py`).
//!
//! On random interval MDPs, written as Storm's interval DRN and read back
//! by `shieldc`'s reader, for `G !"bad"`:
//!
//! * Storm's robust `Pmax` of every state lies within our `[pmax,
//!   pmax_upper]` (widened by Storm's own, unsound, precision), and our
//!   bounds are `PRECISION` apart;
//! * the qualitative winning region is the set of states of value 1;
//! * for ε-shields at several ε: no action is allowed whose robust value
//!   (computed here from Storm's state values with an independent greedy)
//!   is below `1 − ε`, and every action whose value is clearly above
//!   `1 − ε` is allowed.
//!
//! Prints `SKIP:` and passes when Python or stormpy is missing.

// Product-state ids index several parallel arrays.
#![allow(clippy::needless_range_loop)]

mod synth_support;
use synth_support::Rng;

use std::path::{Path, PathBuf};
use std::process::Command;

use host_compiler::model::{self, Format, LoadOptions, Mdp};
use host_compiler::synth::{synthesize, NoProgress, Options, QuantOptions, Synthesis, Threshold};
use serde_json::Value;

const PRECISION: f64 = 1e-8;
/// Storm's robust value iteration stops at relative precision 1e-6 without
/// a soundness guarantee; allow a little more than that.
const STORM_TOLERANCE: f64 = 1e-5;
/// Actions whose value is within this of `1 − ε` are not compared (either
/// decision is right within the two tools' precisions).
const MARGIN: f64 = 1e-4;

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
        println!("SKIP: python3 with stormpy (interval models) is not available; robust Storm differential tests not run");
    }
    ok
}

/// One choice as generated: action index and `(successor, lo, hi)`.
type RawChoice = (usize, Vec<(u32, f64, f64)>);

const NAMES: [&str; 3] = ["a", "b", "c"];

/// A random interval MDP: per state its choices, and which states are bad.
fn random_model(rng: &mut Rng) -> (Vec<Vec<RawChoice>>, Vec<bool>, String) {
    let n = 4 + rng.below(18) as u32;
    let mut states = Vec::new();
    let mut bad = Vec::new();
    for s in 0..n {
        let is_bad = s == n - 1 || (s > 0 && rng.below(7) == 0);
        bad.push(is_bad);
        if is_bad || (s > 0 && rng.below(10) == 0) {
            states.push(vec![(0, vec![(s, 1.0, 1.0)])]);
            continue;
        }
        let k = 1 + rng.below(3) as usize;
        let mut choices = Vec::new();
        for a in 0..k {
            let m = 1 + rng.below(4) as usize;
            let mut succ: Vec<u32> = Vec::new();
            while succ.len() < m {
                let t = rng.below(n as u64) as u32;
                if !succ.contains(&t) {
                    succ.push(t);
                }
            }
            let w: Vec<f64> = succ.iter().map(|_| 1.0 + rng.below(9) as f64).collect();
            let total: f64 = w.iter().sum();
            let widths = [0.0, 0.02, 0.1, 0.3, 1.0];
            let t = succ
                .iter()
                .zip(&w)
                .map(|(&t, &wi)| {
                    let p = wi / total;
                    let (d1, d2) = (widths[rng.below(5) as usize], widths[rng.below(5) as usize]);
                    // Quarters of a percent keep the bounds exact in decimal.
                    let q = |x: f64| (x * 400.0).round() / 400.0;
                    let (lo, hi) = (q((p - d1).max(0.0)), q((p + d2).min(1.0)));
                    (t, lo.min(p), hi.max(p))
                })
                .collect::<Vec<_>>();
            // Keep Σ lo ≤ 1 ≤ Σ hi after the rounding of the bounds.
            let t = t
                .into_iter()
                .map(|(s, lo, hi)| (s, (lo - 0.0025).max(0.0), (hi + 0.0025).min(1.0)))
                .collect();
            choices.push((a, t));
        }
        states.push(choices);
    }
    let mut drn =
        String::from("@type: MDP\n@value_type: double-interval\n@parameters\n\n@reward_models\n\n");
    let choices: usize = states.iter().map(Vec::len).sum();
    drn.push_str(&format!(
        "@nr_states\n{n}\n@nr_choices\n{choices}\n@model\n"
    ));
    for (s, cs) in states.iter().enumerate() {
        drn.push_str(&format!("state {s}"));
        if s == 0 {
            drn.push_str(" init");
        }
        if bad[s] {
            drn.push_str(" bad");
        }
        drn.push('\n');
        for (a, t) in cs {
            drn.push_str(&format!("\taction {}\n", NAMES[*a]));
            for &(q, lo, hi) in t {
                drn.push_str(&format!("\t\t{q} : [{lo:?}, {hi:?}]\n"));
            }
        }
    }
    (states, bad, drn)
}

/// Nature's minimum of `Σ P(t) v(t)` over `lo ≤ P ≤ hi`, `Σ P = 1`,
/// written independently of the engine's: by successor, cheapest first.
fn worst(t: &[(u32, f64, f64)], v: &[f64]) -> f64 {
    let mut order: Vec<usize> = (0..t.len()).collect();
    order.sort_by(|&i, &j| v[t[i].0 as usize].total_cmp(&v[t[j].0 as usize]));
    let mut mass: Vec<f64> = t.iter().map(|x| x.1).collect();
    let mut rem = 1.0 - mass.iter().sum::<f64>();
    for i in order {
        let add = (t[i].2 - t[i].1).min(rem.max(0.0));
        mass[i] += add;
        rem -= add;
    }
    t.iter().zip(&mass).map(|(x, m)| m * v[x.0 as usize]).sum()
}

fn synth(m: &Mdp, threshold: Threshold) -> Synthesis {
    let dfa = host_compiler::ltl::compile("G !\"bad\"").expect("formula");
    let opts = Options {
        quant: Some(QuantOptions {
            precision: PRECISION,
            threshold,
            ..Default::default()
        }),
    };
    synthesize(m, &dfa, &opts, &mut NoProgress).unwrap_or_else(|e| panic!("synthesis: {e}"))
}

#[test]
fn random_interval_models_agree_with_storm() {
    if !storm_available() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("robust_storm_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = Rng(0x0b05_7a11_1e55_0001);
    let mut raws = Vec::new();
    let mut paths = Vec::new();
    for i in 0..40 {
        let (states, bad, drn) = random_model(&mut rng);
        let path = dir.join(format!("m{i}.drn"));
        std::fs::write(&path, &drn).unwrap();
        let m = model::load_str(Format::Drn, "random.drn", &drn, &LoadOptions::default())
            .unwrap_or_else(|e| panic!("model {i}: {e:?}"));
        raws.push((states, bad, m));
        paths.push(path.to_string_lossy().into_owned());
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
    assert_eq!(storm.len(), raws.len());
    let (mut compared, mut strict, mut allowed_checked, mut near, mut interval_models) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    for (i, ((states, bad, m), st)) in raws.iter().zip(&storm).enumerate() {
        interval_models += m.is_interval() as usize;
        let v: Vec<f64> = st["pmax"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let syn = synth(m, Threshold::None);
        let q = syn.quant.as_ref().unwrap();
        let p = &syn.product;
        for k in 0..p.num_states() as usize {
            if p.bad[k] {
                continue;
            }
            let s = p.model_state[k] as usize;
            let (lo, hi) = (q.state_lo[k], q.state_hi[k]);
            assert!(
                lo - STORM_TOLERANCE <= v[s] && v[s] <= hi + STORM_TOLERANCE,
                "model {i} state {s}: Storm's robust Pmax {} outside our [{lo}, {hi}]",
                v[s]
            );
            assert!(
                hi - lo <= PRECISION + 1e-11,
                "model {i} state {s}: gap {}",
                hi - lo
            );
            assert_eq!(
                syn.winning.winning[k],
                v[s] >= 1.0 - 1e-6,
                "model {i} state {s}: winning {} but Storm's value {}",
                syn.winning.winning[k],
                v[s]
            );
            strict += (v[s] > 1e-6 && v[s] < 1.0 - 1e-6) as usize;
            compared += 1;
        }
        for eps in [0.05, 0.2, 0.5] {
            let syn = synth(m, Threshold::Absolute(eps));
            let masks = syn.quant.as_ref().unwrap().masks.as_ref().unwrap();
            let p = &syn.product;
            for k in 0..p.num_states() as usize {
                let s = p.model_state[k] as usize;
                if p.bad[k] || bad[s] {
                    continue;
                }
                for (a, t) in &states[s] {
                    let value = worst(t, &v);
                    let allowed = masks[k] & (1 << *a) != 0;
                    if allowed {
                        assert!(
                            value >= 1.0 - eps - STORM_TOLERANCE,
                            "model {i} state {s}: `{}` allowed at ε = {eps} with robust value {value}",
                            NAMES[*a]
                        );
                    }
                    if (value - (1.0 - eps)).abs() < MARGIN {
                        near += 1;
                        continue;
                    }
                    assert_eq!(
                        allowed,
                        value >= 1.0 - eps,
                        "model {i} state {s}: `{}` at ε = {eps}, robust value {value}",
                        NAMES[*a]
                    );
                    allowed_checked += 1;
                }
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    println!(
        "compared {compared} product states ({strict} of value strictly between 0 and 1) and \
         {allowed_checked} (state, action, ε) decisions with Storm ({near} near the threshold skipped); \
         {interval_models} of 40 models have intervals"
    );
    assert!(strict > 20 && allowed_checked > 100 && interval_models > 30);
}
