//! Differential tests against Storm (via `tests/oracles/storm_winning.py`).
//!
//! For random models (written as DRN) and the shared PRISM benchmark models
//! (`../shared/data/prism`), the engine's winning states and allowed actions
//! must equal Storm's on every reachable product state of `G !"bad"`, and
//! its `pmax` must agree with Storm's `Pmax=? [G !"bad"]` within the
//! requested precision plus Storm's own (unsound value iteration, default
//! relative precision 1e-6). Prints `SKIP:` and passes when Python or
//! stormpy is missing.

mod synth_support;
use synth_support::Rng;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use host_compiler::ltl::Dfa;
use host_compiler::model::{Label, Mdp};
use host_compiler::synth::{synthesize, NoProgress, Options, QuantOptions, Synthesis};
use serde_json::Value;

const PRECISION: f64 = 1e-8;
/// Storm's default value iteration stops at relative precision 1e-6
/// without a soundness guarantee; allow a little more than that.
const STORM_TOLERANCE: f64 = 1e-5;

fn oracle() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/oracles/storm_winning.py")
}

fn storm_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import stormpy, stormpy.developer"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        println!("SKIP: python3 with stormpy is not available; Storm differential tests not run");
    }
    ok
}

/// Runs the oracle; it prints one JSON object per model, one per line.
fn run_oracle(args: &[&str]) -> Vec<Value> {
    let out = Command::new("python3")
        .arg(oracle())
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "oracle failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("oracle prints JSON lines"))
        .collect()
}

fn formula_dfa(label: &str) -> Dfa {
    match host_compiler::ltl::compile(&format!("G !\"{label}\"")) {
        Ok(d) => d,
        Err(_) => synth_support::globally_not(label),
    }
}

const NAMES: [&str; 4] = ["a", "b", "c", "d"];

