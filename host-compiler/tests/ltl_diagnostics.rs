//! Bad input gives a diagnostic with a span, never a panic; and the
//! `shieldc monitor` command line reports them as miette reports.

use std::process::Command;

use host_compiler::ltl::{self, LtlError};
use miette::Diagnostic;

/// The first labelled span of `e` as `(offset, length)`.
fn span(e: &LtlError) -> (usize, usize) {
    let l = e
        .labels()
        .and_then(|mut l| l.next())
        .expect("a labelled span");
    (l.offset(), l.len())
}

#[test]
fn each_kind_of_bad_input_has_its_diagnostic() {
    let cases: &[(&str, &str, (usize, usize))] = &[
        ("", "ltl::empty", (0, 0)),
        ("a & # b", "ltl::unknown_token", (4, 1)),
        ("a {b}", "ltl::unknown_token", (2, 1)),
        ("(a & b", "ltl::unclosed_paren", (0, 1)),
        ("a & b)", "ltl::unmatched_paren", (5, 1)),
        ("a &", "ltl::unexpected", (3, 0)),
        ("G[5,2] a", "ltl::interval", (1, 5)),
        ("\"speed", "ltl::unterminated_string", (0, 6)),
        ("F a", "ltl::not_safety", (0, 1)),
        ("G(req -> F grant)", "ltl::not_safety", (9, 1)),
        ("a U b", "ltl::not_safety", (2, 1)),
        ("G F a", "ltl::not_safety", (2, 1)),
        ("!G a", "ltl::not_safety", (1, 1)),
        ("O(X a)", "ltl::future_in_past", (2, 1)),
    ];
    for &(f, code, at) in cases {
        let e = ltl::compile(f).expect_err(f);
        assert_eq!(
            e.code().map(|c| c.to_string()).as_deref(),
            Some(code),
            "{f}: {e:?}"
        );
        assert_eq!(span(&e), at, "{f}");
    }
}

#[test]
fn absurd_nesting_is_an_error_not_a_stack_overflow() {
    let deep_x = format!("{}a", "X ".repeat(100_000));
    assert!(matches!(
        ltl::compile(&deep_x),
        Err(LtlError::TooDeep { .. })
    ));
    let deep_paren = format!("{}a{}", "(".repeat(100_000), ")".repeat(100_000));
    assert!(matches!(
        ltl::compile(&deep_paren),
        Err(LtlError::TooDeep { .. })
    ));
    let deep_until = format!("{}a", "a U ".repeat(100_000));
    assert!(matches!(
        ltl::compile(&deep_until),
        Err(LtlError::TooDeep { .. })
    ));
    // The bounded form of a long chain is fine.
    let d = ltl::compile("X[1000] a").unwrap();
    assert_eq!(d.num_states, 1003);
}

#[test]
fn liveness_errors_explain_and_suggest_a_bounded_form() {
    let e = ltl::compile("G(obstacle -> F brake)").unwrap_err();
    let help = e.help().unwrap().to_string();
    assert!(help.contains("F[0,n]"), "{help}");
    // The diagnostic names a violating word no finite prefix of which is bad.
    let msg = e.to_string();
    assert!(
        msg.contains("not a safety formula") && msg.contains("^ω"),
        "{msg}"
    );
    let e = ltl::compile("a U b").unwrap_err();
    assert!(e.help().unwrap().to_string().contains("U[0,n]"));
}

#[test]
fn too_many_propositions_is_an_error() {
    let f = (0..65)
        .map(|i| format!("p{i:02}"))
        .collect::<Vec<_>>()
        .join(" & ");
    let e = ltl::compile(&f).unwrap_err();
    assert!(matches!(e, LtlError::TooManyAps { .. }));
    assert_eq!(span(&e).0, f.find("p64").unwrap());
}

#[test]
fn random_garbage_never_panics() {
    let alphabet: Vec<char> = "ab()!&|-><=XGFUWRMYOHS[],.01 \"x^~".chars().collect();
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..3000 {
        let len = (seed % 24) as usize;
        let s: String = (0..len)
            .map(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                alphabet[(seed % alphabet.len() as u64) as usize]
            })
            .collect();
        let _ = ltl::compile(&s);
    }
}

fn shieldc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run shieldc")
}

#[test]
fn cli_reports_errors_with_the_formula_and_exit_code_2() {
    let out = shieldc(&["monitor", "G(req -> F grant)"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not_safety"), "{err}");
    assert!(err.contains("G(req -> F grant)"), "{err}");
    assert!(err.contains("F[0,n]"), "{err}");
    let out = shieldc(&["monitor", "(a & b"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn cli_exports_json_hoa_and_dot() {
    let out = shieldc(&["monitor", "G(b -> X a)", "--format", "json", "--quiet"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["aps"], serde_json::json!(["a", "b"]));
    assert_eq!(v["states"], 3);
    assert_eq!(v["initial"], 0);
    let delta = v["delta"].as_array().unwrap();
    // From the initial state: b (letter 2 or 3) arms the obligation.
    let init = v["initial"].as_u64().unwrap() as usize;
    let armed = delta[init][2].as_u64().unwrap() as usize;
    assert_ne!(armed, init);
    // Armed: a missing (letter 0) is bad, and bad is absorbing.
    let bad = delta[armed][0].as_u64().unwrap();
    assert_eq!(v["bad"], serde_json::json!([bad]));
    assert!(delta[bad as usize]
        .as_array()
        .unwrap()
        .iter()
        .all(|t| t.as_u64() == Some(bad)));

    let out = shieldc(&["monitor", "G(b -> X a)", "--format", "hoa"]);
    assert!(out.status.success());
    let hoa = String::from_utf8_lossy(&out.stdout);
    assert!(hoa.starts_with("HOA: v1") && hoa.contains("--END--"));
    let stats = String::from_utf8_lossy(&out.stderr);
    assert!(
        stats.contains("3 states") && stats.contains("letter classes"),
        "{stats}"
    );

    let out = shieldc(&["monitor", "G(b -> X a)", "--format", "dot", "--quiet"]);
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("digraph"));
}
