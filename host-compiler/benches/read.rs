//! Model reading speed of the DRN and JSON readers (criterion), in bytes
//! per second.
//!
//! `cargo bench -p host-compiler --bench read`. The input is generated:
//! the grid world of `benches/models/grid.prism` at N=1000 (10^6 states,
//! 4·10^6 choices, 1.2·10^7 transitions) explored and written by
//! `drn::write` (about 190 MB, with Storm's layout and shortest
//! round-trip probabilities such as `0.09999999999999998`) and by
//! `json::write`. Reading includes UTF-8 validation, parsing, the
//! distribution checks and building the `Mdp`; the file itself is in
//! memory, so this is the reader's speed, not the disk's.
// `criterion_group!` defines public functions without docs.
#![allow(missing_docs)]

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use host_compiler::model::{drn, json, prism, LoadOptions, Mdp};

/// The grid at side `n`, explored.
fn grid(n: u32) -> Mdp {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/models/grid.prism");
    let text = std::fs::read_to_string(&path).expect("the grid model is in the repository");
    let consts = LoadOptions::parse_consts(&format!("N={n}")).expect("valid constants");
    prism::compile_str("grid.prism", &text, &consts)
        .expect("the model compiles")
        .explore(&LoadOptions::default())
        .expect("the model explores")
}

fn read(c: &mut Criterion) {
    let mdp = grid(1000);
    let options = LoadOptions {
        max_states: None,
        ..LoadOptions::default()
    };
    let drn_text = drn::write(&mdp);
    let json_text = json::write(&mdp);
    let mut g = c.benchmark_group("read");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for (name, text, load) in [
        (
            "drn/grid-1000",
            &drn_text,
            drn::load_str as fn(&str, &str, &LoadOptions) -> _,
        ),
        ("json/grid-1000", &json_text, json::load_str),
    ] {
        // The bytes read, as `from_utf8` of the file's bytes is part of
        // reading a file: criterion reports MB/s from this.
        g.throughput(Throughput::Bytes(text.len() as u64));
        let again = load(name, text, &options).expect("the written model reads back");
        assert_eq!(again.num_states, mdp.num_states);
        g.bench_function(name, |b| {
            b.iter(|| {
                let text = std::str::from_utf8(text.as_bytes()).expect("UTF-8");
                load(name, text, &options).expect("the model reads")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, read);
criterion_main!(benches);
