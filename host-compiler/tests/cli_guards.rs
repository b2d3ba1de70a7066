//! The guards of issue 22 ("a new user's first hour"), end to end through
//! the `shieldc` binary: resource flags every exploring command accepts
//! and a default state cap that stops a huge model within seconds; no
//! silent fail-safe default; formula diagnostics with suggestions; quoted
//! PRISM expressions as propositions; state valuations in dumps; readable
//! outputs of `check`, `inspect` and `multi platoon`.

mod cli_support;

use std::time::{Duration, Instant};

use cli_support::{repo, shieldc, tmp, words as text};

const SUITE: &str = "cli_guards";

/// A 5 × 5 grid with two labels; `crash` is `x=3 & y<2`.
const GRID: &str = "mdp
module grid
  x : [0..4] init 0;
  y : [0..4] init 0;
  [east]  x<4 -> 0.8:(x'=x+1) + 0.2:true;
  [north] y<4 -> 0.8:(y'=y+1) + 0.2:true;
  [stay]  true -> true;
endmodule
label \"Fence\" = x=4;
label \"crash\" = x=3 & y<2;
";

fn grid() -> String {
    let path = tmp(SUITE, "grid.prism");
    std::fs::write(&path, GRID).unwrap();
    path.to_string_lossy().into_owned()
}

fn path(name: &str) -> String {
    tmp(SUITE, name).to_string_lossy().into_owned()
}

/// The drone example with its battery capacity as an undefined constant
/// `W`, as a user would parametrise it: with `--const W=2147483647` the
/// battery lasts 2^31 steps and the reachable states are about 10^11 (7 ×
/// 7 cells × 2^31 battery levels × landed or not). Returns `None` (with a
/// SKIP line) if the example changed shape.
fn wide_drone() -> Option<String> {
    let text = std::fs::read_to_string(repo("examples/drone/drone.prism")).unwrap();
    if !text.contains("const int B = 24;") {
        println!("SKIP: examples/drone/drone.prism no longer declares `const int B = 24;`");
        return None;
    }
    let wide = text.replace("const int B = 24;", "const int W;\nconst int B = W;");
    let path = tmp(SUITE, "drone_w.prism");
    std::fs::write(&path, wide).unwrap();
    Some(path.to_string_lossy().into_owned())
}

#[test]
fn a_huge_constant_stops_within_seconds_at_the_default_state_cap() {
    let Some(model) = wide_drone() else { return };
    let formula = std::fs::read_to_string(repo("examples/drone/formula.ltl")).unwrap();
    let out_path = path("drone_w.bin");
    // Small W: the model compiles as before.
    let o = shieldc(&[
        "compile",
        "--model",
        &model,
        "--const",
        "W=24",
        "--formula",
        formula.trim(),
        "-o",
        &out_path,
        "--fail-safe",
        "hover",
    ]);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
    let t = Instant::now();
    let o = shieldc(&[
        "compile",
        "--model",
        &model,
        "--const",
        "W=2147483647",
        "--formula",
        formula.trim(),
        "-o",
        &out_path,
    ]);
    let elapsed = t.elapsed();
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(all.contains("more than 2000000 states"), "{all}");
    assert!(all.contains("--max-states"), "{all}");
    // The up-front estimate from the variables' ranges (7 · 7 · 2^31 · 2).
    assert!(all.contains("declares up to 2.1·10^11 valuations"), "{all}");
    // A guard, not a benchmark: the unbounded run took minutes and 13 GB.
    assert!(elapsed < Duration::from_secs(10), "took {elapsed:?}: {all}");
}

#[test]
fn every_exploring_command_takes_max_states() {
    let model = grid();
    let table = path("grid.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &model,
        "--formula",
        "G !crash",
        "-o",
        &table,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let heat = path("heat.svg");
    let f = ["--formula", "G !crash"];
    let runs: Vec<Vec<&str>> = vec![
        vec!["compile", "--model", &model, f[0], f[1], "-o", &table],
        vec!["solve", "--model", &model, f[0], f[1]],
        vec!["check", &table, "--model", &model, f[0], f[1]],
        vec![
            "explain", "--model", &model, f[0], f[1], "--state", "0", "--action", "east",
        ],
        vec![
            "render", "heatmap", "--model", &model, f[0], f[1], "--x", "x", "--y", "y", "-o", &heat,
        ],
        vec!["explore", "--model", &model],
    ];
    for mut args in runs {
        args.extend(["--max-states", "3"]);
        let o = shieldc(&args);
        let all = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {all}");
        assert!(all.contains("more than 3 states"), "{args:?}: {all}");
        assert!(
            all.contains("declares up to 25 valuations"),
            "{args:?}: {all}"
        );
        // And `off` lifts the cap.
        let last = args.len() - 1;
        args[last] = "off";
        let o = shieldc(&args);
        assert!(
            matches!(o.status.code(), Some(0 | 1)),
            "{args:?}: {}",
            text(&o)
        );
    }
    let game = repo("examples/coordination/coordination.json");
    let dir = path("multi");
    let o = shieldc(&[
        "multi",
        "compile",
        &game,
        "--avoid",
        "crash",
        "-o",
        &dir,
        "--max-states",
        "1",
    ]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(all.contains("more than --max-states 1"), "{all}");
    let o = shieldc(&[
        "multi",
        "check",
        &game,
        "--avoid",
        "crash",
        "--tables",
        &dir,
        "--max-states",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn the_fail_safe_default_is_named() {
    let model = grid();
    let table = path("failsafe.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &model,
        "--formula",
        "G !crash",
        "-o",
        &table,
    ]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(0), "{all}");
    assert!(
        all.contains("note: no fail-safe action given: the table uses `east`"),
        "{all}"
    );
    assert!(all.contains("fail-safe action east ("), "{all}");
    let o = shieldc(&[
        "compile",
        "--model",
        &model,
        "--formula",
        "G !crash",
        "-o",
        &table,
        "--fail-safe",
        "stay",
    ]);
    let all = text(&o);
    assert!(!all.contains("note: no fail-safe"), "{all}");
    assert!(all.contains("fail-safe action stay (given"), "{all}");
    let o = shieldc(&["inspect", &table]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(0), "{all}");
    assert!(all.contains("fail-safe stay"), "{all}");
    assert!(all.contains("signature none (unsigned)"), "{all}");
    assert!(all.contains("binding none"), "{all}");
    // A signed table: present but not verified without a key; verified with it.
    let key = path("key");
    let o = shieldc(&["keygen", "-o", &key, "--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let (secret, public) = (path("key.secret"), path("key.pub"));
    let signed = path("signed.bin");
    let o = shieldc(&["sign", &table, "--key", &secret, "-o", &signed]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = shieldc(&["inspect", &signed]);
    let all = text(&o);
    assert!(
        all.contains("signature present (Ed25519), not verified"),
        "{all}"
    );
    let o = shieldc(&["inspect", &signed, "--public-key", &public]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(0), "{all}");
    assert!(all.contains("signature verified with"), "{all}");
}

#[test]
fn a_label_typo_gets_a_did_you_mean() {
    let model = grid();
    let o = shieldc(&["solve", "--model", &model, "--formula", "G !crsh"]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(all.contains("`crsh` is not a label of the model"), "{all}");
    assert!(all.contains("did you mean `crash`?"), "{all}");
    assert!(
        all.contains("the model's labels: init, deadlock, Fence, crash"),
        "{all}"
    );
    // The span: the formula is shown, the proposition labelled.
    assert!(
        all.contains("G !crsh") && all.contains("not a label"),
        "{all}"
    );
}

#[test]
fn a_word_split_by_the_lexer_gets_the_quoting_hint() {
    let model = grid();
    let o = shieldc(&["solve", "--model", &model, "--formula", "G !Fence"]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(all.contains("`Fence` is read as `F ence`"), "{all}");
    assert!(
        all.contains("for the label `Fence` write \"Fence\" (quoted)"),
        "{all}"
    );
    // Quoted, it is the label.
    let o = shieldc(&["solve", "--model", &model, "--formula", "G !\"Fence\""]);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
}

#[test]
fn a_quoted_expression_is_a_label_of_a_prism_model() {
    let model = grid();
    let by_expr = path("expr.bin");
    let by_label = path("label.bin");
    let common = ["--model", &model, "--fail-safe", "stay"];
    let o = shieldc(
        &[
            &["compile"],
            &common[..],
            &["--formula", "G !\"x=3 & y<2\"", "-o", &by_expr],
        ]
        .concat(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = shieldc(
        &[
            &["compile"],
            &common[..],
            &["--formula", "G !crash", "-o", &by_label],
        ]
        .concat(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let a = std::fs::read(&by_expr).unwrap();
    let b = std::fs::read(&by_label).unwrap();
    // The headers differ in the fingerprint of the formula text only.
    let h = shield_core::HEADER_LEN;
    assert_eq!(a.len(), b.len());
    assert_eq!(a[h..], b[h..], "the table bodies differ");
    // A bad expression points into it.
    let o = shieldc(&["solve", "--model", &model, "--formula", "G !\"z=3\""]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(
        all.contains("neither a label nor a valid PRISM expression"),
        "{all}"
    );
    assert!(all.contains('z'), "{all}");
}

#[test]
fn dumps_carry_valuations() {
    let model = grid();
    let vals = path("vals.jsonl");
    let o = shieldc(&["explore", "--model", &model, "--valuations", &vals]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&vals)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 25);
    assert_eq!(
        lines[0],
        serde_json::json!({"s": 0, "vars": {"x": 0, "y": 0}})
    );
    let by_state: std::collections::HashMap<u64, serde_json::Value> = lines
        .iter()
        .map(|l| (l["s"].as_u64().unwrap(), l["vars"].clone()))
        .collect();
    let dump = path("dump.jsonl");
    let o = shieldc(&[
        "solve",
        "--model",
        &model,
        "--formula",
        "G !crash",
        "--dump",
        &dump,
        "--valuations",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let text = std::fs::read_to_string(&dump).unwrap();
    let mut n = 0;
    for l in text.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        let s = v["s"].as_u64().unwrap();
        assert_eq!(v["vars"], by_state[&s], "{l}");
        // `crash` states are exactly x=3, y<2; they are never winning.
        let (x, y) = (
            v["vars"]["x"].as_i64().unwrap(),
            v["vars"]["y"].as_i64().unwrap(),
        );
        if x == 3 && y < 2 {
            assert_eq!(v["winning"], false, "{l}");
        }
        n += 1;
    }
    // One line per reachable product state (`solve` reports 23).
    assert_eq!(n, 23, "dump lines");
}

#[test]
fn explain_refuses_an_ambiguous_valuation() {
    let model = grid();
    let f = [
        "--model",
        &model,
        "--formula",
        "G !crash",
        "--action",
        "east",
    ];
    let o = shieldc(&[&["explain"], &f[..], &["--state", "x=2"]].concat());
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(
        all.contains("`x=2` matches 5 reachable states, not one"),
        "{all}"
    );
    assert!(all.contains("(x=2, y=4)"), "{all}");
    let o = shieldc(&[&["explain"], &f[..], &["--state", "x=2,y=0"]].concat());
    let all = text(&o);
    assert_eq!(o.status.code(), Some(0), "{all}");
    assert!(
        all.contains("(x=2, y=0)") && all.contains("`east` is blocked"),
        "{all}"
    );
}

#[test]
fn check_prints_masks_as_action_names() {
    let model = grid();
    let table = path("strict.bin");
    // A table for a stricter formula is not maximal for a weaker one.
    let o = shieldc(&[
        "compile",
        "--model",
        &model,
        "--formula",
        "G !crash",
        "-o",
        &table,
        "--fail-safe",
        "stay",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = shieldc(&[
        "check",
        &table,
        "--model",
        &model,
        "--formula",
        "G !\"x=3 & y=0\"",
        "--maximal",
    ]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("not maximal: allows {"), "{all}");
    assert!(
        all.contains("the maximally permissive set is {east, north, stay}"),
        "{all}"
    );
    assert!(!all.contains("0b"), "{all}");
}

#[test]
fn inspect_refuses_an_initial_state_out_of_range() {
    let model = grid();
    let table = path("init.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &model,
        "--formula",
        "G !crash",
        "-o",
        &table,
        "--fail-safe",
        "stay",
        // `--initial` names a table row; indexed by model states they are the 25 cells.
        "--quotient",
        "off",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = shieldc(&["inspect", &table, "--initial", "25"]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(all.contains("--initial 25 is out of range"), "{all}");
    let o = shieldc(&["inspect", &table, "--initial", "24"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

#[test]
fn the_platoon_report_is_readable() {
    let o = shieldc(&["multi", "platoon", "--cars", "2", "--simulate", "200"]);
    let all = text(&o);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{all}");
    assert!(!all.contains("SimReport"), "{all}");
    assert!(!all.contains('{'), "{all}");
    assert!(
        all.contains("simulation: 200 steps, 2 cars, adversarial leader"),
        "{all}"
    );
    assert!(all.contains("shielded 0 collisions"), "{all}");
    assert!(all.contains("unshielded "), "{all}");
}
