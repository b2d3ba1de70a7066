//! The seed's platoon with local views and assume-guarantee shields: per-car
//! tables certified on their local games, the assume-guarantee chain checked
//! on the emitted tables, and 10^6-step simulations through `shield-core`
//! in which shielded platoons never collide or break up while unshielded
//! ones do.

use host_compiler::multi::certificate::check_decentralised;
use host_compiler::multi::platoon::{self, Leader, PlatoonConfig, SimReport, ACTION_NAMES};
use host_compiler::multi::Coalition;
use shield_core::writer::Provenance;
use shield_core::Table;

fn emitted(config: &PlatoonConfig) -> (Vec<platoon::CarShield>, Vec<Vec<u8>>) {
    let shields = platoon::compile(config).expect("platoon synthesis");
    let bytes = shields
        .iter()
        .map(|s| s.body.to_bytes(Provenance::default()).expect("valid table"))
        .collect();
    (shields, bytes)
}

/// The table row of the local view `(v, v_front, d)`, through the table's
/// own encoder (what a car's controller observes).
fn row(table: &Table<'_>, v: i32, v_front: i32, d: i32) -> u32 {
    table
        .row_of(&[v, v_front, d])
        .expect("every local view has a row")
}

/// What car `table` guarantees, read back from its table: per speed level,
/// the union of its non-empty masks over the local states of that level.
fn guarantee_from_table(config: &PlatoonConfig, table: &Table<'_>) -> Vec<u32> {
    let mut g = vec![0u32; config.levels()];
    for s in 0..config.local_states() {
        let (v, vf, d) = config.local_state(s);
        let r = row(table, v, vf, d);
        for q in 0..table.dfa_states() {
            g[(v / 2) as usize] |= table.allowed_in(r, q).bits();
        }
    }
    g
}

#[test]
fn per_car_tables_are_certified_and_the_chain_is_sound() {
    for cars in [3, 5] {
        let config = PlatoonConfig {
            cars,
            ..PlatoonConfig::default()
        };
        let (shields, bytes) = emitted(&config);
        assert_eq!(shields.len(), cars - 1);
        let tables: Vec<Table<'_>> = bytes
            .iter()
            .map(|b| Table::from_bytes(b).unwrap())
            .collect();
        let dfa = host_compiler::multi::spec::invariant_dfa(&[platoon::BAD_LABEL.into()]).unwrap();
        for (i, (sh, t)) in shields.iter().zip(&tables).enumerate() {
            let info = t.body().agent.as_ref().unwrap();
            assert_eq!(
                (info.agent as usize, info.num_agents as usize),
                (i, cars - 1)
            );
            assert_eq!(info.name, format!("car{i}"));
            assert_eq!(t.num_actions(), 3);
            assert_eq!(t.action_name(0), Some(ACTION_NAMES[0]));
            let c = Coalition::new(&sh.game, vec![0]).unwrap();
            let report = check_decentralised(&sh.game, &dfa, &c, &[t])
                .unwrap()
                .unwrap();
            assert!(report.region_cells > 1000, "car {i}: {report:?}");
            // The platoon's start is inside every car's region.
            let cell = row(t, config.v0, config.v0, config.d0);
            assert!(t.num_states() < 100, "car {i}: {} rows", t.num_states());
            let q = t.dfa_step(0, cell).unwrap();
            assert!(!t.allowed_in(cell, q).is_empty(), "car {i} cannot start");
        }
        // Car behind the leader assumes nothing; every other car assumes at
        // most what its front car's table guarantees.
        assert!(shields[cars - 2].assumption.iter().all(|&m| m == 0b111));
        for i in 0..cars - 2 {
            let g = guarantee_from_table(&config, &tables[i + 1]);
            for (lvl, (&a, &gm)) in shields[i].assumption.iter().zip(&g).enumerate() {
                let a = if a == 0 { 0b111 } else { a };
                assert_eq!(gm & !a, 0, "car {i} assumes too little at level {lvl}");
            }
        }
    }
}

#[test]
fn relying_on_the_front_guarantee_never_shrinks_the_region() {
    // Without the assumption the rear car's local region can only be as
    // large as with it; it is strictly larger when the front car's
    // guarantee rules actions out somewhere.
    let config = PlatoonConfig {
        cars: 3,
        ..PlatoonConfig::default()
    };
    let shields = platoon::compile(&config).unwrap();
    let dfa = host_compiler::multi::spec::invariant_dfa(&[platoon::BAD_LABEL.into()]).unwrap();
    let free = platoon::local_game(&config, "car0", "car1", None).unwrap();
    let c = Coalition::new(&free, vec![0]).unwrap();
    let unassumed = host_compiler::multi::synthesize(&free, &dfa, c).unwrap();
    let with = shields[0].synthesis.region.num_winning();
    let without = unassumed.region.num_winning();
    assert!(with >= without, "{with} < {without}");
    let restricted = shields[0].assumption.iter().any(|&m| m != 0b111);
    if !restricted {
        assert_eq!(with, without);
    }
}

