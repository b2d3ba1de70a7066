//! Probabilistic shields with same-named choices: the stochastic game of
//! the name chooser (safety) against the resolver of same-named choices
//! (reach bad). Closed-form values on hand-built games where plain
//! interval iteration stalled (or, for the zero states, was wrong), a
//! property test against an exhaustive oracle over positional strategies,
//! and the command line.

mod synth_support;

use std::path::PathBuf;
use std::process::{Command, Output};

use host_compiler::model::Mdp;
use host_compiler::synth::{synthesize, NoProgress, Options, QuantOptions, Synthesis, Threshold};
use proptest::prelude::*;
use synth_support::{globally_not, mdp, Choice, Rng};

const PRECISION: f64 = 1e-9;
/// Group bounds come from one Bellman step on the state bounds, each
/// widened by the rounding margin.
const SLACK: f64 = 1e-11;

fn solve(m: &Mdp, precision: f64, threshold: Threshold) -> Synthesis {
    let opts = Options {
        quant: Some(QuantOptions {
            precision,
            threshold,
            ..Default::default()
        }),
    };
    synthesize(m, &globally_not("bad"), &opts, &mut NoProgress).expect("the game solves")
}

/// `(lo, hi)` of name `name` in the product state of (non-bad) model state `s`.
fn bounds(syn: &Synthesis, m: &Mdp, s: u32, name: &str) -> (f64, f64) {
    let a = m.action_names.iter().position(|n| n == name).unwrap() as u32;
    let p = syn
        .product
        .id(s, 0)
        .expect("state is reachable and not bad");
    syn.quant
        .as_ref()
        .unwrap()
        .action_value(m, &syn.groups, &syn.product, p, a)
        .expect("the name is available")
}

fn state_bounds(syn: &Synthesis, s: u32) -> (f64, f64) {
    let p = syn.product.id(s, 0).unwrap() as usize;
    let q = syn.quant.as_ref().unwrap();
    (q.state_lo[p], q.state_hi[p])
}

#[track_caller]
fn assert_value((lo, hi): (f64, f64), v: f64, precision: f64) {
    assert!(
        lo <= v + SLACK && v <= hi + SLACK,
        "value {v} outside [{lo}, {hi}]"
    );
    assert!(hi - lo <= precision + SLACK, "gap {} too large", hi - lo);
}

/// Goal (2, absorbing and safe) and bad (3, absorbing).
fn sinks() -> [Vec<Choice<'static>>; 2] {
    [vec![("go", vec![(2, 1.0)])], vec![("go", vec![(3, 1.0)])]]
}

/// A two-state cycle `p0 ⇄ p1` under name `go`, where the resolver can keep
/// the play in the cycle (safe forever) or leave: from `p0` to bad with
/// probability `b`, from `p1` with `d` (else to the goal). The chooser can
/// also take `risky` in `p0` (bad with probability `g`).
///
/// The resolver must leave at some point (staying forever is safe), so it
/// leaves where it hurts most: `x(p1) = min(x(p0), 1 − d)`, `x(p0) =
/// max(min(x(p1), 1 − b), 1 − g)`, whose greatest solution is
/// `x(p0) = max(min(1 − b, 1 − d), 1 − g)`.
fn cycle(b: f64, d: f64, g: f64) -> Mdp {
    let [goal, bad] = sinks();
    mdp(
        &[
            vec![
                ("go", vec![(1, 1.0)]),
                ("go", vec![(2, 1.0 - b), (3, b)]),
                ("risky", vec![(2, 1.0 - g), (3, g)]),
            ],
            vec![("go", vec![(0, 1.0)]), ("go", vec![(2, 1.0 - d), (3, d)])],
            goal,
            bad,
        ],
        0,
        &[("bad", &[3])],
    )
}

#[test]
fn cycle_with_resolver_exits_has_the_closed_form_value() {
    for (b, d, g) in [
        (0.3, 0.2, 0.5),
        (0.1, 0.4, 0.5),
        (0.3, 0.2, 0.1),
        (0.5, 0.5, 0.9),
    ] {
        let m = cycle(b, d, g);
        let syn = solve(&m, PRECISION, Threshold::None);
        let x0 = f64::max(f64::min(1.0 - b, 1.0 - d), 1.0 - g);
        let x1 = f64::min(x0, 1.0 - d);
        assert_value(bounds(&syn, &m, 0, "go"), f64::min(x1, 1.0 - b), PRECISION);
        assert_value(bounds(&syn, &m, 0, "risky"), 1.0 - g, PRECISION);
        assert_value(bounds(&syn, &m, 1, "go"), f64::min(x0, 1.0 - d), PRECISION);
        assert_value(state_bounds(&syn, 0), x0, PRECISION);
        assert_value(state_bounds(&syn, 1), x1, PRECISION);
    }
    // In the first game the lower bound alone stalls at `risky`'s 0.5 (the
    // cycle is a fixed point of every value ≤ 0.7): deflation lifted it.
    let syn = solve(&cycle(0.3, 0.2, 0.5), PRECISION, Threshold::None);
    assert!(syn.quant.as_ref().unwrap().deflations > 0);
}

