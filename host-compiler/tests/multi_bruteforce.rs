//! Cross-check of the coalition winning region, the winning tuples, the
//! safe rectangles and the certificate check against brute force on random
//! small games.

use host_compiler::multi::certificate::check_decentralised;
use host_compiler::multi::game::{joint_actions, Agent, Game, GameBuilder};
use host_compiler::multi::platoon::SplitMix64;
use host_compiler::multi::spec::invariant_dfa;
use host_compiler::multi::tables::{agent_bodies, TableOptions};
use host_compiler::multi::{synthesize, Coalition};
use proptest::prelude::*;
use shield_core::writer::Provenance;
use shield_core::Table;

/// A random game: `n` states, `agents` agents with 1 to 3 actions, random
/// non-empty enabled sets, 1 to 3 successors per joint action, about a
/// fifth of the states labelled `bad`, every state initial.
fn random_game(seed: u64, n: u32, agents: usize) -> Game {
    let mut rng = SplitMix64(seed);
    let ag: Vec<Agent> = (0..agents)
        .map(|i| Agent {
            name: format!("p{i}"),
            actions: (0..1 + rng.below(3)).map(|a| format!("a{a}")).collect(),
        })
        .collect();
    let mut b = GameBuilder::new(ag.clone(), n);
    for _ in 0..n {
        let enabled: Vec<u32> = ag
            .iter()
            .map(|a| {
                let all = (1u32 << a.actions.len()) - 1;
                let m = (rng.next_u64() as u32) & all;
                if m == 0 {
                    1 << rng.below(a.actions.len() as u32)
                } else {
                    m
                }
            })
            .collect();
        b.state(&enabled, |_| {
            let k = 1 + rng.below(3);
            Ok((0..k).map(|_| (rng.below(n), 1.0 / k as f64)).collect())
        })
        .unwrap();
    }
    let bad: Vec<bool> = (0..n).map(|_| rng.below(5) == 0).collect();
    b.label("bad", |s| bad[s as usize]);
    b.initial((0..n).collect());
    b.finish().unwrap()
}

/// The choice of `s` playing `joint`, by linear search (independent of the
/// engine's mixed-radix indexing).
fn choice(g: &Game, s: u32, joint: &[u8]) -> usize {
    g.choices(s)
        .find(|&c| g.joint(c) == joint)
        .expect("joint action present")
}

fn merge(g: &Game, c: &[usize], a_c: &[u8], o: &[usize], a_o: &[u8]) -> Vec<u8> {
    let mut j = vec![0u8; g.num_agents()];
    for (&i, &a) in c.iter().zip(a_c) {
        j[i] = a;
    }
    for (&i, &a) in o.iter().zip(a_o) {
        j[i] = a;
    }
    j
}

/// Naive greatest fixpoint of `X ↦ ¬bad ∩ CPre_C(X)` over game states.
fn brute_region(g: &Game, c: &[usize]) -> Vec<bool> {
    let bad = g.label("bad").unwrap();
    let others: Vec<usize> = (0..g.num_agents()).filter(|i| !c.contains(i)).collect();
    let mut x: Vec<bool> = (0..g.num_states).map(|s| !bad.contains(s)).collect();
    loop {
        let next: Vec<bool> = (0..g.num_states)
            .map(|s| x[s as usize] && !winning_tuples(g, c, &others, &x, s).is_empty())
            .collect();
        if next == x {
            return x;
        }
        x = next;
    }
}