fn run(
    config: &PlatoonConfig,
    tables: Option<&[Table<'_>]>,
    leader: Leader,
    seed: u64,
) -> SimReport {
    platoon::simulate(config, tables, leader, 1_000_000, seed)
}

#[test]
fn shielded_platoon_never_violates_in_a_million_steps() {
    // 4 cars against a random and an adversarial leader; 3 and 5 cars
    // against the adversarial one. 10^6 steps each.
    let runs = [
        (4, Leader::Random, 1),
        (4, Leader::Adversarial, 2),
        (3, Leader::Adversarial, 3),
        (5, Leader::Adversarial, 4),
    ];
    for (cars, leader, seed) in runs {
        let config = PlatoonConfig {
            cars,
            ..PlatoonConfig::default()
        };
        let (_, bytes) = emitted(&config);
        let tables: Vec<Table<'_>> = bytes
            .iter()
            .map(|b| Table::from_bytes(b).unwrap())
            .collect();
        let r = run(&config, Some(&tables), leader, seed);
        println!("{cars} cars, shielded, {leader:?} leader: {r:?}");
        assert_eq!(r.steps, 1_000_000);
        assert_eq!(
            (r.collisions, r.gap_breaks, r.shield_empty),
            (0, 0, 0),
            "{r:?}"
        );
        assert!(r.min_gap > 0 && r.max_gap < 200, "{r:?}");
        // The random policies really moved the gaps around.
        assert!(r.max_gap - r.min_gap > 20, "{r:?}");

        let u = run(&config, None, leader, seed);
        println!("{cars} cars, unshielded, {leader:?} leader: {u:?}");
        assert!(u.collisions + u.gap_breaks > 0, "{u:?}");
    }
}

#[test]
fn the_csg_model_of_a_pair_is_the_local_game() {
    // examples/platoon/model/pair.prism, read by the PRISM-games reader, has
    // the same reachable states and the same winning region as the local
    // game the platoon compiler builds for the car behind the leader.
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/platoon/model/pair.prism"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let g = host_compiler::multi::csg::parse("pair.prism", &text).unwrap();
    assert_eq!(g.agents[0].actions, vec!["f_dec", "f_keep", "f_acc"]);
    let config = PlatoonConfig::default();
    let dfa = host_compiler::multi::spec::invariant_dfa(&[platoon::BAD_LABEL.into()]).unwrap();
    let syn =
        host_compiler::multi::synthesize(&g, &dfa, Coalition::new(&g, vec![0]).unwrap()).unwrap();
    let local = platoon::local_game(&config, "car0", "car1", None).unwrap();
    let lsyn =
        host_compiler::multi::synthesize(&local, &dfa, Coalition::new(&local, vec![0]).unwrap())
            .unwrap();
    assert_eq!(syn.product.num_states(), lsyn.product.num_states());
    assert_eq!(syn.region.num_winning(), lsyn.region.num_winning());
    let names = g.state_names.as_ref().unwrap();
    for p in 0..syn.product.num_states() {
        let s = syn.product.game_state[p as usize];
        let vals: Vec<i32> = names[s as usize]
            .trim_matches(|c| c == '(' || c == ')')
            .split(", ")
            .map(|kv| kv.split('=').nth(1).unwrap().parse().unwrap())
            .collect();
        let ls = config.local_index(vals[0], vals[1], vals[2]);
        let q = syn.product.dfa_state[p as usize];
        let lp = lsyn.product.id(ls, q).expect("same reachable states");
        assert_eq!(
            syn.region.winning[p as usize], lsyn.region.winning[lp as usize],
            "state {}",
            names[s as usize]
        );
        assert_eq!(
            syn.decentralised.mask(p, 0, 1),
            lsyn.decentralised.mask(lp, 0, 1),
            "state {}",
            names[s as usize]
        );
    }
}

#[test]
fn the_composition_is_safe_exhaustively_for_a_small_platoon() {
    // Beyond simulation: every global state of a 3-car platoon (top speed
    // 4 m/s, start 2 m/s and 50 m) reachable when both followers play any
    // action of their tables' masks, the leader any action and the noise
    // any outcome, keeps both gaps in (0, 200) and both masks non-empty.
    let config = PlatoonConfig {
        cars: 3,
        v_max: 4,
        v0: 2,
        d0: 50,
        ..PlatoonConfig::default()
    };
    let (_, bytes) = emitted(&config);
    let tables: Vec<Table<'_>> = bytes
        .iter()
        .map(|b| Table::from_bytes(b).unwrap())
        .collect();
    let l = config.levels();
    // kin[level][action] = (new level, possible distances covered).
    let kin: Vec<Vec<(usize, Vec<i32>)>> = (0..l)
        .map(|lv| {
            (0..3)
                .map(|a| {
                    let (v2, moves) = config.kinematics(2 * lv as i32, a);
                    (
                        (v2 / 2) as usize,
                        moves.into_iter().map(|(x, _)| x).collect(),
                    )
                })
                .collect()
        })
        .collect();
    let gaps = 199usize;
    let index = |lv: [usize; 3], d: [i32; 2]| {
        ((lv[0] * l + lv[1]) * l + lv[2]) * gaps * gaps
            + (d[0] - 1) as usize * gaps
            + (d[1] - 1) as usize
    };
    let mut seen = vec![false; l * l * l * gaps * gaps];
    let start_lv = (config.v0 / 2) as usize;
    let start = ([start_lv; 3], [config.d0; 2]);
    seen[index(start.0, start.1)] = true;
    let mut stack = vec![start];
    let mut visited = 0u64;
    while let Some((lv, d)) = stack.pop() {
        visited += 1;
        let mask = |i: usize| {
            let s = row(&tables[i], 2 * lv[i] as i32, 2 * lv[i + 1] as i32, d[i]);
            tables[i]
                .allowed_in(s, tables[i].dfa_step(0, s).unwrap())
                .bits()
        };
        let (m0, m1) = (mask(0), mask(1));
        assert!(m0 != 0 && m1 != 0, "empty mask in {lv:?} {d:?}");
        for a0 in (0..3).filter(|a| (m0 >> a) & 1 == 1) {
            for a1 in (0..3).filter(|a| (m1 >> a) & 1 == 1) {
                for a2 in 0..3 {
                    let (k0, k1, k2) = (&kin[lv[0]][a0], &kin[lv[1]][a1], &kin[lv[2]][a2]);
                    let lv2 = [k0.0, k1.0, k2.0];
                    for &x0 in &k0.1 {
                        for &x1 in &k1.1 {
                            for &x2 in &k2.1 {
                                let d2 = [d[0] + x1 - x0, d[1] + x2 - x1];
                                assert!(
                                    d2.iter().all(|&g| 0 < g && g < 200),
                                    "{lv:?} {d:?} --({a0},{a1},{a2})--> {d2:?}"
                                );
                                let i = index(lv2, d2);
                                if !seen[i] {
                                    seen[i] = true;
                                    stack.push((lv2, d2));
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    println!("{visited} reachable global states checked");
    assert!(visited > 10_000, "{visited}");
}

#[test]
fn class_tables_decide_like_local_state_tables_fit_16_kib_and_are_certified() {
    use host_compiler::pipeline::QuotientMode;
    let config = PlatoonConfig::default();
    let (shields, bytes) = emitted(&config);
    let (_, full_bytes) = emitted(&PlatoonConfig {
        quotient: QuotientMode::Off,
        ..config
    });
    let dfa = host_compiler::multi::spec::invariant_dfa(&[platoon::BAD_LABEL.into()]).unwrap();
    for (i, (sh, (b, fb))) in shields
        .iter()
        .zip(bytes.iter().zip(&full_bytes))
        .enumerate()
    {
        assert!(b.len() <= 16 * 1024, "car {i}: {} bytes", b.len());
        let (t, full) = (
            Table::from_bytes(b).unwrap(),
            Table::from_bytes(fb).unwrap(),
        );
        assert_eq!(full.num_states(), config.local_states());
        assert!(t.num_states() < full.num_states());
        for s in 0..config.local_states() {
            let (v, vf, d) = config.local_state(s);
            let r = row(&t, v, vf, d);
            assert_eq!(full.row_of(&[v, vf, d]), Some(s), "car {i}: identity rows");
            for q in 0..t.dfa_states() {
                assert_eq!(
                    t.allowed_in(r, q).bits(),
                    full.allowed_in(s, q).bits(),
                    "car {i}: local state {s} (row {r}) q{q}"
                );
            }
        }
        // Out of the local view's ranges: no row.
        assert_eq!(t.row_of(&[config.v_max + 2, 0, 10]), None);
        assert_eq!(t.row_of(&[0, 0, -1]), None);
        let c = Coalition::new(&sh.game, vec![0]).unwrap();
        check_decentralised(&sh.game, &dfa, &c, &[&t])
            .unwrap()
            .unwrap();
        // The certificate reads the class table through its encoder: a table
        // that allows every action in every winning row is refused.
        let mut loose = sh.body.clone();
        for m in loose.masks.iter_mut().skip(2) {
            *m = 0b111;
        }
        let loose = loose.to_bytes(Provenance::default()).unwrap();
        let loose = Table::from_bytes(&loose).unwrap();
        let verdict = check_decentralised(&sh.game, &dfa, &c, &[&loose]).unwrap();
        assert!(
            verdict.is_err(),
            "car {i}: a table allowing everything passed"
        );
    }
}
