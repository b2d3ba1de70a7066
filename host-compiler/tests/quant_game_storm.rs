//! The game value against Storm where Storm can compute it: when every
//! state has exactly **one** action name (with one or more same-named
//! choices), the name chooser has nothing to choose and the game is the
//! resolver's MDP, so our `Pmax` is Storm's `Pmin=? [G !"bad"]` on the model
//! with the choices as they are. Random DRN models; prints `SKIP:` and
//! passes when Python or stormpy is missing.

mod synth_support;
use synth_support::Rng;

use std::process::Command;

use host_compiler::model::Mdp;
use host_compiler::synth::{synthesize, NoProgress, Options, QuantOptions};

const PRECISION: f64 = 1e-8;
/// Storm's default value iteration (relative precision 1e-6, not sound).
const STORM_TOLERANCE: f64 = 1e-5;

/// Prints one JSON list of `Pmin=? [G !"bad"]` per DRN file given.
const STORM_PMIN: &str = r#"
import json, sys
try:
    import stormpy
except ImportError as e:
    print(f"SKIP: stormpy is not available ({e})")
    sys.exit(77)
prop = stormpy.parse_properties('Pmin=? [G !"bad"]')[0]
for path in sys.argv[1:]:
    model = stormpy.build_model_from_drn(path)
    if "bad" in model.labeling.get_labels():
        values = list(stormpy.model_checking(model, prop).get_value_vector())
    else:
        values = [1.0] * model.nr_states
    print(json.dumps(values))
"#;

/// A random model with one name `a` per state and 1–3 choices of it, as a
/// value and as DRN text: about an eighth of the states are bad, and the
/// last one is a safe sink (values strictly between 0 and 1 need one).
fn random_model(rng: &mut Rng) -> (Mdp, String) {
    let n = 5 + rng.below(36) as u32;
    let bad: Vec<u32> = (1..n - 1).filter(|_| rng.below(8) == 0).collect();
    let mut body = String::new();
    let mut choices_total = 0;
    let mut spec: Vec<Vec<synth_support::Choice<'_>>> = Vec::new();
    for s in 0..n {
        body.push_str(&format!(
            "state {s}{}{}\n",
            if s == 0 { " init" } else { "" },
            if bad.contains(&s) { " bad" } else { "" }
        ));
        let mut choices = Vec::new();
        // One choice for half the states, two or three for the others.
        let k = if s == n - 1 {
            0
        } else {
            [1, 1, 1, 2, 2, 3][rng.below(6) as usize]
        };
        if k == 0 {
            body.push_str(&format!("\taction a\n\t\t{s} : 1\n"));
            choices.push(("a", vec![(s, 1.0)]));
            choices_total += 1;
        }
        for _ in 0..k {
            body.push_str("\taction a\n");
            let mut targets: Vec<u32> = (0..1 + rng.below(3))
                .map(|_| rng.below(n as u64) as u32)
                .collect();
            targets.sort_unstable();
            targets.dedup();
            let weights: Vec<u64> = targets.iter().map(|_| 1 + rng.below(4)).collect();
            let total: u64 = weights.iter().sum();
            let mut dist = Vec::new();
            for (&t, &w) in targets.iter().zip(&weights) {
                let p = w as f64 / total as f64;
                body.push_str(&format!("\t\t{t} : {p:?}\n"));
                dist.push((t, p));
            }
            choices.push(("a", dist));
            choices_total += 1;
        }
        spec.push(choices);
    }
    let drn = format!(
        "@type: MDP\n@parameters\n\n@reward_models\n\n@nr_states\n{n}\n@nr_choices\n{choices_total}\n@model\n{body}"
    );
    let m = synth_support::mdp(&spec, 0, &[("bad", &bad)]);
    (m, drn)
}

#[test]
fn single_name_games_agree_with_storm_pmin() {
    let dir = std::env::temp_dir().join(format!("quant_game_storm_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = Rng(0x9a3e_5eed_0000_0005);
    let mut models = Vec::new();
    let mut paths = Vec::new();
    for i in 0..120 {
        let (m, drn) = random_model(&mut rng);
        let path = dir.join(format!("g{i}.drn"));
        std::fs::write(&path, drn).unwrap();
        models.push(m);
        paths.push(path);
    }
    let out = match Command::new("python3")
        .arg("-c")
        .arg(STORM_PMIN)
        .args(&paths)
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            println!("SKIP: python3 is not available ({e}); Storm game test not run");
            return;
        }
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    if out.status.code() == Some(77) || stdout.starts_with("SKIP") {
        println!("{}", stdout.trim());
        return;
    }
    assert!(
        out.status.success(),
        "Storm failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let storm: Vec<Vec<f64>> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON list per model"))
        .collect();
    assert_eq!(storm.len(), models.len());
    let dfa = synth_support::globally_not("bad");
    let opts = Options {
        quant: Some(QuantOptions {
            precision: PRECISION,
            ..Default::default()
        }),
    };
    let (mut compared, mut strict, mut deflated) = (0, 0, 0);
    for (i, (m, pmin)) in models.iter().zip(&storm).enumerate() {
        let syn = synthesize(m, &dfa, &opts, &mut NoProgress).expect("the game solves");
        let q = syn.quant.as_ref().unwrap();
        deflated += (q.deflations > 0) as usize;
        let p = &syn.product;
        for id in 0..p.num_states() as usize {
            if p.bad[id] {
                continue;
            }
            let s = p.model_state[id] as usize;
            let (lo, hi) = (q.state_lo[id], q.state_hi[id]);
            assert!(
                lo - STORM_TOLERANCE <= pmin[s] && pmin[s] <= hi + STORM_TOLERANCE,
                "model {i} state {s}: Storm Pmin {} outside our [{lo}, {hi}]",
                pmin[s]
            );
            assert!(hi - lo <= PRECISION + 1e-11);
            compared += 1;
            strict += (pmin[s] > 1e-6 && pmin[s] < 1.0 - 1e-6) as usize;
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    println!(
        "compared {compared} product states with Storm's Pmin ({strict} with values strictly \
         between 0 and 1; {deflated} of {} models needed deflation)",
        models.len()
    );
    assert!(
        strict > 0 && deflated > 0,
        "the random games are not trivial"
    );
}
