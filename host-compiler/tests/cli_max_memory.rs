//! `shieldc --max-memory`: a model too large for the heap limit stops with
//! exit code 2 and a diagnostic naming the limit and the phase; the same
//! command on a small model, or without the limit, is unaffected.

use std::path::PathBuf;
use std::process::Command;

/// A random walk on an `N x N` grid: `N^2` states, four choices each.
const GRID: &str = "mdp
const int N;
module walk
  x : [0..N-1] init 0;
  y : [0..N-1] init 0;
  [e] x < N-1 -> 0.9:(x'=x+1) + 0.1:true;
  [w] x > 0   -> 0.9:(x'=x-1) + 0.1:true;
  [n] y < N-1 -> 0.9:(y'=y+1) + 0.1:true;
  [s] y > 0   -> 0.9:(y'=y-1) + 0.1:true;
endmodule
label \"corner\" = x=N-1 & y=N-1;
";

fn grid_file() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shieldc-max-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("grid.prism");
    std::fs::write(&path, GRID).expect("write the model");
    path
}

fn shieldc(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .args(args)
        .output()
        .expect("run shieldc");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn exploring_a_large_model_trips_the_memory_limit() {
    let model = grid_file();
    let model = model.to_str().expect("utf-8 temp path");
    // 10^6 states with 4 choices and up to 8 transitions each need far more
    // than 16 MiB in the explorer's tables.
    let (code, _, err) = shieldc(&[
        "explore",
        "--model",
        model,
        "--const",
        "N=1000",
        "--max-memory",
        "16MiB",
    ]);
    assert_eq!(code, Some(2), "stderr: {err}");
    assert!(err.contains("memory limit of 16.0 MiB exceeded"), "{err}");
    assert!(
        err.contains("while reading and exploring the model"),
        "{err}"
    );
    assert!(err.contains("--max-memory"), "{err}");
}

#[test]
fn compile_reports_the_phase_and_small_models_pass() {
    let model = grid_file();
    let model = model.to_str().expect("utf-8 temp path");
    let out = std::env::temp_dir().join(format!("shieldc-max-memory-{}.bin", std::process::id()));
    let out = out.to_str().expect("utf-8 temp path");
    let big = [
        "compile",
        "--model",
        model,
        "--const",
        "N=1000",
        "--formula",
        "G !corner",
        "-o",
        out,
        "--max-memory",
        "24MiB",
    ];
    let (code, _, err) = shieldc(&big);
    assert_eq!(code, Some(2), "stderr: {err}");
    assert!(
        err.contains("memory limit of 24.0 MiB exceeded while"),
        "{err}"
    );

    // A 10 x 10 grid fits easily into the same limit.
    let small = [
        "compile",
        "--model",
        model,
        "--const",
        "N=10",
        "--formula",
        "G !corner",
        "-o",
        out,
        "--max-memory",
        "24MiB",
    ];
    let (code, _, err) = shieldc(&small);
    assert_eq!(code, Some(0), "stderr: {err}");
    assert!(std::path::Path::new(out).exists());
}

#[test]
fn bad_sizes_are_rejected_by_the_argument_parser() {
    let (code, _, err) = shieldc(&["explore", "--model", "x.prism", "--max-memory", "lots"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("not a size"), "{err}");
    let (code, _, err) = shieldc(&["explore", "--model", "x.prism", "--max-memory", "10KiB"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("minimum"), "{err}");
}
