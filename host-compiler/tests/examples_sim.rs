//! The single-agent example models in `examples/` (seed, minipacman, drone,
//! acc): each shield is compiled through the library, the numbers the
//! READMEs state are checked, and a seeded simulation runs a uniformly
//! random policy behind the shield (`docs/reliability.md`, "Safety by
//! simulation").

use std::path::{Path, PathBuf};

use host_compiler::emit::{self, EmitOptions};
use host_compiler::ltl::{self, Dfa};
use host_compiler::model::{self, LoadOptions, Mdp};
use host_compiler::synth::{self, NoProgress, Options, QuantOptions, Synthesis, Threshold};
use shield_core::{Shield, Table, Verdict};

/// SplitMix64 (Steele, Lea, Flood 2014): a tiny, fast, seedable generator,
/// plenty for sampling a simulation.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)` (53 random bits).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in `0..n`.
    fn below(&mut self, n: u32) -> u32 {
        (((self.next_u64() >> 32) * n as u64) >> 32) as u32
    }
}

fn example(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples")
        .join(path)
}

/// A compiled example: the model, its DFA, the synthesis and the table bytes.
struct Compiled {
    mdp: Mdp,
    dfa: Dfa,
    syn: Synthesis,
    bytes: Vec<u8>,
}

fn compile(
    model_path: &str,
    formula: &str,
    quant: Option<QuantOptions>,
    emit: EmitOptions,
) -> Compiled {
    let mdp = model::load(&example(model_path), &LoadOptions::default()).expect("model loads");
    let dfa = ltl::compile(formula).expect("formula compiles");
    let syn = synth::synthesize(&mdp, &dfa, &Options { quant }, &mut NoProgress)
        .expect("synthesis succeeds");
    let body = emit::build_body(&mdp, &dfa, &syn, &emit, None).expect("table body");
    let bytes = emit::write_table(&body, 1).expect("table bytes");
    Compiled {
        mdp,
        dfa,
        syn,
        bytes,
    }
}

fn emit_opts(fallback: &[&str]) -> EmitOptions {
    EmitOptions {
        fail_safe: fallback.first().map(|s| s.to_string()),
        fallback: fallback.iter().map(|s| s.to_string()).collect(),
        runtime_values: false,
    }
}

/// The choice of model state `s` for the table's action `a` (matched by
/// name, as the table's action indices are the model's action groups).
fn choice_of(mdp: &Mdp, table: &Table<'_>, s: u32, a: u8) -> Option<usize> {
    let name = table.action_name(a)?;
    mdp.choices(s)
        .find(|&c| mdp.action_names[mdp.choice_action[c] as usize] == name)
}

/// Samples a successor of choice `c`.
fn sample(mdp: &Mdp, c: usize, rng: &mut SplitMix64) -> u32 {
    let r = rng.unit();
    let mut acc = 0.0;
    let range = mdp.transitions(c);
    let last = range.end - 1;
    for t in range {
        acc += mdp.prob[t];
        if r < acc {
            return mdp.succ[t];
        }
    }
    mdp.succ[last]
}

/// Statistics of a simulation.
#[derive(Debug, Default)]
struct Run {
    steps: u64,
    episodes: u64,
    interventions: u64,
    /// Episodes that read a bad prefix.
    violations: u64,
    /// Steps whose verdict was not `Safe`.
    not_safe_steps: u64,
}

/// Runs `episodes` episodes of at most `len` steps each: an initial state is
/// drawn uniformly among the model's initial states whose product state is
/// winning, then at each step the shield observes the state, a uniformly
/// random action is proposed, `Shield::filter` decides and the successor is
/// sampled from the model. An emitted action that the model does not enable
/// in the state fails the test (shields only allow enabled actions, and the
/// fail-safe must be enabled everywhere). `stop(s)` ends an episode early
/// (absorbing states).
fn simulate(
    c: &Compiled,
    table: &Table<'_>,
    seed: u64,
    episodes: u64,
    len: u64,
    stop: impl Fn(u32) -> bool,
) -> Run {
    let mut rng = SplitMix64(seed);
    let k = table.num_actions();
    let starts: Vec<u32> = c
        .mdp
        .initial
        .iter()
        .copied()
        .filter(|&s| {
            let mut sh = Shield::new(table);
            sh.observe(s);
            sh.verdict() == Verdict::Safe
        })
        .collect();
    assert!(!starts.is_empty(), "no winning initial state");
    let mut run = Run::default();
    let mut shield = Shield::new(table);
    for _ in 0..episodes {
        run.episodes += 1;
        shield.reset();
        let mut s = starts[rng.below(starts.len() as u32) as usize];
        let mut violated = false;
        for _ in 0..len {
            shield.observe(s);
            violated |= shield.bad_prefix_seen();
            if shield.verdict() != Verdict::Safe {
                run.not_safe_steps += 1;
            }
            if stop(s) {
                break;
            }
            let d = shield.filter(rng.below(k));
            run.interventions += d.intervened as u64;
            let choice = choice_of(&c.mdp, table, s, d.action)
                .unwrap_or_else(|| panic!("action {} not enabled in state {s}", d.action));
            s = sample(&c.mdp, choice, &mut rng);
            run.steps += 1;
        }
        shield.observe(s);
        violated |= shield.bad_prefix_seen();
        run.violations += violated as u64;
    }
    run
}

