//! Explored state counts against the published ones of the Quantitative
//! Verification Benchmark Set (`shared/data/prism/*/index.json`), for every
//! model and parameter set listed there.
//!
//! Sets up to `FAST_LIMIT` states run in the normal suite; the larger ones
//! are in `#[ignore]`d tests (`cargo test --test model_published -- --ignored`)
//! that still assert their counts.
//!
//! firewire.true: the published counts were computed by mcsta on the JANI
//! translation and differ from what Storm builds from the PRISM file
//! (checked with stormpy 2.0 for every firewire.true set up to 7 million
//! states, e.g. 83153 for delay=3, deadline=200 against the published
//! 82979). We follow Storm's PRISM semantics, so for these sets the test
//! asserts Storm's count, listed in `STORM_COUNTS`.

mod cli_support;

use std::path::{Path, PathBuf};

use host_compiler::model::{self, LoadOptions};

/// Largest published count explored by the non-ignored tests.
const FAST_LIMIT: u64 = 2_000_000;

/// Largest published count the ignored test explores (memory bound).
const IGNORED_LIMIT: u64 = 10_000_000;

/// `(file, constants, Storm's state count)` where it differs from the
/// published (mcsta) count.
const STORM_COUNTS: &[(&str, &str, u64)] = &[
    ("firewire.true.prism", "delay=3,deadline=200", 83_153),
    ("firewire.true.prism", "delay=3,deadline=400", 430_537),
    ("firewire.true.prism", "delay=3,deadline=600", 1_078_695),
    ("firewire.true.prism", "delay=3,deadline=800", 1_887_528),
    // Published 6931981; stormpy 2.0 builds 6932041 states, 15669930
    // choices and 15783496 transitions, as we do (ignored test).
    ("firewire.true.prism", "delay=36,deadline=200", 6_932_041),
];

fn data_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/prism");
    d.is_dir().then_some(d)
}

/// One parameter set: model file, `--const` text, expected count.
struct Case {
    file: PathBuf,
    consts: String,
    published: u64,
    expected: u64,
}

fn cases(family: &str) -> Option<Vec<Case>> {
    let Some(dir) = data_dir() else {
        println!("SKIP: ../shared/data/prism is not present");
        return None;
    };
    let index = std::fs::read_to_string(dir.join(family).join("index.json")).ok()?;
    let index: serde_json::Value = serde_json::from_str(&index).expect("index.json is JSON");
    let mut out = Vec::new();
    for f in index["files"].as_array().expect("files") {
        let prism = f["original-file"]
            .as_array()
            .and_then(|o| {
                o.iter()
                    .filter_map(|x| x.as_str())
                    .find(|x| x.ends_with(".prism"))
            })
            .expect("a .prism original file");
        for set in f["open-parameter-values"]
            .as_array()
            .expect("open parameters")
        {
            let consts = cli_support::qvbs_consts(set);
            let published = set["states"][0]["number"].as_u64().expect("state count");
            let expected = STORM_COUNTS
                .iter()
                .find(|(file, c, _)| *file == prism && *c == consts)
                .map_or(published, |x| x.2);
            out.push(Case {
                file: dir.join(family).join(prism),
                consts,
                published,
                expected,
            });
        }
    }
    Some(out)
}

fn check(family: &str, lo: u64, hi: u64) {
    let Some(cases) = cases(family) else { return };
    let mut ran = 0;
    for c in cases
        .iter()
        .filter(|c| c.published > lo && c.published <= hi)
    {
        let options = LoadOptions {
            consts: LoadOptions::parse_consts(&c.consts).unwrap(),
            ..LoadOptions::default()
        };
        let mdp = model::load(&c.file, &options)
            .unwrap_or_else(|e| panic!("{} {}: {e:?}", c.file.display(), c.consts));
        assert_eq!(
            u64::from(mdp.num_states),
            c.expected,
            "{} {} (published {})",
            c.file.display(),
            c.consts,
            c.published
        );
        assert_eq!(mdp.initial.len(), 1);
        assert_eq!(mdp.label("deadlock").map(|l| l.count()), Some(0));
        ran += 1;
    }
    println!("{family}: {ran} parameter sets checked in ({lo}, {hi}] states");
    let skipped: Vec<_> = cases
        .iter()
        .filter(|c| c.published > IGNORED_LIMIT)
        .collect();
    for c in skipped.iter().filter(|_| hi == IGNORED_LIMIT) {
        println!(
            "SKIP: {} {}: {} states need more memory and time than a test has",
            c.file.display(),
            c.consts,
            c.published
        );
    }
}

#[test]
fn consensus_published_counts() {
    check("consensus", 0, FAST_LIMIT);
}

#[test]
fn csma_published_counts() {
    check("csma", 0, FAST_LIMIT);
}

#[test]
fn firewire_published_counts() {
    check("firewire", 0, FAST_LIMIT);
}

/// The sets between 2 and 10 million states (firewire.true with delay=36,
/// deadline=200: 6.9 million states, about 15 s and 2 GB).
#[test]
#[ignore = "explores millions of states; run with --ignored"]
fn large_published_counts() {
    for family in ["consensus", "csma", "firewire"] {
        check(family, FAST_LIMIT, IGNORED_LIMIT);
    }
}

/// `(file, constants, [states, choices, transitions], label sizes)`.
type StormCase = (
    &'static str,
    &'static str,
    [u64; 3],
    &'static [(&'static str, u64)],
);

/// Choice and transition counts (from Storm, stormpy 2.0) and label sizes.
#[test]
fn choices_transitions_and_labels_match_storm() {
    let Some(dir) = data_dir() else {
        println!("SKIP: ../shared/data/prism is not present");
        return;
    };
    let cases: &[StormCase] = &[
        (
            "consensus/consensus.2.prism",
            "K=2",
            [272, 400, 492],
            &[
                ("finished", 8),
                ("all_coins_equal_0", 129),
                ("all_coins_equal_1", 25),
                ("agree", 154),
                ("init", 1),
            ],
        ),
        (
            "csma/csma.2-2.prism",
            "",
            [1038, 1054, 1282],
            &[
                ("all_delivered", 3),
                ("one_delivered", 179),
                ("collision_max_backoff", 2),
            ],
        ),
        (
            "firewire/firewire.false.prism",
            "delay=3,deadline=200",
            [4093, 5519, 5585],
            &[("done", 2)],
        ),
        (
            "firewire/firewire.true.prism",
            "delay=3,deadline=200",
            [83153, 113195, 115467],
            &[("done", 252)],
        ),
    ];
    for (file, consts, [s, c, t], labels) in cases {
        let options = LoadOptions {
            consts: LoadOptions::parse_consts(consts).unwrap(),
            ..LoadOptions::default()
        };
        let mdp = model::load(&dir.join(file), &options).unwrap();
        assert_eq!(
            [
                u64::from(mdp.num_states),
                mdp.num_choices() as u64,
                mdp.num_transitions() as u64
            ],
            [*s, *c, *t],
            "{file}"
        );
        for (name, count) in *labels {
            assert_eq!(
                mdp.label(name).map(|l| l.count()),
                Some(*count),
                "{file} label {name}"
            );
        }
    }
}
