//! Precedence and associativity of PRISM expressions (issue 15, part 2).
//!
//! PRISM's grammar (`PrismParser.jj`), lowest precedence first: `? :`
//! (right-associative), `=>`, `<=>`, `|`, `&`, `!` (prefix), `= !=`,
//! `< <= > >=`, `+ -`, `* /`, unary `-`; every binary level is a
//! left-associative chain (`ExpressionImplies: Iff (=> Iff)*`).
//!
//! * A table of operator pairs with the parentheses dropped, each chosen so
//!   that the other grouping gives a different value (or a type error),
//!   with the value worked out by hand from the grammar. It runs through
//!   both PRISM readers: the MDP front end and the `csg` game reader.
//! * Random nested expressions over every binary operator, printed with
//!   parentheses dropped at random, evaluated by us and by Storm (a label
//!   of a one-state model); the values must agree. Runs when stormpy is
//!   installed, prints `SKIP:` otherwise. Storm 2.0 cannot parse `<=>`
//!   (its lexer takes `<=` first), so `<=>` is in the table test only;
//!   and Storm's `!` binds tighter than `=` (see [`E::print`]).

use std::process::Command;

use host_compiler::model::{self, Format, LoadOptions};
use host_compiler::multi::csg;

/// The value of a boolean PRISM expression, via the MDP front end; `None`
/// if the model is refused.
fn ours(expr: &str) -> Option<bool> {
    let text = format!(
        "mdp\nmodule m\n  x : [0..1] init 0;\n  [] true -> true;\nendmodule\nlabel \"r\" = {expr};\n"
    );
    let m = model::load_str(Format::Prism, "e.prism", &text, &LoadOptions::default()).ok()?;
    Some(m.label("r")?.contains(0))
}

/// The same through the `csg` reader.
fn ours_csg(expr: &str) -> Option<bool> {
    let text = format!(
        "csg\nplayer p m endplayer\nmodule m\n  x : [0..1] init 0;\n  [a] true -> true;\nendmodule\nlabel \"r\" = {expr};\n"
    );
    let g = csg::parse("e.prism", &text).ok()?;
    Some(g.label("r")?.contains(0))
}

/// `(expression, value under PRISM's grammar)`. The comment gives the
/// grouping that the wrong precedence or associativity would pick.
const TABLE: &[(&str, bool)] = &[
    // `=>` is left-associative: right would be `false => (...)`, true.
    ("false => false => false", false),
    ("false => true => false", false),
    // `=>` below `<=>`: `(false => false) <=> false` is false.
    ("false => false <=> false", true),
    // `<=>` below `|`: `(false <=> false) | true` is true.
    ("false <=> false | true", false),
    // `<=>` below `&`: `(false <=> true) & false` is false.
    ("false <=> true & false", true),
    ("false <=> false <=> false", false),
    // `=>` below `|`: `true | (false => false)` is true.
    ("true | false => false", false),
    // `|` below `&`: `(true | true) & false` is false.
    ("true | true & false", true),
    ("false & false | true", true),
    // `!` above `&` and `|`: `!(false & false)` is true, `!(false | true)` false.
    ("!false & false", false),
    ("!false | true", true),
    // `!` below `=`: `(!1) = 2` is a type error.
    ("!1 = 2", true),
    // `=` below the relations: `(true = 1) < 2` is a type error.
    ("true = 1 < 2", true),
    ("1 < 2 = 2 < 1", false),
    ("2 >= 2 = 1 <= 1", true),
    // `= !=` left-associative: `1 = (1 != false)` is a type error.
    ("1 = 1 != false", true),
    // The relations below `+`: `(1 < 1) + 1` is a type error.
    ("1 < 1 + 1", true),
    // `+ -` below `* /`.
    ("1 + 2 * 3 = 7", true),
    ("2 * 3 + 1 = 7", true),
    ("2 - 1 * 3 = -1", true),
    ("6 / 3 - 1 = 1", true),
    // `-` and `/` left-associative: `1 - (1 - 1)` is 1, `8 / (4 / 2)` 4,
    // `8 / (2 * 2)` 2.
    ("1 - 1 - 1 = -1", true),
    ("8 / 4 / 2 = 1", true),
    ("8 / 2 * 2 = 8", true),
    // Unary minus binds tightest: `-(2 + 3)` is -5.
    ("- 2 + 3 = 1", true),
    ("-2 * 3 = -6", true),
    // `? :` is right-associative and the lowest:
    // `(true ? true : false) ? false : false` is false,
    ("true ? true : false ? false : false", true),
    // `(true ? false : false) | true` is true,
    ("true ? false : false | true", false),
    // `true | (false ? false : true)` is true,
    ("true | false ? false : true", false),
    // `false => (true ? false : true)` is true.
    ("false => true ? false : true", false),
];