/// Asserts the qualitative guarantee: over 10^6 steps, no bad prefix and
/// every verdict `Safe`.
fn assert_never_bad(c: &Compiled, seed: u64) -> Run {
    let table = Table::from_bytes(&c.bytes).expect("table loads");
    let run = simulate(c, &table, seed, 1000, 1000, |_| false);
    assert_eq!(run.steps, 1_000_000);
    assert_eq!(run.violations, 0, "{run:?}");
    assert_eq!(run.not_safe_steps, 0, "{run:?}");
    println!("{run:?}");
    run
}

#[test]
fn seed_product_example_states_and_simulation() {
    let c = compile(
        "seed/product.prism",
        "G(a -> X b)",
        None,
        EmitOptions::default(),
    );
    let p = &c.syn.product;
    // s1 = state 0, s2 = 1, s3 = 2; the DFA's q0 (no obligation),
    // q1 (`b` owed), q2 (bad sink).
    let mut states: Vec<(u32, u32)> = (0..p.num_states() as usize)
        .map(|i| (p.model_state[i], p.dfa_state[i]))
        .collect();
    states.sort();
    assert_eq!(states, vec![(0, 1), (1, 0), (2, 2)]);
    assert_eq!(c.dfa.num_states, 3);
    assert!(c.dfa.bad[2] && !c.dfa.bad[0] && !c.dfa.bad[1]);
    let names = |p_id: u32| -> Vec<&str> {
        let mask = c.syn.winning.allowed[p_id as usize];
        (0..32)
            .filter(|b| mask >> b & 1 == 1)
            .map(|b| c.mdp.action_names[b].as_str())
            .collect()
    };
    assert_eq!(names(p.id(0, 1).unwrap()), vec!["wait"]);
    assert_eq!(names(p.id(1, 0).unwrap()), vec!["back", "stay"]);
    assert!(p.bad[p.id(2, 2).unwrap() as usize]);
    let run = assert_never_bad(&c, 11);
    assert!(run.interventions > 0);
}

#[test]
fn seed_four_state_example_and_simulation() {
    let c = compile("seed/four_state.json", "G !bad", None, emit_opts(&["stay"]));
    let p = &c.syn.product;
    let winning: Vec<u32> = (0..p.num_states() as usize)
        .filter(|&i| c.syn.winning.winning[i])
        .map(|i| p.model_state[i])
        .collect();
    assert_eq!(winning, vec![0]);
    let stay = c.mdp.action_names.iter().position(|n| n == "stay").unwrap();
    assert_eq!(
        c.syn.winning.allowed[p.id(0, 0).unwrap() as usize],
        1 << stay
    );
    let run = assert_never_bad(&c, 12);
    // Half of the proposals are `go`, all replaced by `stay`.
    let rate = run.interventions as f64 / run.steps as f64;
    assert!((rate - 0.5).abs() < 0.01, "{rate}");
}

#[test]
fn minipacman_winning_region_and_shielded_random_walk() {
    let c = compile(
        "minipacman/minipacman.prism",
        "G !ghost",
        None,
        emit_opts(&["stay", "left", "right", "up", "down"]),
    );
    let s = c.syn.summary(&c.mdp, &c.dfa);
    assert_eq!(
        (
            s.model_states,
            s.product_states,
            s.winning_states,
            s.winning_pairs,
            s.initial_winning
        ),
        (441, 441, 420, 1860, true)
    );
    let run = assert_never_bad(&c, 13);
    assert!(run.interventions > 0);
}

#[test]
fn acc_shield_never_collides_in_simulation() {
    let c = compile(
        "acc/acc.prism",
        "G !collision & G(close -> X brake)",
        None,
        emit_opts(&["brake", "coast", "accel"]),
    );
    let s = c.syn.summary(&c.mdp, &c.dfa);
    assert_eq!(
        (
            s.model_states,
            s.product_states,
            s.winning_states,
            s.winning_pairs
        ),
        (52, 64, 48, 112)
    );
    let run = assert_never_bad(&c, 14);
    assert!(run.interventions > 0);
}

const DRONE_FORMULA: &str = "G !outside & G(low_battery -> F[0,20] landed)";

#[test]
fn drone_qualitative_shield_has_no_safe_start() {
    let c = compile(
        "drone/drone.prism",
        DRONE_FORMULA,
        None,
        emit_opts(&["hover"]),
    );
    let s = c.syn.summary(&c.mdp, &c.dfa);
    assert_eq!(
        (s.dfa_states, s.model_states, s.product_states),
        (22, 1073, 1373)
    );
    assert_eq!(s.winning_states, 22);
    // Landing fails with probability 0.1 each time: no strategy is sure to
    // land in time, so only the landed states are winning.
    let landed = c.mdp.label("landed").expect("label");
    for p in 0..c.syn.product.num_states() as usize {
        if c.syn.winning.winning[p] {
            assert!(landed.contains(c.syn.product.model_state[p]));
        }
    }
    assert!(!s.initial_winning);
}

