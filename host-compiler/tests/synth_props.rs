//! Property tests: every computed table is closed and maximally permissive
//! (checked by the independent checker), the checker rejects a table that
//! allows one unsafe action, and the probabilistic bounds bracket plain
//! value iteration — on random MDPs and random safety automata (and random
//! safety formulas once the LTL front end accepts them).

mod synth_support;

use host_compiler::emit::{build_body, remap_mask, write_table, EmitOptions};
use host_compiler::ltl::dfa::{Dfa, LetterClasses};
use host_compiler::model::{Label, Mdp};
use host_compiler::synth::check::{check, check_mapped};
use host_compiler::synth::groups::ActionGroups;
use host_compiler::synth::product::Product;
use host_compiler::synth::winning::{Winning, MAX_SWEEPS};
use host_compiler::synth::{
    letters, quotient, synthesize, NoProgress, Options, QuantOptions, Synthesis,
};
use proptest::prelude::*;
use shield_core::Table;

const NAMES: [&str; 3] = ["a", "b", "c"];

/// (name, [(successor, weight)]) per choice, per state; labels p and q.
type RawMdp = (Vec<Vec<(usize, Vec<(usize, u32)>)>>, Vec<bool>, Vec<bool>);

fn raw_mdp() -> impl Strategy<Value = RawMdp> {
    (1usize..9).prop_flat_map(|n| {
        let choice = (0usize..3, prop::collection::vec((0..n, 1u32..4), 1..4));
        (
            prop::collection::vec(prop::collection::vec(choice, 0..4), n),
            prop::collection::vec(any::<bool>(), n),
            prop::collection::vec(prop::bool::weighted(0.3), n),
        )
    })
}

