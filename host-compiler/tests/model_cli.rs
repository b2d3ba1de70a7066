//! `shieldc explore` prints the specified JSON summary and reports bad
//! input with exit code 2 and a located diagnostic.

use std::process::Command;

fn shieldc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shieldc"))
}

fn data(name: &str) -> String {
    format!("{}/tests/data/models/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn explore_json_summary() {
    let out = shieldc()
        .args([
            "explore",
            "--model",
            &data("features.prism"),
            "--const",
            "N=3",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8(out.stdout).unwrap().trim(),
        r#"{"states":512,"choices":800,"transitions":1440,"initial":[0,1],"labels":{"init":2,"deadlock":0,"full":32,"flipped":384}}"#
    );
    let v: serde_json::Value = serde_json::from_slice(
        &shieldc()
            .args(["explore", "--model", &data("die.storm.drn"), "--json"])
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    assert_eq!(v["states"], 13);
    assert_eq!(v["transitions"], 20);
    assert_eq!(v["labels"]["six"], 1);
}

#[test]
fn explore_reports_errors_with_location() {
    let out = shieldc()
        .args(["explore", "--model", &data("features.prism"), "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("constant `N` has no value"), "{err}");
    assert!(err.contains("features.prism:7:1"), "{err}");

    let out = shieldc()
        .args([
            "explore",
            "--model",
            &data("features.prism"),
            "--const",
            "N=3",
            "--max-states",
            "100",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("more than 100 states"));
}

#[test]
fn fix_deadlocks_flag() {
    let dir = std::env::temp_dir().join(format!("shieldc-explore-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("dead.prism");
    std::fs::write(
        &file,
        "mdp\nmodule m\n  x : [0..2];\n  [go] x<2 -> (x'=x+1);\nendmodule\n",
    )
    .unwrap();
    let file = file.to_str().unwrap();
    let out = shieldc()
        .args(["explore", "--model", file, "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("deadlock"));
    let out = shieldc()
        .args(["explore", "--model", file, "--json", "--fix-deadlocks"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8(out.stdout).unwrap().trim(),
        r#"{"states":3,"choices":3,"transitions":3,"initial":[0],"labels":{"init":1,"deadlock":1}}"#
    );
    let _ = std::fs::remove_dir_all(&dir);
}
