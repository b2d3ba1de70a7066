//! The PRISM-games `csg` reader on top of the one PRISM front end:
//!
//! * features only the MDP front end used to have (`formula`, renamed
//!   modules, `mod`, `pow`, `min`, `max`, `floor`, `ceil`) give the game of a
//!   hand-expanded model written without them;
//! * game errors, and language errors in a `csg`, point into the source;
//! * the MDP front end refuses the `csg`-only constructs with a span, and
//!   `shieldc compile` refuses a `csg` file;
//! * the example games' tables are byte-identical to the stored sha256
//!   (`tests/data/multi_tables.sha256`, recorded with the reader this one
//!   replaced).

mod cli_support;

use std::path::{Path, PathBuf};

use host_compiler::model::prism;
use host_compiler::multi::{csg, Game};
use miette::Diagnostic;

fn game(text: &str) -> Game {
    csg::parse("t.prism", text).unwrap_or_else(|e| panic!("{:?}", miette::Report::new(e)))
}

/// The message of `e` and the source text its first label points at.
fn at<'a, E: Diagnostic + std::fmt::Display>(e: &E, text: &'a str) -> (String, &'a str) {
    let l = e
        .labels()
        .and_then(|mut l| l.next())
        .unwrap_or_else(|| panic!("no label: {e}"));
    (e.to_string(), &text[l.offset()..l.offset() + l.len()])
}

fn refused(text: &str) -> (String, &str) {
    match csg::parse("t.prism", text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => at(&e, text),
    }
}

