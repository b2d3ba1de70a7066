//! Strict grammars (issue #24): inputs that one reader could take one way
//! and a reviewer another are refused with exit code 2 and a span, and
//! options that change nothing are warned about.
//!
//! Each case is the smallest input that shows it: duplicate keys in JSON
//! (models and games) and TOML (bindings and shield configurations), the
//! reserved label `deadlock` in DRN, an empty PRISM file with
//! `--fix-deadlocks`, names with control or invisible characters (refused
//! by the readers, escaped by `inspect`), candump logs whose time goes
//! back, and the no-op options `--risk 1`, `--relative 0` and a
//! `--fallback` that names an action twice.

mod cli_support;

use std::path::PathBuf;

use cli_support::{compile_acc, repo, shieldc, text, tmp as tmp_in, words};

fn tmp(name: &str) -> PathBuf {
    tmp_in("strict_inputs", name)
}

fn write(name: &str, content: &str) -> String {
    let path = tmp(name);
    std::fs::write(&path, content).unwrap();
    path.to_string_lossy().into_owned()
}

/// Runs `shieldc explore` on `model` and asserts exit 2 with `message` and
/// a source span (miette draws the file name and a label under the line).
fn refused(model: &str, extra: &[&str], message: &str) -> String {
    let mut args = vec!["explore", "--model", model];
    args.extend_from_slice(extra);
    let o = shieldc(&args);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(w.contains(message), "expected {message:?} in: {w}");
    let file = std::path::Path::new(model)
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    assert!(
        w.contains(&format!("{file}:")),
        "expected a span in {file}: {w}"
    );
    w
}

const JSON_MODEL: &str = r#"{"states": 3, "initial": [0], "actions": ["a"],
 "labels": {"bad": [2], "bad": [1]},
 "transitions": [[[[1, 1.0]]], [[[2, 1.0]]], [[[2, 1.0]]]]}"#;

