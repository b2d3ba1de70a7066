//! Certified bindings: a binding whose command decoding reads one action as
//! another is refused by `shieldc compile`, and, forced into a table, fails
//! `shieldc check` (`host_compiler::binding::certify`).
//!
//! The case is the one an independent review found: in the ACC example,
//! `actions = ["brake", "brake", "accel"]` gives `coast` no bin, so its
//! sent value 0.0 falls in brake's bin and every `coast` command would be
//! read as `brake` and forwarded unblocked.

mod cli_support;

use std::path::{Path, PathBuf};

use cli_support::{compile_acc, repo, shieldc, text, tmp as tmp_in, words, ACC_FORMULA};
use shield_core::binding::BindingSpec;
use shield_core::Table;

fn tmp(name: &str) -> PathBuf {
    tmp_in("binding_certify", name)
}

/// The ACC binding with `actions` replaced, its DBC path made absolute.
fn acc_binding_with(actions: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo("examples/acc/binding.toml")).unwrap();
    let dbc = std::fs::canonicalize(repo("examples/acc/acc.dbc")).unwrap();
    let original = "actions = [\"brake\", \"coast\", \"accel\"]";
    assert!(text.contains(original), "the example binding changed");
    let changed = text.replace(original, actions).replace(
        "dbc = \"acc.dbc\"",
        &format!("dbc = {:?}", dbc.display().to_string()),
    );
    let path = tmp(&format!("binding-{}.toml", changed.len()));
    std::fs::write(&path, changed).unwrap();
    path
}

fn compile(binding: &Path, out: &Path) -> std::process::Output {
    compile_acc(binding.to_str().unwrap(), out)
}

fn check(table: &Path, binding: Option<&Path>) -> std::process::Output {
    let model = repo("examples/acc/acc.prism");
    let table = table.to_str().unwrap();
    let mut args = vec!["check", table, "--model", &model, "--formula", ACC_FORMULA];
    let binding = binding.map(|b| b.to_str().unwrap().to_owned());
    if let Some(b) = &binding {
        args.extend(["--binding", b]);
    }
    shieldc(&args)
}

#[test]
fn compile_refuses_an_action_without_a_bin_with_its_span() {
    let binding = acc_binding_with("actions = [\"brake\", \"brake\", \"accel\"]");
    let o = compile(&binding, &tmp("alias.bin"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains("action `brake` names a second bin of the command signal"),
        "{w}"
    );
    // The span points at the second "brake" of the actions array.
    assert!(w.contains("named again here"), "{w}");
}

#[test]
fn compile_refuses_an_emitted_action_without_a_bin() {
    // Two bins only: `coast` may be emitted (the fallback list names it)
    // but has no bin, so its value is read as `brake`.
    let original = std::fs::read_to_string(repo("examples/acc/binding.toml")).unwrap();
    let dbc = std::fs::canonicalize(repo("examples/acc/acc.dbc")).unwrap();
    let changed = original
        .replace(
            "actions = [\"brake\", \"coast\", \"accel\"]",
            "actions = [\"brake\", \"accel\"]",
        )
        .replace(
            "thresholds = [-0.5, 0.5]                            # m/s^2",
            "thresholds = [0.5]",
        )
        .replace(
            "dbc = \"acc.dbc\"",
            &format!("dbc = {:?}", dbc.display().to_string()),
        );
    let path = tmp("two-bins.toml");
    std::fs::write(&path, changed).unwrap();
    let o = compile(&path, &tmp("two-bins.bin"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains("the shield may emit `coast`, but no bin of the command signal is `coast`"),
        "{w}"
    );
    assert!(w.contains("is read as `brake`"), "{w}");
}

#[test]
fn the_example_binding_is_certified_by_check() {
    let good = tmp("good.bin");
    let o = compile(Path::new(&repo("examples/acc/binding.toml")), &good);
    assert!(o.status.success(), "{}", text(&o));
    for binding in [
        None,
        Some(Path::new(&repo("examples/acc/binding.toml")).to_path_buf()),
    ] {
        let o = check(&good, binding.as_deref());
        assert!(o.status.success(), "{}", text(&o));
        let w = words(&o);
        assert!(
            w.contains("binding command 3 emitted action(s) read back as themselves (3 bins"),
            "{w}"
        );
    }
}

#[test]
fn an_aliasing_binding_forced_into_a_table_fails_check() {
    let good = tmp("good-for-forcing.bin");
    let o = compile(Path::new(&repo("examples/acc/binding.toml")), &good);
    assert!(o.status.success(), "{}", text(&o));
    let bytes = std::fs::read(&good).unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    let section = table.body().binding.unwrap();
    let mut spec = BindingSpec::from_bytes(section).unwrap();
    let brake = table.action_by_name("brake").unwrap();
    let accel = table.action_by_name("accel").unwrap();
    spec.command.bin_action = heapless::Vec::from_slice(&[brake, brake, accel]).unwrap();
    let forced_section = postcard::to_stdvec(&spec).unwrap();
    // `attach_binding` loads the result and builds a gateway on it: the
    // section is structurally valid, only its meaning is wrong.
    let forced = host_compiler::binding::attach_binding(&bytes, &forced_section)
        .expect("the aliasing section is structurally valid");
    let forced_path = tmp("forced.bin");
    std::fs::write(&forced_path, forced).unwrap();
    for binding in [
        None,
        Some(Path::new(&repo("examples/acc/binding.toml")).to_path_buf()),
    ] {
        let o = check(&forced_path, binding.as_deref());
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        let w = words(&o);
        assert!(w.contains("binding command FAILED"), "{w}");
        assert!(
            w.contains("action `brake` owns proposal bins 0 and 1"),
            "{w}"
        );
    }
    // Only the bins changed: the duplicate alone is caught first, and with
    // distinct but wrong bins (coast's value in accel's bin) the read-back
    // names the confusion.
    spec.command.bin_action =
        heapless::Vec::from_slice(&[brake, accel, table.action_by_name("coast").unwrap()]).unwrap();
    let section = postcard::to_stdvec(&spec).unwrap();
    let forced = host_compiler::binding::attach_binding(&bytes, &section).unwrap();
    std::fs::write(&forced_path, forced).unwrap();
    let o = check(&forced_path, None);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains("the value sent for `coast` (raw 0) is read back as `accel`"),
        "{w}"
    );
    let o = shieldc(&[
        "check",
        forced_path.to_str().unwrap(),
        "--model",
        &repo("examples/acc/acc.prism"),
        "--formula",
        ACC_FORMULA,
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["ok"], false);
    assert_eq!(v["binding_command"]["ok"], false);
}