#[test]
fn operator_pairs_without_parentheses_follow_prisms_grammar() {
    for &(expr, want) in TABLE {
        assert_eq!(ours(expr), Some(want), "PRISM reader: {expr}");
        assert_eq!(ours_csg(expr), Some(want), "csg reader: {expr}");
    }
    // Relations chain as in PRISM, so a second one compares a boolean with
    // a number: a type error, not another grouping.
    assert_eq!(ours("3 > 2 > 1"), None);
    assert_eq!(ours_csg("3 > 2 > 1"), None);
}

/// xorshift64*, deterministic.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }

    fn coin(&mut self) -> bool {
        self.below(2) == 0
    }
}

/// An expression tree node, printed with some parentheses dropped.
enum E {
    Lit(String),
    Not(Box<E>),
    Neg(Box<E>),
    Bin(&'static str, Box<E>, Box<E>),
    Ite(Box<E>, Box<E>, Box<E>),
}

/// The operators that bind tighter than `!`: a `!` operand of theirs
/// needs parentheses in PRISM's grammar (`1 = !b` does not parse).
const ABOVE_NOT: &[&str] = &["=", "!=", "<", "<=", ">", ">=", "+", "-", "*", "/"];

impl E {
    fn print(&self, rng: &mut Rng) -> String {
        match self {
            E::Lit(s) => s.clone(),
            // Storm's `!` binds tighter than everything but atoms (it
            // refuses `!2 <= 1`, which PRISM's grammar reads as
            // `!(2 <= 1)`); where both accept a text, the readings agree
            // (on booleans `!(a = b)` is `(!a) = b`), so only typing
            // differs. The table test covers `!` against `=`; here the
            // operand of `!` drops its parentheses only when its text
            // starts with a boolean.
            E::Not(a) => {
                let inner = a.print(rng);
                let boolean_start = ["true", "false", "!"].iter().any(|b| inner.starts_with(b));
                if matches!(**a, E::Lit(_)) || (boolean_start && rng.coin()) {
                    format!("!{inner}")
                } else {
                    format!("!({inner})")
                }
            }
            E::Neg(a) => {
                let s = a.operand(rng, true);
                if s.starts_with('-') {
                    format!("- {s}")
                } else {
                    format!("-{s}")
                }
            }
            E::Bin(op, a, b) => {
                let tight = ABOVE_NOT.contains(op);
                format!("{} {op} {}", a.operand(rng, tight), b.operand(rng, tight))
            }
            E::Ite(c, a, b) => format!(
                "{} ? {} : {}",
                c.operand(rng, false),
                a.operand(rng, false),
                b.operand(rng, false)
            ),
        }
    }

