//! Byte-for-byte regression check of everything the model front ends and
//! the compilers produce: for every example, the test models, the
//! benchmark models (the grid world, models generated from them in DRN and
//! JSON, interval models, the platoon the CLI generates) and the QVBS
//! models of `../shared/data/prism` (skipped visibly when absent), the
//! sha256 of
//!
//! * the loaded [`Mdp`] itself (every array, label, valuation and
//!   interval, in order: `model/...` keys),
//! * the table bytes `shieldc compile` and `shieldc multi compile` write,
//! * the text of `shieldc explore --json` and of `shieldc solve` (text,
//!   `--json` and the `--dump` file), and the `--valuations` file.
//!
//! Outputs carry no wall-clock times (`explore --json` has none; the text
//! outputs that name a path or a time have those lines dropped, see
//! [`deterministic`]). The expected digests are in
//! `tests/data/fingerprints.txt`, generated from the code before a
//! refactoring: `SHIELDC_BLESS=1 cargo test -p host-compiler --test
//! fingerprints` rewrites the file. A refactoring that claims to change
//! no output must leave the test passing without a bless.

use std::collections::BTreeMap;
mod cli_support;

use std::path::{Path, PathBuf};
use std::process::Command;

use host_compiler::model::{self, drn, json, LoadOptions, Mdp};
use sha2::{Digest, Sha256};