/// Two nested cycles: `A = {0, 1}` whose resolver exit from 0 leads into
/// `B = {4, 5}` (or bad), and `B` with exits to the goal or bad.
///
/// * `B`: `x4 = max(min(x5, 0.5), 0.3)` (name `c` is the chooser's own
///   exit), `x5 = min(x4, 0.8)`: `x4 = x5 = 0.5`.
/// * `A`: `x0 = min(x1, 0.6 · x4) = min(x1, 0.3)`,
///   `x1 = min((x0 + x1) / 2, 0.9)`: `x0 = x1 = 0.3`.
fn nested() -> Mdp {
    let [goal, bad] = sinks();
    mdp(
        &[
            vec![("a", vec![(1, 1.0)]), ("a", vec![(4, 0.6), (3, 0.4)])],
            vec![
                ("a", vec![(0, 0.5), (1, 0.5)]),
                ("a", vec![(2, 0.9), (3, 0.1)]),
            ],
            goal,
            bad,
            vec![
                ("b", vec![(5, 1.0)]),
                ("b", vec![(2, 0.5), (3, 0.5)]),
                ("c", vec![(2, 0.3), (3, 0.7)]),
            ],
            vec![("b", vec![(4, 1.0)]), ("b", vec![(2, 0.8), (3, 0.2)])],
        ],
        0,
        &[("bad", &[3])],
    )
}

#[test]
fn nested_cycles_deflate_in_turn() {
    let m = nested();
    let syn = solve(&m, PRECISION, Threshold::None);
    assert_value(bounds(&syn, &m, 4, "b"), 0.5, PRECISION);
    assert_value(bounds(&syn, &m, 4, "c"), 0.3, PRECISION);
    assert_value(bounds(&syn, &m, 5, "b"), 0.5, PRECISION);
    assert_value(bounds(&syn, &m, 0, "a"), 0.3, PRECISION);
    assert_value(bounds(&syn, &m, 1, "a"), 0.3, PRECISION);
}

/// One state whose only name loops or goes to the goal or bad with ½ each.
/// The goal is avoidable, yet the value is ½: looping forever is safe, so
/// the resolver has to take the risky choice. (The MDP test "cannot reach
/// W" would call it 0, with the upper bound 0 below the value.)
#[test]
fn avoiding_the_winning_region_is_not_value_zero_in_a_game() {
    let [goal, bad] = sinks();
    let m = mdp(
        &[
            vec![("a", vec![(0, 1.0)]), ("a", vec![(2, 0.5), (3, 0.5)])],
            vec![("a", vec![(3, 1.0)])],
            goal,
            bad,
        ],
        0,
        &[("bad", &[3])],
    );
    let syn = solve(&m, PRECISION, Threshold::None);
    assert_value(bounds(&syn, &m, 0, "a"), 0.5, PRECISION);
}

/// The resolver can force bad almost surely (every resolution either goes
/// bad or comes back): value exactly 0, found by the graph pass.
#[test]
fn almost_sure_reach_bad_is_value_zero() {
    let [goal, bad] = sinks();
    let m = mdp(
        &[
            vec![("a", vec![(1, 1.0)]), ("a", vec![(2, 1.0)])],
            vec![("a", vec![(0, 0.5), (3, 0.5)])],
            goal,
            bad,
        ],
        0,
        &[("bad", &[3])],
    );
    let syn = solve(&m, PRECISION, Threshold::None);
    for s in [0, 1] {
        // Exact zeros (the group bounds carry only the rounding margin).
        assert_eq!(state_bounds(&syn, s).0, 0.0);
        let (lo, hi) = bounds(&syn, &m, s, "a");
        assert!(lo == 0.0 && hi <= 1e-12, "[{lo}, {hi}]");
    }
    // Nothing was left to iterate.
    assert_eq!(syn.quant.as_ref().unwrap().sweeps, 1);
}

