//! The README, the examples and the docs need nothing outside the
//! repository: no file of them names `../shared` (the shared benchmark
//! data beside a development checkout, which a clone of the project does
//! not have). The commands themselves are run by `cargo xtask readme`.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repository")
        .to_path_buf()
}

/// Every file under `dir` (or `dir` itself, if it is a file).
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    if dir.is_file() {
        out.push(dir.to_path_buf());
        return;
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("a directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        files(&p, out);
    }
}

#[test]
fn readme_examples_and_docs_do_not_name_shared_data() {
    let root = root();
    let mut all = Vec::new();
    for part in ["README.md", "examples", "docs"] {
        files(&root.join(part), &mut all);
    }
    assert!(all.len() > 20, "found only {} files", all.len());
    let needle = b"../shared";
    let mut hits = Vec::new();
    for path in &all {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
            if line.windows(needle.len()).any(|w| w == needle) {
                hits.push(format!(
                    "{}:{}: {}",
                    path.strip_prefix(&root).unwrap_or(path).display(),
                    i + 1,
                    String::from_utf8_lossy(line).trim()
                ));
            }
        }
    }
    assert!(
        hits.is_empty(),
        "these lines need files outside the repository:\n{}",
        hits.join("\n")
    );
}

#[test]
fn every_dbc_a_binding_names_is_in_the_repository() {
    let root = root();
    let mut all = Vec::new();
    files(&root.join("examples"), &mut all);
    let mut bindings = 0;
    for path in all
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
    {
        let text = std::fs::read_to_string(path).unwrap();
        for line in text.lines() {
            let Some(rest) = line.trim().strip_prefix("dbc") else {
                continue;
            };
            let Some(value) = rest.trim().strip_prefix('=') else {
                continue;
            };
            let name = value.split('#').next().unwrap().trim().trim_matches('"');
            let dbc = path.parent().unwrap().join(name);
            let canonical = std::fs::canonicalize(&dbc)
                .unwrap_or_else(|e| panic!("{}: {} : {e}", path.display(), dbc.display()));
            assert!(
                canonical.starts_with(std::fs::canonicalize(&root).unwrap()),
                "{} names {}, outside the repository",
                path.display(),
                canonical.display()
            );
            bindings += 1;
        }
    }
    assert!(bindings >= 1, "no binding of the examples names a DBC file");
}
