//! `shieldc render`: DFA pictures and heat maps of the winning region.

use std::path::PathBuf;
use std::process::Command;

fn shieldc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shieldc"))
}

fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shieldc-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn dfa_as_dot() {
    let out = scratch("dfa.dot");
    let status = shieldc()
        .args(["render", "dfa", "G(a -> X b)", "-o"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let dot = std::fs::read_to_string(&out).unwrap();
    assert!(dot.contains("digraph"), "{dot}");
    // Three states: q0, the pending obligation, the bad sink.
    assert!(dot.matches("->").count() >= 3, "{dot}");
}

#[test]
fn minipacman_heatmap_has_one_cell_per_position() {
    let out = scratch("pac.svg");
    let model = repo().join("examples/minipacman/minipacman.prism");
    let result = shieldc()
        .args(["render", "heatmap", "--model"])
        .arg(&model)
        .args(["--formula", "G !ghost", "--x", "px", "--y", "py", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let svg = std::fs::read_to_string(&out).unwrap();
    // The background plus one rectangle per cell of the 5×5 grid.
    assert_eq!(svg.matches("<rect").count(), 1 + 25);
    // Pillar cells have no reachable state: grey.
    assert!(svg.contains("#C8C8C8"));
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(stdout.contains("5×5 cells"), "{stdout}");
}

#[test]
fn unknown_variable_is_bad_input() {
    let model = repo().join("examples/minipacman/minipacman.prism");
    let result = shieldc()
        .args(["render", "heatmap", "--model"])
        .arg(&model)
        .args(["--formula", "G !ghost", "--x", "nope", "--y", "py", "-o"])
        .arg(scratch("never.svg"))
        .output()
        .unwrap();
    assert_eq!(result.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&result.stderr).contains("no variable `nope`"));
}
