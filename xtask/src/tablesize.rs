//! `cargo xtask bench table-size`: the size of compiled tables, per
//! reachable product state and per array, for the examples and the
//! benchmark grid; written to `docs/benchmarks/table-size.md`.
//!
//! Sizes are exact (bytes of the files `shieldc compile` writes), so this
//! part of the benchmark page does not depend on the machine's load.

use std::fmt::Write as _;
use std::process::Command;

use crate::util::repo_root;

/// The section this writes, relative to the repository root.
const PAGE: &str = "docs/benchmarks/table-size.md";

/// One compiled case: a name and the `shieldc compile` arguments (relative
/// to the repository root) before `-o`.
const CASES: [(&str, &[&str]); 11] = [
    (
        "seed four-state, `G !bad`",
        &["examples/seed/four_state.toml"],
    ),
    (
        "seed product, `G(a -> X b)`",
        &["examples/seed/product.toml"],
    ),
    (
        "minipacman, `G !ghost`",
        &["examples/minipacman/shield.toml"],
    ),
    ("drone geofence (ε-shield)", &["examples/drone/shield.toml"]),
    (
        "drone geofence, `--quotient off`",
        &["examples/drone/shield.toml", "--quotient", "off"],
    ),
    ("acc with CAN binding", &["examples/acc/shield.toml"]),
    (
        "acc with CAN binding, `--quotient off`",
        &["examples/acc/shield.toml", "--quotient", "off"],
    ),
    (
        "grid N=100, `G !\"bad\"`",
        &[
            "--model",
            "host-compiler/benches/models/grid.prism",
            "--const",
            "N=100",
            "--formula",
            "G !\"bad\"",
        ],
    ),
    (
        "grid N=100, `--quotient off`",
        &[
            "--model",
            "host-compiler/benches/models/grid.prism",
            "--const",
            "N=100",
            "--formula",
            "G !\"bad\"",
            "--quotient",
            "off",
        ],
    ),
    (
        "grid N=1000, `G !\"bad\"`",
        &[
            "--model",
            "host-compiler/benches/models/grid.prism",
            "--const",
            "N=1000",
            "--formula",
            "G !\"bad\"",
        ],
    ),
    (
        "grid N=1000, `--quotient off`",
        &[
            "--model",
            "host-compiler/benches/models/grid.prism",
            "--const",
            "N=1000",
            "--formula",
            "G !\"bad\"",
            "--quotient",
            "off",
        ],
    ),
];

/// Large published models from `../shared/data/prism` (QComp benchmark
/// set, not in the repository): compiled when present, listed as skipped
/// otherwise. `(name, model path under ../shared/data/prism, constants,
/// formula)`.
const SHARED_CASES: [(&str, &str, &str, &str); 2] = [
    (
        "firewire (true, delay 3, deadline 800; 1.89·10^6 states), `G (\"done\" \\| \"t<deadline\")`",
        "firewire/firewire.true.prism",
        "delay=3,deadline=800",
        "G (\"done\" | \"t<deadline\")",
    ),
    (
        "csma 3-4 (1.46·10^6 states), `G !\"collision_max_backoff\"`",
        "csma/csma.3-4.prism",
        "",
        "G !\"collision_max_backoff\"",
    ),
];

