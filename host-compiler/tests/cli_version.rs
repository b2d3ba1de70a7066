//! `shieldc --version` names the crate version and the table format it
//! writes, both taken from the crates (never a number written twice).

mod cli_support;

use cli_support::{shieldc, text};

#[test]
fn version_names_the_crate_and_the_table_format() {
    let o = shieldc(&["--version"]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.starts_with(&format!("shieldc {} ", env!("CARGO_PKG_VERSION"))),
        "{out}"
    );
    assert!(
        out.contains(&format!(
            "table format {}",
            shield_core::header::FORMAT_VERSION
        )),
        "{out}"
    );
    assert!(
        out.contains(&format!(
            "binding section version {}",
            shield_core::binding::BINDING_VERSION
        )),
        "{out}"
    );
}
