//! `cargo xtask fuzz [--seconds N] [TARGET...]`: runs the libFuzzer targets
//! of `fuzz/` with `cargo fuzz`, each for N seconds, from the seed corpora
//! in `fuzz/corpus/<target>` (new inputs go to a scratch corpus under
//! `target/`, so the repository's seeds stay small and reviewed).
//!
//! Limits: `-rss_limit_mb=2048` (no unbounded allocation), `-timeout=10`
//! (no hang), `-max_len` per target. Any crash fails the task and leaves the
//! reproducer in `fuzz/artifacts/<target>/`.

use std::path::Path;

use crate::util::{cargo, command_exists, repo_root, run, Cmd};

/// The fuzz targets and their largest input in bytes.
pub const TARGETS: &[(&str, usize)] = &[
    ("table_loader", 8192),
    ("formula", 512),
    ("model_prism", 4096),
    ("model_drn", 4096),
    ("model_json", 4096),
    ("binding", 4096),
    ("dbc", 8192),
    ("candump", 4096),
    ("slcan", 1024),
];

/// Parses the arguments of `cargo xtask fuzz` and runs the targets.
pub fn run_cli(args: &[String]) -> Result<(), String> {
    let mut seconds = 60u64;
    let mut chosen = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seconds" => {
                seconds = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or("--seconds needs a number")?;
            }
            name => chosen.push(name.to_string()),
        }
    }
    run_targets(seconds, &chosen)
}

/// Runs `chosen` targets (all when empty) for `seconds` each.
pub fn run_targets(seconds: u64, chosen: &[String]) -> Result<(), String> {
    ensure_cargo_fuzz()?;
    let root = repo_root();
    let mut summary = Vec::new();
    for &(target, max_len) in TARGETS {
        if !chosen.is_empty() && !chosen.iter().any(|c| c == target) {
            continue;
        }
        let seeds = root.join("fuzz/corpus").join(target);
        let scratch = root.join("target/fuzz-corpus").join(target);
        std::fs::create_dir_all(&scratch).map_err(|e| e.to_string())?;
        std::fs::create_dir_all(&seeds).map_err(|e| e.to_string())?;
        let log = root
            .join("target/fuzz-corpus")
            .join(format!("{target}.log"));
        let status = fuzz_cmd(&root)
            .args(["fuzz", "run", "--sanitizer", "none", target])
            .arg_path(&scratch)
            .arg_path(&seeds)
            .args([
                "--".to_string(),
                format!("-max_total_time={seconds}"),
                "-rss_limit_mb=2048".into(),
                "-timeout=10".into(),
                format!("-max_len={max_len}"),
                "-print_final_stats=1".into(),
            ])
            .run_logged(&log);
        let execs = read_execs(&log);
        summary.push((target, execs, status));
        if !status {
            return Err(format!(
                "fuzz target `{target}` found a failure; see {} and fuzz/artifacts/{target}/",
                log.display()
            ));
        }
    }
    for (target, execs, _) in &summary {
        println!("fuzz: {target:<16} {execs:>12} executions, no finding");
    }
    println!("{} passed, 0 failed", summary.len());
    Ok(())
}

/// `cargo fuzz` through the stable toolchain: `RUSTC_BOOTSTRAP=1` lets it
/// pass the `-Z` flags that libFuzzer instrumentation needs.
fn fuzz_cmd(root: &Path) -> Cmd {
    cargo().dir(root).env("RUSTC_BOOTSTRAP", "1")
}

fn ensure_cargo_fuzz() -> Result<(), String> {
    if command_exists("cargo-fuzz") {
        return Ok(());
    }
    println!("fuzz: installing cargo-fuzz (cargo install cargo-fuzz --locked)");
    run(cargo().args(["install", "cargo-fuzz", "--locked"]))
}

/// The `stat::number_of_executed_units` libFuzzer prints with `-print_final_stats=1`.
fn read_execs(log: &Path) -> u64 {
    std::fs::read_to_string(log)
        .ok()
        .and_then(|text| {
            text.lines()
                .filter_map(|l| l.strip_prefix("stat::number_of_executed_units:"))
                .next_back()
                .and_then(|v| v.trim().parse().ok())
        })
        .unwrap_or(0)
}