fn build_mdp(raw: &RawMdp) -> Mdp {
    let (states, p, q) = raw;
    let n = states.len();
    let mut m = Mdp {
        num_states: n as u32,
        initial: vec![0],
        state_choices: vec![0],
        choice_trans: vec![0],
        action_names: NAMES.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    // A table needs an action: a model without any choice gets one self-loop.
    let fallback = vec![(0usize, vec![(0usize, 1u32)])];
    let all_empty = states.iter().all(|c| c.is_empty());
    for (s, choices) in states.iter().enumerate() {
        let choices = if all_empty && s == 0 {
            &fallback
        } else {
            choices
        };
        for (a, succ) in choices {
            m.choice_action.push(*a as u32);
            let total: u32 = succ.iter().map(|x| x.1).sum();
            for &(s, w) in succ {
                m.succ.push(s as u32);
                m.prob.push(w as f64 / total as f64);
            }
            m.choice_trans.push(m.succ.len() as u32);
        }
        m.state_choices.push(m.choice_action.len() as u32);
    }
    for (name, set) in [("p", p), ("q", q)] {
        let mut bits = vec![0u64; n.div_ceil(64)];
        for (s, &b) in set.iter().enumerate() {
            if b {
                bits[s / 64] |= 1 << (s % 64);
            }
        }
        m.labels.push(Label {
            name: name.into(),
            bits,
        });
    }
    m
}

/// A random complete DFA over {p, q} (four letters, one class each) with
/// `good` non-bad states and one absorbing bad state.
fn raw_dfa() -> impl Strategy<Value = (usize, Vec<usize>)> {
    (1usize..4).prop_flat_map(|good| (Just(good), prop::collection::vec(0..good + 1, good * 4)))
}

fn build_dfa(good: usize, targets: &[usize]) -> Dfa {
    let mut delta: Vec<u32> = targets.iter().map(|&t| t as u32).collect();
    delta.extend([good as u32; 4]);
    let mut bad = vec![false; good];
    bad.push(true);
    Dfa {
        aps: vec!["p".into(), "q".into()],
        num_states: good as u32 + 1,
        initial: 0,
        bad,
        num_classes: 4,
        delta,
        classes: LetterClasses {
            cubes: (0..4u64).map(|l| vec![(3, l)]).collect(),
        },
    }
}

/// See `shared_products_and_sweeps_agree`; returns whether the shared
/// product was the model.
fn prop_assert_agree(m: &Mdp, d: &Dfa) -> Result<bool, TestCaseError> {
    let classes = letters::state_classes(m, d).unwrap();
    let groups = ActionGroups::new(m);
    let shared = Product::explore_with(m, d, &classes, true, &mut NoProgress).unwrap();
    let stored = Product::explore_with(m, d, &classes, false, &mut NoProgress).unwrap();
    prop_assert!(!stored.is_model());
    prop_assert_eq!(&shared.model_state, &stored.model_state);
    prop_assert_eq!(&shared.dfa_state, &stored.dfa_state);
    prop_assert_eq!(&shared.bad, &stored.bad);
    prop_assert_eq!(&shared.trans_start, &stored.trans_start);
    prop_assert_eq!(&shared.initial, &stored.initial);
    prop_assert_eq!(shared.num_transitions(), stored.num_transitions());
    for p in 0..stored.num_states() {
        prop_assert_eq!(shared.row(m, p), stored.row(m, p), "row of {}", p);
    }
    prop_assert_eq!(
        shared.successors(m).collect::<Vec<_>>(),
        stored.successors(m).collect::<Vec<_>>()
    );
    for s in 0..m.num_states + 1 {
        for q in 0..d.num_states + 1 {
            prop_assert_eq!(shared.id(s, q), stored.id(s, q), "id({}, {})", s, q);
        }
    }
    let reference = Winning::compute_with(m, &groups, &stored, 0, &mut NoProgress).unwrap();
    prop_assert!(reference.reverse_edges || reference.sweeps == 0);
    for max_sweeps in [0, 1, 2, 3, MAX_SWEEPS, u32::MAX] {
        for product in [&shared, &stored] {
            let w =
                Winning::compute_with(m, &groups, product, max_sweeps, &mut NoProgress).unwrap();
            prop_assert_eq!(&w.winning, &reference.winning, "max_sweeps {}", max_sweeps);
            prop_assert_eq!(&w.allowed, &reference.allowed);
            prop_assert_eq!(&w.rank, &reference.rank);
            prop_assert_eq!(w.groups_killed, reference.groups_killed);
            prop_assert!(w.sweeps <= max_sweeps);
        }
    }
    Ok(shared.is_model())
}

/// A chain `0 → 1 → … → 11` whose last state is bad: removal ranks 11 down
/// to 0, so every sweep limit below 12 hands over to the reverse edges in
/// the middle of the fixed point; the chain is numbered breadth first, so
/// its product for `G !p` is the model.
#[test]
fn deep_attractors_resume_over_reverse_edges() {
    let n = 12usize;
    let raw: RawMdp = (
        (0..n)
            .map(|s| vec![(0, vec![((s + 1).min(n - 1), 1)])])
            .collect(),
        (0..n).map(|s| s == n - 1).collect(),
        vec![false; n],
    );
    let m = build_mdp(&raw);
    // Good state 0 stays good on `!p` and goes to the bad state 1 on `p`.
    let d = build_dfa(1, &[0, 1, 0, 1]);
    assert!(
        prop_assert_agree(&m, &d).unwrap(),
        "the chain's product is the model"
    );
    let classes = letters::state_classes(&m, &d).unwrap();
    let groups = ActionGroups::new(&m);
    let product = Product::explore(&m, &d, &classes, &mut NoProgress).unwrap();
    let w = Winning::compute(&m, &groups, &product, &mut NoProgress).unwrap();
    assert!(w.reverse_edges && w.sweeps == MAX_SWEEPS);
    assert_eq!(w.rank, (0..n as u32).rev().collect::<Vec<_>>());
    assert!(w.winning.iter().all(|&x| !x));
}

fn table_of(m: &Mdp, d: &Dfa, syn: &Synthesis) -> Vec<u8> {
    let body = build_body(m, d, syn, &EmitOptions::default(), None).unwrap();
    write_table(&body, 7).unwrap()
}

fn assert_certified(m: &Mdp, d: &Dfa) -> Result<(), TestCaseError> {
    let syn = synthesize(m, d, &Options::default(), &mut NoProgress).unwrap();
    let bytes = table_of(m, d, &syn);
    let table = Table::from_bytes(&bytes).unwrap();
    let rep = check(&table, m, d, true).unwrap();
    let init_ok = syn.initial_allowed();
    prop_assert_eq!(rep.initial_allowed, init_ok);
    // The only acceptable violation is an unsafe initial state.
    for v in &rep.violations {
        prop_assert!(v.what.contains("initial") && !init_ok, "{:?}", v);
    }
    // Winning states have non-empty masks; losing ones empty.
    for p in 0..syn.product.num_states() as usize {
        prop_assert_eq!(syn.winning.winning[p], syn.winning.allowed[p] != 0);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// A product that shares the model's successors (stored until the first
    /// state numbered apart from its model state) answers exactly as the
    /// one that stores them all, and the fixed point gives the same result
    /// with reverse edges from the start, after 1, 2 or 3 sweeps, after the
    /// default number, or with sweeps only.
    #[test]
    fn shared_products_and_sweeps_agree(raw in raw_mdp(), (good, t) in raw_dfa()) {
        let m = build_mdp(&raw);
        let d = build_dfa(good, &t);
        prop_assert_agree(&m, &d)?;
    }

    #[test]
    fn tables_are_closed_and_maximal(raw in raw_mdp(), (good, t) in raw_dfa()) {
        let m = build_mdp(&raw);
        let d = build_dfa(good, &t);
        assert_certified(&m, &d)?;
    }

    #[test]
    fn checker_rejects_one_unsafe_action(raw in raw_mdp(), (good, t) in raw_dfa()) {
        let m = build_mdp(&raw);
        let d = build_dfa(good, &t);
        let syn = synthesize(&m, &d, &Options::default(), &mut NoProgress).unwrap();
        let mut body = build_body(&m, &d, &syn, &EmitOptions::default(), None).unwrap();
        // A winning product state with an available but blocked action.
        let p = &syn.product;
        let target = (0..p.num_states()).find_map(|i| {
            let s = p.model_state[i as usize];
            let present = m.choices(s).fold(0u32, |acc, c| acc | 1 << m.choice_action[c]);
            let extra = present & !syn.winning.allowed[i as usize];
            (syn.winning.winning[i as usize] && extra != 0).then(|| (i, extra.trailing_zeros()))
        });
        let Some((i, a)) = target else { return Ok(()) };
        let cell = (p.model_state[i as usize] * d.num_states + p.dfa_state[i as usize]) as usize;
        body.masks.push(remap_mask(syn.winning.allowed[i as usize] | 1 << a, &m.used_actions()));
        body.product_mask[cell] = body.masks.len() as u16 - 1;
        let bytes = write_table(&body, 0).unwrap();
        let table = Table::from_bytes(&bytes).unwrap();
        let rep = check(&table, &m, &d, false).unwrap();
        prop_assert!(!rep.ok(), "the checker accepted allowing `{}` in {:?}", NAMES[a as usize], p.model_state[i as usize]);
    }

    #[test]
    fn quotient_tables_are_certified_through_their_map(raw in raw_mdp(), (good, t) in raw_dfa()) {
        let m = build_mdp(&raw);
        let d = build_dfa(good, &t);
        let syn = synthesize(&m, &d, &Options::default(), &mut NoProgress).unwrap();
        let full = build_body(&m, &d, &syn, &EmitOptions::default(), None).unwrap();
        let rows = quotient::table_rows(&m, &syn, |s, q| {
            full.product_mask[(s * d.num_states + q) as usize]
        });
        let small = build_body(&m, &d, &syn, &EmitOptions::default(), Some(&rows)).unwrap();
        let small_bytes = write_table(&small, 0).unwrap();
        let small_table = Table::from_bytes(&small_bytes).unwrap();
        let full_bytes = write_table(&full, 0).unwrap();
        let full_table = Table::from_bytes(&full_bytes).unwrap();
        // Through its map the quotient table decides exactly as the full one.
        let by_map = check_mapped(&small_table, &m, &d, true, Some(&rows.block)).unwrap();
        let by_state = check(&full_table, &m, &d, true).unwrap();
        prop_assert_eq!(by_map.explored, by_state.explored);
        prop_assert_eq!(by_map.allowed_cells, by_state.allowed_cells);
        prop_assert_eq!(&by_map.violations, &by_state.violations);
        // Sending one reachable state to another class of the same label
        // class whose mask differs in that state's DFA state is caught there.
        let p = &syn.product;
        let class_of_block = |b: u32| {
            let r = rows.block.iter().position(|&x| x == b).unwrap();
            syn.state_class[r]
        };
        let target = (0..p.num_states() as usize).find_map(|i| {
            let (s, q) = (p.model_state[i], p.dfa_state[i]);
            let own = rows.block[s as usize];
            (0..rows.blocks)
                .find(|&b| {
                    b != own
                        && class_of_block(b) == syn.state_class[s as usize]
                        && small_table.allowed_in(b, q) != small_table.allowed_in(own, q)
                })
                .map(|b| (s, b))
        });
        let Some((s, b)) = target else { return Ok(()) };
        let mut map = rows.block.clone();
        map[s as usize] = b;
        let moved = check_mapped(&small_table, &m, &d, true, Some(&map)).unwrap();
        prop_assert!(
            moved.violations.iter().any(|v| v.state == s),
            "moving state {} to class {} went unnoticed: {:?}", s, b, moved.violations
        );
    }

    #[test]
    fn interval_bounds_bracket_value_iteration(raw in raw_mdp(), (good, t) in raw_dfa()) {
        let m = build_mdp(&raw);
        let d = build_dfa(good, &t);
        let opts = Options { quant: Some(QuantOptions { precision: 1e-7, ..Default::default() }) };
        // Converges with shared names too (end-component deflation).
        let syn = match synthesize(&m, &d, &opts, &mut NoProgress) {
            Ok(syn) => syn,
            Err(e) => return Err(TestCaseError::fail(e.to_string())),
        };
        let q = syn.quant.as_ref().unwrap();
        let p = &syn.product;
        let n = p.num_states() as usize;
        // Plain Jacobi value iteration from below (0) and above (1), with the
        // adversarial same-name resolution, 400 sweeps.
        let value = |x: &[f64], i: usize| -> f64 {
            if p.bad[i] { return 0.0; }
            let s = p.model_state[i];
            let mut best = 0.0f64;
            for a in 0..3u32 {
                let mut worst: Option<f64> = None;
                for c in m.choices(s).filter(|&c| m.choice_action[c] == a) {
                    let v: f64 = m.transitions(c).map(|t| m.prob[t] * x[p.succ_of(&m, i as u32, t).unwrap() as usize]).sum();
                    worst = Some(worst.map_or(v, |w: f64| w.min(v)));
                }
                if let Some(w) = worst { best = best.max(w); }
            }
            best
        };
        let mut lo: Vec<f64> = (0..n).map(|i| if syn.winning.winning[i] { 1.0 } else { 0.0 }).collect();
        let mut hi: Vec<f64> = (0..n).map(|i| if p.bad[i] { 0.0 } else { 1.0 }).collect();
        for _ in 0..400 {
            lo = (0..n).map(|i| if syn.winning.winning[i] { 1.0 } else { value(&lo, i) }).collect();
            hi = (0..n).map(|i| value(&hi, i)).collect();
        }
        for i in 0..n {
            prop_assert!(q.state_lo[i] <= q.state_hi[i]);
            prop_assert!(q.state_hi[i] - q.state_lo[i] <= 1e-7 + 1e-11);
            prop_assert!(lo[i] <= q.state_hi[i] + 1e-9, "state {}: VI lower {} > hi {}", i, lo[i], q.state_hi[i]);
            prop_assert!(q.state_lo[i] <= hi[i] + 1e-9, "state {}: lo {} > VI upper {}", i, q.state_lo[i], hi[i]);
            prop_assert_eq!(syn.winning.winning[i], q.state_lo[i] == 1.0);
        }
    }
}

/// Random safety formulas over `p` and `q` (needs the LTL front end).
fn formula() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        Just("p".to_string()),
        Just("q".to_string()),
        Just("!p".to_string()),
        Just("!q".to_string()),
    ];
    leaf.prop_recursive(3, 12, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} & {b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} | {b})")),
            inner.clone().prop_map(|a| format!("X {a}")),
            inner.prop_map(|a| format!("G {a}")),
        ]
    })
}

#[test]
fn random_formulas_give_certified_tables() {
    if host_compiler::ltl::compile("G !p").is_err() {
        println!("SKIP: the LTL front end does not compile `G !p` yet");
        return;
    }
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: 128,
        ..ProptestConfig::default()
    });
    let compiled = std::cell::Cell::new(0u32);
    runner
        .run(&(raw_mdp(), formula()), |(raw, f)| {
            let Ok(d) = host_compiler::ltl::compile(&format!("G {f}")) else {
                return Ok(());
            };
            compiled.set(compiled.get() + 1);
            assert_certified(&build_mdp(&raw), &d)
        })
        .unwrap();
    assert!(compiled.get() > 0, "no random formula compiled");
}
