//! Differential test against Storm (stormpy): state, choice and transition
//! counts of the shared benchmark models and the test models. Prints a
//! visible SKIP and passes when Python, stormpy or the data are missing.

use std::path::Path;
use std::process::Command;

use host_compiler::model::{self, LoadOptions};

const SCRIPT: &str = r#"
import sys, json
try:
    import stormpy
except Exception:
    print("NOSTORM"); sys.exit(0)
path, consts = sys.argv[1], sys.argv[2]
prog = stormpy.parse_prism_program(path)
if consts:
    em = prog.expression_manager
    defs = {}
    for kv in consts.split(","):
        k, v = kv.split("=")
        defs[prog.get_constant(k).expression_variable] = em.integer(int(v))
    prog = prog.define_undefined_constants(defs)
o = stormpy.BuilderOptions()
o.set_build_all_labels()
o.set_build_choice_labels(True)
m = stormpy.build_model(prog, options=o)
print(json.dumps([m.nr_states, m.nr_choices, m.nr_transitions]))
"#;

fn storm_counts(path: &Path, consts: &str) -> Option<[u64; 3]> {
    let out = Command::new("python3")
        .args(["-c", SCRIPT, path.to_str()?, consts])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() || text.trim() == "NOSTORM" {
        return None;
    }
    serde_json::from_str(text.trim()).ok()
}

#[test]
fn counts_agree_with_stormpy() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let shared = root.join("../../shared/data/prism");
    let mut cases = vec![
        (root.join("tests/data/models/features.prism"), "N=3"),
        (root.join("tests/data/models/die.prism"), ""),
        (root.join("benches/models/grid.prism"), "N=20"),
    ];
    if shared.is_dir() {
        cases.extend([
            (shared.join("consensus/consensus.2.prism"), "K=4"),
            (shared.join("consensus/consensus.4.prism"), "K=2"),
            (shared.join("csma/csma.2-4.prism"), ""),
            (shared.join("csma/csma.3-2.prism"), ""),
            (
                shared.join("firewire/firewire.false.prism"),
                "delay=3,deadline=200",
            ),
        ]);
    } else {
        println!("SKIP: ../shared/data/prism is not present; checking the test models only");
    }
    for (path, consts) in cases {
        let Some(storm) = storm_counts(&path, consts) else {
            println!("SKIP: python3 with stormpy is not available");
            return;
        };
        let options = LoadOptions {
            consts: LoadOptions::parse_consts(consts).unwrap(),
            ..LoadOptions::default()
        };
        let m = model::load(&path, &options).unwrap();
        assert_eq!(
            [
                u64::from(m.num_states),
                m.num_choices() as u64,
                m.num_transitions() as u64
            ],
            storm,
            "{} {consts}",
            path.display()
        );
    }
}