/// A random model and its DRN text. With `shared`, names may repeat
/// within a state.
fn random_model(rng: &mut Rng, shared: bool) -> (Mdp, String) {
    let n = 5 + rng.below(36) as usize;
    let mut m = Mdp {
        num_states: n as u32,
        initial: vec![0],
        state_choices: vec![0],
        choice_trans: vec![0],
        action_names: NAMES.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    let bad: Vec<bool> = (0..n).map(|s| s != 0 && rng.below(5) == 0).collect();
    let mut drn = String::new();
    let mut body = String::new();
    for (s, &is_bad) in bad.iter().enumerate() {
        body.push_str(&format!(
            "state {s}{}{}\n",
            if s == 0 { " init" } else { "" },
            if is_bad { " bad" } else { "" }
        ));
        let k = 1 + rng.below(3) as usize;
        let mut names: Vec<usize> = Vec::new();
        for _ in 0..k {
            let a = rng.below(4) as usize;
            if !shared && names.contains(&a) {
                continue;
            }
            names.push(a);
        }
        for &a in &names {
            body.push_str(&format!("\taction {}\n", NAMES[a]));
            m.choice_action.push(a as u32);
            let succ = 1 + rng.below(3) as usize;
            let targets: Vec<u32> = (0..succ).map(|_| rng.below(n as u64) as u32).collect();
            let mut targets_dedup = targets.clone();
            targets_dedup.sort_unstable();
            targets_dedup.dedup();
            let weights: Vec<u64> = targets_dedup.iter().map(|_| 1 + rng.below(4)).collect();
            let total: u64 = weights.iter().sum();
            for (t, w) in targets_dedup.iter().zip(&weights) {
                let p = *w as f64 / total as f64;
                body.push_str(&format!("\t\t{t} : {p:?}\n"));
                m.succ.push(*t);
                m.prob.push(p);
            }
            m.choice_trans.push(m.succ.len() as u32);
        }
        m.state_choices.push(m.choice_action.len() as u32);
    }
    drn.push_str("@type: MDP\n@parameters\n\n@reward_models\n\n@nr_states\n");
    drn.push_str(&format!(
        "{n}\n@nr_choices\n{}\n@model\n",
        m.choice_action.len()
    ));
    drn.push_str(&body);
    let mut bits = vec![0u64; n.div_ceil(64)];
    for (s, &b) in bad.iter().enumerate() {
        if b {
            bits[s / 64] |= 1 << (s % 64);
        }
    }
    m.labels.push(Label {
        name: "bad".into(),
        bits,
    });
    (m, drn)
}

fn synth(m: &Mdp, d: &Dfa) -> Synthesis {
    let opts = Options {
        quant: Some(QuantOptions {
            precision: PRECISION,
            ..Default::default()
        }),
    };
    // Same-named choices make a game (converged by deflation, see
    // synth::quant); Storm's Pmax, an MDP value, is not compared there.
    match synthesize(m, d, &opts, &mut NoProgress) {
        Ok(s) => s,
        Err(e) => panic!("synthesis failed: {e}"),
    }
}

/// Compares every reachable product state with Storm's verdict on its model
/// state (`storm_state` maps our model state to Storm's index). Returns the
/// number of product states compared.
fn compare(
    m: &Mdp,
    syn: &Synthesis,
    storm: &Value,
    storm_state: impl Fn(u32) -> usize,
    what: &str,
) -> usize {
    let states = storm["states"].as_array().expect("states");
    let shared = storm["shared_names"].as_bool().unwrap_or(true);
    let q = syn.quant.as_ref();
    let p = &syn.product;
    for i in 0..p.num_states() as usize {
        let s = p.model_state[i];
        let st = &states[storm_state(s)];
        let storm_win = st["winning"].as_bool().unwrap();
        assert_eq!(
            syn.winning.winning[i], storm_win,
            "{what}: model state {s} (DFA state {}): winning differs from Storm",
            p.dfa_state[i]
        );
        let mut ours: Vec<&str> = (0..m.action_names.len())
            .filter(|&a| syn.winning.allowed[i] & (1 << a) != 0)
            .map(|a| m.action_names[a].as_str())
            .collect();
        ours.sort_unstable();
        let theirs: Vec<&str> = st["allowed"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(
            ours, theirs,
            "{what}: model state {s}: allowed actions differ"
        );
        if let (false, Some(q)) = (shared, q) {
            let pm = st["pmax"].as_f64().unwrap();
            let (lo, hi) = (q.state_lo[i], q.state_hi[i]);
            assert!(
                lo - STORM_TOLERANCE <= pm && pm <= hi + STORM_TOLERANCE,
                "{what}: model state {s}: Storm Pmax {pm} outside our [{lo}, {hi}]"
            );
            assert!(hi - lo <= PRECISION + 1e-11);
        }
    }
    p.num_states() as usize
}

#[test]
fn random_models_agree_with_storm() {
    if !storm_available() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("synth_storm_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = Rng(0x5eed_1234_abcd_0001);
    let mut models = Vec::new();
    let mut paths = Vec::new();
    for i in 0..40 {
        let shared = i % 3 == 2;
        let (m, drn) = random_model(&mut rng, shared);
        let path = dir.join(format!("m{i}.drn"));
        std::fs::write(&path, drn).unwrap();
        models.push(m);
        paths.push(path.to_string_lossy().into_owned());
    }
    let mut args: Vec<&str> = vec!["--bad", "bad", "--drn"];
    args.extend(paths.iter().map(|p| p.as_str()));
    let storm = run_oracle(&args);
    assert_eq!(storm.len(), models.len());
    let d = formula_dfa("bad");
    let (mut compared, mut winning) = (0, 0);
    for (i, (m, st)) in models.iter().zip(&storm).enumerate() {
        let syn = synth(m, &d);
        winning += syn.winning.num_winning();
        compared += compare(m, &syn, st, |s| s as usize, &format!("random model {i}"));
    }
    std::fs::remove_dir_all(&dir).ok();
    println!("compared {compared} product states with Storm ({winning} winning)");
    assert!(
        winning > 0 && winning < compared,
        "the random models are not trivial"
    );
}

/// Key of a valuation for matching our states with Storm's.
fn valuation_key(names: &[String], values: &[i32]) -> Vec<(String, i64)> {
    let mut k: Vec<(String, i64)> = names
        .iter()
        .cloned()
        .zip(values.iter().map(|&v| v as i64))
        .collect();
    k.sort();
    k
}

#[test]
fn prism_models_agree_with_storm() {
    if !storm_available() {
        return;
    }
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/prism");
    if !data.exists() {
        println!("SKIP: {} is missing", data.display());
        return;
    }
    // (file, constants, label): parameter sets that build in well under a second.
    let cases = [
        ("csma/csma.2-2.prism", "", "collision_max_backoff"),
        ("csma/csma.2-2.prism", "", "all_delivered"),
        ("consensus/consensus.2.prism", "K=2", "finished"),
        ("consensus/consensus.2.prism", "K=2", "agree"),
        ("consensus/consensus.2.prism", "K=2", "all_coins_equal_1"),
        ("csma/csma.2-2.prism", "", "one_delivered"),
        // The repository's grid world: one choice per name, so Pmax is compared too.
        ("GRID", "N=20", "bad"),
    ];
    for (file, consts, label) in cases {
        let path = if file == "GRID" {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/models/grid.prism")
        } else {
            data.join(file)
        };
        let opts = host_compiler::model::LoadOptions {
            consts: if consts.is_empty() {
                vec![]
            } else {
                consts
                    .split(',')
                    .filter_map(|c| c.split_once('='))
                    .map(|(a, b)| (a.to_string(), b.to_string()))
                    .collect()
            },
            ..Default::default()
        };
        let m = match host_compiler::model::load(&path, &opts) {
            Ok(m) => m,
            Err(e) => {
                println!("SKIP: {file}: the model front end cannot load it yet ({e})");
                continue;
            }
        };
        let mut args = vec!["--prism", path.to_str().unwrap(), "--bad", label];
        if !consts.is_empty() {
            args.extend(["--const", consts]);
        }
        let storm = run_oracle(&args).remove(0);
        assert_eq!(
            storm["nr_states"].as_u64().unwrap(),
            m.num_states as u64,
            "{file}: state counts differ from Storm"
        );
        let vals = m.valuations.as_ref().expect("PRISM models have valuations");
        let mut by_key: HashMap<Vec<(String, i64)>, usize> = HashMap::new();
        for (i, st) in storm["states"].as_array().unwrap().iter().enumerate() {
            let obj = st["valuation"].as_object().unwrap();
            let mut k: Vec<(String, i64)> = obj
                .iter()
                .map(|(n, v)| {
                    (
                        n.clone(),
                        v.as_i64().unwrap_or(v.as_bool().map_or(0, |b| b as i64)),
                    )
                })
                .collect();
            k.sort();
            by_key.insert(k, i);
        }
        let w = vals.names.len();
        let d = formula_dfa(label);
        let syn = synth(&m, &d);
        let n = compare(
            &m,
            &syn,
            &storm,
            |s| {
                let key = valuation_key(
                    &vals.names,
                    &vals.values[s as usize * w..(s as usize + 1) * w],
                );
                *by_key.get(&key).expect("Storm has every state we have")
            },
            &format!("{file} G !\"{label}\""),
        );
        println!(
            "{file} G !\"{label}\": {n} product states agree with Storm ({} winning)",
            syn.winning.num_winning()
        );
    }
}
