//! `cargo xtask fuzz [--seconds N] [TARGET...]`: runs the libFuzzer targets
//! of `fuzz/` with `cargo fuzz`, each for N seconds, from the seed corpora
//! in `fuzz/corpus/<target>` (new inputs go to a scratch corpus under
//! `target/`, so the repository's seeds stay small and reviewed).
//!
//! `cargo xtask fuzz --write-seeds` (re)writes the generated seeds of the
//! table loader, `fuzz/corpus/table_loader/format3-*.bin` ([`table_seeds`]),
//! and runs nothing; a test checks that the committed files are current.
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
    ("model_umb", 16384),
    ("model_json", 4096),
    ("binding", 4096),
    ("dbc", 8192),
    ("candump", 4096),
    ("slcan", 1024),
    ("dronecan", 2048),
    ("mavlink", 2048),
    ("drone_links", 4096),
];

/// Parses the arguments of `cargo xtask fuzz` and runs the targets.
pub fn run_cli(args: &[String]) -> Result<(), String> {
    let mut seconds = 60u64;
    let mut chosen = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--write-seeds" => return write_table_seeds(),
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

/// The directory of the table loader's seeds.
const TABLE_SEEDS: &str = "fuzz/corpus/table_loader";

/// The generated seeds of the table loader, by file name: format-3 tables
/// with each encoder form (the documentation example with its identity
/// encoder, the same with a security section, identity over two variables, dense and decision-diagram maps
/// with 2- and 4-byte entries, the on-target count tables of
/// `qemu::valuations`), each as a whole table (`NAME.bin`) and as the
/// target's second input form, a flags byte and the body behind a header
/// the target seals itself (`NAME_body.bin`). Reproducible: fixed seeds,
/// the writer of this shield-core.
pub fn table_seeds() -> Result<Vec<(String, Vec<u8>)>, String> {
    let example = shield_core::example_table();
    let secured = shield_core::writer::with_security(
        &example,
        shield_core::Security {
            version: 7,
            key_id: 0,
            product_id: 3,
        },
    )
    .map_err(|e| e.to_string())?;
    let mut tables = vec![
        ("example".to_string(), example),
        ("security".to_string(), secured),
    ];
    for (name, bytes) in crate::qemu::valuations::encoder_tables()? {
        let stem: String = name
            .split(',')
            .next()
            .unwrap_or(&name)
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        tables.push((stem, bytes));
    }
    let mut out = Vec::new();
    for (stem, bytes) in tables {
        let header = shield_core::Header::parse(&bytes).map_err(|e| e.to_string())?;
        let mut body = vec![(header.flags & 0x17) as u8];
        body.extend_from_slice(&bytes[shield_core::HEADER_LEN..]);
        out.push((format!("format3-{stem}.bin"), bytes));
        out.push((format!("format3-{stem}_body.bin"), body));
    }
    Ok(out)
}

/// Writes [`table_seeds`] into `fuzz/corpus/table_loader`, replacing the
/// generated seeds there (files named `format3-*`; others are kept).
fn write_table_seeds() -> Result<(), String> {
    let dir = repo_root().join(TABLE_SEEDS);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for entry in std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))? {
        let path = entry.map_err(|e| e.to_string())?.path();
        let generated = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("format3-"));
        if generated {
            std::fs::remove_file(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        }
    }
    let seeds = table_seeds()?;
    for (name, bytes) in &seeds {
        let path = dir.join(name);
        std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    println!(
        "fuzz: wrote {} table loader seeds to {TABLE_SEEDS}",
        seeds.len()
    );
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed seeds are what `cargo xtask fuzz --write-seeds`
    /// writes, and none is larger than the target's `-max_len`.
    #[test]
    fn table_loader_seeds_are_current() {
        let dir = repo_root().join(TABLE_SEEDS);
        let max_len = TARGETS
            .iter()
            .find(|t| t.0 == "table_loader")
            .map(|t| t.1)
            .unwrap();
        let seeds = table_seeds().unwrap();
        assert!(seeds.len() >= 10);
        for (name, bytes) in &seeds {
            assert!(bytes.len() <= max_len, "{name}: {} B", bytes.len());
            let on_disk = std::fs::read(dir.join(name)).unwrap_or_default();
            assert!(
                on_disk == *bytes,
                "{TABLE_SEEDS}/{name} is missing or stale: run `cargo xtask fuzz --write-seeds`"
            );
        }
        // Every whole-table seed loads.
        for (name, bytes) in seeds.iter().filter(|(n, _)| !n.ends_with("_body.bin")) {
            shield_core::Table::from_bytes(bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}
