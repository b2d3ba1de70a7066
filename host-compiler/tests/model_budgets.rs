//! Budgets that bound what a hostile model can make `shieldc` build (issue
//! 24): formula expansion and synchronised choices end with exit 2 and a
//! span within seconds, before memory grows. The models are generated here
//! (the same shapes as `../shared/repro/fd24.prism` and `sync6x10.prism`,
//! which are run too when present).

mod cli_support;

use std::time::{Duration, Instant};

use cli_support::{shieldc, tmp, words as text};

const SUITE: &str = "model_budgets";

/// `formula g{i+1} = g{i} + g{i};` `depth` times: the guard `g{depth} > 0`
/// expands to `2^depth` leaves.
fn doubling_formulas(depth: u32) -> String {
    let mut m = format!(
        "mdp\nmodule m\n x : [0..3] init 0;\n [up] g{depth} > 0 -> (x'=1);\n [st] true -> true;\nendmodule\nformula g0 = x;\n"
    );
    for i in 0..depth {
        m.push_str(&format!("formula g{} = g{i} + g{i};\n", i + 1));
    }
    m
}

/// `modules` modules, each with `commands` commands on one action `a`:
/// `commands^modules` synchronised choices in every state.
fn synchronising(modules: u32, commands: u32) -> String {
    let mut m = String::from("mdp\n");
    for k in 0..modules {
        m.push_str(&format!("module m{k}\n y{k} : [0..1] init 0;\n"));
        for _ in 0..commands {
            m.push_str(&format!(" [a] true -> 0.5:(y{k}'=0) + 0.5:(y{k}'=1);\n"));
        }
        m.push_str("endmodule\n");
    }
    m
}

/// Compiles `model` under a 1 GiB memory limit and returns (exit code,
/// text, seconds); fails when the limit is what stopped it.
fn compile(model: &std::path::Path, formula: &str) -> (Option<i32>, String, Duration) {
    let out = tmp(SUITE, "t.bin");
    let t = Instant::now();
    let o = shieldc(&[
        "compile",
        "--model",
        model.to_str().unwrap(),
        "--formula",
        formula,
        "--max-states",
        "1000",
        // Under 1 GB: past it the run would end with `limits::max_memory`,
        // which every caller rules out.
        "--max-memory",
        "1GiB",
        "-o",
        out.to_str().unwrap(),
    ]);
    let all = text(&o);
    assert!(!all.contains("limits::max_memory"), "over 1 GiB: {all}");
    (o.status.code(), all, t.elapsed())
}

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let p = tmp(SUITE, name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_formula_that_doubles_24_times_is_refused_at_once_with_its_span() {
    let (code, all, took) = compile(&write("fd24.prism", &doubling_formulas(24)), "G !\"x=1\"");
    assert_eq!(code, Some(2), "{all}");
    assert!(
        all.contains("nodes once its formulas are substituted"),
        "{all}"
    );
    assert!(all.contains("g24 > 0"), "the span shows the guard: {all}");
    // A guard, not a benchmark: unbounded, this took 35 s and 4.7 GB.
    assert!(took < Duration::from_secs(10), "took {took:?}");
    // Below the budget the same shape compiles: 2^12 leaves are fine.
    let (code, all, _) = compile(&write("fd12.prism", &doubling_formulas(12)), "G !\"x=1\"");
    assert!(matches!(code, Some(0 | 1)), "{all}");
}

#[test]
fn six_modules_of_ten_synchronising_commands_are_refused_before_enumeration() {
    let (code, all, took) = compile(
        &write("sync6x10.prism", &synchronising(6, 10)),
        "G !\"y0=1\"",
    );
    assert_eq!(code, Some(2), "{all}");
    assert!(all.contains("1000000 choices for action `a`"), "{all}");
    assert!(took < Duration::from_secs(10), "took {took:?}");
    // 3 modules of 10: 1000 choices per state, built as before.
    let (code, all, _) = compile(
        &write("sync3x10.prism", &synchronising(3, 10)),
        "G !\"y0=1\"",
    );
    assert!(matches!(code, Some(0 | 1)), "{all}");
}

#[test]
fn the_shared_reproducers_end_with_exit_2() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/repro");
    for (file, formula) in [
        ("fd24.prism", "G !\"x=1\""),
        ("sync6x10.prism", "G !\"y0=1\""),
    ] {
        let path = dir.join(file);
        if !path.exists() {
            println!("SKIP: {} is absent", path.display());
            continue;
        }
        let (code, all, took) = compile(&path, formula);
        assert_eq!(code, Some(2), "{file}: {all}");
        assert!(took < Duration::from_secs(10), "{file} took {took:?}");
    }
}

/// A value that decays by a factor 1 − 10^-6 per step: a finite-horizon
/// iteration changes it for about 7·10^8 steps.
const DECAY: &str = "mdp
module m
  x : [0..1] init 0;
  [go] x=0 -> 0.999999:(x'=0) + 0.000001:(x'=1);
  [stay] x=1 -> (x'=1);
endmodule
label \"bad\" = x=1;
";

/// A chain that reaches `bad` in three steps: every value is final after
/// three steps of a finite-horizon iteration.
const CHAIN: &str = "mdp
module m
  x : [0..3] init 0;
  [go] x<3 -> 0.5:(x'=x+1) + 0.5:(x'=0);
  [stop] x<3 -> (x'=x);
  [stay] x=3 -> (x'=3);
endmodule
label \"bad\" = x=3;
";

fn solve(model: &std::path::Path, horizon: &str, extra: &[&str]) -> (Option<i32>, String, String) {
    let dump = tmp(SUITE, &format!("dump-{horizon}.jsonl"));
    let mut args = vec![
        "solve",
        "--model",
        model.to_str().unwrap(),
        "--formula",
        "G !bad",
        "--horizon",
        horizon,
        "--risk",
        "0.1",
        "--dump",
        dump.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = shieldc(&args);
    let dumped = std::fs::read_to_string(&dump).unwrap_or_default();
    (o.status.code(), text(&o), dumped)
}

#[test]
fn a_horizon_past_its_work_budget_stops_with_exit_2_and_an_estimate() {
    let model = write("decay.prism", DECAY);
    let t = Instant::now();
    let (code, out, _) = solve(&model, "1000000", &["--horizon-budget", "100000"]);
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("shieldc::horizon_budget"), "{out}");
    assert!(
        out.contains("the finite-horizon iteration stopped after")
            && out.contains("of 1000000 steps"),
        "{out}"
    );
    assert!(out.contains("they would take about"), "{out}");
    assert!(t.elapsed() < Duration::from_secs(10));
}

#[test]
fn a_horizon_whose_values_stop_changing_ends_early_with_the_same_values() {
    let model = write("chain.prism", CHAIN);
    let (code, out, short) = solve(&model, "50", &[]);
    assert_eq!(code, Some(0), "{out}");
    // 4·10^9 steps would be far past the default budget; the values are
    // final after a few steps, so the iteration stops there.
    let t = Instant::now();
    let (code, out, long) = solve(&model, "4000000000", &[]);
    assert_eq!(code, Some(0), "{out}");
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    assert!(!short.is_empty());
    assert_eq!(
        short, long,
        "the values of 50 steps and of 4·10^9 steps differ"
    );
}
