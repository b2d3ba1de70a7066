//! Replays a sequence of shield calls through `shield_core` and prints
//! every result: the reference the Python package's tests compare against
//! (`python/tests/test_equivalence.py`).
//!
//! Usage: `replay TABLE OPS`, where OPS has one call per line:
//! `o S` (observe state S), `a` (allowed), `f P` (filter proposal P),
//! `v` (verdict), `r` (reset), `m 0|1` (enforce / monitor-only). Output:
//! one line per call: `o DFA_STATE`, `a BITS`, `f ACTION INTERVENED
//! VERDICT`, `v VERDICT`, `r`, `m`. Verdicts are `safe`, `violated`,
//! `out-of-model`. S and P are signed; values outside `u32` are mapped to
//! `u32::MAX` (an unknown state, not an action), as the Python binding
//! documents.

use std::process::ExitCode;

use shield_core::{Mode, Shield, Table, Verdict};

fn verdict(v: Verdict) -> &'static str {
    match v {
        Verdict::Safe => "safe",
        Verdict::Violated => "violated",
        _ => "out-of-model",
    }
}

fn arg(parts: &[&str]) -> Result<u32, String> {
    let text = parts.get(1).ok_or("missing argument")?;
    let v: i64 = text.parse().map_err(|e| format!("`{text}`: {e}"))?;
    Ok(u32::try_from(v).unwrap_or(u32::MAX))
}

fn run(table_path: &str, ops_path: &str) -> Result<String, String> {
    let bytes = std::fs::read(table_path).map_err(|e| format!("{table_path}: {e}"))?;
    let ops = std::fs::read_to_string(ops_path).map_err(|e| format!("{ops_path}: {e}"))?;
    let table = Table::from_bytes(&bytes).map_err(|e| format!("{table_path}: {e}"))?;
    let mut shield = Shield::new(&table);
    let mut out = String::new();
    for (n, line) in ops.lines().enumerate() {
        let parts: Vec<&str> = line.split_whitespace().collect();
        let at = |e: String| format!("{ops_path}:{}: {e}", n + 1);
        let text = match parts.first().copied() {
            None => continue,
            Some("o") => {
                shield.observe(arg(&parts).map_err(at)?);
                format!("o {}", shield.dfa_state())
            }
            Some("a") => format!("a {}", shield.allowed().bits()),
            Some("f") => {
                let d = shield.filter(arg(&parts).map_err(at)?);
                format!(
                    "f {} {} {}",
                    d.action,
                    d.intervened as u8,
                    verdict(d.verdict())
                )
            }
            Some("v") => format!("v {}", verdict(shield.verdict())),
            Some("r") => {
                shield.reset();
                "r".to_string()
            }
            Some("m") => {
                let monitor = arg(&parts).map_err(at)? == 1;
                shield.set_mode(if monitor {
                    Mode::MonitorOnly
                } else {
                    Mode::Enforce
                });
                "m".to_string()
            }
            Some(other) => return Err(at(format!("unknown call `{other}`"))),
        };
        out.push_str(&text);
        out.push('\n');
    }
    Ok(out)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        eprintln!("usage: replay TABLE OPS");
        return ExitCode::from(2);
    }
    match run(&args[1], &args[2]) {
        Ok(out) => {
            print!("{out}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("replay: {e}");
            ExitCode::from(1)
        }
    }
}
