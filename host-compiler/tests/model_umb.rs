//! UMB (unified Markov binary format) reading and writing:
//!
//! * round trips in Rust: every example and test model (PRISM, DRN,
//!   JSON, interval models, fixed deadlocks) written as UMB and read back
//!   gives the same `Mdp`, array for array;
//! * `umbi` (PyPI) as the oracle, when `python3 -c "import umbi"` works
//!   (or the interpreter in `SHIELD_UMBI_PYTHON`; a visible `SKIP`
//!   otherwise): umbi reads what shieldc writes (states, choices,
//!   branches, probabilities bit for bit, actions, propositions,
//!   valuations), and shieldc reads what umbi writes (random MDPs with
//!   rational, double and interval probabilities) as it reads the same
//!   model in DRN;
//! * bad files: truncated, wrong magic, bad index, targets out of range,
//!   probabilities not summing to 1, ... give a `ModelError` naming the
//!   problem, never a panic;
//! * the CLI: `shieldc explore --output m.umb`, then `solve` on the UMB
//!   file gives what it gives on the source model.

mod cli_support;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

use host_compiler::model::{self, drn, umb, Format, LoadOptions, Mdp, ModelError};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn options(consts: &str, fix_deadlocks: bool) -> LoadOptions {
    LoadOptions {
        consts: LoadOptions::parse_consts(consts).unwrap(),
        fix_deadlocks,
        ..LoadOptions::default()
    }
}

/// Interval DRN (as in `fingerprints.rs`): exact, point and proper
/// intervals, duplicates to merge.
const INTERVAL_DRN: &str = "@type: MDP\n@value_type: double-interval\n@nr_states\n3\n@nr_choices\n4\n@model\n\
state 0 init\n\taction a\n\t\t1 : [0.2, 0.7]\n\t\t2 : [0.3, 0.9]\n\taction b\n\t\t0 : 0.5\n\t\t1 : [0.5, 0.5]\n\
state 1 goal\n\taction a\n\t\t2 : [0.1, 0.6]\n\t\t2 : [0.1, 0.3]\n\t\t0 : [0.2, 1]\n\
state 2\n\taction b\n\t\t2 : 1\n";

/// A DRN model with a deadlock (state 2) and an unlabelled action.
const DEAD_DRN: &str = "@type: MDP\n@nr_states\n3\n@nr_choices\n2\n@model\nstate 0 init\n\taction a\n\t\t1 : 1/2\n\t\t2 : 0.5\n\
state 1\n\taction __NOLABEL__\n\t\t1 : 1\nstate 2 end\n";

/// The models of the round trips: `(name, model, with --fix-deadlocks)`.
fn models() -> Vec<(String, Mdp)> {
    let r = root();
    let files: &[(&str, &str)] = &[
        ("examples/seed/four_state.json", ""),
        ("examples/seed/product.prism", ""),
        ("examples/minipacman/minipacman.prism", ""),
        ("examples/drone/drone.prism", ""),
        ("examples/acc/acc.prism", ""),
        ("host-compiler/tests/data/models/die.prism", ""),
        ("host-compiler/tests/data/models/die.storm.drn", ""),
        ("host-compiler/tests/data/models/features.prism", "N=3"),
        ("host-compiler/tests/data/models/features.storm.drn", ""),
        ("host-compiler/benches/models/grid.prism", "N=20"),
    ];
    let mut out = Vec::new();
    for (file, consts) in files {
        let m = model::load(&r.join(file), &options(consts, false))
            .unwrap_or_else(|e| panic!("{file}: {e:?}"));
        out.push((file.to_string(), m));
    }
    let iv = drn::load_str("interval.drn", INTERVAL_DRN, &options("", true)).unwrap();
    assert!(iv.intervals.is_some());
    out.push(("interval.drn".into(), iv));
    let dead = drn::load_str("dead.drn", DEAD_DRN, &options("", true)).unwrap();
    assert_eq!(dead.label("deadlock").unwrap().count(), 1);
    out.push(("dead.drn".into(), dead));
    out
}

/// `m` as UMB reads it back: the same, but without the DRN/JSON file
/// index (a UMB file's state numbers are the model's).
fn expected(m: &Mdp) -> Mdp {
    let mut e = m.clone();
    e.file_index = None;
    e
}

fn read_back(bytes: &[u8]) -> Result<Mdp, ModelError> {
    umb::load_bytes("rt.umb", bytes, &LoadOptions::default())
}

