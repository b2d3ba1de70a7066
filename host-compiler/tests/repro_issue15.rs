//! Issue 15's reproducers (model semantics) and the risk summary.
//!
//! Each bug is shown twice: on the reproducer files in `../shared/repro`
//! (a visible `SKIP:` when they are absent) and on small copies of their
//! essential shape written here, so the tests do not depend on the shared
//! data. Values are compared with Storm when stormpy is installed (a
//! visible `SKIP:` otherwise).
//!
//! 1. Merged successor probabilities that round above 1 (nine updates of
//!    1/9 to one successor), and float32 exports off 1 by ~3e-8, are
//!    accepted in every format: exit 0, initial state winning.
//! 2. PRISM's `=>` is left-associative: `bug_impl.prism` has 1 state and 1
//!    choice, as in Storm.
//! 3. Duplicate action names in single-agent JSON: exit 2 naming the name.
//! 4. `|` in multi-agent action names (joint-name collisions): exit 2.
//! 5. `solve --risk`: `winning_*` is the qualitative region, `allowed_*`
//!    the table's, in the summary and in the dump alike.

mod cli_support;

use std::path::{Path, PathBuf};
use std::process::Command;

use host_compiler::model::{self, Format, LoadOptions};
use serde_json::Value;

fn shieldc(args: &[&str]) -> (i32, String, String) {
    let o = cli_support::shieldc(args);
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        cli_support::text(&o),
    )
}

fn tmp(name: &str) -> PathBuf {
    cli_support::tmp("repro_issue15", name)
}

/// Writes `text` to a temporary file `name` and returns its path.
fn write(name: &str, text: &str) -> String {
    let p = tmp(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// The shared reproducer `name`, or `None` with a visible SKIP.
fn shared(name: &str) -> Option<String> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/repro")
        .join(name);
    if p.is_file() {
        Some(p.to_string_lossy().into_owned())
    } else {
        println!(
            "SKIP: {} is absent; only the in-repo copy is tested",
            p.display()
        );
        None
    }
}

fn storm_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import stormpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        println!("SKIP: python3 with stormpy is not available; Storm comparison not run");
    }
    ok
}

/// Runs a Python snippet (with stormpy) and parses its last stdout line
/// as JSON.
fn python(script: &str, args: &[&str]) -> Value {
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.lines().last().unwrap_or("null")).expect("JSON")
}

/// `solve --json` (plus `extra`), its summary and the dump line of model
/// state 0 (the initial state of every model here).
fn solve(model: &str, formula: &str, extra: &[&str]) -> (i32, Value, Value, String) {
    let dump = tmp(&format!("{}.jsonl", model.replace(['/', '.'], "_")));
    let dump_s = dump.to_string_lossy().into_owned();
    let mut args = vec![
        "solve",
        "--model",
        model,
        "--formula",
        formula,
        "--json",
        "--dump",
        &dump_s,
    ];
    args.extend_from_slice(extra);
    let (code, stdout, all) = shieldc(&args);
    if code == 2 {
        return (code, Value::Null, Value::Null, all);
    }
    let summary: Value = serde_json::from_str(stdout.trim()).unwrap_or(Value::Null);
    let line = std::fs::read_to_string(&dump)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .find(|l| l["s"] == 0)
        .unwrap_or(Value::Null);
    (code, summary, line, all)
}

// ---------------------------------------------------------------------------
// 1. Merged sums above 1 and float32 exports.

/// `bug_sum2.prism`'s shape: nine updates of 1/9 to one successor.
const NINE_NINTHS_PRISM: &str = "mdp
module A
  x : [0..1] init 0;
  [] true -> 1/9 : true + 1/9 : true + 1/9 : true + 1/9 : true + 1/9 : true + 1/9 : true + 1/9 : true + 1/9 : true + 1/9 : true;
endmodule
label \"l\" = x=1;
";