/// The thresholded shield of the first cycle: `--risk 0.35` allows `go`
/// (0.7) and blocks `risky` (0.5) in `p0`.
#[test]
fn risk_threshold_on_a_game() {
    let m = cycle(0.3, 0.2, 0.5);
    let syn = solve(&m, 1e-6, Threshold::Absolute(0.35));
    let p0 = syn.product.id(0, 0).unwrap();
    let go = m.action_names.iter().position(|n| n == "go").unwrap();
    assert_eq!(syn.table_mask(p0), 1 << go);
}

// ---------------------------------------------------------------------------
// Property test: an exhaustive oracle over positional strategies.

/// Per state, per name (a, b, c) present: its choices (1 or 2), each a list
/// of (successor, weight); and which states are bad. The last two states
/// are an absorbing goal and an absorbing bad state (so that values strictly
/// between 0 and 1 are common); the others are random.
type RawGame = (Vec<Vec<(usize, Vec<Vec<(usize, u32)>>)>>, Vec<bool>);

const NAMES: [&str; 3] = ["a", "b", "c"];

/// A game's choices per state: (name index, distribution).
type GameChoices = Vec<Vec<(usize, Vec<(u32, f64)>)>>;

fn raw_game() -> impl Strategy<Value = RawGame> {
    (2usize..6).prop_flat_map(|inner| {
        let n = inner + 2;
        let choice = prop::collection::vec((0..n, 1u32..4), 1..4);
        // One choice for most names, two for some (the game part).
        let choices = prop_oneof![
            2 => prop::collection::vec(choice.clone(), 1..2),
            1 => prop::collection::vec(choice, 2..3),
        ];
        let name = (0usize..3, choices);
        (
            prop::collection::vec(prop::collection::vec(name, 1..4), inner),
            prop::collection::vec(prop::bool::weighted(0.1), inner),
        )
            .prop_map(move |(mut states, mut bad)| {
                states.push(vec![(0, vec![vec![(n - 2, 1)]])]);
                states.push(vec![(0, vec![vec![(n - 1, 1)]])]);
                bad[0] = false;
                bad.extend([false, true]);
                (states, bad)
            })
    })
}

/// The model (names deduplicated per state: the first entry of a name
/// wins) and, per state, the choices as (name, distribution).
fn build_game(raw: &RawGame) -> (Mdp, GameChoices) {
    let (states, bad) = raw;
    let mut choices: GameChoices = Vec::new();
    for names in states {
        let mut seen = [false; 3];
        let mut cs = Vec::new();
        for (a, dists) in names {
            if std::mem::replace(&mut seen[*a], true) {
                continue;
            }
            for d in dists {
                let mut merged: Vec<(u32, u32)> = Vec::new();
                for &(t, w) in d {
                    match merged.iter_mut().find(|x| x.0 == t as u32) {
                        Some(x) => x.1 += w,
                        None => merged.push((t as u32, w)),
                    }
                }
                let total: u32 = merged.iter().map(|x| x.1).sum();
                cs.push((
                    *a,
                    merged
                        .iter()
                        .map(|&(t, w)| (t, w as f64 / total as f64))
                        .collect(),
                ));
            }
        }
        choices.push(cs);
    }
    let spec: Vec<Vec<Choice<'_>>> = choices
        .iter()
        .map(|cs| cs.iter().map(|(a, d)| (NAMES[*a], d.clone())).collect())
        .collect();
    let bad_states: Vec<u32> = (0..bad.len() as u32).filter(|&s| bad[s as usize]).collect();
    let mut m = mdp(&spec, 0, &[("bad", &bad_states)]);
    // Fixed action indices a, b, c whatever the order of appearance.
    let order: Vec<u32> = m
        .action_names
        .iter()
        .map(|n| NAMES.iter().position(|x| x == n).unwrap() as u32)
        .collect();
    for a in &mut m.choice_action {
        *a = order[*a as usize];
    }
    m.action_names = NAMES.iter().map(|s| s.to_string()).collect();
    (m, choices)
}