#[test]
fn every_model_round_trips() {
    for (name, m) in models() {
        let bytes = umb::write(&m);
        let back = read_back(&bytes).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        assert_eq!(back, expected(&m), "{name}");
        // Deterministic, and a fixed point.
        assert_eq!(umb::write(&m), bytes, "{name}: the same bytes twice");
        assert_eq!(umb::write(&back), bytes, "{name}: written again");
    }
}

#[test]
fn a_umb_file_loads_by_its_extension() {
    let (_, m) = models().swap_remove(5);
    let path = cli_support::tmp("model_umb", "die.umb");
    std::fs::write(&path, umb::write(&m)).unwrap();
    assert_eq!(Format::of_path(&path), Some(Format::Umb));
    assert_eq!(model::load(&path, &LoadOptions::default()).unwrap(), m);
    assert!(model::read(&path).is_err(), "UMB is not text");
    let (format, bytes) = model::read_bytes(&path).unwrap();
    assert_eq!(format, Format::Umb);
    assert_eq!(
        model::load_bytes(format, "die.umb", &bytes, &LoadOptions::default()).unwrap(),
        m
    );
}

#[test]
fn the_loader_options_apply() {
    // --max-states, as for DRN.
    let (_, m) = models().swap_remove(5);
    let bytes = umb::write(&m);
    let limited = LoadOptions {
        max_states: Some(5),
        ..LoadOptions::default()
    };
    let e = umb::load_bytes("die.umb", &bytes, &limited).unwrap_err();
    assert!(
        matches!(e, ModelError::TooManyStates { limit: 5, .. }),
        "{e:?}"
    );
    // A deadlock is refused without --fix-deadlocks and fixed with it.
    let mut spec = Spec {
        state_choices: vec![0, 1, 1],
        choice_branches: vec![0, 2],
        targets: vec![0, 1],
        probs: vec![0.5, 0.5],
        ..Spec::default()
    };
    spec.index["transition-system"]["#branches"] = 2.into();
    let dead = build(&spec);
    let text = error_of(&dead);
    assert!(
        text.contains("deadlock: state 1 has no choice") && text.contains("--fix-deadlocks"),
        "{text}"
    );
    let m = umb::load_bytes("d.umb", &dead, &options("", true)).unwrap();
    assert_eq!(m.label("deadlock").unwrap().count(), 1);
    assert_eq!(m.choices(1).len(), 1);
}

// ---------------------------------------------------------------------
// Hand-made archives for the reader's checks.

/// A small MDP's arrays, to write as UMB members (uncompressed tar) with
/// one thing broken at a time. The default: 2 states, state 0 has one
/// choice to {0: 0.5, 1: 0.5}, state 1 one choice to itself.
#[derive(Clone)]
struct Spec {
    index: serde_json::Value,
    state_choices: Vec<u64>,
    choice_branches: Vec<u64>,
    targets: Vec<u64>,
    probs: Vec<f64>,
    initial: u64,
    /// `branch-to-probability.bin` as given, instead of `probs`.
    raw_probs: Option<Vec<u8>>,
    extra: Vec<(String, Vec<u8>)>,
    skip: Vec<&'static str>,
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            index: serde_json::json!({
                "format-version": 0,
                "format-revision": 1,
                "transition-system": {
                    "time": "discrete", "#players": 1, "#states": 2,
                    "#initial-states": 1, "#choices": 2, "#choice-actions": 1,
                    "#branches": 3, "#branch-actions": 0, "#observations": 0,
                    "branch-probability-type": {"type": "double", "size": 64}
                }
            }),
            state_choices: vec![0, 1, 2],
            choice_branches: vec![0, 2, 3],
            targets: vec![0, 1, 1],
            probs: vec![0.5, 0.5, 1.0],
            initial: 1,
            raw_probs: None,
            extra: Vec::new(),
            skip: Vec::new(),
        }
    }
}