#[test]
fn formulas_mod_pow_min_max_give_the_hand_expanded_game() {
    let with = r#"csg
const int N = 4;
formula step = pow(2, 1) - 1;
formula next = mod(x + step, N);
player p m endplayer
player q env endplayer
module m
  x : [0..3] init 0;
  [go] true -> (x' = next);
  [stay] true -> (x' = min(max(x, 0), N - 1));
endmodule
module env
  e : [0..2] init 0;
  [up] true -> 0.5 : (e' = min(e + 1, 2)) + 0.5 : (e' = max(e - 1, floor(0.5)));
  [down] e > 0 -> (e' = ceil(e / 2));
endmodule
label "top" = x = N - 1;
"#;
    let without = r#"csg
player p m endplayer
player q env endplayer
module m
  x : [0..3] init 0;
  [go] true -> (x' = (x = 3 ? 0 : x + 1));
  [stay] true -> (x' = x);
endmodule
module env
  e : [0..2] init 0;
  [up] true -> 0.5 : (e' = (e = 2 ? 2 : e + 1)) + 0.5 : (e' = (e = 0 ? 0 : e - 1));
  [down] e > 0 -> (e' = 1);
endmodule
label "top" = x = 3;
"#;
    let (a, b) = (game(with), game(without));
    assert_eq!(a, b);
    assert_eq!(a.num_states, 12);
    // p: 2 actions everywhere; q: `up`, and `down` where e > 0 (8 states).
    assert_eq!(a.num_choices(), 2 * (4 + 2 * 8));
    assert_eq!(a.agents[0].actions, ["go", "stay"]);
    assert_eq!(a.agents[1].actions, ["up", "down"]);
    a.validate().unwrap();
}

#[test]
fn renamed_modules_give_the_written_out_game() {
    let renamed = r#"csg
const double p = 0.25;
player a m1 endplayer
player b m2 endplayer
module m1
  x : [0..2] init 0;
  [a_go] x < 2 -> p : (x' = x + 1) + 1 - p : true;
  [a_wait] true -> true;
endmodule
module m2 = m1 [x = y, a_go = b_go, a_wait = b_wait] endmodule
module judge
  crash : bool init false;
  [a_go, b_go] x = 1 & y = 1 -> (crash' = true);
endmodule
label "crash" = crash;
"#;
    let written = r#"csg
player a m1 endplayer
player b m2 endplayer
module m1
  x : [0..2] init 0;
  [a_go] x < 2 -> 0.25 : (x' = x + 1) + 0.75 : true;
  [a_wait] true -> true;
endmodule
module m2
  y : [0..2] init 0;
  [b_go] y < 2 -> 0.25 : (y' = y + 1) + 0.75 : true;
  [b_wait] true -> true;
endmodule
module judge
  crash : bool init false;
  [a_go, b_go] x = 1 & y = 1 -> (crash' = true);
endmodule
label "crash" = crash;
"#;
    let (g, h) = (game(renamed), game(written));
    assert_eq!(g, h);
    assert_eq!(g.agents[1].actions, ["b_go", "b_wait"]);
    // x, y in 0..2 and crash; crash only from (1, 1) on (a_go, b_go).
    let crash = g.label("crash").unwrap();
    let n_crash = (0..g.num_states).filter(|&s| crash.contains(s)).count();
    assert!(
        n_crash > 0 && g.num_states == 9 + n_crash as u32,
        "{}",
        g.num_states
    );
    // (a_go, b_go) in the initial state: 4 successors (1/16, 3/16, 3/16, 9/16).
    let c = g.choices(0).start;
    let mut p: Vec<f64> = g.transitions(c).map(|t| g.prob[t]).collect();
    p.sort_by(f64::total_cmp);
    assert_eq!(p, [0.0625, 0.1875, 0.1875, 0.5625]);
}

const BASE: &str = r#"csg
player p m endplayer
player q n endplayer
module m
  x : [0..2] init 0;
  [a] x < 2 -> (x' = x + 1);
  [b] true -> true;
endmodule
module n
  [c] true -> true;
endmodule
"#;

#[test]
fn game_errors_point_at_the_source() {
    // An action no player owns: at the label.
    let t = format!("{BASE}module o\n  [z] true -> true;\nendmodule\n");
    let (m, s) = refused(&t);
    assert!(m.contains("action `z` belongs to no player"), "{m}");
    assert_eq!(s, "z");
    // An action two players list: at the second listing.
    let t = BASE.replace(
        "player q n endplayer",
        "player q n, [a] endplayer\nplayer r [a] endplayer",
    );
    let (m, s) = refused(&t);
    assert!(m.contains("action `a` belongs to two players"), "{m}");
    assert_eq!(s, "a");
    let e = csg::parse("t.prism", &t).unwrap_err();
    let l = e.labels().and_then(|mut l| l.next()).unwrap();
    assert_eq!(Some(l.offset()), t.find("r [a]").map(|i| i + 3));
    // Two commands of a module for one joint action: at the second.
    let t = BASE.replace(
        "[b] true -> true;",
        "[b] true -> true;\n  [b] x = 0 -> (x' = 2);",
    );
    let (m, s) = refused(&t);
    assert!(
        m.contains("module `m` has two commands for one joint action in state (x=0)"),
        "{m}"
    );
    assert_eq!(s, "[b] x = 0 -> (x' = 2);");
    // Two actions of one player in one label.
    let t = BASE.replace("[a] x < 2", "[a, b] x < 2");
    let (m, s) = refused(&t);
    assert!(m.contains("two actions of player `p`"), "{m}");
    assert_eq!(s, "b");
    // A player without actions, and an unknown module.
    let t = BASE.replace(
        "player q n endplayer",
        "player q n endplayer\nplayer r m endplayer",
    );
    let (m, s) = refused(&t);
    assert!(m.contains("player `r` has 0 actions"), "{m}");
    assert_eq!(s, "r");
    let t = BASE.replace("player q n endplayer", "player q nn endplayer");
    let (m, s) = refused(&t);
    assert!(m.contains("`nn` is not a module"), "{m}");
    assert_eq!(s, "nn");
    // A player with no enabled action.
    let t = BASE.replace("[c] true", "[c] x = 0");
    let (m, s) = refused(&t);
    assert!(
        m.contains("player `q` has no enabled action in state (x=1)"),
        "{m}"
    );
    assert_eq!(s, "q");
    // A value outside the range: at the command.
    let t = BASE.replace("x < 2 -> (x' = x + 1)", "true -> (x' = x + 1)");
    let (m, s) = refused(&t);
    assert!(m.contains("`x` would become 3, outside [0..2]"), "{m}");
    assert_eq!(s, "[a] true -> (x' = x + 1);");
}

#[test]
fn language_errors_in_a_csg_come_from_the_prism_front_end() {
    // Unlabelled commands, globals, `init`: refused for games.
    let t = BASE.replace("[c] true", "[] true");
    let (m, s) = refused(&t);
    assert!(m.contains("need an action label"), "{m}");
    assert_eq!(s, "[]");
    let t = BASE.replace("module n\n", "global g : [0..1] init 0;\nmodule n\n");
    let (m, s) = refused(&t);
    assert!(m.contains("global variables are not supported"), "{m}");
    assert_eq!(s, "g : [0..1] init 0;");
    // A type error, an undefined name, a syntax error, a division by zero.
    let t = BASE.replace("(x' = x + 1)", "(x' = true)");
    let (m, s) = refused(&t);
    assert!(m.contains("must be an int"), "{m}");
    assert_eq!(s, "true");
    let t = BASE.replace("(x' = x + 1)", "(x' = y)");
    let (_, s) = refused(&t);
    assert_eq!(s, "y");
    let t = BASE.replace("[a] x < 2", "[a x < 2");
    let (m, _) = refused(&t);
    assert!(m.contains("expected"), "{m}");
    let t = BASE.replace("(x' = x + 1)", "(x' = mod(x, x - x))");
    let (m, s) = refused(&t);
    assert!(m.to_lowercase().contains("division by zero"), "{m}");
    assert_eq!(s, "x - x");
    // A model without `csg` is no game.
    let t = BASE.replace("csg\n", "mdp\n");
    let (m, s) = refused(&t);
    assert!(m.contains("expected `csg`"), "{m}");
    assert_eq!(s, "mdp");
}

#[test]
fn the_mdp_front_end_refuses_csg_constructs_with_spans() {
    let load = |t: &str| {
        prism::load_str("t.prism", t, &Default::default())
            .map(|_| ())
            .unwrap_err()
    };
    let e = load(BASE);
    let (m, s) = at(&e, BASE);
    assert!(m.contains("shieldc multi"), "{m}");
    assert_eq!(s, "csg");
    let mdp = "mdp\nplayer p m endplayer\nmodule m\n  x : [0..1] init 0;\n  [a] true -> true;\nendmodule\n";
    let (m, s) = at(&load(mdp), mdp);
    assert!(
        m.contains("`player p … endplayer` blocks belong to PRISM-games"),
        "{m}"
    );
    assert_eq!(s, "player p m endplayer");
    let mdp = "mdp\nmodule m\n  x : [0..1] init 0;\n  [a, b] true -> true;\nendmodule\n";
    let (m, s) = at(&load(mdp), mdp);
    assert!(m.contains("several actions"), "{m}");
    assert_eq!(s, "[a, b]");
    // `player` is a keyword now, in every PRISM model.
    let mdp = "mdp\nmodule m\n  player : [0..1] init 0;\n  [a] true -> true;\nendmodule\n";
    let (m, s) = at(&load(mdp), mdp);
    assert!(m.contains("keyword"), "{m}");
    assert_eq!(s, "player");
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Exit code and output text of `shieldc args`.
fn shieldc(args: &[&str]) -> (i32, String) {
    let out = cli_support::shieldc(args);
    (out.status.code().unwrap_or(-1), cli_support::text(&out))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shieldc-csg-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn shieldc_compile_refuses_a_csg_file() {
    let pair = repo().join("examples/platoon/model/pair.prism");
    let out = tmp("mdp");
    let (code, text) = shieldc(&[
        "compile",
        "--model",
        pair.to_str().unwrap(),
        "--formula",
        "G !\"gap_bad\"",
        "-o",
        out.join("t.shield").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("shieldc multi compile"), "{text}");
    let _ = std::fs::remove_dir_all(&out);
}

/// SHA-256 (FIPS 180-4), enough for comparing table files.
fn sha256(data: &[u8]) -> String {
    const K: [u32; 64] = [
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4,
        0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe,
        0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f,
        0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
        0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc,
        0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b,
        0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116,
        0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
        0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
        0xc67178f2,
    ];
    let mut h: [u32; 8] = [
        0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab,
        0x5be0cd19,
    ];
    let mut msg = data.to_vec();
    msg.push(0x80);
    while msg.len() % 64 != 56 {
        msg.push(0);
    }
    msg.extend_from_slice(&((data.len() as u64) * 8).to_be_bytes());
    for block in msg.chunks(64) {
        let mut w = [0u32; 64];
        for i in 0..16 {
            w[i] = u32::from_be_bytes([
                block[4 * i],
                block[4 * i + 1],
                block[4 * i + 2],
                block[4 * i + 3],
            ]);
        }
        for i in 16..64 {
            let s0 = w[i - 15].rotate_right(7) ^ w[i - 15].rotate_right(18) ^ (w[i - 15] >> 3);
            let s1 = w[i - 2].rotate_right(17) ^ w[i - 2].rotate_right(19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16]
                .wrapping_add(s0)
                .wrapping_add(w[i - 7])
                .wrapping_add(s1);
        }
        let mut v = h;
        for i in 0..64 {
            let s1 = v[4].rotate_right(6) ^ v[4].rotate_right(11) ^ v[4].rotate_right(25);
            let ch = (v[4] & v[5]) ^ (!v[4] & v[6]);
            let t1 = v[7]
                .wrapping_add(s1)
                .wrapping_add(ch)
                .wrapping_add(K[i])
                .wrapping_add(w[i]);
            let s0 = v[0].rotate_right(2) ^ v[0].rotate_right(13) ^ v[0].rotate_right(22);
            let maj = (v[0] & v[1]) ^ (v[0] & v[2]) ^ (v[1] & v[2]);
            let t2 = s0.wrapping_add(maj);
            v = [
                t1.wrapping_add(t2),
                v[0],
                v[1],
                v[2],
                v[3].wrapping_add(t1),
                v[4],
                v[5],
                v[6],
            ];
        }
        for (x, y) in h.iter_mut().zip(v) {
            *x = x.wrapping_add(y);
        }
    }
    h.iter().map(|x| format!("{x:08x}")).collect()
}

#[test]
fn sha256_is_sha256() {
    assert_eq!(
        sha256(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
    assert_eq!(
        sha256(&[b'a'; 1000]),
        "41edece42d63e8d9bf515a9ba6932e1c20cbc9f5a5d134645adb5db1b9737ea3"
    );
}

/// The example games' tables, as `multi compile` writes them, against the
/// sha256 recorded before the `csg` reader moved onto the PRISM front end.
/// `tests/data/multi_tables.sha256` lists `hash  case/table` lines; the
/// cases are the runs below.
#[test]
fn example_game_tables_are_byte_identical() {
    let expected = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/multi_tables.sha256"),
    )
    .unwrap();
    let pair = repo().join("examples/platoon/model/pair.prism");
    let coord = repo().join("examples/coordination/coordination.json");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/csg");
    let dir = tmp("tables");
    let cases: Vec<(&str, Vec<String>)> = vec![
        (
            "pair",
            vec![
                pair.display().to_string(),
                "--coalition".into(),
                "follower".into(),
                "--avoid".into(),
                "gap_bad".into(),
                "--centralised".into(),
            ],
        ),
        (
            "pair_qoff",
            vec![
                pair.display().to_string(),
                "--coalition".into(),
                "follower".into(),
                "--avoid".into(),
                "gap_bad".into(),
                "--quotient".into(),
                "off".into(),
            ],
        ),
        (
            "coord_json",
            vec![
                coord.display().to_string(),
                "--avoid".into(),
                "crash".into(),
                "--centralised".into(),
            ],
        ),
        (
            "coord",
            vec![
                data.join("coord.prism").display().to_string(),
                "--avoid".into(),
                "crash".into(),
                "--centralised".into(),
            ],
        ),
        (
            "coord_qoff",
            vec![
                data.join("coord.prism").display().to_string(),
                "--avoid".into(),
                "crash".into(),
                "--centralised".into(),
                "--quotient".into(),
                "off".into(),
            ],
        ),
        (
            "sum9",
            vec![
                data.join("sum9.prism").display().to_string(),
                "--avoid".into(),
                "crash".into(),
                "--centralised".into(),
            ],
        ),
    ];
    let mut got = String::new();
    for (name, args) in &cases {
        let out = dir.join(name);
        let mut all: Vec<&str> = vec!["multi", "compile"];
        all.extend(args.iter().map(String::as_str));
        all.extend(["-o", out.to_str().unwrap()]);
        let (code, text) = shieldc(&all);
        assert_eq!(code, 0, "{name}: {text}");
        let mut files: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|f| f.ends_with(".shield"))
            .collect();
        files.sort();
        for f in files {
            let bytes = std::fs::read(out.join(&f)).unwrap();
            got += &format!("{}  {name}/{f}\n", sha256(&bytes));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(
        got, expected,
        "table bytes changed (left: now, right: stored)"
    );
}
