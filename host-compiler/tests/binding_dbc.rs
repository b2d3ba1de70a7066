//! The DBC reader on the real opendbc files in `../shared/data/dbc`.

use std::path::PathBuf;

use host_compiler::binding::dbc::Dbc;
use shield_core::binding::{ByteOrder, Layout};

fn dbc_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/dbc"
    ));
    if dir.is_dir() {
        Some(dir)
    } else {
        println!("SKIP: {} is missing", dir.display());
        None
    }
}

#[test]
fn reads_all_three_dbc_files_completely() {
    let Some(dir) = dbc_dir() else { return };
    // Counts of `BO_` and ` SG_` lines in the files.
    for (file, messages, signals) in [
        ("toyota_2017.dbc", 50, 310),
        ("toyota_2017_ref_pt.dbc", 143, 1315),
        ("toyota_adas.dbc", 33, 179),
    ] {
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text.lines().filter(|l| l.starts_with("BO_ ")).count(),
            messages
        );
        let dbc = Dbc::load(&path).unwrap();
        assert_eq!(dbc.messages.len(), messages, "{file}");
        assert_eq!(dbc.num_signals(), signals, "{file}");
        for m in &dbc.messages {
            assert!(m.len <= 8, "{file}: {} has {} bytes", m.name, m.len);
            for s in &m.signals {
                let layout = s
                    .layout()
                    .unwrap_or_else(|| panic!("{file}: {}.{} does not fit", m.name, s.name));
                assert!(
                    layout.fits(m.len.max(1)) || m.len == 0,
                    "{file}: {}.{}",
                    m.name,
                    s.name
                );
            }
        }
    }
}

#[test]
fn toyota_signals_have_their_dbc_layouts() {
    let Some(dir) = dbc_dir() else { return };
    let dbc = Dbc::load(&dir.join("toyota_2017.dbc")).unwrap();
    let speed = dbc.message("SPEED").unwrap();
    assert_eq!((speed.key, speed.len), (0xB4, 8));
    let s = speed.signal("SPEED").unwrap();
    assert_eq!(
        s.layout(),
        Some(Layout {
            start: 47,
            len: 16,
            order: ByteOrder::Motorola,
            signed: false,
            offset: 0,
            float: false,
        })
    );
    assert_eq!((s.factor, s.offset, s.unit.as_str()), (0.01, 0.0, "km/h"));
    let acc = dbc.message("ACC_CONTROL").unwrap();
    assert_eq!(acc.key, 835);
    let a = acc.signal("ACCEL_CMD").unwrap();
    assert_eq!(
        a.layout(),
        Some(Layout {
            start: 7,
            len: 16,
            order: ByteOrder::Motorola,
            signed: true,
            offset: 0,
            float: false,
        })
    );
    assert_eq!(a.factor, 0.001);
    let net = dbc.message("CLUTCH").unwrap().signal("ACCEL_NET").unwrap();
    assert_eq!(net.order, ByteOrder::Intel);
    assert_eq!((net.start, net.len, net.offset), (48, 16, -6.5536));
}

#[test]
fn bad_dbc_text_is_an_error_not_a_panic() {
    let r = Dbc::parse(
        std::path::Path::new("bad.dbc"),
        "BO_ notanumber X: 8 Y\n SG_ ",
    );
    assert!(r.is_err());
    let r = Dbc::load(std::path::Path::new("/nonexistent/file.dbc"));
    assert!(r.is_err());
}