fn u64s(v: &[u64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A plain tar of `members`.
fn tar_of(members: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut b = tar::Builder::new(Vec::new());
    for (name, data) in members {
        let mut h = tar::Header::new_ustar();
        h.set_size(data.len() as u64);
        h.set_mode(0o644);
        b.append_data(&mut h, name, data.as_slice()).unwrap();
    }
    b.into_inner().unwrap()
}

/// The UMB file of `spec` (plain tar), with the choices' counts fixed up
/// in the index from the arrays.
fn build(spec: &Spec) -> Vec<u8> {
    let mut index = spec.index.clone();
    let ts = &mut index["transition-system"];
    if ts["#states"] == 2 && spec.state_choices.len() != 3 {
        ts["#states"] = (spec.state_choices.len() as u64 - 1).into();
    }
    ts["#choices"] = (*spec.state_choices.last().unwrap()).into();
    let mut members = vec![
        (
            "index.json".to_string(),
            serde_json::to_vec(&index).unwrap(),
        ),
        ("state-is-initial.bin".into(), u64s(&[spec.initial])),
        ("state-to-choices.bin".into(), u64s(&spec.state_choices)),
        ("choice-to-branches.bin".into(), u64s(&spec.choice_branches)),
        ("branch-to-target.bin".into(), u64s(&spec.targets)),
        (
            "branch-to-probability.bin".into(),
            spec.raw_probs
                .clone()
                .unwrap_or_else(|| spec.probs.iter().flat_map(|p| p.to_le_bytes()).collect()),
        ),
    ];
    members.retain(|(n, _)| !spec.skip.contains(&n.as_str()));
    members.extend(spec.extra.iter().cloned());
    tar_of(&members)
}

/// The error of reading `bytes`, as the user sees it (message and help).
fn error_of(bytes: &[u8]) -> String {
    match umb::load_bytes("bad.umb", bytes, &LoadOptions::default()) {
        Ok(m) => panic!("read a bad file: {m:?}"),
        Err(e) => {
            let help = miette::Diagnostic::help(&e)
                .map(|h| h.to_string())
                .unwrap_or_default();
            format!("{e} {help}")
        }
    }
}

fn assert_error(bytes: &[u8], needle: &str) {
    let e = error_of(bytes);
    assert!(e.contains(needle), "expected `{needle}` in: {e}");
}

#[test]
fn the_hand_made_model_reads() {
    let m = umb::load_bytes("ok.umb", &build(&Spec::default()), &LoadOptions::default()).unwrap();
    assert_eq!(m.num_states, 2);
    assert_eq!(m.succ, vec![0, 1, 1]);
    assert_eq!(
        m.action_names,
        vec!["0"],
        "an action without a string is named by its number"
    );
    assert_eq!(m.initial, vec![0]);
    // Also with gzip, as umbi writes it.
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &build(&Spec::default())).unwrap();
    let gz = gz.finish().unwrap();
    let again = umb::load_bytes("ok.umb", &gz, &LoadOptions::default()).unwrap();
    assert_eq!(again, m);
}

#[test]
fn wrong_magic_and_unsupported_compression_are_refused() {
    assert_error(b"", "not a UMB file");
    assert_error(b"hello, this is not a model", "not a UMB file");
    assert_error(b"@type: MDP\n@nr_states\n1\n", "not a UMB file");
    assert_error(&[0xFD, b'7', b'z', b'X', b'Z', 0, 1, 2], "xz-compressed");
    assert_error(b"BZh91AY&SY", "bzip2-compressed");
    assert_error(&[0x1F, 0x8B, 8, 0, 0, 0], "not a");
    // A tar without an index.
    assert_error(
        &tar_of(&[("readme.txt".into(), b"hi".to_vec())]),
        "no index.json",
    );
}

#[test]
fn truncated_files_are_errors() {
    let (_, m) = models().swap_remove(5);
    let gz = umb::write(&m);
    for len in 0..gz.len() {
        let r = umb::load_bytes("cut.umb", &gz[..len], &LoadOptions::default());
        assert!(r.is_err(), "the first {len} of {} bytes read", gz.len());
    }
    // A plain tar cut anywhere before its end-of-archive blocks (two zero
    // blocks, the last 1024 bytes: a tar reader stops at the first).
    let plain = build(&Spec::default());
    for len in (0..plain.len() - 1024).step_by(7) {
        let r = umb::load_bytes("cut.umb", &plain[..len], &LoadOptions::default());
        assert!(r.is_err(), "the first {len} of {} bytes read", plain.len());
    }
}

#[test]
fn a_bad_index_is_refused() {
    let with = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut s = Spec::default();
        f(&mut s.index);
        build(&s)
    };
    let members = vec![("index.json".to_string(), b"{not json".to_vec())];
    assert_error(&tar_of(&members), "index.json: not valid JSON");
    assert_error(
        &with(&|i| i["format-version"] = 1.into()),
        "format version 1",
    );
    assert_error(
        &with(&|i| i["transition-system"]["time"] = "stochastic".into()),
        "continuous-time",
    );
    assert_error(
        &with(&|i| i["transition-system"]["#players"] = 2.into()),
        "games",
    );
    assert_error(
        &with(&|i| i["transition-system"]["#observations"] = 3.into()),
        "partially observable",
    );
    assert_error(
        &with(&|i| {
            i["transition-system"]
                .as_object_mut()
                .unwrap()
                .remove("#branches");
        }),
        "\"#branches\" is missing",
    );
    assert_error(
        &with(&|i| i["transition-system"]["branch-probability-type"]["type"] = "int".into()),
        "not supported",
    );
    assert_error(
        &with(&|i| i["transition-system"]["branch-probability-type"]["size"] = 32.into()),
        "64 bits",
    );
    assert_error(
        &with(&|i| i["transition-system"]["#initial-states"] = 2.into()),
        "#initial-states is 2",
    );
    assert_error(
        &with(&|i| i["transition-system"]["#initial-states"] = 0.into()),
        "no initial state",
    );
    assert_error(
        &with(&|i| {
            i["transition-system"]["branch-probability-type"] =
                serde_json::json!({"type": "rational", "size": 1u64 << 40})
        }),
        "not supported (at most 4096)",
    );
    // Counts no data backs: refused before anything is allocated for them.
    let mut huge = Spec::default();
    huge.index["transition-system"]["#states"] = (u64::from(u32::MAX) - 2).into();
    huge.skip = vec!["state-to-choices.bin"];
    let opts = LoadOptions {
        max_states: None,
        ..LoadOptions::default()
    };
    let e = umb::load_bytes("huge.umb", &build(&huge), &opts).unwrap_err();
    assert!(e.to_string().contains("#choices is 2"), "{e}");
    let mut s = Spec::default();
    s.index["transition-system"]["#branches"] = 1.into();
    s.targets.truncate(1);
    s.probs.truncate(1);
    assert_error(&build(&s), "#choices is 2 but #branches only 1");
}

