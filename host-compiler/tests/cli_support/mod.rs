//! Helpers shared by the end-to-end tests that run the `shieldc` binary.

// Each test crate uses its own subset.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `shieldc` with `args` and returns its output.
pub fn shieldc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .args(args)
        .output()
        .expect("shieldc runs")
}

/// Stdout and stderr of a run, for assertion messages and searches.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// [`text`] as one line of words: every run of whitespace one space, the
/// report's frame characters dropped and words split at a hyphen joined
/// again (diagnostics wrap their text at the terminal width).
pub fn words(o: &Output) -> String {
    text(o)
        .split_whitespace()
        .filter(|w| !matches!(*w, "│" | "·" | "|"))
        .collect::<Vec<_>>()
        .join(" ")
        .replace("- ", "-")
}

/// A path `name` in a temporary directory of this test process (`suite`
/// keeps the test crates apart).
pub fn tmp(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("{suite}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A path relative to the repository root, as a string argument.
pub fn repo(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(rel)
        .to_string_lossy()
        .into_owned()
}

/// The formula of the ACC example (`examples/acc/formula.ltl`).
pub const ACC_FORMULA: &str = "G !collision & G(close -> X brake)";

/// `shieldc compile` of the ACC example with the given binding file into
/// `out`, with the settings of `examples/acc/shield.toml` as flags.
pub fn compile_acc(binding: &str, out: &Path) -> Output {
    shieldc(&[
        "compile",
        "--model",
        &repo("examples/acc/acc.prism"),
        "--formula",
        ACC_FORMULA,
        "--fallback",
        "brake,coast,accel",
        "--fail-safe",
        "brake",
        "--binding",
        binding,
        "-o",
        &out.to_string_lossy(),
    ])
}

/// The open parameters of one QVBS parameter set (an entry of an
/// `index.json`'s `open-parameter-values`) as a `--const` value,
/// `K=4,N=2` (empty for none).
pub fn qvbs_consts(set: &serde_json::Value) -> String {
    set["values"]
        .as_array()
        .map(|vs| {
            vs.iter()
                .map(|v| format!("{}={}", v["name"].as_str().unwrap_or(""), v["value"]))
                .collect::<Vec<_>>()
                .join(",")
        })
        .unwrap_or_default()
}