    /// This node as an operand: compound nodes keep their parentheses with
    /// probability 1/2, and always when the text would put a `!` right
    /// after an operator that binds tighter than `!`.
    fn operand(&self, rng: &mut Rng, tight: bool) -> String {
        let s = self.print(rng);
        match self {
            E::Lit(_) => s,
            _ if tight && s.starts_with('!') => format!("({s})"),
            _ if rng.coin() => format!("({s})"),
            _ => s,
        }
    }
}

fn boolean(rng: &mut Rng, depth: u32) -> E {
    if depth == 0 || rng.below(5) == 0 {
        return E::Lit(if rng.coin() { "true" } else { "false" }.into());
    }
    let d = depth - 1;
    match rng.below(7) {
        0 => E::Not(Box::new(boolean(rng, d))),
        1 | 2 => {
            let op = ["=>", "|", "&", "=", "!="][rng.below(5) as usize];
            E::Bin(op, Box::new(boolean(rng, d)), Box::new(boolean(rng, d)))
        }
        3..=5 => {
            let op = ["=", "!=", "<", "<=", ">", ">="][rng.below(6) as usize];
            E::Bin(op, Box::new(number(rng, d)), Box::new(number(rng, d)))
        }
        _ => E::Ite(
            Box::new(boolean(rng, d)),
            Box::new(boolean(rng, d)),
            Box::new(boolean(rng, d)),
        ),
    }
}

/// Numbers stay small dyadic rationals (divisors 1, 2, 4), so both
/// evaluators compute them exactly.
fn number(rng: &mut Rng, depth: u32) -> E {
    if depth == 0 || rng.below(4) == 0 {
        return E::Lit(rng.below(4).to_string());
    }
    let d = depth - 1;
    match rng.below(7) {
        0 => E::Neg(Box::new(number(rng, d))),
        1..=3 => {
            let op = ["+", "-", "*"][rng.below(3) as usize];
            E::Bin(op, Box::new(number(rng, d)), Box::new(number(rng, d)))
        }
        4 | 5 => E::Bin(
            "/",
            Box::new(number(rng, d)),
            Box::new(E::Lit(["1", "2", "4"][rng.below(3) as usize].into())),
        ),
        _ => E::Ite(
            Box::new(boolean(rng, d)),
            Box::new(number(rng, d)),
            Box::new(number(rng, d)),
        ),
    }
}

const STORM_LABELS: &str = r#"
import sys, json, os, tempfile
try:
    import stormpy
except Exception:
    print(json.dumps("NOSTORM")); sys.exit(0)
exprs = json.load(open(sys.argv[1]))
out = []
d = tempfile.mkdtemp()
path = os.path.join(d, "e.prism")
for e in exprs:
    with open(path, "w") as f:
        f.write('dtmc\nmodule m\n  x : [0..1] init 0;\n  [] true -> true;\nendmodule\nlabel "r" = %s;\n' % e)
    try:
        m = stormpy.build_model(stormpy.parse_prism_program(path))
        out.append("r" in m.states[0].labels)
    except Exception:
        out.append(None)
print(json.dumps(out))
"#;

#[test]
fn random_expressions_evaluate_as_in_storm() {
    let mut rng = Rng(0x15_2026_0015);
    let mut exprs = Vec::new();
    while exprs.len() < 400 {
        let depth = 2 + rng.below(4) as u32;
        let e = boolean(&mut rng, depth);
        if matches!(e, E::Lit(_)) {
            continue;
        }
        exprs.push(e.print(&mut rng));
    }
    let input = std::env::temp_dir().join(format!("prism_expr_storm_{}.json", std::process::id()));
    std::fs::write(&input, serde_json::to_string(&exprs).unwrap()).unwrap();
    let out = Command::new("python3")
        .arg("-c")
        .arg(STORM_LABELS)
        .arg(&input)
        .output();
    let _ = std::fs::remove_file(&input);
    let Ok(out) = out else {
        println!("SKIP: python3 is not available; Storm expression comparison not run");
        return;
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let storm: serde_json::Value = match text.lines().last().map(serde_json::from_str) {
        Some(Ok(v)) => v,
        _ => panic!(
            "the Storm script failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ),
    };
    if storm == "NOSTORM" {
        println!("SKIP: stormpy is not installed; Storm expression comparison not run");
        return;
    }
    let storm = storm.as_array().expect("a list");
    assert_eq!(storm.len(), exprs.len());
    let (mut compared, mut only_ours) = (0, Vec::new());
    for (e, s) in exprs.iter().zip(storm) {
        let us = ours(e);
        match (s.as_bool(), us) {
            (Some(s), Some(u)) => {
                assert_eq!(u, s, "`{e}`: ours {u}, Storm {s}");
                assert_eq!(ours_csg(e), Some(s), "csg reader: `{e}`");
                compared += 1;
            }
            (Some(s), None) => panic!("`{e}`: Storm evaluates it to {s}, we refuse it"),
            (None, Some(u)) => only_ours.push(format!("`{e}` = {u}")),
            (None, None) => {}
        }
    }
    println!(
        "{compared} of {} random expressions evaluated equally by Storm and us",
        exprs.len()
    );
    // Dropped parentheses make some expressions ill-typed for both; most
    // must still be compared.
    assert!(compared >= exprs.len() / 2, "only {compared} compared");
    assert!(
        only_ours.is_empty(),
        "we accept what Storm refuses: {only_ours:?}"
    );
}