fn winning_tuples(g: &Game, c: &[usize], others: &[usize], x: &[bool], s: u32) -> Vec<Vec<u8>> {
    let cm: Vec<u32> = c.iter().map(|&i| g.enabled(s, i)).collect();
    let om: Vec<u32> = others.iter().map(|&i| g.enabled(s, i)).collect();
    joint_actions(&cm)
        .into_iter()
        .filter(|a_c| {
            joint_actions(&om).iter().all(|a_o| {
                let ch = choice(g, s, &merge(g, c, a_c, others, a_o));
                g.transitions(ch).all(|t| x[g.succ[t] as usize])
            })
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn coalition_region_matches_brute_force(
        seed in any::<u64>(),
        n in 1u32..9,
        agents in 1usize..4,
        coalition_bits in 1u32..8,
    ) {
        let g = random_game(seed, n, agents);
        let members: Vec<usize> = (0..agents).filter(|i| (coalition_bits >> i) & 1 == 1).collect();
        prop_assume!(!members.is_empty());
        let coalition = Coalition::new(&g, members.clone()).unwrap();
        let others: Vec<usize> = (0..agents).filter(|i| !members.contains(i)).collect();
        let dfa = invariant_dfa(&["bad".into()]).unwrap();
        let syn = synthesize(&g, &dfa, coalition.clone()).unwrap();
        let brute = brute_region(&g, &members);

        for p in 0..syn.product.num_states() {
            let s = syn.product.game_state[p as usize];
            let bad = syn.product.bad[p as usize];
            prop_assert_eq!(bad, g.label("bad").unwrap().contains(s));
            prop_assert_eq!(syn.region.winning[p as usize], !bad && brute[s as usize], "state {}", s);
            if !syn.region.winning[p as usize] {
                continue;
            }
            // Winning tuples agree.
            let mut engine: Vec<Vec<u8>> = syn
                .region
                .winning_tuples(p)
                .map(|t| coalition.tuple_at(&g, s, t))
                .collect();
            engine.sort();
            let mut want = winning_tuples(&g, &members, &others, &brute, s);
            want.sort();
            prop_assert_eq!(&engine, &want);

            // The rectangle: inside W, maximal, and of the largest size
            // (the exact search applies to these small action sets).
            let masks: Vec<u32> = (0..members.len())
                .map(|k| syn.decentralised.mask(p, k, members.len()))
                .collect();
            let inside = |m: &[u32]| joint_actions(m).iter().all(|t| want.contains(t));
            prop_assert!(masks.iter().all(|&m| m != 0));
            prop_assert!(inside(&masks));
            for k in 0..members.len() {
                let e = g.enabled(s, members[k]);
                for a in 0..32 {
                    if (e >> a) & 1 == 1 && (masks[k] >> a) & 1 == 0 {
                        let mut grown = masks.clone();
                        grown[k] |= 1 << a;
                        prop_assert!(!inside(&grown), "rectangle not maximal");
                    }
                }
            }
            let size = |m: &[u32]| m.iter().map(|x| x.count_ones()).product::<u32>();
            let enabled: Vec<u32> = members.iter().map(|&i| g.enabled(s, i)).collect();
            let mut best = 0;
            let mut subsets: Vec<Vec<u32>> = vec![Vec::new()];
            for &e in &enabled {
                subsets = subsets
                    .into_iter()
                    .flat_map(|pre| {
                        (1..=e).filter(move |m| m & !e == 0).map(move |m| {
                            let mut v = pre.clone();
                            v.push(m);
                            v
                        })
                    })
                    .collect();
            }
            for r in &subsets {
                if inside(r) {
                    best = best.max(size(r));
                }
            }
            prop_assert_eq!(size(&masks), best);
        }

        // The emitted per-agent tables pass the certificate exactly when
        // every initial state is winning (all states are initial here).
        let bodies = agent_bodies(&g, &dfa, &syn.product, &coalition, &syn.decentralised, &TableOptions::default()).unwrap();
        let bytes: Vec<Vec<u8>> = bodies.iter().map(|b| b.to_bytes(Provenance::default()).unwrap()).collect();
        let tables: Vec<Table<'_>> = bytes.iter().map(|b| Table::from_bytes(b).unwrap()).collect();
        let refs: Vec<&Table<'_>> = tables.iter().collect();
        let verdict = check_decentralised(&g, &dfa, &coalition, &refs).unwrap();
        prop_assert_eq!(verdict.is_ok(), syn.initial_winning(), "{:?}", verdict);
    }
}