/// Largest published state count of a shared QVBS parameter set that is
/// explored here (larger sets take seconds each in a test build). The
/// larger ones are compared between two release binaries, the one before
/// a refactoring and the one after, by `python3
/// xtask/scripts/compare_binaries.py OLD NEW`.
const SHARED_LIMIT: u64 = 300_000;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A digest of every field of `mdp`, in a fixed order.
fn mdp_digest(mdp: &Mdp) -> String {
    let mut h = Sha256::new();
    let mut words = |tag: &str, xs: &[u32]| {
        h.update(tag.as_bytes());
        h.update((xs.len() as u64).to_le_bytes());
        for x in xs {
            h.update(x.to_le_bytes());
        }
    };
    words("n", &[mdp.num_states]);
    words("initial", &mdp.initial);
    words("state_choices", &mdp.state_choices);
    words("choice_action", &mdp.choice_action);
    words("choice_trans", &mdp.choice_trans);
    words("succ", &mdp.succ);
    if let Some(f) = &mdp.file_index {
        words("file_index", f);
    }
    h.update(b"prob");
    h.update((mdp.prob.len() as u64).to_le_bytes());
    for p in mdp.prob.iter() {
        h.update(p.to_bits().to_le_bytes());
    }
    let mut text = |tag: &str, s: &str| {
        h.update(tag.as_bytes());
        h.update((s.len() as u64).to_le_bytes());
        h.update(s.as_bytes());
    };
    for a in &mdp.action_names {
        text("action", a);
    }
    for l in &mdp.labels {
        text("label", &l.name);
    }
    for l in &mdp.labels {
        h.update((l.bits.len() as u64).to_le_bytes());
        for w in &l.bits {
            h.update(w.to_le_bytes());
        }
    }
    if let Some(v) = &mdp.valuations {
        for n in &v.names {
            h.update(b"var");
            h.update(n.as_bytes());
        }
        h.update((v.values.len() as u64).to_le_bytes());
        for x in &v.values {
            h.update(x.to_le_bytes());
        }
    }
    if let Some(iv) = &mdp.intervals {
        h.update(b"intervals");
        for x in iv.lo.iter().chain(&iv.hi) {
            h.update(x.to_bits().to_le_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// `text` without the lines that name a path of this run or a time.
fn deterministic(text: &str, out: &Path) -> String {
    let out = out.display().to_string();
    text.lines()
        .filter(|l| !l.contains(&out) && !l.contains("time") && !l.contains(" s wall"))
        .map(|l| format!("{l}\n"))
        .collect()
}

/// The digests found so far, by key.
struct Prints {
    found: BTreeMap<String, String>,
    work: PathBuf,
}

impl Prints {
    fn put(&mut self, key: String, digest: String) {
        assert!(
            self.found.insert(key.clone(), digest).is_none(),
            "key {key} twice"
        );
    }

    /// Runs `shieldc args`, returns stdout; records the exit code with it.
    fn run(&mut self, key: &str, args: &[String]) -> String {
        let o = Command::new(env!("CARGO_BIN_EXE_shieldc"))
            .args(args)
            .output()
            .expect("shieldc runs");
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            matches!(o.status.code(), Some(0 | 1)),
            "{key}: shieldc {args:?} failed: {}{}",
            stdout,
            String::from_utf8_lossy(&o.stderr)
        );
        let text = format!(
            "exit {:?}\n{}",
            o.status.code(),
            deterministic(&stdout, &self.work)
        );
        self.put(format!("{key}/stdout"), hex(text.as_bytes()));
        stdout
    }

    fn tmp(&self, name: &str) -> PathBuf {
        self.work.join(name)
    }

    fn file(&mut self, key: &str, path: &Path) {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        self.put(key.to_string(), hex(&bytes));
    }

    /// The model digest of `path` loaded with `consts`, and the digests of
    /// its DRN and JSON exports read back (the readers on generated models).
    fn model(&mut self, key: &str, path: &Path, consts: &str, fix_deadlocks: bool) -> Mdp {
        let options = LoadOptions {
            consts: LoadOptions::parse_consts(consts).expect("constants"),
            fix_deadlocks,
            ..LoadOptions::default()
        };
        let mdp =
            model::load(path, &options).unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
        self.put(format!("model/{key}"), mdp_digest(&mdp));
        let plain = LoadOptions::default();
        let d = drn::write(&mdp);
        self.put(format!("drn-export/{key}"), hex(d.as_bytes()));
        let back = drn::load_str("export.drn", &d, &plain).expect("the DRN export reads back");
        self.put(format!("model-from-drn/{key}"), mdp_digest(&back));
        let j = json::write(&mdp);
        self.put(format!("json-export/{key}"), hex(j.as_bytes()));
        let back = json::load_str("export.json", &j, &plain).expect("the JSON export reads back");
        self.put(format!("model-from-json/{key}"), mdp_digest(&back));
        mdp
    }

    /// `shieldc explore --json` (and `--valuations` for PRISM models).
    fn explore(&mut self, key: &str, path: &Path, consts: &str, extra: &[&str]) {
        let mut args = vec![
            "explore".to_string(),
            "--model".into(),
            path.display().to_string(),
            "--json".into(),
        ];
        if !consts.is_empty() {
            args.extend(["--const".into(), consts.into()]);
        }
        args.extend(extra.iter().map(|s| s.to_string()));
        let prism = model::Format::of_path(path) == Some(model::Format::Prism);
        let vals = self.tmp(&format!("{}.valuations", key.replace('/', "_")));
        if prism {
            args.extend(["--valuations".into(), vals.display().to_string()]);
        }
        self.run(&format!("explore/{key}"), &args);
        if prism {
            self.file(&format!("explore/{key}/valuations"), &vals);
        }
    }

    /// `shieldc solve` in text and in JSON with `--dump`.
    fn solve(&mut self, key: &str, model_args: &[&str], extra: &[&str]) {
        let base: Vec<String> = ["solve"]
            .iter()
            .chain(model_args)
            .chain(extra)
            .map(|s| s.to_string())
            .collect();
        self.run(&format!("solve/{key}"), &base);
        let dump = self.tmp(&format!("{}.jsonl", key.replace('/', "_")));
        let mut args = base.clone();
        args.extend(["--json".into(), "--dump".into(), dump.display().to_string()]);
        self.run(&format!("solve-json/{key}"), &args);
        self.file(&format!("solve-json/{key}/dump"), &dump);
    }

    /// `shieldc compile ARGS -o FILE`: the table bytes and the summary.
    fn compile(&mut self, key: &str, args: &[&str]) {
        let out = self.tmp(&format!("{}.bin", key.replace('/', "_")));
        let mut a: Vec<String> = vec!["compile".into()];
        a.extend(args.iter().map(|s| s.to_string()));
        a.extend(["-o".into(), out.display().to_string()]);
        self.run(&format!("compile/{key}"), &a);
        self.file(&format!("compile/{key}/table"), &out);
    }

    /// `shieldc multi ARGS -o DIR`: every table written and the summary.
    fn multi(&mut self, key: &str, args: &[&str]) {
        let dir = self.tmp(&key.replace('/', "_"));
        let _ = std::fs::remove_dir_all(&dir);
        let mut a: Vec<String> = vec!["multi".into()];
        a.extend(args.iter().map(|s| s.to_string()));
        a.extend(["-o".into(), dir.display().to_string()]);
        self.run(&format!("multi/{key}"), &a);
        let mut tables: Vec<PathBuf> = std::fs::read_dir(&dir)
            .expect("the tables directory")
            .map(|e| e.expect("an entry").path())
            .collect();
        tables.sort();
        for t in tables {
            let name = t
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            self.file(&format!("multi/{key}/{name}"), &t);
        }
    }
}

/// The QVBS parameter sets up to [`SHARED_LIMIT`] states: `(key, file,
/// constants)`; `None` when `../shared/data/prism` is absent.
fn shared_cases() -> Option<Vec<(String, PathBuf, String)>> {
    let dir = root().join("../shared/data/prism");
    if !dir.is_dir() {
        return None;
    }
    let mut out = Vec::new();
    for family in ["consensus", "csma", "firewire"] {
        let index = std::fs::read_to_string(dir.join(family).join("index.json")).ok()?;
        let index: serde_json::Value = serde_json::from_str(&index).expect("index.json is JSON");
        for f in index["files"].as_array().expect("files") {
            let Some(prism) = f["original-file"].as_array().and_then(|o| {
                o.iter()
                    .filter_map(|x| x.as_str())
                    .find(|x| x.ends_with(".prism"))
            }) else {
                continue;
            };
            for set in f["open-parameter-values"].as_array().expect("parameters") {
                let states = set["states"][0]["number"].as_u64().unwrap_or(u64::MAX);
                if states > SHARED_LIMIT {
                    continue;
                }
                let consts = cli_support::qvbs_consts(set);
                out.push((
                    format!("shared/{prism}/{consts}"),
                    dir.join(family).join(prism),
                    consts,
                ));
            }
        }
    }
    Some(out)
}

/// Small interval MDPs in DRN and JSON (exact, point and proper intervals,
/// duplicates to merge, a deadlock fixed).
const INTERVAL_DRN: &str = "@type: MDP\n@value_type: double-interval\n@nr_states\n3\n@nr_choices\n4\n@model\n\
state 0 init\n\taction a\n\t\t1 : [0.2, 0.7]\n\t\t2 : [0.3, 0.9]\n\taction b\n\t\t0 : 0.5\n\t\t1 : [0.5, 0.5]\n\
state 1 goal\n\taction a\n\t\t2 : [0.1, 0.6]\n\t\t2 : [0.1, 0.3]\n\t\t0 : [0.2, 1]\n\
state 2\n\taction b\n\t\t2 : 1\n";

const INTERVAL_JSON: &str = r#"{"states": 3, "initial": [0], "actions": ["a", "b"],
 "labels": {"goal": [1]},
 "transitions": [
  [[[1, [0.2, 0.7]], [2, [0.3, 0.9]]], [[0, 0.5], [1, [0.5, 0.5]]]],
  [[[2, [0.1, 0.6]], [2, [0.1, 0.3]], [0, [0.2, 1]]]],
  [null, null]
 ]}"#;

#[test]
fn outputs_match_the_stored_fingerprints() {
    let work = std::env::temp_dir().join(format!("shieldc_fingerprints_{}", std::process::id()));
    std::fs::create_dir_all(&work).expect("a temporary directory");
    let mut p = Prints {
        found: BTreeMap::new(),
        work,
    };
    let r = root();
    let ex = |rel: &str| r.join(rel).display().to_string();

    // Single-agent examples: models, explore, solve, compile as the READMEs do.
    let models: &[(&str, &str, &str)] = &[
        ("seed/four_state", "examples/seed/four_state.json", ""),
        ("seed/product", "examples/seed/product.prism", ""),
        ("minipacman", "examples/minipacman/minipacman.prism", ""),
        ("drone", "examples/drone/drone.prism", ""),
        ("acc", "examples/acc/acc.prism", ""),
        (
            "data/die.prism",
            "host-compiler/tests/data/models/die.prism",
            "",
        ),
        (
            "data/die.drn",
            "host-compiler/tests/data/models/die.storm.drn",
            "",
        ),
        (
            "data/features.prism",
            "host-compiler/tests/data/models/features.prism",
            "N=3",
        ),
        (
            "data/features.drn",
            "host-compiler/tests/data/models/features.storm.drn",
            "",
        ),
        (
            "grid/N=30",
            "host-compiler/benches/models/grid.prism",
            "N=30",
        ),
        (
            "grid/N=300",
            "host-compiler/benches/models/grid.prism",
            "N=300",
        ),
    ];
    for (key, path, consts) in models {
        p.model(key, &r.join(path), consts, false);
        p.explore(key, &r.join(path), consts, &[]);
    }
    // The benchmark grid at the size of the speed figures (no exports:
    // the DRN text alone would be 180 MB).
    let grid = r.join("host-compiler/benches/models/grid.prism");
    let mdp = model::load(
        &grid,
        &LoadOptions {
            consts: LoadOptions::parse_consts("N=1000").expect("constants"),
            ..LoadOptions::default()
        },
    )
    .expect("the grid explores");
    p.put("model/grid/N=1000".into(), mdp_digest(&mdp));
    drop(mdp);
    p.explore("grid/N=1000", &grid, "N=1000", &[]);
    // Deadlocks fixed, in each reader.
    let dead_prism = p.tmp("dead.prism");
    std::fs::write(
        &dead_prism,
        "mdp\nmodule m\n x : [0..3] init 0;\n [a] x<2 -> 0.5:(x'=x+1) + 0.5:(x'=3);\n [b] x=0 -> (x'=2);\nendmodule\nlabel \"end\" = x=3;\n",
    )
    .expect("write");
    p.model("dead/prism", &dead_prism, "", true);
    let dead_drn = p.tmp("dead.drn");
    std::fs::write(
        &dead_drn,
        "@type: MDP\n@nr_states\n3\n@nr_choices\n2\n@model\nstate 0 init\n\taction a\n\t\t1 : 1/2\n\t\t2 : 0.5\n\
         state 1\n\taction __NOLABEL__\n\t\t1 : 1\nstate 2 end\n",
    )
    .expect("write");
    p.model("dead/drn", &dead_drn, "", true);
    let dead_json = p.tmp("dead.json");
    std::fs::write(
        &dead_json,
        r#"{"initial": [0], "actions": ["a"], "labels": {"end": [2]},
            "transitions": [[[[1, 0.5], [2, 0.25], [2, 0.25]]], [[[1, 1]]], []]}"#,
    )
    .expect("write");
    p.model("dead/json", &dead_json, "", true);
    // Interval models.
    let iv_drn = p.tmp("interval.drn");
    std::fs::write(&iv_drn, INTERVAL_DRN).expect("write");
    p.model("interval/drn", &iv_drn, "", true);
    let iv_json = p.tmp("interval.json");
    std::fs::write(&iv_json, INTERVAL_JSON).expect("write");
    p.model("interval/json", &iv_json, "", true);

    p.solve(
        "seed/product",
        &["--model", &ex("examples/seed/product.prism")],
        &["--formula", "G(a -> X b)"],
    );
    p.solve(
        "seed/four_state",
        &["--model", &ex("examples/seed/four_state.json")],
        &["--formula", "G !bad"],
    );
    let drone_formula = "G !outside & G(low_battery -> F[0,20] landed)";
    p.solve(
        "drone/risk",
        &["--model", &ex("examples/drone/drone.prism")],
        &["--formula", drone_formula, "--risk", "0.01"],
    );
    p.solve(
        "drone",
        &["--model", &ex("examples/drone/drone.prism")],
        &["--formula", drone_formula],
    );
    p.solve(
        "minipacman",
        &["--model", &ex("examples/minipacman/minipacman.prism")],
        &["--formula", "G !ghost"],
    );
    p.solve(
        "acc",
        &["--model", &ex("examples/acc/acc.prism")],
        &["--formula", "G !collision & G(close -> X brake)"],
    );
    p.solve(
        "grid/N=100",
        &["--model", &grid.display().to_string(), "--const", "N=100"],
        &["--formula", "G !\"bad\""],
    );
    p.solve(
        "interval/drn",
        &["--model", &iv_drn.display().to_string(), "--fix-deadlocks"],
        &["--formula", "G !goal"],
    );

    // The compiled tables of cargo xtask bench table-size and the READMEs.
    for (key, file) in [
        ("seed/four_state", "examples/seed/four_state.toml"),
        ("seed/product", "examples/seed/product.toml"),
        ("minipacman", "examples/minipacman/shield.toml"),
        ("drone", "examples/drone/shield.toml"),
        ("acc", "examples/acc/shield.toml"),
    ] {
        p.compile(key, &[&ex(file)]);
        p.compile(
            &format!("{key}/quotient-off"),
            &[&ex(file), "--quotient", "off"],
        );
    }
    p.compile(
        "drone/qualitative",
        &[
            "--model",
            &ex("examples/drone/drone.prism"),
            "--formula",
            drone_formula,
        ],
    );
    let g = grid.display().to_string();
    for n in ["N=100", "N=300"] {
        p.compile(
            &format!("grid/{n}"),
            &["--model", &g, "--const", n, "--formula", "G !\"bad\""],
        );
        p.compile(
            &format!("grid/{n}/quotient-off"),
            &[
                "--model",
                &g,
                "--const",
                n,
                "--formula",
                "G !\"bad\"",
                "--quotient",
                "off",
            ],
        );
    }
    p.compile(
        "interval/json",
        &[
            "--model",
            &iv_json.display().to_string(),
            "--fix-deadlocks",
            "--formula",
            "G !goal",
        ],
    );

    // Games: the coordination example, the platoon pair and the generated platoon.
    p.multi(
        "coordination",
        &[
            "compile",
            &ex("examples/coordination/coordination.json"),
            "--avoid",
            "crash",
            "--centralised",
        ],
    );
    p.multi(
        "platoon/pair",
        &[
            "compile",
            &ex("examples/platoon/model/pair.prism"),
            "--coalition",
            "follower",
            "--avoid",
            "gap_bad",
        ],
    );
    p.multi(
        "platoon/cars=3",
        &[
            "platoon",
            "--cars",
            "3",
            "--simulate",
            "20000",
            "--leader",
            "random",
        ],
    );

    // The published models, when present.
    let shared = shared_cases();
    match &shared {
        None => println!(
            "SKIP: ../shared/data/prism is not present: the shared/ fingerprints are not checked"
        ),
        Some(cases) => {
            for (key, file, consts) in cases {
                p.model(key, file, consts, false);
                p.explore(key, file, consts, &[]);
            }
        }
    }

    let stored_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fingerprints.txt");
    let found: String = p.found.iter().map(|(k, v)| format!("{v}  {k}\n")).collect();
    let _ = std::fs::remove_dir_all(&p.work);
    if std::env::var_os("SHIELDC_BLESS").is_some() {
        assert!(
            shared.is_some(),
            "bless with ../shared/data/prism present, so that its fingerprints are kept"
        );
        std::fs::write(&stored_path, found).expect("write the fingerprints");
        println!("blessed {} fingerprints", p.found.len());
        return;
    }
    let stored = std::fs::read_to_string(&stored_path).expect("tests/data/fingerprints.txt");
    let mut expected = BTreeMap::new();
    for line in stored.lines() {
        let (digest, key) = line.split_once("  ").expect("`DIGEST  KEY` lines");
        expected.insert(key.to_string(), digest.to_string());
    }
    let mut wrong = Vec::new();
    for (key, digest) in &expected {
        match p.found.get(key) {
            Some(d) if d == digest => {}
            Some(d) => wrong.push(format!("{key}: stored {digest}, now {d}")),
            None if key.starts_with("shared/") || key.contains("/shared/") => {}
            None => wrong.push(format!("{key}: stored but not computed")),
        }
    }
    for key in p.found.keys().filter(|k| !expected.contains_key(*k)) {
        wrong.push(format!(
            "{key}: computed but not stored (bless with SHIELDC_BLESS=1)"
        ));
    }
    assert!(
        wrong.is_empty(),
        "{} of {} fingerprints differ:\n{}",
        wrong.len(),
        expected.len(),
        wrong.join("\n")
    );
    println!("{} fingerprints match", p.found.len());
}
