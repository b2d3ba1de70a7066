//! No input makes the readers panic: random bytes, and valid models with
//! random edits, for all three formats.

use host_compiler::model::{self, Format, LoadOptions};
use proptest::prelude::*;

const PRISM: &str = include_str!("data/models/features.prism");
const DIE: &str = include_str!("data/models/die.prism");

fn opts() -> LoadOptions {
    LoadOptions {
        consts: vec![("N".into(), "2".into())],
        max_states: Some(5000),
        ..LoadOptions::default()
    }
}

fn json_model() -> String {
    let m = model::load_str(Format::Prism, "die.prism", DIE, &LoadOptions::default()).unwrap();
    model::json::write(&m)
}

fn drn_model() -> String {
    let m = model::load_str(Format::Prism, "die.prism", DIE, &LoadOptions::default()).unwrap();
    model::drn::write(&m)
}

/// Applies `edits` (position, replacement byte, delete?) to `text`.
fn garble(text: &str, edits: &[(usize, u8, bool)]) -> String {
    let mut b = text.as_bytes().to_vec();
    for &(pos, byte, delete) in edits {
        if b.is_empty() {
            break;
        }
        let p = pos % b.len();
        if delete {
            b.remove(p);
        } else {
            b[p] = byte;
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

fn all_formats(text: &str) {
    for f in [Format::Prism, Format::Drn, Format::Json] {
        // Errors are fine; panics are not. Rendering must not panic either.
        if let Err(e) = model::load_str(f, "fuzz", text, &opts()) {
            let _ = e.location();
            let mut out = String::new();
            let _ = miette::GraphicalReportHandler::new().render_report(&mut out, &e);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        all_formats(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn random_tokens(words in proptest::collection::vec(prop::sample::select(vec![
        "mdp", "dtmc", "module", "endmodule", "m", "x", ":", "[", "]", "0", "..", "2", ";",
        "->", "(", ")", "x'", "=", "+", "&", "|", "!", "?", "1/0", "0.5", "init", "endinit",
        "const", "int", "N", "formula", "label", "\"l\"", "true", "min", "max", ",", "mod",
        "global", "g", "[a]", "rewards", "endrewards", "pow", "floor", "-", "*", "/",
    ]), 0..80)) {
        all_formats(&words.join(" "));
    }

    #[test]
    fn garbled_prism(edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<bool>()), 1..8)) {
        all_formats(&garble(PRISM, &edits));
        all_formats(&garble(DIE, &edits));
    }

    #[test]
    fn garbled_explicit(edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<bool>()), 1..8)) {
        all_formats(&garble(&json_model(), &edits));
        all_formats(&garble(&drn_model(), &edits));
    }
}

#[test]
fn hostile_nesting() {
    for text in [
        "(".repeat(1_000_000),
        format!(
            "mdp module m x : [0..1]; [] {}true -> true; endmodule",
            "!".repeat(100_000)
        ),
        format!(
            "mdp module m x : [0..1]; [] x={} -> true; endmodule",
            vec!["1"; 100_000].join("+")
        ),
        "[".repeat(1_000_000),
        "{\"a\":".repeat(100_000),
    ] {
        all_formats(&text);
    }
}

#[test]
fn overflow_is_an_error() {
    let src = "mdp\nconst int big = 9223372036854775807;\nmodule m\n  x : [0..1];\n  [] x + big + 1 > 0 -> true;\nendmodule\n";
    let e = model::load_str(Format::Prism, "o.prism", src, &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("overflow"), "{e}");
}
