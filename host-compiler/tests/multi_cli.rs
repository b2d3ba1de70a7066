//! `shieldc multi compile` / `check` end to end on the coordination example.

mod cli_support;

use std::path::PathBuf;

const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../examples/coordination/coordination.json"
);

/// Exit code and output text of `shieldc args`.
fn shieldc(args: &[&str]) -> (i32, String) {
    let out = cli_support::shieldc(args);
    (out.status.code().unwrap_or(-1), cli_support::text(&out))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shieldc-multi-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn compile_then_check() {
    let dir = tmp("ok");
    let d = dir.to_str().unwrap();
    let (code, out) = shieldc(&[
        "multi",
        "compile",
        MODEL,
        "--avoid",
        "crash",
        "-o",
        d,
        "--centralised",
    ]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("unsound factorisation (refused): 1"), "{out}");
    for f in ["A.shield", "B.shield", "coalition.shield"] {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        shield_core::Table::from_bytes(&bytes).unwrap();
    }
    let (code, out) = shieldc(&["multi", "check", MODEL, "--avoid", "crash", "--tables", d]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("certificate holds: 3 cells"), "{out}");
    let central = dir.join("coalition.shield");
    let (code, out) = shieldc(&[
        "multi",
        "check",
        MODEL,
        "--avoid",
        "crash",
        "--centralised",
        central.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}");
    // B's table swapped for A's: the names do not match.
    std::fs::copy(dir.join("A.shield"), dir.join("B.shield")).unwrap();
    let (code, out) = shieldc(&["multi", "check", MODEL, "--avoid", "crash", "--tables", d]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("expected `B`"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_lone_agent_has_no_safe_start_and_bad_input_is_reported() {
    let dir = tmp("lone");
    let d = dir.to_str().unwrap();
    let (code, out) = shieldc(&[
        "multi",
        "compile",
        MODEL,
        "--coalition",
        "A",
        "--avoid",
        "crash",
        "-o",
        d,
    ]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("no safe initial state"), "{out}");
    let (code, out) = shieldc(&[
        "multi",
        "compile",
        MODEL,
        "--coalition",
        "Z",
        "--avoid",
        "crash",
        "-o",
        d,
    ]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("`Z` is not an agent"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}