#[test]
fn bad_arrays_are_refused() {
    let broken = |f: &dyn Fn(&mut Spec)| {
        let mut s = Spec::default();
        f(&mut s);
        build(&s)
    };
    assert_error(
        &broken(&|s| s.targets[1] = 2),
        "branch-to-target.bin: entry 1 is 2, but there are only 2 states",
    );
    assert_error(
        &broken(&|s| s.targets[2] = u64::MAX),
        "but there are only 2 states",
    );
    assert_error(
        &broken(&|s| s.probs = vec![0.5, 0.25, 1.0]),
        "state 0, choice 0: the probabilities sum to 0.75, not 1",
    );
    assert_error(
        &broken(&|s| s.probs = vec![0.5, f64::NAN, 1.0]),
        "probability NaN",
    );
    assert_error(
        &broken(&|s| s.probs = vec![1.5, -0.5, 1.0]),
        "probability -0.5",
    );
    assert_error(
        &broken(&|s| s.choice_branches = vec![0, 3, 2]),
        "the ranges must follow each other",
    );
    assert_error(
        &broken(&|s| s.choice_branches = vec![1, 2, 3]),
        "the first offset is 1",
    );
    assert_error(
        &broken(&|s| s.choice_branches = vec![0, 2, 2]),
        "the last offset is 2, but there are 3 entries",
    );
    assert_error(
        &broken(&|s| s.choice_branches = vec![0, 2]),
        "choice-to-branches.bin: has 16 bytes, expected 24",
    );
    assert_error(
        &broken(&|s| s.probs.push(0.0)),
        "branch-to-probability.bin: the member has 32 bytes, more than the 24",
    );
    assert_error(
        &broken(&|s| s.skip.push("branch-to-target.bin")),
        "the archive has no branch-to-target.bin",
    );
    assert_error(&broken(&|s| s.initial = 0), "0 states are initial");
    assert_error(
        &broken(&|s| s.initial = 3),
        "2 states are initial, but #initial-states is 1",
    );
    // Rationals (int64 numerator, uint64 denominator per 128 bits).
    let rationals = |parts: &[(i64, u64)], size: u64| {
        let mut s = Spec::default();
        s.index["transition-system"]["branch-probability-type"] =
            serde_json::json!({"type": "rational", "size": size});
        let half = (size / 16) as usize;
        let mut raw = Vec::new();
        for &(n, d) in parts {
            let mut num = n.to_le_bytes().to_vec();
            num.resize(half, if n < 0 { 0xFF } else { 0 });
            let mut den = d.to_le_bytes().to_vec();
            den.resize(half, 0);
            raw.extend(num);
            raw.extend(den);
        }
        s.raw_probs = Some(raw);
        build(&s)
    };
    let ok = umb::load_bytes(
        "r.umb",
        &rationals(&[(1, 3), (2, 3), (7, 7)], 128),
        &LoadOptions::default(),
    )
    .unwrap();
    assert_eq!(
        ok.prob.iter().collect::<Vec<_>>(),
        vec![1.0 / 3.0, 2.0 / 3.0, 1.0]
    );
    let wide = umb::load_bytes(
        "r.umb",
        &rationals(&[(1, 3), (2, 3), (7, 7)], 256),
        &LoadOptions::default(),
    )
    .unwrap();
    assert_eq!(wide, ok, "a 256-bit rational of small parts");
    assert_error(
        &rationals(&[(1, 0), (1, 2), (1, 1)], 128),
        "the rational 1/0",
    );
    assert_error(
        &rationals(&[(-1, 2), (3, 2), (1, 1)], 128),
        "probability -0.5",
    );
    let mut s = Spec::default();
    s.index["transition-system"]["branch-probability-type"] =
        serde_json::json!({"type": "rational", "size": 256});
    let mut raw = vec![0u8; 32 * 3];
    raw[8] = 1; // numerator bit 64 set: does not fit 64 bits
    s.raw_probs = Some(raw);
    assert_error(&build(&s), "does not fit 64 bits");
    // A choice without branches.
    assert_error(
        &broken(&|s| {
            s.choice_branches = vec![0, 3, 3];
            s.probs = vec![0.5, 0.25, 0.25];
        }),
        "state 1, choice 1: the choice has no branches",
    );
    // Action names: values out of range, strings not UTF-8.
    let actions = |values: &[u32], strings: &[u8]| {
        let s = Spec {
            extra: vec![
                (
                    "actions/choices/values.bin".into(),
                    values.iter().flat_map(|v| v.to_le_bytes()).collect(),
                ),
                (
                    "actions/choices/string-mapping.bin".into(),
                    u64s(&[0, strings.len() as u64]),
                ),
                ("actions/choices/strings.bin".into(), strings.to_vec()),
            ],
            ..Spec::default()
        };
        build(&s)
    };
    let ok = umb::load_bytes("a.umb", &actions(&[0, 0], b"go"), &LoadOptions::default()).unwrap();
    assert_eq!(ok.action_names, vec!["go"]);
    assert_error(
        &actions(&[0, 1], b"go"),
        "entry 1 is 1, but there are only 1 choice actions",
    );
    assert_error(
        &actions(&[0, 0], &[0xFF, 0xFE]),
        "string 0 is not valid UTF-8",
    );
    assert_error(
        &actions(&[0, 0], b"g\x1bo"),
        "control or invisible character",
    );
    // An atomic proposition whose bits are missing or of the wrong size.
    let ap = |bits: Option<Vec<u8>>, name: &str| {
        let mut s = Spec::default();
        s.index["annotations"] = serde_json::json!({"aps": {name: {
            "applies-to": ["states"], "type": {"type": "bool", "size": 1}}}});
        if let Some(b) = bits {
            s.extra
                .push((format!("annotations/aps/{name}/states/values.bin"), b));
        }
        build(&s)
    };
    let ok = umb::load_bytes(
        "a.umb",
        &ap(Some(u64s(&[2])), "goal"),
        &LoadOptions::default(),
    )
    .unwrap();
    assert!(ok.label("goal").unwrap().contains(1));
    assert_error(
        &ap(None, "goal"),
        "no annotations/aps/goal/states/values.bin",
    );
    assert_error(&ap(Some(vec![1, 0]), "goal"), "has 2 bytes, expected 8");
    assert_error(&ap(Some(u64s(&[1])), "Goal"), "not of the form [0-9a-z_-]+");
    assert_error(
        &ap(Some(u64s(&[2])), "init"),
        "differs from the initial states",
    );
    assert_error(
        &ap(Some(u64s(&[1])), "deadlock"),
        "label \"deadlock\" is reserved",
    );
}

