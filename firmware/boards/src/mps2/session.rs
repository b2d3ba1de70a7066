//! The QEMU tests' session-end channel of the raw-byte (MAVLink) builds:
//! a test-only control channel on UART1's receiver, never on the links.
//!
//! MAVLink has no "close channel" command like SLCAN's `C`, and no byte
//! sequence on a link may be reserved for the test harness (every byte
//! of a link goes through the gateway). So the harness ends a session on
//! UART1, the defmt log UART, whose receive side is otherwise unused: it
//! sends 8 bytes, two little-endian `u32`s, the number of bytes it wrote on
//! the controller link (UART0) and on the vehicle link (UART2). The
//! firmware ends the session (semihosting exit 0) once it has read that
//! many bytes from each link and sent everything they made. The counts
//! make the end independent of timing: bytes still on their way through
//! QEMU when the command arrives are read and handled first.
//!
//! Only the MPS2 (QEMU) builds have this channel; on the STM32F407 the
//! gateway serves forever.

use super::mmio::Reg;
use super::{CORE_HZ, UART1};

const DATA: Reg = Reg::at(UART1, 0x00);
const STATE: Reg = Reg::at(UART1, 0x04);
const CTRL: Reg = Reg::at(UART1, 0x08);
const BAUDDIV: Reg = Reg::at(UART1, 0x10);
const STATE_RX_FULL: u32 = 1 << 1;

/// The session-end command as it arrives on UART1's receiver.
pub struct SessionEnd {
    bytes: [u8; 8],
    len: usize,
}

impl SessionEnd {
    /// Enables UART1's transmitter (the defmt log, which enables the same
    /// bits on its first message) and receiver. Call once, before the
    /// first log message.
    pub fn new() -> SessionEnd {
        BAUDDIV.write(CORE_HZ / 115_200);
        CTRL.write(0b11);
        SessionEnd {
            bytes: [0; 8],
            len: 0,
        }
    }

    /// Reads what UART1 has received; once the whole command is in, the
    /// byte counts it names, `[controller link, vehicle link]` (and the
    /// same on every later call).
    ///
    /// Reading UART1's receive side does not disturb the logger, which
    /// only writes its data register and reads its transmit-full bit.
    pub fn poll(&mut self) -> Option<[u32; 2]> {
        while self.len < self.bytes.len() && STATE.read() & STATE_RX_FULL != 0 {
            self.bytes[self.len] = DATA.read() as u8;
            self.len += 1;
        }
        if self.len < self.bytes.len() {
            return None;
        }
        let b = self.bytes;
        Some([
            u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            u32::from_le_bytes([b[4], b[5], b[6], b[7]]),
        ])
    }
}

impl Default for SessionEnd {
    fn default() -> Self {
        Self::new()
    }
}