/// Exact probability that the shielded uniformly random policy reads a bad
/// prefix in an episode from `s0` (ended by `stop` or after `len` steps):
/// the distribution over product states is pushed forward step by step,
/// each product state carrying the real `Shield` that decides there (it is
/// `Copy`), so the replacement logic is exactly the one the simulation uses.
fn shielded_violation_probability(
    c: &Compiled,
    table: &Table<'_>,
    s0: u32,
    len: u64,
    stop: impl Fn(u32) -> bool,
) -> f64 {
    use std::collections::BTreeMap;
    let k = table.num_actions();
    let mut start = Shield::new(table);
    start.observe(s0);
    // key: (model state, product index) -> (probability, shield there)
    let mut dist: BTreeMap<(u32, Option<u32>), (f64, Shield<'_, '_>)> = BTreeMap::new();
    dist.insert((s0, start.product_index()), (1.0, start));
    let mut bad = 0.0;
    for _ in 0..len {
        let mut next: BTreeMap<(u32, Option<u32>), (f64, Shield<'_, '_>)> = BTreeMap::new();
        for (&(s, _), &(p, sh)) in &dist {
            if sh.bad_prefix_seen() {
                bad += p; // the bad sink is absorbing
                continue;
            }
            if stop(s) {
                continue;
            }
            for a in 0..k {
                let d = sh.filter(a);
                let ch = choice_of(&c.mdp, table, s, d.action).expect("enabled action");
                for t in c.mdp.transitions(ch) {
                    let s2 = c.mdp.succ[t];
                    let mut sh2 = sh;
                    sh2.observe(s2);
                    let e = next.entry((s2, sh2.product_index())).or_insert((0.0, sh2));
                    e.0 += p * c.mdp.prob[t] / k as f64;
                }
            }
        }
        dist = next;
        if dist.is_empty() {
            break;
        }
    }
    bad + dist
        .values()
        .filter(|(_, sh)| sh.bad_prefix_seen())
        .map(|(p, _)| p)
        .sum::<f64>()
}

#[test]
fn drone_epsilon_shield_violation_frequency_within_bound() {
    const EPS: f64 = 0.01;
    let c = compile(
        "drone/drone.prism",
        DRONE_FORMULA,
        Some(QuantOptions {
            threshold: Threshold::Absolute(EPS),
            ..Default::default()
        }),
        emit_opts(&["hover", "land", "west", "north", "south", "east"]),
    );
    let s = c.syn.summary(&c.mdp, &c.dfa);
    assert!(s.initial_allowed && !s.initial_winning);
    let table = Table::from_bytes(&c.bytes).expect("table loads");
    let s0 = c.mdp.initial[0];
    // Episodes end when the drone has landed, left the fence or hovers with
    // an empty battery (absorbing states); B + 1 steps always suffice.
    let absorbing = |s: u32| {
        let cs = c.mdp.choices(s);
        cs.len() == 1 && {
            let ts = c.mdp.transitions(cs.start);
            ts.len() == 1 && c.mdp.succ[ts.start] == s
        }
    };
    let exact = shielded_violation_probability(&c, &table, s0, 100, absorbing);
    let episodes = 200_000u64;
    let run = simulate(&c, &table, 15, episodes, 100, absorbing);
    let freq = run.violations as f64 / episodes as f64;
    // One-sided Hoeffding bound: P(freq - p >= t) <= exp(-2 n t^2); at
    // 99.9% confidence t = sqrt(ln(1000) / (2 n)).
    let t = ((1000f64).ln() / (2.0 * episodes as f64)).sqrt();
    println!("drone eps-shield: {run:?}, frequency {freq:.5}, exact {exact:.5}, eps {EPS}, margin {t:.5}");
    // What the eps-shield guarantees: from the start, the best strategy
    // inside the shield keeps the formula with probability >= 1 - EPS.
    let q = c.syn.quant.as_ref().expect("values");
    let p0 = c.syn.product.initial[0] as usize;
    assert!(q.state_lo[p0] >= 1.0 - EPS, "{}", q.state_lo[p0]);
    // What it does not guarantee: the risk of an arbitrary (here uniformly
    // random) policy behind it. That risk is computed exactly from the
    // table and the model, and it is far above EPS for this model (the
    // random walk drifts into states below the threshold, where the
    // fail-safe `hover` drains the battery); docs/reliability.md.
    assert!((0.2..0.25).contains(&exact), "{exact}");
    // The observed frequency stays within the computed bound: one-sided
    // Hoeffding at 99.9%; and it is not far below it either (the other
    // side, also 99.9%), so the simulation and the analysis agree.
    assert!(
        freq <= exact + t,
        "frequency {freq} above bound {}",
        exact + t
    );
    assert!(freq >= exact - t, "frequency {freq} below {}", exact - t);
}