#[test]
fn corrupted_files_never_panic() {
    // Flip bytes of the plain archive (headers, index and arrays alike):
    // every outcome is a model or an error.
    let (_, m) = models().swap_remove(5);
    let gz = umb::write(&m);
    let mut plain = Vec::new();
    flate2::read::GzDecoder::new(gz.as_slice())
        .read_to_end(&mut plain)
        .unwrap();
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    for _ in 0..3000 {
        let mut b = plain.clone();
        for _ in 0..1 + next() % 3 {
            let at = (next() % b.len() as u64) as usize;
            b[at] = next() as u8;
        }
        let _ = umb::load_bytes("flip.umb", &b, &LoadOptions::default());
    }
}

// ---------------------------------------------------------------------
// The CLI.

#[test]
fn explore_writes_umb_and_solve_reads_it() {
    let acc = cli_support::repo("examples/acc/acc.prism");
    let out = cli_support::tmp("model_umb", "acc.umb");
    let o = cli_support::shieldc(&[
        "explore",
        "--model",
        &acc,
        "--output",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", cli_support::text(&o));
    let formula = cli_support::ACC_FORMULA;
    let from_prism =
        cli_support::shieldc(&["solve", "--model", &acc, "--formula", formula, "--json"]);
    let from_umb = cli_support::shieldc(&[
        "solve",
        "--model",
        out.to_str().unwrap(),
        "--formula",
        formula,
        "--json",
    ]);
    assert!(
        from_umb.status.success(),
        "{}",
        cli_support::text(&from_umb)
    );
    assert_eq!(from_prism.stdout, from_umb.stdout);
    // The DRN export of the UMB file is the DRN export of the PRISM model.
    let drn_a = cli_support::tmp("model_umb", "acc_a.drn");
    let drn_b = cli_support::tmp("model_umb", "acc_b.drn");
    for (model, drn) in [(&acc, &drn_a), (&out.display().to_string(), &drn_b)] {
        let o = cli_support::shieldc(&["explore", "--model", model, "-o", drn.to_str().unwrap()]);
        assert!(o.status.success(), "{}", cli_support::text(&o));
    }
    assert_eq!(
        std::fs::read(&drn_a).unwrap(),
        std::fs::read(&drn_b).unwrap()
    );
    // A bad UMB file is a diagnostic with exit code 2.
    let bad = cli_support::tmp("model_umb", "bad.umb");
    std::fs::write(&bad, b"not a model").unwrap();
    let o = cli_support::shieldc(&["explore", "--model", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        cli_support::words(&o).contains("not a UMB file"),
        "{}",
        cli_support::text(&o)
    );
    // An unknown output extension is refused.
    let o = cli_support::shieldc(&["explore", "--model", &acc, "-o", "/tmp/x.txt"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(cli_support::words(&o).contains(".drn, .json or .umb"));
}

// ---------------------------------------------------------------------
// umbi as the oracle.

/// A Python interpreter with `umbi`: `SHIELD_UMBI_PYTHON`, else
/// `python3` (as the stormpy tests use it).
fn umbi_python() -> Option<String> {
    let mut candidates = Vec::new();
    if let Ok(p) = std::env::var("SHIELD_UMBI_PYTHON") {
        candidates.push(p);
    }
    candidates.push("python3".into());
    candidates.into_iter().find(|p| {
        Command::new(p)
            .args(["-c", "import umbi, umbi.umb, umbi.ats"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// umbi reads a UMB file and prints its contents as JSON (probabilities
/// as the bits of their doubles, so that the comparison is exact).
const UMBI_READ: &str = r#"
import sys, json, struct
import umbi.umb
u = umbi.umb.read(sys.argv[1], strict=True)
ts = u.index.transition_system
bits = lambda x: struct.unpack('<Q', struct.pack('<d', float(x)))[0]
def prob(p):
    if hasattr(p, "left"):
        return [bits(p.left), bits(p.right)]
    return bits(p)
aps = {}
for ident, ann in ((u.index.annotations or {}).get("aps") or {}).items():
    vals = u.annotations["aps"][ident]["states"]
    aps[ann.alias or ident] = [i for i, v in enumerate(vals) if v]
vals = None
if u.valuations and "states" in u.valuations:
    vals = [[int(v) for v in row.values()] for row in u.valuations["states"]]
print(json.dumps({
    "states": ts.num_states, "choices": ts.num_choices, "branches": ts.num_branches,
    "players": ts.num_players,
    "initial": [i for i, v in enumerate(u.state_is_initial) if v],
    "state_to_choices": u.state_to_choices,
    "choice_to_branches": u.choice_to_branches,
    "targets": u.branch_to_target,
    "probs": [prob(p) for p in u.branch_to_probability],
    "actions": [u.choice_action_to_string[a] for a in u.choice_to_choice_action],
    "aps": aps,
    "valuations": vals,
}))
"#;

/// umbi writes a random MDP (`argv[2]`: seed, `argv[3]`: `rational`,
/// `double`, `interval` or `rational-interval`) to `argv[1]` and prints
/// the same model in DRN.
const UMBI_WRITE: &str = r#"
import sys, random
from fractions import Fraction
import umbi.ats as A
from umbi.datatypes import Interval
path, seed, kind = sys.argv[1], int(sys.argv[2]), sys.argv[3]
rng = random.Random(seed)
n = rng.randint(3, 15)
names = ["go", "stay", "__NOLABEL__", "left-turn", "x"]
ats = A.ExplicitAts()
ats.time = A.TimeType.DISCRETE
ats.num_players = 1
ats.num_choice_actions = len(names)
ats.choice_action_to_name = names
for s in range(n):
    ats.add_state()
initial = sorted(rng.sample(range(n), rng.randint(1, 2)))
ats.num_initial_states = len(initial)
ats.set_initial_states(initial)
goal = [s for s in range(n) if rng.random() < 0.4] or [n - 1]
safe = [s for s in range(n) if rng.random() < 0.5] or [0]
drn = ["@type: MDP", "@value_type: " + ("double-interval" if "interval" in kind else "double"),
       "@nr_states", str(n), "@nr_choices", "CHOICES", "@model"]
choices = 0
for s in range(n):
    labels = (["init"] if s in initial else []) + (['"at goal"'] if s in goal else []) + (["safe_zone"] if s in safe else [])
    drn.append(" ".join(["state", str(s)] + labels))
    for _ in range(rng.randint(1, 3)):
        choices += 1
        c = ats.add_state_choice(state=s)
        c.action = rng.randrange(len(names))
        drn.append("\taction " + names[c.action])
        m = rng.randint(1, min(4, n))
        targets = rng.sample(range(n), m)
        cuts = sorted(rng.sample(range(1, 16), m - 1))
        parts = [b - a for a, b in zip([0] + cuts, cuts + [16])]
        for t, k in zip(targets, parts):
            p = Fraction(k, 16)
            if kind == "rational":
                c.add_branch(target=t, prob=p)
                drn.append(f"\t\t{t} : {k}/16")
            elif kind == "double":
                c.add_branch(target=t, prob=float(p))
                drn.append(f"\t\t{t} : {float(p)!r}")
            elif kind == "interval":
                lo, hi = max(0.0, float(p) - 0.0625), min(1.0, float(p) + 0.0625)
                c.add_branch(target=t, prob=Interval(lo, hi))
                drn.append(f"\t\t{t} : [{lo!r}, {hi!r}]")
            else:
                lo, hi = max(Fraction(0), p - Fraction(1, 16)), min(Fraction(1), p + Fraction(1, 16))
                c.add_branch(target=t, prob=Interval(lo, hi))
                drn.append(f"\t\t{t} : [{lo.numerator}/{lo.denominator}, {hi.numerator}/{hi.denominator}]")
drn[5] = str(choices)
a = ats.add_ap_annotation(name="goal", alias="at goal")
a.set_state_values([s in goal for s in range(n)])
a = ats.add_ap_annotation(name="safe_zone")
a.set_state_values([s in safe for s in range(n)])
A.write(ats, path)
print("\n".join(drn))
"#;

fn run_python(python: &str, script: &str, args: &[&str]) -> String {
    let o = Command::new(python)
        .args(["-c", script])
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        o.status.success(),
        "umbi failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("UTF-8")
}

/// Same model up to the order of the action names and of the labels.
fn assert_equivalent(a: &Mdp, b: &Mdp, what: &str) {
    assert_eq!(a.num_states, b.num_states, "{what}");
    assert_eq!(a.initial, b.initial, "{what}");
    assert_eq!(a.state_choices, b.state_choices, "{what}");
    assert_eq!(a.choice_trans, b.choice_trans, "{what}");
    assert_eq!(a.succ, b.succ, "{what}");
    let bits = |m: &Mdp| m.prob.iter().map(f64::to_bits).collect::<Vec<_>>();
    assert_eq!(bits(a), bits(b), "{what}");
    assert_eq!(a.intervals, b.intervals, "{what}");
    let names = |m: &Mdp| -> Vec<String> {
        m.choice_action
            .iter()
            .map(|&x| m.action_names[x as usize].clone())
            .collect()
    };
    assert_eq!(names(a), names(b), "{what}");
    let mut la: Vec<_> = a.labels.iter().map(|l| (&l.name, &l.bits)).collect();
    let mut lb: Vec<_> = b.labels.iter().map(|l| (&l.name, &l.bits)).collect();
    la.sort();
    lb.sort();
    assert_eq!(la, lb, "{what}");
}

#[test]
fn umbi_reads_what_shieldc_writes() {
    let Some(python) = umbi_python() else {
        println!("SKIP: python3 with umbi is not available (pip install umbi); the umbi oracle is not run");
        return;
    };
    for (name, m) in models() {
        let path = cli_support::tmp("model_umb", &format!("{}.umb", name.replace('/', "_")));
        std::fs::write(&path, umb::write(&m)).unwrap();
        let out = run_python(&python, UMBI_READ, &[path.to_str().unwrap()]);
        let v: serde_json::Value = serde_json::from_str(out.trim()).expect("umbi's JSON");
        let u64s = |key: &str| -> Vec<u64> {
            v[key]
                .as_array()
                .unwrap_or_else(|| panic!("{name}: {key}"))
                .iter()
                .map(|x| x.as_u64().unwrap())
                .collect()
        };
        let wide = |xs: &[u32]| xs.iter().map(|&x| u64::from(x)).collect::<Vec<u64>>();
        assert_eq!(v["states"], m.num_states, "{name}");
        assert_eq!(v["choices"], m.num_choices(), "{name}");
        assert_eq!(v["branches"], m.num_transitions(), "{name}");
        assert_eq!(u64s("initial"), wide(&m.initial), "{name}");
        assert_eq!(u64s("state_to_choices"), wide(&m.state_choices), "{name}");
        assert_eq!(u64s("choice_to_branches"), wide(&m.choice_trans), "{name}");
        assert_eq!(u64s("targets"), wide(&m.succ), "{name}");
        let probs: Vec<serde_json::Value> = match &m.intervals {
            Some(iv) => iv
                .lo
                .iter()
                .zip(&iv.hi)
                .map(|(l, h)| serde_json::json!([l.to_bits(), h.to_bits()]))
                .collect(),
            None => m.prob.iter().map(|p| p.to_bits().into()).collect(),
        };
        assert_eq!(v["probs"].as_array().unwrap(), &probs, "{name}");
        let actions: Vec<&str> = m
            .choice_action
            .iter()
            .map(|&a| m.action_names[a as usize].as_str())
            .collect();
        let theirs: Vec<&str> = v["actions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| match x.as_str().unwrap() {
                drn::NO_LABEL => "",
                a => a,
            })
            .collect();
        assert_eq!(theirs, actions, "{name}");
        for l in &m.labels {
            if l.name == "init" || (l.name == "deadlock" && l.count() == 0) {
                assert!(v["aps"].get(&l.name).is_none(), "{name}: {}", l.name);
                continue;
            }
            let states: Vec<u64> = (0..m.num_states)
                .filter(|&s| l.contains(s))
                .map(u64::from)
                .collect();
            let theirs: Vec<u64> = v["aps"][&l.name]
                .as_array()
                .unwrap_or_else(|| panic!("{name}: umbi has no proposition {}", l.name))
                .iter()
                .map(|x| x.as_u64().unwrap())
                .collect();
            assert_eq!(theirs, states, "{name}: label {}", l.name);
        }
        match &m.valuations {
            Some(vals) => {
                let rows = v["valuations"].as_array().expect("valuations");
                assert_eq!(rows.len(), m.num_states as usize, "{name}");
                let flat: Vec<i64> = rows
                    .iter()
                    .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_i64().unwrap()))
                    .collect();
                let ours: Vec<i64> = vals.values.iter().map(|&x| i64::from(x)).collect();
                assert_eq!(flat, ours, "{name}: valuations");
            }
            None => assert!(v["valuations"].is_null(), "{name}"),
        }
    }
}

#[test]
fn shieldc_reads_what_umbi_writes() {
    let Some(python) = umbi_python() else {
        println!("SKIP: python3 with umbi is not available (pip install umbi); the umbi oracle is not run");
        return;
    };
    for kind in ["rational", "double", "interval", "rational-interval"] {
        for seed in 0..8 {
            let what = format!("{kind} seed {seed}");
            let path = cli_support::tmp("model_umb", &format!("umbi_{kind}_{seed}.umb"));
            let drn_text = run_python(
                &python,
                UMBI_WRITE,
                &[path.to_str().unwrap(), &seed.to_string(), kind],
            );
            let from_drn = drn::load_str("umbi.drn", &drn_text, &LoadOptions::default())
                .unwrap_or_else(|e| panic!("{what}: {e:?}\n{drn_text}"));
            let from_umb = model::load(&path, &LoadOptions::default())
                .unwrap_or_else(|e| panic!("{what}: {e:?}"));
            assert_equivalent(&from_umb, &from_drn, &what);
            assert!(
                from_umb.label("at goal").is_some(),
                "{what}: the alias names the label"
            );
            assert_eq!(
                from_umb.intervals.is_some(),
                kind.contains("interval"),
                "{what}"
            );
        }
    }
}