#[test]
fn json_models_refuse_duplicate_keys() {
    let m = write("dup-label.json", JSON_MODEL);
    refused(&m, &[], "duplicate key \"bad\" in this object");
    let top = JSON_MODEL.replacen("\"states\": 3,", "\"states\": 3, \"states\": 3,", 1);
    let m = write("dup-top.json", &top);
    refused(&m, &[], "duplicate key \"states\" in this object");
    // Without the duplicate the model reads.
    let ok = JSON_MODEL.replace(", \"bad\": [1]", "");
    let o = shieldc(&["explore", "--model", &write("ok.json", &ok)]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn game_files_refuse_duplicate_keys() {
    let game = std::fs::read_to_string(repo("examples/coordination/coordination.json")).unwrap();
    assert!(
        game.contains("\"initial\": [0],"),
        "the example game changed"
    );
    let doubled = game.replace(
        "\"initial\": [0],",
        "\"initial\": [0],\n  \"initial\": [1],",
    );
    let key = "\"initial\"";
    let path = write("dup-game.json", &doubled);
    let o = shieldc(&[
        "multi",
        "compile",
        &path,
        "--avoid",
        "crash",
        "-o",
        &tmp("dup-game-out").to_string_lossy(),
        "--centralised",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains(&format!("duplicate key {key} in an object")),
        "{w}"
    );
    assert!(w.contains("dup-game.json:"), "{w}");
}

#[test]
fn toml_files_refuse_duplicate_keys() {
    let binding = std::fs::read_to_string(repo("examples/acc/binding.toml")).unwrap();
    let dbc = std::fs::canonicalize(repo("examples/acc/acc.dbc")).unwrap();
    let doubled = binding
        .replace(
            "dbc = \"acc.dbc\"",
            &format!("dbc = {:?}", dbc.display().to_string()),
        )
        .replace(
            "timeout_ms = 250\n",
            "timeout_ms = 250\ntimeout_ms = 5000\n",
        );
    let path = write("dup-binding.toml", &doubled);
    let o = shieldc(&[
        "compile",
        "--model",
        &repo("examples/acc/acc.prism"),
        "--formula",
        "G !collision",
        "--binding",
        &path,
        "-o",
        &tmp("dup-binding.bin").to_string_lossy(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(w.contains("duplicate key"), "{w}");
    assert!(w.contains("dup-binding.toml:"), "{w}");

    let config = format!(
        "model = {:?}\nformula = \"G !collision\"\nformula = \"true\"\noutput = {:?}\n",
        repo("examples/acc/acc.prism"),
        tmp("dup-config.bin").to_string_lossy()
    );
    let path = write("dup-shield.toml", &config);
    let o = shieldc(&["compile", &path]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(words(&o).contains("duplicate key"), "{}", text(&o));
}

const DRN_FIXED: &str = "@type: MDP
@parameters

@reward_models

@nr_states
2
@nr_choices
2
@model
state 0 init
\taction a
\t\t1 : 1
state 1 deadlock
\taction a
\t\t1 : 1
";

#[test]
fn drn_reserves_the_deadlock_label() {
    // Storm writes `deadlock` on a fixed deadlock (its only choice a
    // self-loop): accepted, with that meaning.
    let ok = write("fixed.drn", DRN_FIXED);
    let o = shieldc(&["explore", "--model", &ok, "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("\"deadlock\":1"), "{}", text(&o));
    // On any other state it would give `G !deadlock` another meaning.
    let bad = DRN_FIXED.replace("state 0 init", "state 0 init deadlock");
    let bad = write("reserved.drn", &bad);
    refused(
        &bad,
        &[],
        "label \"deadlock\" is reserved for states whose only choice is a self-loop",
    );
}

#[test]
fn an_empty_prism_file_is_not_a_model() {
    let empty = write("empty.prism", "");
    refused(&empty, &["--fix-deadlocks"], "the model has no module");
    let only_type = write("only-type.prism", "mdp\n");
    refused(&only_type, &["--fix-deadlocks"], "the model has no module");
}

#[test]
fn names_with_control_characters_are_refused() {
    let json = JSON_MODEL
        .replace(", \"bad\": [1]", "")
        .replace("[\"a\"]", "[\"br\\u001b[2Jake\"]");
    let m = write("ansi-action.json", &json);
    refused(
        &m,
        &[],
        "action name br\\u{1b}[2Jake contains the control or invisible character U+001B",
    );
    let json = JSON_MODEL
        .replace(", \"bad\": [1]", "")
        .replace("\"bad\"", "\"b\\u202ead\"");
    let m = write("bidi-label.json", &json);
    refused(
        &m,
        &[],
        "label name b\\u{202e}ad contains the control or invisible character U+202E",
    );
    let drn = DRN_FIXED.replace("state 1 deadlock", "state 1").replace(
        "\taction a\n\t\t1 : 1\nstate 1",
        "\taction a\u{1b}[31m\n\t\t1 : 1\nstate 1",
    );
    let m = write("ansi-action.drn", &drn);
    refused(
        &m,
        &[],
        "contains the control or invisible character U+001B",
    );
}

#[test]
fn game_files_refuse_names_with_control_characters() {
    let game = std::fs::read_to_string(repo("examples/coordination/coordination.json")).unwrap();
    let original = "{ \"name\": \"A\", \"actions\": [\"L\", \"R\"] }";
    assert!(game.contains(original), "the example game changed");
    let bad = game.replacen(
        original,
        "{ \"name\": \"A\", \"actions\": [\"L\\u001b[2J\", \"R\"] }",
        1,
    );
    let path = write("ansi-game.json", &bad);
    let out = tmp("ansi-game-out").to_string_lossy().into_owned();
    let o = shieldc(&[
        "multi",
        "compile",
        &path,
        "--avoid",
        "crash",
        "-o",
        &out,
        "--centralised",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains("contains the control or invisible character U+001B"),
        "{w}"
    );
    assert!(w.contains("ansi-game.json:"), "{w}");
}

#[test]
fn inspect_escapes_names_from_any_table() {
    // A table written by another tool (here: shield-core's writer) with an
    // ANSI escape in an action name.
    let mut body = shield_core::writer::example_body();
    body.action_names[1] = "go\u{1b}[2J".into();
    let bytes = body
        .to_bytes(shield_core::writer::Provenance::default())
        .expect("the table encodes");
    let path = tmp("ansi.bin");
    std::fs::write(&path, &bytes).unwrap();
    let o = shieldc(&["inspect", &path.to_string_lossy()]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        !out.contains('\u{1b}'),
        "a raw escape reached the terminal: {out:?}"
    );
    assert!(out.contains("go\\u{1b}[2J"), "{out}");
}

#[test]
fn candump_time_may_not_go_back() {
    let log = "(1.000000) can0 0B4#0000000000000000\n(0.500000) can0 0B4#0000000000000000\n";
    let err = host_compiler::candump::parse("back.candump", log).unwrap_err();
    assert_eq!(err.line, 2);
    assert!(
        err.message
            .contains("time stamp goes back: 0.500000 s after 1.000000 s"),
        "{}",
        err.message
    );
    // Equal time stamps (two frames in one microsecond) are fine.
    let same = "(1.000000) can0 0B4#00\n(1.000000) can0 0B4#00\n";
    assert_eq!(
        host_compiler::candump::parse("same.candump", same)
            .unwrap()
            .len(),
        2
    );

    // End to end: `simulate` refuses the log with a span.
    let table = tmp("acc-for-log.bin");
    let o = compile_acc(&repo("examples/acc/binding.toml"), &table);
    assert!(o.status.success(), "{}", text(&o));
    let trace = std::fs::read_to_string(repo("examples/acc/trace.candump")).unwrap();
    let mut lines: Vec<&str> = trace.lines().filter(|l| l.starts_with('(')).collect();
    lines.swap(3, 10);
    let path = write("swapped.candump", &(lines.join("\n") + "\n"));
    let o = shieldc(&["simulate", &table.to_string_lossy(), "--trace", &path]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(w.contains("time stamp goes back"), "{w}");
    assert!(w.contains("swapped.candump:"), "{w}");
}

#[test]
fn no_op_options_are_warned_about() {
    let out = tmp("noop.bin");
    let o = shieldc(&[
        "compile",
        "--model",
        &repo("examples/acc/acc.prism"),
        "--formula",
        "G !collision",
        "--fallback",
        "brake,brake",
        "-o",
        &out.to_string_lossy(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains(
            "warning: --fallback names `brake` twice; only its first place in the order counts"
        ),
        "{w}"
    );
    let o = shieldc(&[
        "compile",
        "--model",
        &repo("examples/drone/drone.prism"),
        "--formula",
        "G !crash",
        "--risk",
        "1",
        "-o",
        &out.to_string_lossy(),
    ]);
    let w = words(&o);
    assert!(w.contains("warning: --risk 1 allows every action"), "{w}");
    // An option that does something draws no warning.
    let o = shieldc(&[
        "compile",
        "--model",
        &repo("examples/acc/acc.prism"),
        "--formula",
        "G !collision",
        "--fallback",
        "brake,coast",
        "-o",
        &out.to_string_lossy(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!text(&o).contains("warning:"), "{}", text(&o));
}