/// Builds a release `shieldc`, compiles every case and writes the page.
pub fn run_cli() -> Result<(), String> {
    let shieldc = crate::bench::release_shieldc()?;
    let root = repo_root();
    let target = crate::bench::target_dir();
    let work = target.join("table-size");
    std::fs::create_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;
    let mut rows = String::new();
    let mut parts = String::new();
    let shared = root.join("../shared/data/prism");
    let mut cases: Vec<(String, Vec<String>)> = CASES
        .iter()
        .map(|(n, a)| (n.to_string(), a.iter().map(|x| x.to_string()).collect()))
        .collect();
    let mut skipped = Vec::new();
    for (name, model, consts, formula) in SHARED_CASES {
        let path = shared.join(model);
        if !path.exists() {
            println!("SKIP: table-size {name}: {} is absent", path.display());
            skipped.push(name);
            continue;
        }
        let mut args = vec!["--model".to_string(), path.to_string_lossy().into_owned()];
        if !consts.is_empty() {
            args.extend(["--const".to_string(), consts.to_string()]);
        }
        args.extend(["--formula".to_string(), formula.to_string()]);
        cases.push((name.to_string(), args));
    }
    for (i, (name, args)) in cases.iter().enumerate() {
        let out = work.join(format!("case{i}.bin"));
        let _ = std::fs::remove_file(&out);
        let output = Command::new(&shieldc)
            .arg("compile")
            .args(args.iter())
            .arg("-o")
            .arg(&out)
            .arg("--json")
            .current_dir(&root)
            .output()
            .map_err(|e| format!("could not start {}: {e}", shieldc.display()))?;
        // Exit code 1: the table was written, but its initial state is not
        // safe (the shield emits the fail-safe action from the start).
        let unsafe_start = output.status.code() == Some(1) && out.exists();
        if !output.status.success() && !unsafe_start {
            return Err(format!(
                "shieldc compile {args:?} failed:\n{}",
                String::from_utf8_lossy(&output.stderr)
            ));
        }
        let name = if unsafe_start {
            format!("{name} (initial state not safe)")
        } else {
            name.clone()
        };
        let json = String::from_utf8_lossy(&output.stdout);
        let product = number(&json, "product_states").unwrap_or(0);
        let bytes = std::fs::read(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        let table = shield_core::Table::from_bytes(&bytes)
            .map_err(|e| format!("{name}: the compiled table does not load: {e}"))?;
        let b = table.body();
        let (s, q) = (b.num_states as usize, b.dfa_states as usize);
        let m = b.masks.len() / 4;
        writeln!(
            rows,
            "| {name} | {s} | {q} | {product} | {m} | {} | {:.2} | {:.2} |",
            bytes.len(),
            bytes.len() as f64 / product.max(1) as f64,
            bytes.len() as f64 / (s * q) as f64,
        )
        .ok();
        let binding = b.binding.map_or(0, <[u8]>::len);
        let quant = b.quant.as_ref().map_or(0, |x| x.values.len());
        let enc = table.encoder();
        let form = match enc.map {
            shield_core::EncoderMap::Identity => "identity",
            shield_core::EncoderMap::Dense { .. } => "dense",
            shield_core::EncoderMap::Diagram { .. } => "diagram",
        };
        let encoder = enc.map_bytes() + enc.ranges.len() + enc.names.len();
        writeln!(
            parts,
            "| {name} | {} | {} | {} | {} | {} | {} | {encoder} ({form}) | {} |",
            b.step.len(),
            b.rows.len(),
            b.product_mask.len(),
            b.delta.len() + b.state_class.len() + b.dfa_bad.len(),
            quant,
            binding,
            bytes.len()
                - b.step.len()
                - b.rows.len()
                - b.product_mask.len()
                - b.delta.len()
                - b.state_class.len()
                - b.dfa_bad.len()
                - quant
                - binding
                - encoder,
        )
        .ok();
    }
    let multi = multi_rows(&shieldc, &root, &work)?;
    let skipped = if skipped.is_empty() {
        String::new()
    } else {
        format!(
            "Skipped (their models, from the shared development data, were absent): {}.\n\n",
            skipped.join("; ")
        )
    };
    let page = format!(
        "# Table size\n\n\
         Exact sizes of the tables `shieldc compile` writes (format version {}), \
         from `cargo xtask bench table-size` (also part of a plain `cargo xtask bench`). \
         `S` table rows (model states, or their row classes: the default),  `Q` DFA states, `M` masks in the dictionary; \
         \"per product state\" divides by the reachable product states, \"per cell\" by `S × Q`.\n\n\
         | table | S | Q | reachable product states | M | bytes | bytes / product state | bytes / cell |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n{rows}\n{skipped}\
         Where the bytes go: `step` (the precomputed step, `4 (S+1)(Q+1)`), `rows` \
         (decision rows, `72 (M+3)`), `product_mask` (`2 S Q`, kept for tools and the \
         quantitative section), the DFA (`delta`, `state_class`, `dfa_bad`), the \
         quantitative values, the CAN binding, the state encoder (its map, the \
         variables' ranges and names; `identity`, `dense` or `diagram`, whichever is \
         smallest, `docs/table-format.md`), and the rest (header, masks, orders, names, \
         postcard lengths).\n\n\
         | table | step | rows | product_mask | DFA | quant | binding | encoder | rest |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|\n{parts}\n\
         The step array dominates large tables: it is the price of the 40-instruction \
         step (`docs/table-format.md`, \"Why this layout\"). Row classes of model \
         states (`docs/shieldc.md`, \"Quotient\") shrink every state-sized array; \
         they are the default whenever there are fewer classes than model states, \
         since the table's own encoder leads from the system's variables to the \
         classes (`Shield::observe_valuation`). `--quotient off` keeps the table \
         by model states.\n\n\
         ## Multi-agent tables\n\n\
         Per-agent tables of `shieldc multi platoon` (the 4-car platoon, one table \
         per follower over its local view `v, v_front, d`) and of `shieldc multi \
         compile` on `examples/platoon/model/pair.prism`, indexed by row classes of \
         local states (the default) and with `--quotient off`.\n\n\
         | table | bytes | rows |\n|---|---:|---:|\n{multi}",
        shield_core::header::FORMAT_VERSION
    );
    let path = root.join(PAGE);
    std::fs::write(&path, page).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("table-size: wrote {PAGE}");
    Ok(())
}

/// The rows of the multi-agent section: every table the two commands write.
fn multi_rows(
    shieldc: &std::path::Path,
    root: &std::path::Path,
    work: &std::path::Path,
) -> Result<String, String> {
    let mut out = String::new();
    let bases: [(&str, &[&str]); 2] = [
        ("platoon (4 cars)", &["multi", "platoon", "--cars", "4"]),
        (
            "pair.prism, coalition `follower`",
            &[
                "multi",
                "compile",
                "examples/platoon/model/pair.prism",
                "--coalition",
                "follower",
                "--avoid",
                "gap_bad",
            ],
        ),
    ];
    // Each run by classes (the default) and with `--quotient off`.
    let runs = bases.iter().flat_map(|&(name, args)| {
        [
            (name.to_string(), args.to_vec()),
            (
                format!("{name}, `--quotient off`"),
                [args, &["--quotient", "off"][..]].concat(),
            ),
        ]
    });
    for (i, (name, args)) in runs.enumerate() {
        let dir = work.join(format!("multi{i}"));
        let _ = std::fs::remove_dir_all(&dir);
        let output = Command::new(shieldc)
            .args(args.iter())
            .arg("-o")
            .arg(&dir)
            .current_dir(root)
            .output()
            .map_err(|e| format!("could not start {}: {e}", shieldc.display()))?;
        if !output.status.success() {
            return Err(format!(
                "shieldc {args:?} failed:\n{}",
                String::from_utf8_lossy(&output.stderr)
            ));
        }
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        files.sort();
        for f in files {
            let bytes = std::fs::read(&f).map_err(|e| format!("{}: {e}", f.display()))?;
            let table = shield_core::Table::from_bytes(&bytes)
                .map_err(|e| format!("{}: the table does not load: {e}", f.display()))?;
            let file = f
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            writeln!(
                out,
                "| {name}: `{file}` | {} | {} |",
                bytes.len(),
                table.num_states()
            )
            .ok();
        }
    }
    Ok(out)
}

/// The unsigned integer after `"key":` in flat JSON.
fn number(json: &str, key: &str) -> Option<u64> {
    let pat = format!("\"{key}\":");
    let rest = &json[json.find(&pat)? + pat.len()..];
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok()
}
