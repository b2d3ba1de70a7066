//! `cargo xtask python`: the Python package (`python/`, import name
//! `shield`) built as a wheel into a venv and tested with pytest.
//!
//! Steps: `cargo fmt --check` and `cargo clippy -D warnings` on the
//! `python/` crate (it is not a member of the main workspace: a PyO3
//! extension module cannot be linked into workspace test binaries); the
//! `shield-core` replay helper (`shield-core/examples/replay.rs`, the Rust
//! reference of the equivalence tests) and `shieldc` (the tables of
//! `shield.compile` must be its bytes); a venv in `target/python-venv` with
//! maturin, pytest, numpy, gymnasium and pettingzoo from PyPI; `maturin
//! build` (dev profile, decision path optimised) and `pip install` of the wheel; pytest on
//! `python/tests`. Without `python3` or its `venv` module the stage prints
//! `SKIP:` and passes.

use std::path::{Path, PathBuf};

use crate::util::{cargo, command_exists, repo_root, run, Cmd};

/// The PyPI packages of the test venv.
const PACKAGES: &[&str] = &[
    "maturin>=1.7,<2",
    "pytest",
    "numpy",
    "gymnasium",
    "pettingzoo",
];

/// Runs the stage.
pub fn run_stage() -> Result<(), String> {
    let root = repo_root();
    let manifest = root.join("python").join("Cargo.toml");
    // Cargo reads `python/.cargo/config.toml` (the shared target
    // directory) only when run from `python/`.
    let dir = root.join("python");
    run(cargo()
        .args(["fmt", "--check", "--manifest-path"])
        .arg_path(&manifest)
        .dir(dir.as_path()))?;
    run(cargo()
        .args(["clippy", "--all-targets", "--manifest-path"])
        .arg_path(&manifest)
        .args(["--", "-D", "warnings"])
        .dir(dir.as_path()))?;
    let python = std::env::var("SHIELD_PYTHON").unwrap_or_else(|_| "python3".into());
    if !command_exists(&python) && !Path::new(&python).is_file() {
        println!("SKIP: python: `{python}` not found; the Python package is not tested");
        return Ok(());
    }
    let venv = root.join("target").join("python-venv");
    let bin = venv.join("bin");
    if !bin.join("python").is_file() {
        let ok = Cmd::new(&python)
            .args(["-m", "venv"])
            .arg_path(&venv)
            .status_ok();
        if !ok {
            println!(
                "SKIP: python: `{python} -m venv` failed (no venv module?); the Python package is not tested"
            );
            return Ok(());
        }
    }
    let vpython = bin.join("python");
    let vpython = vpython.to_str().ok_or("non-UTF-8 venv path")?;
    run(Cmd::new(vpython)
        .args(["-m", "pip", "install", "--quiet", "--upgrade"])
        .args(PACKAGES.iter().copied()))?;
    run(cargo().args(["build", "-p", "shield-core", "--example", "replay"]))?;
    run(cargo().args(["build", "-p", "host-compiler", "--bin", "shieldc"]))?;
    // Where cargo put them: `CARGO_TARGET_DIR` when set (a CI runner's
    // shared cache), not necessarily the checkout's `target/`.
    let debug = crate::bench::target_dir().join("debug");
    let shieldc = debug.join("shieldc");
    let replay = debug.join("examples").join("replay");
    let wheels = root.join("target").join("python-wheels");
    // Only the wheel built now is installed.
    let _ = std::fs::remove_dir_all(&wheels);
    run(
        Cmd::new(bin.join("maturin").to_str().ok_or("non-UTF-8 venv path")?)
            // The dev profile with the decision path optimised
            // (python/Cargo.toml), in the workspace's target directory.
            .args(["build", "--manifest-path"])
            .arg_path(&manifest)
            .args(["--interpreter", vpython, "--out"])
            .arg_path(&wheels)
            .dir(dir.as_path()),
    )?;
    let wheel = only_wheel(&wheels)?;
    run(Cmd::new(vpython)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--force-reinstall",
            "--no-deps",
        ])
        .arg_path(&wheel))?;
    // pytest prints its summary line (`N passed ...`) itself.
    run(Cmd::new(vpython)
        .args(["-m", "pytest", "-q", "-rs"])
        .arg_path(&root.join("python").join("tests"))
        .env("SHIELD_REPLAY", &replay)
        .env("SHIELD_SHIELDC", &shieldc)
        .env("SHIELD_REPO", &root)
        .dir(root.as_path()))
}

/// The one wheel in `dir`.
fn only_wheel(dir: &Path) -> Result<PathBuf, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let wheels: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "whl"))
        .collect();
    match wheels.as_slice() {
        [one] => Ok(one.clone()),
        _ => Err(format!(
            "expected one wheel in {}, found {}",
            dir.display(),
            wheels.len()
        )),
    }
}