/// Probability of reaching a bad state from each state of the Markov chain
/// `next[s]` (bad states absorbing): graph pre-pass for the states that
/// cannot reach bad, then Gaussian elimination with partial pivoting on
/// the rest.
fn reach_bad(next: &[&[(u32, f64)]], bad: &[bool]) -> Vec<f64> {
    let n = next.len();
    let mut can = bad.to_vec();
    loop {
        let mut grew = false;
        for s in 0..n {
            if !can[s] && next[s].iter().any(|&(t, _)| can[t as usize]) {
                can[s] = true;
                grew = true;
            }
        }
        if !grew {
            break;
        }
    }
    let unknown: Vec<usize> = (0..n).filter(|&s| can[s] && !bad[s]).collect();
    let k = unknown.len();
    let mut col = vec![usize::MAX; n];
    for (i, &s) in unknown.iter().enumerate() {
        col[s] = i;
    }
    // (I − Q) r = b, augmented.
    let mut a = vec![vec![0.0f64; k + 1]; k];
    for (i, &s) in unknown.iter().enumerate() {
        a[i][i] += 1.0;
        for &(t, p) in next[s] {
            let t = t as usize;
            if bad[t] {
                a[i][k] += p;
            } else if col[t] != usize::MAX {
                a[i][col[t]] -= p;
            }
        }
    }
    for c in 0..k {
        let piv = (c..k)
            .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
            .unwrap();
        a.swap(c, piv);
        for r in 0..k {
            if r != c {
                let f = a[r][c] / a[c][c];
                if f != 0.0 {
                    let pivot = a[c].clone();
                    for (x, y) in a[r][c..].iter_mut().zip(&pivot[c..]) {
                        *x -= f * y;
                    }
                }
            }
        }
    }
    let mut r: Vec<f64> = bad.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect();
    for (i, &s) in unknown.iter().enumerate() {
        r[s] = a[i][k] / a[i][i];
    }
    r
}

/// The game value (safety) of every state: the pointwise maximum over the
/// chooser's positional strategies of the pointwise minimum over the
/// resolver's (positional deterministic strategies are optimal for both
/// players of a turn-based stochastic safety game, and uniformly so, which
/// makes the pointwise extrema the value vector). States without choices
/// have value 0 (they are deadlocks, i.e. violations).
fn oracle(choices: &GameChoices, bad: &[bool]) -> Vec<f64> {
    let n = choices.len();
    // Per state: its names, and per name its choice indices.
    let names: Vec<Vec<Vec<usize>>> = choices
        .iter()
        .map(|cs| {
            let mut by: Vec<(usize, Vec<usize>)> = Vec::new();
            for (i, (a, _)) in cs.iter().enumerate() {
                match by.iter_mut().find(|x| x.0 == *a) {
                    Some(x) => x.1.push(i),
                    None => by.push((*a, vec![i])),
                }
            }
            by.into_iter().map(|x| x.1).collect()
        })
        .collect();
    let deadlock: Vec<bool> = (0..n).map(|s| !bad[s] && choices[s].is_empty()).collect();
    let lost: Vec<bool> = (0..n).map(|s| bad[s] || deadlock[s]).collect();
    let selfloop = [(0u32, 1.0)];
    let mut best = vec![0.0f64; n];
    let mut sigma = vec![0usize; n];
    loop {
        let mut worst = vec![1.0f64; n];
        let mut tau = vec![0usize; n];
        loop {
            let next: Vec<&[(u32, f64)]> = (0..n)
                .map(|s| {
                    if lost[s] {
                        &selfloop[..]
                    } else {
                        &choices[s][names[s][sigma[s]][tau[s]]].1[..]
                    }
                })
                .collect();
            let r = reach_bad(&next, &lost);
            for s in 0..n {
                worst[s] = worst[s].min(1.0 - r[s]);
            }
            if !advance(
                &mut tau,
                |s| if lost[s] { 1 } else { names[s][sigma[s]].len() },
            ) {
                break;
            }
        }
        for s in 0..n {
            best[s] = best[s].max(worst[s]);
        }
        if !advance(&mut sigma, |s| if lost[s] { 1 } else { names[s].len() }) {
            break;
        }
    }
    best
}

/// The next combination of a mixed-radix counter; false after the last.
fn advance(digits: &mut [usize], radix: impl Fn(usize) -> usize) -> bool {
    for (s, d) in digits.iter_mut().enumerate() {
        *d += 1;
        if *d < radix(s) {
            return true;
        }
        *d = 0;
    }
    false
}

