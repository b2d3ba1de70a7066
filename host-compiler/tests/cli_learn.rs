//! `shieldc learn` end to end: a skeleton and a CSV / JSON-lines trace
//! give an interval DRN that contains the empirical distribution, that
//! `solve` reads and solves robustly; bad trace lines are errors naming
//! the file and line.

mod cli_support;

use host_compiler::learn;
use host_compiler::model::{self, LoadOptions};

const SKELETON: &str = "@type: MDP
@value_type: double
@parameters

@nr_states
3
@nr_choices
3
@model
state 0 init
\taction go
\t\t0 : 0.5
\t\t1 : 0.25
\t\t2 : 0.25
state 1 bad
\taction go
\t\t1 : 1
state 2
\taction go
\t\t2 : 1
";

fn path(name: &str) -> String {
    cli_support::tmp("cli_learn", name)
        .to_string_lossy()
        .into_owned()
}

#[test]
fn learn_writes_an_interval_model_that_solve_reads() {
    let skeleton = path("skeleton.drn");
    std::fs::write(&skeleton, SKELETON).unwrap();
    // 600 steps from state 0: 400 stay, 20 to bad, 180 to the safe sink.
    let mut csv = String::from("state,action,next\n");
    for i in 0..600 {
        let next = if i < 400 {
            0
        } else if i < 420 {
            1
        } else {
            2
        };
        csv.push_str(&format!("0,go,{next}\n"));
    }
    let trace = path("trace.csv");
    std::fs::write(&trace, csv).unwrap();
    let jsonl = path("more.jsonl");
    std::fs::write(&jsonl, "{\"state\": 2, \"action\": \"go\", \"next\": 2}\n").unwrap();
    let out = path("learned.drn");
    let o = cli_support::shieldc(&[
        "learn",
        "--model",
        &skeleton,
        "--trace",
        &trace,
        "--trace",
        &jsonl,
        "--confidence",
        "0.95",
        "-o",
        &out,
        "--json",
    ]);
    assert!(o.status.success(), "{}", cli_support::text(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("a JSON summary");
    assert_eq!(summary["steps"], 601);
    assert_eq!(summary["visited_choices"], 2);
    let m = model::load(std::path::Path::new(&out), &LoadOptions::default()).unwrap();
    let iv = m.intervals.as_ref().expect("intervals");
    // K = 5 triples, α = 0.05, n = 600: Clopper–Pearson with α/(2 K n(n+1))
    // per tail, never wider than Hoeffding with the same union bounds.
    let r = learn::hoeffding_radius(600, 5, 0.05);
    for (t, p) in [
        (0usize, 400.0 / 600.0),
        (1, 20.0 / 600.0),
        (2, 180.0 / 600.0),
    ] {
        assert!(iv.lo[t] <= p && p <= iv.hi[t]);
        assert!((iv.hi[t] - iv.lo[t]) <= 2.0 * r + 1e-12);
    }
    let (lo, hi) = learn::binomial::clopper_pearson(600, 20, learn::tail(600, 5, 0.05));
    assert!(lo > 0.0, "20 of 600 rules out 0 at this confidence");
    assert!((iv.lo[1] - lo).abs() < 1e-12 && (iv.hi[1] - hi).abs() < 1e-12);
    // Near 0 the exact tails are much narrower than Hoeffding.
    assert!(iv.hi[1] - iv.lo[1] < r);
    let dump = path("dump.jsonl");
    let o = cli_support::shieldc(&[
        "solve",
        "--model",
        &out,
        "--formula",
        "G !bad",
        "--quantitative",
        "--dump",
        &dump,
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", cli_support::text(&o));
    let first: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(&dump)
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    // Robust: nature sends as much as it can to bad at every step, and
    // staying forever is safe, so it leaves: x = hi(bad)/(hi(bad) + lo(sink)).
    let pmax = first["pmax"].as_f64().unwrap();
    let hi_bad = iv.hi[1];
    let expected =
        iv.lo[2].max(1.0 - iv.hi[0] - hi_bad) / (iv.lo[2].max(1.0 - iv.hi[0] - hi_bad) + hi_bad);
    assert!(
        (pmax - expected).abs() < 1e-5,
        "pmax {pmax}, expected {expected}"
    );
}

#[test]
fn bad_trace_lines_name_the_file_and_line() {
    let skeleton = path("skeleton2.drn");
    std::fs::write(&skeleton, SKELETON).unwrap();
    let out = path("never.drn");
    for (name, text, message) in [
        ("impossible.csv", "0,go,0\n1,go,2\n", "impossible"),
        ("action.csv", "0,go,0\n0,fly,0\n", "no action `fly`"),
        ("state.jsonl", "{\"state\": 0, \"action\": \"go\", \"next\": 0}\n{\"state\": 9, \"action\": \"go\", \"next\": 0}\n", "no state 9"),
    ] {
        let trace = path(name);
        std::fs::write(&trace, text).unwrap();
        let o = cli_support::shieldc(&["learn", "--model", &skeleton, "--trace", &trace, "-o", &out]);
        assert_eq!(o.status.code(), Some(2));
        let err = cli_support::text(&o);
        assert!(err.contains(&format!("{name}:2")) && err.contains(message), "{err}");
    }
}
