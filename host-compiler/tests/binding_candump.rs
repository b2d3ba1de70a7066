//! candump logs: parsing, formatting, round trips and errors.

use host_compiler::candump::{self, LogEntry};
use proptest::prelude::*;
use shield_core::binding::{Frame, MAX_EXTENDED_ID, MAX_STANDARD_ID};

#[test]
fn parses_the_issue_example() {
    let log = candump::parse("t.log", "(1700000000.000000) can0 0B4#0000000000001A2B\n").unwrap();
    assert_eq!(log.len(), 1);
    let e = &log[0];
    assert_eq!(e.time_us, 1_700_000_000_000_000);
    assert_eq!(e.interface, "can0");
    assert_eq!(
        e.frame,
        Frame::new(0xB4, false, &[0, 0, 0, 0, 0, 0, 0x1A, 0x2B]).unwrap()
    );
    assert_eq!(
        candump::format(&log),
        "(1700000000.000000) can0 0B4#0000000000001A2B\n"
    );
}

#[test]
fn extended_remote_empty_and_comments() {
    let text = "# a comment\n\n(1.5) vcan1 12345678#DEADBEEF\r\n(2.000001) can0 123#R\n(3.000000) can0 7FF#R8\n(4.000000) can0 001#\n";
    let log = candump::parse("t.log", text).unwrap();
    assert_eq!(log.len(), 4);
    assert_eq!(log[0].time_us, 1_500_000);
    assert!(log[0].frame.is_extended());
    assert_eq!(log[0].frame.id(), 0x1234_5678);
    assert_eq!(log[0].frame.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
    assert!(log[1].frame.is_remote() && log[1].frame.is_empty());
    assert!(log[2].frame.is_remote() && log[2].frame.len() == 8);
    assert!(log[3].frame.is_empty());
    let again = candump::parse("t.log", &candump::format(&log)).unwrap();
    assert_eq!(again, log);
    assert_eq!(
        candump::format_entry(&log[0]),
        "(1.500000) vcan1 12345678#DEADBEEF"
    );
}

#[test]
fn errors_name_the_line() {
    for (text, line, what) in [
        ("(1.0) can0 0B4#00\n1.0 can0 0B4#00\n", 2, "parentheses"),
        ("(1.0) can0 0B4#0\n", 1, "two hex digits"),
        ("(1.0) can0 0B4#GG\n", 1, "not hex"),
        ("(1.0) can0 0B#00\n", 1, "3 (standard) or 8"),
        ("(1.0) can0 800#00\n", 1, "out of range"),
        ("(1.0) can0 0B4##100\n", 1, "CAN FD"),
        ("(x) can0 0B4#00\n", 1, "time stamp"),
        ("(1.0) can0\n", 1, "expected"),
        ("(1.0) can0 0B4#000000000000000000\n", 1, "0 to 8 bytes"),
    ] {
        let err = candump::parse("t.log", text).unwrap_err();
        assert_eq!(err.line, line, "{text}");
        assert!(
            err.message.contains(what),
            "`{}` lacks `{what}`",
            err.message
        );
        let _ = format!("{:?}", miette::Report::new(err));
    }
}

proptest! {
    #[test]
    fn format_then_parse_round_trips(
        time_us in 0u64..4_000_000_000_000_000,
        id in any::<u32>(),
        extended in any::<bool>(),
        remote in any::<bool>(),
        data in proptest::collection::vec(any::<u8>(), 0..=8),
        iface in "[a-z]{1,4}[0-9]",
    ) {
        let id = if extended { id & MAX_EXTENDED_ID } else { id & MAX_STANDARD_ID };
        let frame = if remote { Frame::remote(id, extended, data.len() as u8) } else { Frame::new(id, extended, &data) }.unwrap();
        let e = LogEntry { time_us, interface: iface, frame };
        let text = candump::format(std::slice::from_ref(&e));
        prop_assert_eq!(candump::parse("p.log", &text).unwrap(), vec![e]);
    }

    #[test]
    fn garbage_never_panics(text in "\\PC{0,80}") {
        let _ = candump::parse("g.log", &text);
    }
}