/// Number of strategy pairs the oracle enumerates.
fn oracle_size(choices: &GameChoices) -> usize {
    choices.iter().map(|cs| cs.len().max(1)).product()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn bounds_bracket_the_exhaustive_game_value(raw in raw_game()) {
        let (m, choices) = build_game(&raw);
        prop_assume!(oracle_size(&choices) <= 20_000);
        let precision = 1e-6;
        let syn = solve(&m, precision, Threshold::None);
        let bad = &raw.1;
        let x = oracle(&choices, bad);
        let q = syn.quant.as_ref().unwrap();
        let p = &syn.product;
        for i in 0..p.num_states() {
            let s = p.model_state[i as usize] as usize;
            if p.bad[i as usize] {
                continue;
            }
            let (lo, hi) = (q.state_lo[i as usize], q.state_hi[i as usize]);
            prop_assert!(lo <= x[s] + 1e-9 && x[s] <= hi + 1e-9,
                "state {}: value {} outside [{}, {}]", s, x[s], lo, hi);
            prop_assert!(hi - lo <= precision + SLACK);
            for (a, name) in NAMES.iter().enumerate() {
                let cs: Vec<&Vec<(u32, f64)>> = choices[s].iter().filter(|c| c.0 == a).map(|c| &c.1).collect();
                let got = q.action_value(&m, &syn.groups, p, i, a as u32);
                prop_assert_eq!(got.is_some(), !cs.is_empty());
                let Some((lo, hi)) = got else { continue };
                let v = cs.iter().map(|d| d.iter().map(|&(t, pr)| pr * x[t as usize]).sum::<f64>()).fold(f64::INFINITY, f64::min);
                prop_assert!(lo <= v + 1e-9 && v <= hi + 1e-9,
                    "state {} name {}: value {} outside [{}, {}]", s, name, v, lo, hi);
                prop_assert!(hi - lo <= precision + SLACK);
            }
        }
    }
}

#[test]
fn the_oracle_solves_the_closed_form_cycle() {
    // The oracle itself on the first cycle game (names: go = 0, risky = 1).
    let choices = vec![
        vec![
            (0, vec![(1, 1.0)]),
            (0, vec![(2, 0.7), (3, 0.3)]),
            (1, vec![(2, 0.5), (3, 0.5)]),
        ],
        vec![(0, vec![(0, 1.0)]), (0, vec![(2, 0.8), (3, 0.2)])],
        vec![(0, vec![(2, 1.0)])],
        vec![(0, vec![(3, 1.0)])],
    ];
    let x = oracle(&choices, &[false, false, false, true]);
    for (got, want) in x.iter().zip([0.7, 0.7, 1.0, 0.0]) {
        assert!((got - want).abs() < 1e-12, "{x:?}");
    }
}

// ---------------------------------------------------------------------------
// The command line.

fn shieldc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .args(args)
        .output()
        .expect("shieldc runs")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quant_game_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The first cycle game as a JSON model (two `go` choices in states 0, 1).
const CYCLE_JSON: &str = r#"{
  "states": 4,
  "initial": [0],
  "actions": ["go", "risky"],
  "labels": {"bad": [3]},
  "transitions": [
    [[[[1, 1.0]], [[2, 0.7], [3, 0.3]]], [[2, 0.5], [3, 0.5]]],
    [[[[0, 1.0]], [[2, 0.8], [3, 0.2]]], null],
    [[[2, 1.0]], null],
    [[[3, 1.0]], null]
  ]
}"#;

#[test]
fn cli_solves_a_game_with_closed_form_values() {
    let model = tmp("cycle.json");
    std::fs::write(&model, CYCLE_JSON).unwrap();
    let dump = tmp("cycle.jsonl");
    let o = shieldc(&[
        "solve",
        "--model",
        model.to_str().unwrap(),
        "--formula",
        "G !\"bad\"",
        "--json",
        "--quantitative",
        "--risk",
        "0.35",
        "--precision",
        "1e-9",
        "--dump",
        dump.to_str().unwrap(),
    ]);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(o.status.code(), Some(0), "{text}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["shared_action_names"], true);
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&dump)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let state = |s: u64| lines.iter().find(|l| l["s"] == s).expect("state dumped");
    let close = |x: &serde_json::Value, want: f64| {
        let x = x.as_f64().unwrap();
        assert!((x - want).abs() <= 1e-8, "{x} vs {want}");
    };
    for s in [0, 1] {
        close(&state(s)["pmax"], 0.7);
        close(&state(s)["pmax_upper"], 0.7);
        close(&state(s)["action_pmax"]["go"], 0.7);
    }
    close(&state(0)["action_pmax"]["risky"], 0.5);
    assert_eq!(state(0)["allowed"], serde_json::json!(["go"]));
    // And a table: `compile --risk` succeeds on the game.
    let out = tmp("cycle.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        model.to_str().unwrap(),
        "--formula",
        "G !\"bad\"",
        "--risk",
        "0.35",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.exists());
}

