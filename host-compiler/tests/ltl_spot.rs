//! Differential test against Spot: runs `tests/oracles/spot_ltl.py`, which
//! compares `shieldc monitor` with Spot's minimised monitors on random
//! safety formulas (same language by product exploration, same number of
//! states, HOA export equivalent to the formula). Skips visibly when
//! `python3` or the `spot` module is missing.

use std::path::Path;
use std::process::Command;

#[test]
fn dfa_matches_spot_monitors_on_random_safety_formulas() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let script = root.join("tests/oracles/spot_ltl.py");
    let out = match Command::new("python3")
        .arg(&script)
        .args(["--shieldc", env!("CARGO_BIN_EXE_shieldc")])
        .args(["--count", "300", "--seed", "1"])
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
    let compared: usize = stdout
        .split(" compiled and compared")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(
        compared >= 250,
        "only {compared} formulas compared:\n{stdout}"
    );
}
