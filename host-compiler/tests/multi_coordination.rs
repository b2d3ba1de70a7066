//! The seed's two-agent coordination example: `W_A = {(L,L), (R,R)}` in the
//! approach state. The projection `{L,R} × {L,R}` is an unsound
//! factorisation (it contains the colliding `(L,R)`); the decentralised
//! masks must be a safe rectangle, and the certificate check must refuse
//! the projection.

use host_compiler::multi::certificate::{check_centralised, check_decentralised};
use host_compiler::multi::spec::invariant_dfa;
use host_compiler::multi::tables::{agent_bodies, centralised_body, TableOptions};
use host_compiler::multi::{json, synthesize, Coalition, Game};
use shield_core::writer::{OwnedBody, Provenance};
use shield_core::{Shield, Table};

const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../examples/coordination/coordination.json"
);

fn game() -> Game {
    let text = std::fs::read_to_string(MODEL).expect("example file");
    json::parse("coordination.json", &text).expect("valid game")
}

fn tables(bodies: &[OwnedBody]) -> Vec<Vec<u8>> {
    bodies
        .iter()
        .map(|b| b.to_bytes(Provenance::default()).expect("valid table"))
        .collect()
}

#[test]
fn coalition_region_and_safe_rectangle() {
    let g = game();
    let dfa = invariant_dfa(&["crash".into()]).unwrap();
    let both = Coalition::by_names(&g, &["A".into(), "B".into()]).unwrap();
    let syn = synthesize(&g, &dfa, both.clone()).unwrap();
    assert!(syn.initial_winning());
    let p0 = syn.product.initial[0];
    // Winning tuples of the approach state: exactly (L,L) and (R,R).
    let mut w: Vec<String> = syn
        .region
        .winning_tuples(p0)
        .map(|t| both.tuple_name(&g, &both.tuple_at(&g, 0, t)))
        .collect();
    w.sort();
    assert_eq!(w, vec!["L|L", "R|R"]);
    // The projection was refused and a single-tuple rectangle chosen.
    let dec = &syn.decentralised;
    assert_eq!(dec.refused_projections, 1);
    let (ma, mb) = (dec.mask(p0, 0, 2), dec.mask(p0, 1, 2));
    assert_eq!(ma.count_ones(), 1);
    assert_eq!(
        ma, mb,
        "the rectangle must be (L,L) or (R,R): {ma:b} × {mb:b}"
    );
    // The crash state is losing, the passed states allow everything.
    let crash = syn.product.id(3, 1).unwrap();
    assert!(!syn.region.winning[crash as usize]);
    let left = syn.product.id(1, 0).unwrap();
    assert_eq!(dec.mask(left, 0, 2), 0b11);
}

#[test]
fn per_agent_tables_pass_the_certificate_and_the_projection_fails() {
    let g = game();
    let dfa = invariant_dfa(&["crash".into()]).unwrap();
    let both = Coalition::by_names(&g, &["A".into(), "B".into()]).unwrap();
    let syn = synthesize(&g, &dfa, both.clone()).unwrap();
    let bodies = agent_bodies(
        &g,
        &dfa,
        &syn.product,
        &both,
        &syn.decentralised,
        &TableOptions::default(),
    )
    .unwrap();
    let bytes = tables(&bodies);
    let loaded: Vec<Table<'_>> = bytes
        .iter()
        .map(|b| Table::from_bytes(b).unwrap())
        .collect();
    for (k, t) in loaded.iter().enumerate() {
        let info = t.body().agent.as_ref().expect("agent section");
        assert_eq!((info.agent, info.num_agents), (k as u32, 2));
    }
    let refs: Vec<&Table<'_>> = loaded.iter().collect();
    let report = check_decentralised(&g, &dfa, &both, &refs)
        .unwrap()
        .unwrap();
    assert_eq!(report.region_cells, 3);

    // The unsound factorisation: give both agents {L, R} in the approach state.
    let mut naive = bodies.clone();
    for b in &mut naive {
        let cell = 0; // (state 0, q0)
        let id = b.masks.len() as u16;
        b.masks.push(0b11);
        b.product_mask[cell] = id;
    }
    let bytes = tables(&naive);
    let loaded: Vec<Table<'_>> = bytes
        .iter()
        .map(|b| Table::from_bytes(b).unwrap())
        .collect();
    let refs: Vec<&Table<'_>> = loaded.iter().collect();
    let err = check_decentralised(&g, &dfa, &both, &refs)
        .unwrap()
        .unwrap_err();
    assert!(
        err.0.contains("A=L, B=R") || err.0.contains("A=R, B=L"),
        "{err}"
    );
    assert!(err.0.contains("crash"), "{err}");
}

