//! `cargo xtask readme`: runs every command the README and the examples'
//! READMEs show, as written, from the repository root.
//!
//! The commands are taken from the files themselves: every line of every
//! ```` ```sh ```` block of `README.md` and `examples/*/README.md`, with
//! `\` continuation lines joined; blank lines and `#` comment lines (the
//! expected output the READMEs show) are not commands. Each runs with
//! `bash -eo pipefail -c` in the repository root and must exit with 0.
//!
//! Two documented adjustments:
//! * `cargo run [-q] [--release] [-p host-compiler] --bin shieldc --` is
//!   replaced by the release `shieldc` this stage builds once
//!   (`target/release/shieldc`, or under `CARGO_TARGET_DIR`), so that the commands do not each start a
//!   cargo build (the debug and release builds give the same results);
//! * a command that carries the marker [`SKIP_MARKER`] in a trailing
//!   comment (`cargo xtask ci`, which runs this stage; `cargo install`,
//!   which changes `~/.cargo/bin`) is not run, and the stage lists it with
//!   the reason given after the marker.
//!
//! Every command runs even after a failure; the stage then fails and names
//! each failing command with the end of its output.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use crate::util::{cargo, repo_root, run};

/// The marker of a command this stage does not run, followed by the reason
/// and `)`: `cargo xtask ci   # (not run by cargo xtask readme: it runs it)`.
pub const SKIP_MARKER: &str = "# (not run by cargo xtask readme:";

/// One command of a README.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Shown {
    /// The file, relative to the repository root.
    pub file: String,
    /// The 1-based line where the command starts.
    pub line: usize,
    /// The command as written (continuations joined with a space).
    pub text: String,
    /// Why it is not run, for a command with [`SKIP_MARKER`].
    pub skip: Option<String>,
}

/// The READMEs whose commands run: the top-level one, then each example's
/// in name order.
fn readmes(root: &Path) -> Result<Vec<PathBuf>, String> {
    let mut files = vec![root.join("README.md")];
    let examples = root.join("examples");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&examples)
        .map_err(|e| format!("{}: {e}", examples.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("README.md").is_file())
        .collect();
    dirs.sort();
    files.extend(dirs.into_iter().map(|d| d.join("README.md")));
    Ok(files)
}

/// The commands of the `sh` blocks of one Markdown text.
pub fn extract(file: &str, text: &str) -> Vec<Shown> {
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut in_other = false;
    let mut pending: Option<(usize, String)> = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(lang) = line.strip_prefix("```") {
            if in_sh || in_other {
                in_sh = false;
                in_other = false;
                pending = None;
            } else if lang.trim() == "sh" {
                in_sh = true;
            } else {
                in_other = true;
            }
            continue;
        }
        if !in_sh {
            continue;
        }
        let (start, mut text) = match pending.take() {
            Some((start, so_far)) => (start, so_far + " " + line),
            None if line.is_empty() || line.starts_with('#') => continue,
            None => (i + 1, line.to_string()),
        };
        if text.ends_with('\\') {
            text.pop();
            pending = Some((start, text.trim_end().to_string()));
            continue;
        }
        let skip = text.find(SKIP_MARKER).map(|at| {
            let reason = text[at + SKIP_MARKER.len()..].trim();
            reason.trim_end_matches(')').trim().to_string()
        });
        out.push(Shown {
            file: file.to_string(),
            line: start,
            text,
            skip,
        });
    }
    out
}

/// `text` with a leading `cargo run ... --bin shieldc --` replaced by
/// `shieldc` (a path), when the flags before `--bin` are only `-q`,
/// `--quiet`, `--release` and `-p host-compiler`.
pub fn with_built_shieldc(text: &str, shieldc: &str) -> String {
    let Some(rest) = text.strip_prefix("cargo run ") else {
        return text.to_string();
    };
    let Some((flags, after)) = rest.split_once("--bin shieldc --") else {
        return text.to_string();
    };
    let words: Vec<&str> = flags.split_whitespace().collect();
    let mut k = 0;
    while k < words.len() {
        match words[k] {
            "-q" | "--quiet" | "--release" => k += 1,
            "-p" if words.get(k + 1) == Some(&"host-compiler") => k += 2,
            _ => return text.to_string(),
        }
    }
    format!("{shieldc}{after}")
}