/// `bug_sum.prism`'s shape: two synchronising modules of three thirds,
/// whose product sends 9 x 1/9 to one successor.
const SYNC_THIRDS_PRISM: &str = "mdp
module A
  x : [0..1] init 0;
  [s] true -> 1/3 : true + 1/3 : true + 1/3 : true;
endmodule
module B = A [x=y] endmodule
label \"l\" = x=1;
";

/// `bug_sum.drn`'s shape.
fn nine_ninths_drn() -> String {
    let mut s = String::from(
        "@type: MDP\n@value_type: double\n@parameters\n\n@reward_models\n\n@nr_states\n1\n\
         @nr_choices\n1\n@model\nstate 0 init\n\taction a\n",
    );
    for _ in 0..9 {
        s.push_str("\t\t0 : 1/9\n");
    }
    s
}

/// `bug_sum.json`'s shape.
fn nine_ninths_json() -> String {
    let pairs = ["[0, 0.1111111111111111]"; 9].join(", ");
    format!(r#"{{"states": 1, "initial": [0], "actions": ["a"], "transitions": [[[{pairs}]]]}}"#)
}

#[test]
fn merged_sums_above_one_are_accepted_in_every_format() {
    let mut cases: Vec<(String, &str)> = vec![
        (write("nine.prism", NINE_NINTHS_PRISM), "G !\"l\""),
        (write("sync.prism", SYNC_THIRDS_PRISM), "G !\"l\""),
        (write("nine.drn", &nine_ninths_drn()), "G \"init\""),
        (write("nine.json", &nine_ninths_json()), "G \"init\""),
    ];
    for (name, formula) in [
        ("bug_sum.prism", "G !\"l\""),
        ("bug_sum2.prism", "G !\"l\""),
        ("bug_sum.drn", "G \"init\""),
        ("bug_sum.json", "G \"init\""),
    ] {
        if let Some(p) = shared(name) {
            cases.push((p, formula));
        }
    }
    let storm = storm_available();
    for (model, formula) in &cases {
        for cmd in [&["--quantitative"][..], &[]] {
            let (code, summary, line, out) = solve(model, formula, cmd);
            assert_eq!(code, 0, "{model}: {out}");
            assert_eq!(summary["initial_winning"], true, "{model}: {summary}");
            assert_eq!(line["winning"], true, "{model}: {line}");
            if !cmd.is_empty() {
                // The property holds in these models' only reachable state.
                assert_eq!(line["pmax"].as_f64(), Some(1.0), "{model}: {line}");
            }
        }
        if storm && !model.ends_with(".json") {
            // Storm builds the same model and gives the same value.
            let v = python(STORM_PMAX_OF, &[model, &format!("Pmax=? [{formula}]")]);
            assert_eq!(v[0].as_u64(), Some(1), "{model}: Storm {v}");
            assert_eq!(v[2].as_f64(), Some(1.0), "{model}: Storm {v}");
        }
        let out = tmp("nine.bin");
        let (code, _, all) = shieldc(&[
            "compile",
            "--model",
            model,
            "--formula",
            formula,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{model}: {all}");
        // Every stored probability is a true probability.
        let mdp = model::load(Path::new(model), &LoadOptions::default()).unwrap();
        assert!(mdp.prob.iter().all(|p| p > 0.0 && p <= 1.0), "{model}");
    }
}

/// `sum9.json`'s shape: a joint action sending 9 x 1/9 to one state.
const SUM9_GAME_JSON: &str = r#"{"agents": [{"name": "A", "actions": ["a"]}, {"name": "B", "actions": ["b"]}],
 "initial": [0],
 "states": [{"id": 0, "transitions": [{"joint": ["a", "b"], "to": [[0, 0.1111111111111111], [0, 0.1111111111111111], [0, 0.1111111111111111], [0, 0.1111111111111111], [0, 0.1111111111111111], [0, 0.1111111111111111], [0, 0.1111111111111111], [0, 0.1111111111111111], [0, 0.1111111111111111]]}]},
            {"id": 1, "labels": ["crash"], "otherwise": 1}]}"#;

/// `sum9.prism`'s shape: two players' thirds multiply to 9 x 1/9.
const SUM9_CSG: &str = "csg
player p1 m1 endplayer
player p2 m2 endplayer
module m1
  x : [0..1] init 0;
  [a] true -> 1/3 : (x'=0) + 1/3 : (x'=0) + 1/3 : (x'=0);
endmodule
module m2
  y : [0..1] init 0;
  [b] true -> 1/3 : (y'=0) + 1/3 : (y'=0) + 1/3 : (y'=0);
endmodule
label \"crash\" = x=1;
";

#[test]
fn merged_sums_above_one_are_accepted_in_games() {
    let mut cases = vec![
        write("sum9.json", SUM9_GAME_JSON),
        write("sum9.prism", SUM9_CSG),
    ];
    cases.extend(shared("sum9.json"));
    cases.extend(shared("sum9.prism"));
    for model in &cases {
        let dir = tmp("sum9_tables");
        let (code, _, all) = shieldc(&[
            "multi",
            "compile",
            model,
            "--avoid",
            "crash",
            "--centralised",
            "-o",
            dir.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{model}: {all}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// Probabilities of a float32 array, as a learner exports them.
fn f32s(ps: &[f32]) -> Vec<f64> {
    ps.iter().map(|&p| p as f64).collect()
}

/// A model with non-trivial values: from state 0, `a` reaches the bad
/// state 1 w.p. 3/9 and the safe sink 2 w.p. 6/9 (as 1/9 nine times, so
/// successors are merged), `b` stays w.p. 8/9 and reaches bad w.p. 1/9;
/// state 2's choice merges 9 x 1/9 to itself. `Pmax[G !bad](0) = 2/3`.
/// And the same with float32 probabilities 0.3 / 0.7 for `a`
/// (`Pmax ≈ 0.7`), whose sum is 1 + 3e-8.
fn value_models() -> Vec<(String, String)> {
    let ninths = |succ: &[u32]| -> String {
        succ.iter()
            .map(|s| format!("\t\t{s} : 1/9\n"))
            .collect::<String>()
    };
    let header =
        "@type: MDP\n@parameters\n\n@reward_models\n\n@nr_states\n3\n@nr_choices\n4\n@model\n";
    let drn = format!(
        "{header}state 0 init\n\taction a\n{}\taction b\n{}state 1 bad\n\taction c\n\t\t1 : 1\n\
         state 2\n\taction c\n{}",
        ninths(&[1, 1, 1, 2, 2, 2, 2, 2, 2]),
        ninths(&[0, 0, 0, 0, 0, 0, 0, 0, 1]),
        ninths(&[2; 9]),
    );
    let p = f32s(&[0.3, 0.7, 1.0 / 9.0, 8.0 / 9.0]);
    let drn32 = format!(
        "{header}state 0 init\n\taction a\n\t\t1 : {:?}\n\t\t2 : {:?}\n\taction b\n\t\t0 : {:?}\n\
         \t\t1 : {:?}\nstate 1 bad\n\taction c\n\t\t1 : 1\nstate 2\n\taction c\n\t\t2 : 1\n",
        p[0], p[1], p[3], p[2]
    );
    let prism = "mdp
module m
  s : [0..2] init 0;
  [a] s=0 -> 1/9:(s'=1) + 1/9:(s'=1) + 1/9:(s'=1) + 1/9:(s'=2) + 1/9:(s'=2) + 1/9:(s'=2) + 1/9:(s'=2) + 1/9:(s'=2) + 1/9:(s'=2);
  [b] s=0 -> 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:(s'=1);
  [c] s>0 -> 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true + 1/9:true;
endmodule
label \"bad\" = s=1;
"
    .to_string();
    vec![
        (write("value.drn", &drn), "2/3".into()),
        (write("value32.drn", &drn32), "0.7".into()),
        (write("value.prism", &prism), "2/3".into()),
    ]
}

/// Storm's states, choices and value of property `argv[2]` at state 0.
const STORM_PMAX_OF: &str = r#"
import sys, json, stormpy
path = sys.argv[1]
if path.endswith(".drn"):
    m = stormpy.build_model_from_drn(path)
else:
    m = stormpy.build_model(stormpy.parse_prism_program(path))
r = stormpy.model_checking(m, stormpy.parse_properties(sys.argv[2])[0])
print(json.dumps([m.nr_states, m.nr_choices, r.get_value_vector()[0]]))
"#;

#[test]
fn values_of_merged_and_float32_distributions_equal_storms() {
    let storm = storm_available();
    for (model, expect) in value_models() {
        // Qualitatively losing (`a` may reach bad); `--risk 0.35` allows
        // `a` (2/3 or 0.7) but not `b` (8/9 of that).
        let (code, summary, line, out) = solve(
            &model,
            "G !\"bad\"",
            &["--risk", "0.35", "--precision", "1e-9"],
        );
        assert_eq!(code, 0, "{model}: {out}");
        assert_eq!(summary["initial_allowed"], true, "{summary}");
        assert_eq!(summary["initial_winning"], false, "{summary}");
        assert_eq!(line["allowed"], serde_json::json!(["a"]), "{line}");
        let pmax = line["pmax"].as_f64().unwrap();
        let want = if expect == "2/3" { 2.0 / 3.0 } else { 0.7 };
        assert!(
            (pmax - want).abs() < 1e-6,
            "{model}: pmax {pmax}, want {want}"
        );
        if storm {
            let v = python(STORM_PMAX_OF, &[&model, "Pmax=? [G !\"bad\"]"]);
            assert_eq!((v[0].as_u64(), v[1].as_u64()), (Some(3), Some(4)), "{v}");
            let storm_pmax = v[2].as_f64().unwrap();
            // Storm does not rescale the float32 sums (off by 3e-8) and
            // stops its value iteration at relative precision 1e-6.
            assert!(
                (pmax - storm_pmax).abs() < 1e-5,
                "{model}: ours {pmax}, Storm {storm_pmax}"
            );
        }
    }
}

#[test]
fn sums_beyond_the_tolerance_are_refused_with_a_location() {
    // 0.5 + 0.5 + 1e-5: off by more than 1e-6.
    let json = r#"{"states": 1, "initial": [0], "actions": ["a"], "transitions": [[[[0, 0.5], [0, 0.50001]]]]}"#;
    let (code, _, _, out) = solve(&write("over.json", json), "G \"init\"", &[]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("sum to 1.00001"), "{out}");
    assert!(out.contains("state 0"), "{out}");
    let drn = "@type: MDP\n@nr_states\n1\n@nr_choices\n1\n@model\nstate 0 init\n\taction a\n\t\t0 : 0.99\n";
    let (code, _, _, out) = solve(&write("under.drn", drn), "G \"init\"", &[]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("sum to 0.99"), "{out}");
    let prism =
        "mdp\nmodule m\n x : [0..1] init 0;\n [] true -> 0.5 : true + 0.4 : (x'=1);\nendmodule\n";
    let (code, _, _, out) = solve(&write("under.prism", prism), "G \"init\"", &[]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("sum to 0.9") && out.contains("x=0"), "{out}");
    // Within 1e-6 (a float32 export): accepted.
    let json = r#"{"states": 1, "initial": [0], "actions": ["a"], "transitions": [[[[0, 0.5], [0, 0.5000004]]]]}"#;
    let (code, _, _, out) = solve(&write("f32.json", json), "G \"init\"", &[]);
    assert_eq!(code, 0, "{out}");
}

// ---------------------------------------------------------------------------
// 2. `=>` is left-associative.

/// `bug_impl.prism`'s shape: `false => false => false` is
/// `(false => false) => false`, false, so the first command never fires.
const IMPLIES_PRISM: &str = "mdp
module m
  x : [0..1] init 0;
  [] x=0 & (false => false => false) -> (x'=1);
  [] true -> true;
endmodule
label \"one\" = x=1;
";

const STORM_COUNTS: &str = r#"
import sys, json, stormpy
m = stormpy.build_model(stormpy.parse_prism_program(sys.argv[1]))
print(json.dumps([m.nr_states, m.nr_choices]))
"#;

#[test]
fn implication_chains_explore_to_storms_counts() {
    let mut cases = vec![write("implies.prism", IMPLIES_PRISM)];
    cases.extend(shared("bug_impl.prism"));
    let storm = storm_available();
    for path in &cases {
        let mdp = model::load(Path::new(path), &LoadOptions::default()).unwrap();
        assert_eq!((mdp.num_states, mdp.num_choices()), (1, 1), "{path}");
        if storm {
            let v = python(STORM_COUNTS, &[path]);
            assert_eq!(v, serde_json::json!([1, 1]), "{path}: Storm");
        }
        let (code, summary, _, out) = solve(path, "G !\"one\"", &[]);
        assert_eq!(code, 0, "{out}");
        assert_eq!(summary["initial_winning"], true, "{summary}");
    }
}

// ---------------------------------------------------------------------------
// 3. Duplicate action names.

#[test]
fn duplicate_action_names_are_refused_at_load() {
    let copy = r#"{"states":2,"initial":[0],"actions":["go","go"],"labels":{"bad":[1]},
        "transitions":[[[[0,1.0]],[[1,1.0]]],[[[1,1.0]], null]]}"#;
    let mut cases = vec![write("dup.json", copy)];
    cases.extend(shared("dupaction2.json"));
    for path in &cases {
        let (code, _, _, out) = solve(path, "G !\"bad\"", &[]);
        assert_eq!(code, 2, "{path}: {out}");
        assert!(out.contains("is listed twice"), "{path}: {out}");
        assert!(out.contains("`go`") || out.contains("`a`"), "{path}: {out}");
        let (code, _, all) = shieldc(&[
            "compile",
            "--model",
            path,
            "--formula",
            "G !\"bad\"",
            "-o",
            tmp("dup.bin").to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{all}");
    }
    // DRN and PRISM intern action names, so a repeated name is one action.
    let drn = "@type: MDP\n@nr_states\n1\n@nr_choices\n2\n@model\nstate 0 init\n\taction a\n\t\t0 : 1\n\taction a\n\t\t0 : 1\n";
    let m = model::load_str(Format::Drn, "d.drn", drn, &LoadOptions::default()).unwrap();
    assert_eq!(m.action_names, ["a"]);
    assert_eq!(m.choice_action, [0, 0]);
}

/// The engine, the table writer and the checker refuse two actions with
/// one name even when a model is built in code (not through a reader).
#[test]
fn engine_writer_and_checker_refuse_shared_action_names() {
    use host_compiler::emit::{build_body, write_table, EmitError, EmitOptions};
    use host_compiler::synth::{self, check::check, NoProgress, Options, SynthError};
    let json = r#"{"states":2,"initial":[0],"actions":["go","stay"],"labels":{"bad":[1]},
        "transitions":[[[[0,1.0]],[[1,1.0]]],[[[1,1.0]], null]]}"#;
    let mdp = model::load_str(Format::Json, "m.json", json, &LoadOptions::default()).unwrap();
    let dfa = host_compiler::ltl::compile("G !\"bad\"").unwrap();
    let syn = synth::synthesize(&mdp, &dfa, &Options::default(), &mut NoProgress).unwrap();
    let mut body = build_body(&mdp, &dfa, &syn, &EmitOptions::default(), None).unwrap();
    assert!(write_table(&body, 1).is_ok());
    body.action_names = vec!["go".into(), "go".into()];
    match write_table(&body, 1) {
        Err(EmitError::DuplicateAction(name)) => assert_eq!(name, "go"),
        other => panic!("{other:?}"),
    }
    // A table written around the check (by another tool, say).
    let bytes = body
        .to_bytes(shield_core::writer::Provenance {
            fingerprint: 1,
            compiler_version: (0, 0, 0),
        })
        .unwrap();
    let table = shield_core::Table::from_bytes(&bytes).unwrap();
    let err = check(&table, &mdp, &dfa, true).unwrap_err();
    assert!(err.to_string().contains("two actions named `go`"), "{err}");
    // A model built in code with a shared name.
    let mut shared = mdp.clone();
    shared.action_names = vec!["go".into(), "go".into()];
    match synth::synthesize(&shared, &dfa, &Options::default(), &mut NoProgress) {
        Err(SynthError::Malformed(m)) => assert!(m.contains("`go`"), "{m}"),
        other => panic!("{:?}", other.map(|_| ())),
    }
}

// ---------------------------------------------------------------------------
// 4. The joint-name separator.

#[test]
fn the_joint_name_separator_is_refused_in_agent_actions() {
    let copy = r#"{"agents": [{"name": "A", "actions": ["u", "u|v"]}, {"name": "B", "actions": ["v"]}],
 "initial": [0],
 "states": [{"id": 0, "transitions": [{"joint": ["u", "v"], "to": 0}, {"joint": ["u|v", "v"], "to": 1}]},
            {"id": 1, "labels": ["crash"], "otherwise": 1}]}"#;
    let mut cases = vec![(write("pipe.json", copy), "u|v")];
    cases.extend(shared("pipe.json").map(|p| (p, "x|y")));
    for (path, name) in &cases {
        let dir = tmp("pipe_tables");
        let (code, _, all) = shieldc(&[
            "multi",
            "compile",
            path,
            "--avoid",
            "crash",
            "--centralised",
            "-o",
            dir.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{path}: {all}");
        assert!(all.contains(&format!("`{name}`")), "{path}: {all}");
        assert!(all.contains("separator"), "{path}: {all}");
    }
}

// ---------------------------------------------------------------------------
// 5. `--risk`: the two notions have two names.

#[test]
fn risk_summary_and_dump_name_the_qualitative_and_the_table_region_apart() {
    let (model, _) = &value_models()[0];
    let dump = tmp("risk_dump.jsonl");
    let (code, stdout, all) = shieldc(&[
        "solve",
        "--model",
        model,
        "--formula",
        "G !\"bad\"",
        "--risk",
        "0.5",
        "--json",
        "--dump",
        dump.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{all}");
    let v: Value = serde_json::from_str(stdout.trim()).unwrap();
    let lines: Vec<Value> = std::fs::read_to_string(&dump)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let winning = lines.iter().filter(|l| l["winning"] == true).count() as u64;
    let allowed = lines
        .iter()
        .filter(|l| l["allowed"].as_array().is_some_and(|a| !a.is_empty()))
        .count() as u64;
    // Only the safe sink is qualitatively winning; the start is allowed too.
    assert_eq!(v["winning_states"].as_u64(), Some(winning), "{v}");
    assert_eq!(v["allowed_states"].as_u64(), Some(allowed), "{v}");
    assert_eq!((winning, allowed), (1, 2), "{v}");
    assert_eq!(v["initial_winning"], false);
    assert_eq!(v["initial_allowed"], true);
    // The text summary says both.
    let (code, _, all) = shieldc(&[
        "solve",
        "--model",
        model,
        "--formula",
        "G !\"bad\"",
        "--risk",
        "0.5",
    ]);
    assert_eq!(code, 0, "{all}");
    assert!(all.contains("allowed states             2"), "{all}");
    assert!(all.contains("initial state winning      false"), "{all}");
    // Without a threshold the table is the qualitative shield: exit 1.
    let (code, _, all) = shieldc(&["solve", "--model", model, "--formula", "G !\"bad\""]);
    assert_eq!(code, 1, "{all}");
}