#[test]
fn centralised_table_holds_the_winning_tuples() {
    let g = game();
    let dfa = invariant_dfa(&["crash".into()]).unwrap();
    let both = Coalition::by_names(&g, &["A".into(), "B".into()]).unwrap();
    let syn = synthesize(&g, &dfa, both.clone()).unwrap();
    let body = centralised_body(
        &g,
        &dfa,
        &syn.product,
        &both,
        &syn.region,
        &TableOptions::default(),
    )
    .unwrap();
    assert_eq!(body.action_names, vec!["L|L", "L|R", "R|L", "R|R"]);
    let bytes = body.to_bytes(Provenance::default()).unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    assert_eq!(table.allowed_in(0, 0).bits(), 0b1001);
    check_centralised(&g, &dfa, &both, &table).unwrap().unwrap();
    // shield-core runs it: a proposed (L,R) is replaced by a winning tuple.
    let mut sh = Shield::new(&table);
    sh.observe(0);
    let d = sh.filter(1);
    assert!(d.intervened && (d.action == 0 || d.action == 3), "{d:?}");
}

#[test]
fn a_single_agent_cannot_win_alone() {
    // With B an outsider, A must commit before seeing B's choice: no tuple
    // of A is safe against both of B's, so the approach state is losing.
    let g = game();
    let dfa = invariant_dfa(&["crash".into()]).unwrap();
    let a = Coalition::by_names(&g, &["A".into()]).unwrap();
    let syn = synthesize(&g, &dfa, a).unwrap();
    assert!(!syn.initial_winning());
    assert_eq!(syn.region.num_winning(), 0);
}

#[test]
fn an_ltl_formula_with_memory_through_the_front_end() {
    // Never crash, and never pass on the left twice in a row: after
    // `passed-left` the next approach must be resolved to the right, so the
    // rectangle depends on the DFA state, not only on the game state.
    let g = game();
    let dfa =
        host_compiler::ltl::compile("G !crash & G (left -> X X !left)").expect("safety formula");
    let both = Coalition::by_names(&g, &["A".into(), "B".into()]).unwrap();
    let syn = synthesize(&g, &dfa, both.clone()).unwrap();
    assert!(syn.initial_winning());
    let approach: Vec<u32> = (0..syn.product.num_states())
        .filter(|&p| syn.product.game_state[p as usize] == 0 && syn.region.winning[p as usize])
        .collect();
    let masks: Vec<(u32, u32)> = approach
        .iter()
        .map(|&p| {
            (
                syn.decentralised.mask(p, 0, 2),
                syn.decentralised.mask(p, 1, 2),
            )
        })
        .collect();
    // Some approach state (after passing left) forces (R, R).
    assert!(masks.contains(&(0b10, 0b10)), "{masks:?}");
    let bodies = agent_bodies(
        &g,
        &dfa,
        &syn.product,
        &both,
        &syn.decentralised,
        &TableOptions::default(),
    )
    .unwrap();
    let bytes = tables(&bodies);
    let loaded: Vec<Table<'_>> = bytes
        .iter()
        .map(|b| Table::from_bytes(b).unwrap())
        .collect();
    let refs: Vec<&Table<'_>> = loaded.iter().collect();
    check_decentralised(&g, &dfa, &both, &refs)
        .unwrap()
        .unwrap();
    // Tables compiled for the weaker `G !crash` do not certify the stronger
    // formula: the monitors disagree.
    let weak_dfa = invariant_dfa(&["crash".into()]).unwrap();
    let weak = synthesize(&g, &weak_dfa, both.clone()).unwrap();
    let bodies = agent_bodies(
        &g,
        &weak_dfa,
        &weak.product,
        &both,
        &weak.decentralised,
        &TableOptions::default(),
    )
    .unwrap();
    let bytes = tables(&bodies);
    let loaded: Vec<Table<'_>> = bytes
        .iter()
        .map(|b| Table::from_bytes(b).unwrap())
        .collect();
    let refs: Vec<&Table<'_>> = loaded.iter().collect();
    check_decentralised(&g, &weak_dfa, &both, &refs)
        .unwrap()
        .unwrap();
    let err = check_decentralised(&g, &dfa, &both, &refs)
        .unwrap()
        .unwrap_err();
    assert!(err.0.contains("monitor"), "{err}");
    // The plain invariant through the front end gives the --avoid region.
    let inv = host_compiler::ltl::compile("G !crash").unwrap();
    let a = synthesize(&g, &inv, both.clone()).unwrap();
    let b = synthesize(&g, &invariant_dfa(&["crash".into()]).unwrap(), both).unwrap();
    assert_eq!(a.region.num_winning(), b.region.num_winning());
}
