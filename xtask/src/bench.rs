//! `cargo xtask bench`: runs the criterion benchmarks and writes
//! `docs/benchmarks.md`.
//!
//! The page has two parts: a generated table of this run's criterion
//! medians (read from `target/criterion/**/new/estimates.json`, so it is
//! exactly what was measured, with the command), and the curated sections
//! in `docs/benchmarks/*.md`, which hold the analysis, ratios against Storm
//! and MASA-Safe-RL, and instruction counts, each with its own command.
//! Machines here are shared and noisy: compare ratios within one run and
//! quote medians.
//!
//! `cargo xtask bench compare` (also part of a plain `cargo xtask bench`)
//! runs `xtask/scripts/compare.py`: shieldc against Storm (stormpy) and
//! MASA-Safe-RL on the same models, each as a ratio measured in one run,
//! written to `docs/benchmarks/compare.md`. It is skipped visibly when
//! Python, stormpy or MASA-Safe-RL is missing.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::util::{cargo, command_exists, repo_root, run, Cmd};

/// The criterion benchmarks: (package, bench target).
const BENCHES: [(&str, &str); 6] = [
    ("host-compiler", "dfa"),
    ("host-compiler", "explore"),
    ("host-compiler", "read"),
    ("host-compiler", "synth"),
    ("host-compiler", "quant"),
    ("shield-core", "step"),
];

/// The pseudo-benchmark that writes the exact table sizes.
const TABLE_SIZE: &str = "table-size";

/// The pseudo-benchmark that runs the drone learning experiment
/// (`host-compiler/examples/learning.rs`, release mode), which writes
/// `docs/benchmarks/learning.md` and `docs/learning.svg`. Run only when
/// named.
const LEARN: &str = "learn";

/// The pseudo-benchmark that runs the comparison script.
const COMPARE: &str = "compare";

/// The comparison script, relative to the repository root.
const COMPARE_SCRIPT: &str = "xtask/scripts/compare.py";

/// The section it writes, relative to the repository root.
const COMPARE_PAGE: &str = "docs/benchmarks/compare.md";

/// Runs per tool and model in the comparison (medians are reported).
const COMPARE_RUNS: &str = "5";

/// Runs the benchmarks (all, or those named; `table-size` writes the exact
/// table sizes, `compare` is the comparison against Storm and
/// MASA-Safe-RL, `learn` the drone learning experiment, only when named)
/// and regenerates the page.
pub fn run_cli(args: &[String]) -> Result<(), String> {
    let chosen: Vec<&str> = if args.is_empty() {
        BENCHES
            .iter()
            .map(|(_, bench)| *bench)
            .chain([TABLE_SIZE, COMPARE])
            .collect()
    } else {
        args.iter().map(String::as_str).collect()
    };
    for bench in &chosen {
        match *bench {
            COMPARE => compare()?,
            LEARN => run(cargo().args([
                "run",
                "--release",
                "-p",
                "host-compiler",
                "--example",
                "learning",
            ]))?,
            TABLE_SIZE => crate::tablesize::run_cli()?,
            name => {
                let Some((package, _)) = BENCHES.iter().find(|(_, b)| *b == name) else {
                    let known: Vec<&str> = BENCHES.iter().map(|(_, b)| *b).collect();
                    return Err(format!(
                        "unknown benchmark `{name}`; known: {}, {TABLE_SIZE}, {COMPARE}, {LEARN}",
                        known.join(", ")
                    ));
                };
                run(cargo().args(["bench", "-p", package, "--bench", name]))?;
            }
        }
    }
    write_page()
}

/// The cargo target directory (`CARGO_TARGET_DIR` or `target/`).
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("target"))
}

/// Builds a release `shieldc` and returns its path.
pub fn release_shieldc() -> Result<PathBuf, String> {
    run(cargo().args([
        "build",
        "--release",
        "-p",
        "host-compiler",
        "--bin",
        "shieldc",
    ]))?;
    Ok(target_dir().join("release").join("shieldc"))
}

/// Builds a release `shieldc` and runs the comparison script with it.
fn compare() -> Result<(), String> {
    if !command_exists("python3") {
        println!("SKIP: bench compare: python3 not found; {COMPARE_PAGE} left unchanged");
        return Ok(());
    }
    let shieldc = release_shieldc()?;
    run(Cmd::new("python3")
        .args([
            COMPARE_SCRIPT,
            "--runs",
            COMPARE_RUNS,
            "--out",
            COMPARE_PAGE,
            "--from-xtask",
        ])
        .args(["--shieldc"])
        .arg_path(&shieldc))
}

/// One criterion result: benchmark id and median in nanoseconds.
struct Estimate {
    id: String,
    median_ns: f64,
}

fn collect(dir: &Path, out: &mut Vec<Estimate>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n == "new") {
                if let Some(e) = read_estimate(&path) {
                    out.push(e);
                }
            } else if path
                .file_name()
                .is_some_and(|n| n != "report" && n != "base")
            {
                collect(&path, out);
            }
        }
    }
}

/// Reads `new/estimates.json` (median point estimate) and `new/benchmark.json` (full id).
fn read_estimate(new_dir: &Path) -> Option<Estimate> {
    let estimates = std::fs::read_to_string(new_dir.join("estimates.json")).ok()?;
    let median_ns = json_number_after(&estimates, "\"median\"", "\"point_estimate\"")?;
    let id = std::fs::read_to_string(new_dir.join("benchmark.json"))
        .ok()
        .and_then(|b| json_string_after(&b, "\"full_id\""))
        .unwrap_or_else(|| {
            new_dir
                .parent()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        });
    Some(Estimate { id, median_ns })
}

