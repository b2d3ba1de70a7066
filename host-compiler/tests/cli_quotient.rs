//! Quotient tables end to end: `shieldc compile` indexes every table by
//! row classes when that is smaller, and `shieldc check` certifies quotient
//! tables through the map the system uses to find its row (the table's own
//! encoder by default, `--binding` or `--quotient-map`), and rejects a
//! wrong map.

mod cli_support;

use std::path::{Path, PathBuf};
use std::process::Output;

use cli_support::{repo, shieldc, text};

fn tmp(name: &str) -> PathBuf {
    cli_support::tmp("cli_quotient", name)
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", text(o));
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

const ACC_FORMULA: &str = "G !collision & G(close -> X brake)";

#[test]
fn binding_tables_are_indexed_by_classes_and_checked_through_the_binding() {
    let cfg = repo("examples/acc/shield.toml");
    let small = tmp("acc-quotient.bin");
    let full = tmp("acc-full.bin");
    let auto = json(&shieldc(&[
        "compile",
        &cfg,
        "-o",
        small.to_str().unwrap(),
        "--json",
    ]));
    let off = json(&shieldc(&[
        "compile",
        &cfg,
        "-o",
        full.to_str().unwrap(),
        "--quotient",
        "off",
        "--json",
    ]));
    assert_eq!(auto["quotient_used"], true, "{auto}");
    assert_eq!(off["quotient_used"], false, "{off}");
    let blocks = auto["quotient_blocks"].as_u64().unwrap();
    assert!(blocks < auto["model_states"].as_u64().unwrap(), "{auto}");
    assert!(
        auto["bytes"].as_u64().unwrap() < off["bytes"].as_u64().unwrap(),
        "quotient {auto} vs full {off}"
    );
    // Both sizes are reported, without binding and signature.
    assert!(
        auto["quotient_table_bytes"].as_u64().unwrap()
            < auto["model_state_table_bytes"].as_u64().unwrap()
    );
    let inspect = json(&shieldc(&["inspect", small.to_str().unwrap(), "--json"]));
    assert_eq!(inspect["model_states"].as_u64(), Some(blocks));

    let model = repo("examples/acc/acc.prism");
    let binding = repo("examples/acc/binding.toml");
    let check = |table: &Path, extra: &[&str]| {
        let mut args = vec![
            "check",
            table.to_str().unwrap(),
            "--model",
            &model,
            "--formula",
            ACC_FORMULA,
            "--maximal",
        ];
        args.extend_from_slice(extra);
        shieldc(&args)
    };
    // Through the table's own encoder and through the binding: closed and
    // maximal, for both tables.
    for t in [&small, &full] {
        for extra in [&[][..], &["--binding", &binding][..]] {
            let o = check(t, extra);
            assert_eq!(o.status.code(), Some(0), "{extra:?}: {}", text(&o));
            assert!(text(&o).contains("maximally permissive"), "{}", text(&o));
        }
    }
}

#[test]
fn quotient_map_tables_are_checked_through_the_map_and_a_wrong_map_fails() {
    let grid = repo("host-compiler/benches/models/grid.prism");
    let table = tmp("grid-quotient.bin");
    let map = tmp("grid-map.json");
    let summary = json(&shieldc(&[
        "compile",
        "--model",
        &grid,
        "--const",
        "N=20",
        "--formula",
        "G !\"bad\"",
        "-o",
        table.to_str().unwrap(),
        "--quotient-map",
        map.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(summary["quotient_used"], true);
    let check_with = |extra: &[&str]| {
        let mut args = vec![
            "check",
            table.to_str().unwrap(),
            "--model",
            &grid,
            "--const",
            "N=20",
            "--formula",
            "G !\"bad\"",
            "--maximal",
        ];
        args.extend_from_slice(extra);
        shieldc(&args)
    };
    let check = |map: &Path| check_with(&["--quotient-map", map.to_str().unwrap()]);
    let o = check(&map);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    // Move the initial state to each other class in turn: every class
    // differs from its own in the label class or in the mask in the
    // initial DFA state, so each move must be reported.
    let original: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&map).unwrap()).unwrap();
    let blocks = original["blocks"].as_u64().unwrap();
    assert!(blocks > 1, "{original}");
    let own = original["map"][0].as_u64().unwrap();
    for other in (0..blocks).filter(|&b| b != own) {
        let mut moved = original.clone();
        moved["map"][0] = other.into();
        let wrong = tmp(&format!("grid-map-{other}.json"));
        std::fs::write(&wrong, moved.to_string()).unwrap();
        let o = check(&wrong);
        assert_eq!(o.status.code(), Some(1), "class {other}: {}", text(&o));
        assert!(text(&o).contains("violation"), "{}", text(&o));
    }

    // A map that does not fit the table is bad input.
    let mut short = original.clone();
    short["blocks"] = (blocks + 1).into();
    let bad = tmp("grid-map-bad.json");
    std::fs::write(&bad, short.to_string()).unwrap();
    let o = check(&bad);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    // Without a map: through the table's own encoder.
    let o = check_with(&[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

#[test]
fn every_table_is_a_quotient_by_default_and_checked_through_its_encoder() {
    let grid = repo("host-compiler/benches/models/grid.prism");
    let table = tmp("grid-default.bin");
    let full = tmp("grid-off.bin");
    let compile = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "compile",
            "--model",
            &grid,
            "--const",
            "N=40",
            "--formula",
            "G !\"bad\"",
            "-o",
            out.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        json(&shieldc(&args))
    };
    let auto = compile(&table, &[]);
    let off = compile(&full, &["--quotient", "off"]);
    assert_eq!(auto["quotient_used"], true, "{auto}");
    assert_eq!(off["quotient_used"], false, "{off}");
    assert!(
        auto["bytes"].as_u64() < off["bytes"].as_u64(),
        "{auto} {off}"
    );
    // Both encoder forms were sized; the chosen one is the smaller.
    let (dense, diagram) = (
        auto["encoder_dense_bytes"].as_u64().unwrap(),
        auto["encoder_diagram_bytes"].as_u64().unwrap(),
    );
    assert_eq!(
        auto["encoder_bytes"].as_u64(),
        Some(dense.min(diagram)),
        "{auto}"
    );
    let check = |t: &Path| {
        shieldc(&[
            "check",
            t.to_str().unwrap(),
            "--model",
            &grid,
            "--const",
            "N=40",
            "--formula",
            "G !\"bad\"",
            "--maximal",
        ])
    };
    for t in [&table, &full] {
        let o = check(t);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }
    // The table alone answers for a valuation, and knows its variables.
    let inspect = json(&shieldc(&["inspect", table.to_str().unwrap(), "--json"]));
    assert_eq!(inspect["encoder"]["variables"][0]["name"], "x", "{inspect}");
    assert_eq!(inspect["encoder"]["variables"][1]["hi"], 39, "{inspect}");
    let explain = |state: &str| {
        json(&shieldc(&[
            "explain",
            "--table",
            table.to_str().unwrap(),
            "--state",
            state,
            "--action",
            "east",
            "--json",
        ]))
    };
    // (5, 3) is lava: losing in every DFA state it was reached in.
    let lava = explain("x=5,y=3");
    assert!(lava["row"].is_u64(), "{lava}");
    for q in lava["dfa_states"].as_array().unwrap() {
        assert_eq!(q["allowed"].as_array().unwrap().len(), 0, "{lava}");
    }
    let outside = explain("x=40,y=0");
    assert!(outside["row"].is_null(), "{outside}");
    // A wrong variable name is bad input.
    let o = shieldc(&[
        "explain",
        "--table",
        table.to_str().unwrap(),
        "--state",
        "z=1",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn quotient_off_and_quotient_map_exclude_each_other() {
    let grid = repo("host-compiler/benches/models/grid.prism");
    let o = shieldc(&[
        "compile",
        "--model",
        &grid,
        "--const",
        "N=5",
        "--formula",
        "G !\"bad\"",
        "-o",
        tmp("x.bin").to_str().unwrap(),
        "--quotient",
        "off",
        "--quotient-map",
        tmp("x.json").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn the_million_state_grid_compiles_to_a_certified_table_of_at_most_64_kib() {
    // Issue 16: the 10^6-state grid (N = 1000) with its encoder included
    // fits 64 KiB (the diagram over the coordinates' bits stays small for
    // the grid's periodic labels), and `shieldc check` certifies it through
    // that encoder.
    let grid = repo("host-compiler/benches/models/grid.prism");
    let table = tmp("grid-1000.bin");
    let args = |cmd: &'static str| {
        vec![
            cmd.to_string(),
            "--model".into(),
            grid.clone(),
            "--const".into(),
            "N=1000".into(),
            "--formula".into(),
            "G !\"bad\"".into(),
        ]
    };
    let mut compile = args("compile");
    compile.extend(["-o".into(), table.to_str().unwrap().into(), "--json".into()]);
    let compile: Vec<&str> = compile.iter().map(String::as_str).collect();
    let summary = json(&shieldc(&compile));
    let bytes = std::fs::read(&table).unwrap();
    assert!(bytes.len() <= 64 * 1024, "{} bytes: {summary}", bytes.len());
    assert_eq!(summary["quotient_used"], true, "{summary}");
    assert_eq!(summary["model_states"], 1_000_000, "{summary}");
    let t = shield_core::Table::from_bytes(&bytes).unwrap();
    assert_eq!(t.encoder().valuations(), Some(1_000_000));
    let mut check = args("check");
    check.insert(1, table.to_str().unwrap().into());
    let check: Vec<&str> = check.iter().map(String::as_str).collect();
    let o = shieldc(&check);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("OK"), "{}", text(&o));
}