/// Runs every command of the READMEs.
pub fn run_all() -> Result<(), String> {
    let root = repo_root();
    let mut shown = Vec::new();
    for path in readmes(&root)? {
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let name = path
            .strip_prefix(&root)
            .unwrap_or(&path)
            .display()
            .to_string();
        shown.extend(extract(&name, &text));
    }
    if shown.is_empty() {
        return Err("no commands found in the READMEs".into());
    }
    println!("readme: building the release shieldc the commands use");
    run(cargo().args([
        "build",
        "--quiet",
        "--release",
        "-p",
        "host-compiler",
        "--bin",
        "shieldc",
    ]))?;
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let shieldc = target.join("release/shieldc").display().to_string();
    let (mut passed, mut skipped, mut failed) = (Vec::new(), Vec::new(), Vec::new());
    for s in &shown {
        let at = format!("{}:{}", s.file, s.line);
        if let Some(reason) = &s.skip {
            println!("\nreadme: SKIP {at}: {}  ({reason})", s.text);
            skipped.push(at);
            continue;
        }
        let command = with_built_shieldc(&s.text, &shieldc);
        println!("\nreadme: {at}\n$ {}", s.text);
        let started = Instant::now();
        let output = Command::new("bash")
            .args(["-eo", "pipefail", "-c", &command])
            .current_dir(&root)
            .output()
            .map_err(|e| format!("could not start bash: {e}"))?;
        let mut all = String::from_utf8_lossy(&output.stdout).into_owned();
        all.push_str(&String::from_utf8_lossy(&output.stderr));
        let tail = last_lines(&all, 12);
        if output.status.success() {
            println!(
                "readme: ok in {:.1?}; output ends:\n{tail}",
                started.elapsed()
            );
            passed.push(at);
        } else {
            println!(
                "readme: FAILED with {}; output ends:\n{tail}",
                output.status
            );
            failed.push(format!("{at}: `{}` ({}):\n{tail}", s.text, output.status));
        }
    }
    println!(
        "\nreadme: {} commands passed, {} skipped ({}), {} failed",
        passed.len(),
        skipped.len(),
        skipped.join(", "),
        failed.len()
    );
    if failed.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} README command(s) failed:\n{}",
            failed.len(),
            failed.join("\n")
        ))
    }
}

/// The last `n` lines of `text`, indented.
fn last_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..]
        .iter()
        .map(|l| format!("    {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extracts_sh_blocks_joins_continuations_and_reads_markers() {
        let md = "intro\n```sh\n# a comment\ncargo run --release --bin shieldc -- compile a \\\n    -o b\n\n\
                  cargo xtask ci   # (not run by cargo xtask readme: it runs this stage)\n```\n\
                  ```\nnot a command\n```\n```rust\nlet x = 1;\n```\n```sh\necho hi\n```\n";
        let got = extract("R.md", md);
        assert_eq!(
            got,
            [
                Shown {
                    file: "R.md".into(),
                    line: 4,
                    text: "cargo run --release --bin shieldc -- compile a -o b".into(),
                    skip: None,
                },
                Shown {
                    file: "R.md".into(),
                    line: 7,
                    text: "cargo xtask ci   # (not run by cargo xtask readme: it runs this stage)"
                        .into(),
                    skip: Some("it runs this stage".into()),
                },
                Shown {
                    file: "R.md".into(),
                    line: 16,
                    text: "echo hi".into(),
                    skip: None,
                },
            ]
        );
    }

    #[test]
    fn cargo_run_of_shieldc_becomes_the_built_binary() {
        let b = "/r/target/release/shieldc";
        assert_eq!(
            with_built_shieldc("cargo run -q --bin shieldc -- monitor 'G a'", b),
            "/r/target/release/shieldc monitor 'G a'"
        );
        assert_eq!(
            with_built_shieldc(
                "cargo run --release -p host-compiler --bin shieldc -- multi check x",
                b
            ),
            "/r/target/release/shieldc multi check x"
        );
        // Anything else runs as written.
        for other in [
            "cargo run --features x --bin shieldc -- monitor a",
            "cargo test -p host-compiler --test multi_cli",
            "cargo xtask demo",
        ] {
            assert_eq!(with_built_shieldc(other, b), other);
        }
    }

    #[test]
    fn the_readmes_have_commands_and_every_skip_has_a_reason() {
        let root = repo_root();
        let mut all = Vec::new();
        for path in readmes(&root).unwrap() {
            let text = std::fs::read_to_string(&path).unwrap();
            all.extend(extract(&path.display().to_string(), &text));
        }
        assert!(all.iter().any(|s| s.text == "cargo xtask demo"), "{all:?}");
        assert!(all.len() > 15, "{all:?}");
        for s in &all {
            if let Some(r) = &s.skip {
                assert!(
                    !r.is_empty(),
                    "{}:{} skips without a reason",
                    s.file,
                    s.line
                );
            }
        }
        // The stage must not run itself: `cargo xtask ci` is marked.
        let ci: Vec<_> = all
            .iter()
            .filter(|s| s.text.starts_with("cargo xtask ci"))
            .collect();
        assert!(
            !ci.is_empty() && ci.iter().all(|s| s.skip.is_some()),
            "{ci:?}"
        );
    }
}