/// The number after `key` that follows `section` (criterion's JSON is flat
/// enough that this needs no JSON parser in the task runner).
fn json_number_after(text: &str, section: &str, key: &str) -> Option<f64> {
    let rest = &text[text.find(section)?..];
    let rest = &rest[rest.find(key)? + key.len()..];
    let rest = rest.trim_start_matches([':', ' ']);
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    rest[..end].trim().parse().ok()
}

fn json_string_after(text: &str, key: &str) -> Option<String> {
    let rest = &text[text.find(key)? + key.len()..];
    let start = rest.find('"')? + 1;
    let end = start + rest[start..].find('"')?;
    Some(rest[start..end].to_string())
}

fn human(ns: f64) -> String {
    if ns >= 1e9 {
        format!("{:.3} s", ns / 1e9)
    } else if ns >= 1e6 {
        format!("{:.2} ms", ns / 1e6)
    } else if ns >= 1e3 {
        format!("{:.2} µs", ns / 1e3)
    } else {
        format!("{ns:.1} ns")
    }
}

/// The per-area page of `docs/benchmarks/` a criterion benchmark id
/// belongs to.
fn area_of(id: &str) -> &'static str {
    const AREAS: [(&str, &str); 11] = [
        ("read/", "read.md"),
        ("G(", "ltl.md"),
        ("n invariants", "ltl.md"),
        ("n next-invariants", "ltl.md"),
        ("compile/", "explore.md"),
        ("explore/", "explore.md"),
        ("end_to_end/", "synth.md"),
        ("quant/", "synth.md"),
        ("winning_region", "synth.md"),
        ("shield_step/", "runtime.md"),
        ("table_load/", "runtime.md"),
    ];
    AREAS
        .iter()
        .find(|(prefix, _)| id.starts_with(prefix))
        .map_or("synth.md", |(_, page)| page)
}

/// The mark of a median kept from an earlier run on a page regenerated
/// with fresh results for other benchmarks.
const EARLIER: &str = " (earlier run)";

/// The median rows of the page as it stands (`| `id` | median |`), kept
/// when no criterion results are at hand, so that regenerating the page
/// without running the benchmarks loses nothing.
fn previous_medians(page: &str) -> Vec<(String, String)> {
    // Only the first table of the page holds criterion medians.
    page.lines()
        .skip_while(|l| !l.starts_with("| `"))
        .take_while(|l| l.starts_with("| `"))
        .filter_map(|l| {
            let l = l.strip_prefix("| `")?;
            let (id, rest) = l.split_once("` | ")?;
            let median = rest.split(" | ").next()?.trim_end_matches(" |").trim();
            Some((id.to_string(), median.to_string()))
        })
        .collect()
}

/// Regenerates `docs/benchmarks.md`: one page of criterion medians, each
/// linked to the per-area page of `docs/benchmarks/` that says what it
/// measures, and the list of those pages (their text is written once,
/// there, never pasted here).
pub fn write_page() -> Result<(), String> {
    let root = repo_root();
    let out = root.join("docs/benchmarks.md");
    let mut estimates = Vec::new();
    let criterion_dir = target_dir().join("criterion");
    collect(&criterion_dir, &mut estimates);
    let mut rows: Vec<(String, String)> = estimates
        .iter()
        .map(|e| (e.id.clone(), human(e.median_ns)))
        .collect();
    let fresh = !rows.is_empty();
    // Benchmarks not run this time keep their last median, marked as such.
    let previous = previous_medians(&std::fs::read_to_string(&out).unwrap_or_default());
    for (id, median) in previous {
        if !rows.iter().any(|(r, _)| *r == id) {
            let median = median.trim_end_matches(EARLIER).to_string();
            rows.push((
                id,
                if fresh {
                    format!("{median}{EARLIER}")
                } else {
                    median
                },
            ));
        }
    }
    rows.sort();
    let mut page = String::new();
    page.push_str("# Benchmarks\n\n");
    page.push_str(
        "Criterion medians from `cargo xtask bench` on a shared 2-core machine: compare \
         ratios within one run, not absolute numbers across runs. Each benchmark links to the \
         page that says what it measures, with its command; instruction counts of the \
         runtime (exact, from QEMU traces) are on the runtime page. A median marked \
         \"(earlier run)\" is from the last run of that benchmark, not this one.\n\n",
    );
    if !fresh && !rows.is_empty() {
        page.push_str(
            "_These medians are from the last run recorded here (no criterion results were \
             at hand when the page was regenerated)._\n\n",
        );
    }
    if rows.is_empty() {
        page.push_str("_No criterion results found: run `cargo xtask bench`._\n\n");
    } else {
        page.push_str("| benchmark | median | page |\n|---|---:|---|\n");
        for (id, median) in &rows {
            let area = area_of(id);
            let _ = writeln!(
                page,
                "| `{id}` | {median} | [{}](benchmarks/{area}) |",
                area.trim_end_matches(".md")
            );
        }
        page.push('\n');
    }
    page.push_str("## Pages\n\n");
    let sections_dir = root.join("docs/benchmarks");
    let mut sections: Vec<PathBuf> = std::fs::read_dir(&sections_dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    sections.sort();
    for path in sections
        .iter()
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
    {
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        let title = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# "))
            .unwrap_or("");
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let _ = writeln!(page, "- [{title}](benchmarks/{name})");
    }
    std::fs::write(&out, page).map_err(|e| e.to_string())?;
    println!(
        "bench: wrote {} ({} criterion results{})",
        out.display(),
        rows.len(),
        if fresh { "" } else { ", kept from the page" }
    );
    Ok(())
}