/// A chain of `k` cycles `a_i ⇄ b_i` (name `x`), each one's resolver exit
/// from `a_i` going on to `a_{i+1}` with 0.9 (bad 0.1; the last one to the
/// goal), the exit from `b_i` to the goal with 0.95 (bad 0.05). The
/// resolver leaves each cycle where it hurts most, so
/// `x(a_i) = x(b_i) = min(0.9 · x(a_{i+1}), 0.95) = 0.9^(k − i)`
/// (0-based `i`): every cycle stalls plain iteration, and each one's exit
/// value depends on the next one's deflation.
#[test]
fn a_chain_of_stalling_cycles_converges_to_the_closed_form() {
    let k = 40u32;
    let (goal, bad) = (2 * k, 2 * k + 1);
    let mut states: Vec<Vec<Choice<'_>>> = Vec::new();
    for i in 0..k {
        let next = if i + 1 < k { 2 * (i + 1) } else { goal };
        states.push(vec![
            ("x", vec![(2 * i + 1, 1.0)]),
            ("x", vec![(next, 0.9), (bad, 0.1)]),
        ]);
        states.push(vec![
            ("x", vec![(2 * i, 1.0)]),
            ("x", vec![(goal, 0.95), (bad, 0.05)]),
        ]);
    }
    states.push(vec![("x", vec![(goal, 1.0)])]);
    states.push(vec![("x", vec![(bad, 1.0)])]);
    let m = mdp(&states, 0, &[("bad", &[bad])]);
    let syn = solve(&m, PRECISION, Threshold::None);
    for i in 0..k {
        let v = 0.9f64.powi((k - i) as i32);
        assert_value(state_bounds(&syn, 2 * i), v, PRECISION);
        assert_value(state_bounds(&syn, 2 * i + 1), v, PRECISION);
    }
    let q = syn.quant.as_ref().unwrap();
    println!(
        "{k} cycles: {} sweeps, {} deflations",
        q.sweeps, q.deflations
    );
}

/// Larger random games (20–220 states, up to three names with up to three
/// choices each, mostly local successors so that loops are common): the
/// iteration reaches precision 1e-9 on every one (the error for a
/// floating-point fixed point is a safety net only), and most of them need
/// deflation.
#[test]
fn larger_random_games_converge() {
    let mut rng = Rng(12345);
    let (mut deflated, mut slowest) = (0, 0);
    for _ in 0..400 {
        let n = 20 + rng.below(200) as u32;
        let bad: Vec<u32> = (1..n - 1).filter(|_| rng.below(10) == 0).collect();
        let mut spec: Vec<Vec<Choice<'_>>> = Vec::new();
        for s in 0..n - 1 {
            let mut cs = Vec::new();
            for a in 0..1 + rng.below(3) {
                for _ in 0..[1, 1, 2, 2, 3][rng.below(5) as usize] {
                    let mut t: Vec<u32> = (0..1 + rng.below(3))
                        .map(|_| {
                            if rng.below(3) > 0 {
                                (s + rng.below(5) as u32) % n
                            } else {
                                rng.below(n as u64) as u32
                            }
                        })
                        .collect();
                    t.sort_unstable();
                    t.dedup();
                    let w: Vec<u64> = t.iter().map(|_| 1 + rng.below(9)).collect();
                    let total: u64 = w.iter().sum();
                    let dist = t.iter().zip(&w);
                    cs.push((
                        NAMES[a as usize],
                        dist.map(|(&t, &w)| (t, w as f64 / total as f64)).collect(),
                    ));
                }
            }
            spec.push(cs);
        }
        // The last state is a safe sink.
        spec.push(vec![("a", vec![(n - 1, 1.0)])]);
        let m = mdp(&spec, 0, &[("bad", &bad)]);
        let syn = solve(&m, PRECISION, Threshold::None);
        let q = syn.quant.as_ref().unwrap();
        assert!(q.max_gap <= PRECISION + SLACK, "gap {}", q.max_gap);
        deflated += (q.deflations > 0) as u32;
        slowest = slowest.max(q.sweeps);
    }
    println!("{deflated} of 400 games needed deflation; the slowest took {slowest} sweeps");
    assert!(deflated > 200);
}
