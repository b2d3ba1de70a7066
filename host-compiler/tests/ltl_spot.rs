//! Differential test against Spot: runs `tests/oracles/spot_ltl.py`, which
//! compares `shieldc monitor` with Spot's minimised monitors on 1,000
//! random formulas Spot classifies as safety (every one accepted, same
//! language by product exploration, same number of states, HOA export
//! equivalent to the formula), and checks that 1,000 random formulas Spot
//! classifies as not safety are all rejected with a lasso word that
//! violates the formula and lies in its safety closure (every prefix
//! extendable). Skips visibly when `python3` or the `spot` module is
//! missing.

use std::path::Path;
use std::process::Command;

#[test]
fn dfa_matches_spot_monitors_on_random_safety_formulas() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let script = root.join("tests/oracles/spot_ltl.py");
    let out = match Command::new("python3")
        .arg(&script)
        .args(["--shieldc", env!("CARGO_BIN_EXE_shieldc")])
        .args(["--count", "1000", "--seed", "21"])
        .args(["--liveness", "1000", "--liveness-seed", "2021"])
        .output()
    {
        Ok(out) => out,
        Err(e) => {
            println!("SKIP: cannot run python3 ({e}); the Spot differential test did not run");
            return;
        }
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    eprintln!("{stderr}");
    if stdout.contains("SKIP:") {
        return;
    }
    assert!(
        out.status.success(),
        "Spot differential test failed:\n{stdout}\n{stderr}"
    );
    // The script must really have compared formulas.
    let count_before = |marker: &str| -> usize {
        stdout
            .split(marker)
            .next()
            .and_then(|s| s.rsplit(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0)
    };
    let compared = count_before(" compiled and compared");
    assert!(
        compared >= 1000,
        "only {compared} safety formulas compared:\n{stdout}"
    );
    let rejected = count_before(" rejected with a checked lasso");
    assert!(
        rejected >= 1000,
        "only {rejected} non-safety formulas checked:\n{stdout}"
    );
}
