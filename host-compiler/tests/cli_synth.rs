//! End-to-end tests of `shieldc compile`, `solve`, `inspect`, `check` and
//! `explain` with the real model and LTL front ends.

mod cli_support;

use std::path::{Path, PathBuf};

use cli_support::{shieldc, text};

fn grid() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches/models/grid.prism")
        .to_string_lossy()
        .into_owned()
}

fn tmp(name: &str) -> PathBuf {
    cli_support::tmp("cli_synth", name)
}

const FORMULA: &str = "G !\"bad\"";

#[test]
fn compile_inspect_check_round_trip() {
    let out = tmp("grid.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &grid(),
        "--const",
        "N=20",
        "--formula",
        FORMULA,
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let t = text(&o);
    for key in [
        "DFA states",
        "reachable product states",
        "winning states",
        "table bytes",
        "time",
    ] {
        assert!(t.contains(key), "summary lacks `{key}`: {t}");
    }
    let o = shieldc(&["inspect", out.to_str().unwrap(), "--json", "--initial", "0"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "format_version",
        "fingerprint",
        "model_states",
        "dfa_states",
        "product_states",
        "winning_states",
        "winning_pairs",
        "actions",
        "bytes",
        "initial_winning",
    ] {
        assert!(v.get(key).is_some(), "inspect lacks `{key}`: {v}");
    }
    // Indexed by classes by default: the encoder covers the 400 cells.
    assert_eq!(v["encoder"]["valuations"], 400);
    assert_eq!(v["rows"], v["model_states"]);
    assert!(v["rows"].as_u64().unwrap() < 400);
    assert_eq!(v["initial_winning"], true);
    assert_eq!(v["actions"].as_array().unwrap().len(), 4);
    assert!(v["winning_states"].as_u64().unwrap() < 400);
    let o = shieldc(&[
        "check",
        out.to_str().unwrap(),
        "--model",
        &grid(),
        "--const",
        "N=20",
        "--formula",
        FORMULA,
        "--maximal",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("OK"));
    // The same table checked against another formula fails.
    let o = shieldc(&[
        "check",
        out.to_str().unwrap(),
        "--model",
        &grid(),
        "--const",
        "N=20",
        "--formula",
        "G !\"goal\"",
        "--maximal",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
}

#[test]
fn shield_toml_gives_the_same_table_as_flags() {
    let a = tmp("flags.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &grid(),
        "--const",
        "N=10",
        "--formula",
        FORMULA,
        "--fallback",
        "north,east",
        "--fail-safe",
        "south",
        "-o",
        a.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let cfg = tmp("shield.toml");
    std::fs::write(
        &cfg,
        format!(
            "model = {:?}\nformula = '{FORMULA}'\nfallback = [\"north\", \"east\"]\nfail-safe = \"south\"\noutput = \"toml.bin\"\n\n[const]\nN = 10\n",
            grid()
        ),
    )
    .unwrap();
    let o = shieldc(&["compile", cfg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let b = cfg.with_file_name("toml.bin");
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let o = shieldc(&["inspect", b.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["fail_safe"], "south");
    // A typo in the file is a diagnostic pointing at it, exit 2.
    std::fs::write(&cfg, "modle = \"x\"\n").unwrap();
    let o = shieldc(&["compile", cfg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("modle"), "{}", text(&o));
}

#[test]
fn unknown_proposition_is_bad_input() {
    let o = shieldc(&[
        "compile",
        "--model",
        &grid(),
        "--const",
        "N=10",
        "--formula",
        "G !\"lava\"",
        "-o",
        tmp("x.bin").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("lava") && t.contains("the model's labels:") && t.contains("bad, goal"),
        "{t}"
    );
}

#[test]
fn unsafe_initial_state_exits_1() {
    // `G !"goal"` is winning (just never go there) — use a formula whose
    // initial state is already bad: (x=0, y=0) is not goal, so ask for
    // "always goal".
    let out = tmp("init.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &grid(),
        "--const",
        "N=10",
        "--formula",
        "G \"goal\"",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("warning"));
    assert!(out.exists(), "the table is still written");
    let refused = tmp("refused.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &grid(),
        "--const",
        "N=10",
        "--formula",
        "G \"goal\"",
        "--require-safe-init",
        "-o",
        refused.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(!refused.exists());
}

#[test]
fn solve_json_and_dump() {
    let dump = tmp("dump.jsonl");
    let o = shieldc(&[
        "solve",
        "--model",
        &grid(),
        "--const",
        "N=20",
        "--formula",
        FORMULA,
        "--json",
        "--quantitative",
        "--dump",
        dump.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = v["product_states"].as_u64().unwrap();
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&dump)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len() as u64, n);
    let winning = lines.iter().filter(|l| l["winning"] == true).count() as u64;
    assert_eq!(winning, v["winning_states"].as_u64().unwrap());
    for l in &lines {
        let p = l["pmax"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&p));
        assert_eq!(l["winning"] == true, p == 1.0, "{l}");
        assert!(l["s"].is_u64() && l["q"].is_u64() && l["allowed"].is_array());
    }
}

#[test]
fn probabilistic_table_with_runtime_values() {
    let out = tmp("risk.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &grid(),
        "--const",
        "N=20",
        "--formula",
        FORMULA,
        "--risk",
        "0.25",
        "--runtime-threshold",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = shieldc(&["inspect", out.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["quantitative"]["horizon"], 0);
    // More permissive than the qualitative shield.
    let q = tmp("qual.bin");
    shieldc(&[
        "compile",
        "--model",
        &grid(),
        "--const",
        "N=20",
        "--formula",
        FORMULA,
        "-o",
        q.to_str().unwrap(),
    ]);
    let o = shieldc(&["inspect", q.to_str().unwrap(), "--json"]);
    let w: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        v["winning_pairs"].as_u64() > w["winning_pairs"].as_u64(),
        "{v} {w}"
    );
}

#[test]
fn explain_blocked_move_into_lava() {
    // Lava occupies x = 5, y = 3..5: east from (4, 4) enters it w.p. 0.8.
    let o = shieldc(&[
        "explain",
        "--model",
        &grid(),
        "--const",
        "N=10",
        "--formula",
        FORMULA,
        "--state",
        "x=4,y=4",
        "--action",
        "east",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("blocked") && t.contains("x=5") && t.contains("0.8"),
        "{t}"
    );
    let o = shieldc(&[
        "explain",
        "--model",
        &grid(),
        "--const",
        "N=10",
        "--formula",
        FORMULA,
        "--state",
        "x=0,y=0",
        "--action",
        "north",
    ]);
    assert!(text(&o).contains("allowed"), "{}", text(&o));
}

/// A formula with a syntax error is reported as one (`ltl::…`), even when
/// its broken text also names propositions the model lacks: the library
/// pipeline parses the formula before it resolves propositions.
#[test]
fn a_broken_formula_is_a_syntax_error_not_an_unknown_proposition() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .args(["solve", "--model"])
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/seed/four_state.json"
        ))
        .args(["--formula", "G (bad &&& x"])
        .output()
        .expect("shieldc runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Exit code 2: the input was refused.
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("ltl::unexpected"), "{stderr}");
    assert!(!stderr.contains("unknown_proposition"), "{stderr}");
}
