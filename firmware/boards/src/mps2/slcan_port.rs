//! The simulated CAN bus of the QEMU boards: frames in SLCAN (Lawicel
//! ASCII) lines over the CMSDK UART, the framing USB-CAN adapters use, so
//! that a host can drive the firmware like a real bus (`slcand`, or a test
//! harness writing `t0B48...\r` lines).
//!
//! Received lines are decoded with `shield_core::slcan::Decoder`; frames
//! sent go out as `shield_core::slcan::encode` lines. The SLCAN "close
//! channel" command `C` ends the session ([`PortError::Closed`]), which the
//! QEMU tests use to stop the firmware cleanly.

use embedded_can::ErrorKind;
use shield_core::slcan::{encode, Decoder, SlcanError, MAX_LINE};

use super::Uart;
use crate::can::{BusHealth, CanFrame};

/// What can go wrong on the SLCAN channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortError {
    /// A line that is not a frame (noise, an unsupported command).
    Line(SlcanError),
    /// The host sent `C` (close the channel).
    Closed,
}

impl embedded_can::Error for PortError {
    fn kind(&self) -> ErrorKind {
        match self {
            PortError::Line(_) => ErrorKind::Other,
            PortError::Closed => ErrorKind::Other,
        }
    }
}

/// An `embedded-can` port over SLCAN on a UART.
pub struct SlcanPort {
    uart: Uart,
    decoder: Decoder,
}

impl SlcanPort {
    /// A port on `uart`.
    pub fn new(uart: Uart) -> Self {
        SlcanPort {
            uart,
            decoder: Decoder::new(),
        }
    }
}

impl embedded_can::nb::Can for SlcanPort {
    type Frame = CanFrame;
    type Error = PortError;

    /// Queues `frame` as one SLCAN line (the UART transmits byte by byte;
    /// there is no mailbox to displace, so the result is always `None`).
    fn transmit(&mut self, frame: &CanFrame) -> nb::Result<Option<CanFrame>, PortError> {
        let mut line = [0u8; MAX_LINE];
        let n = encode(frame.inner(), &mut line);
        for &b in line.iter().take(n) {
            self.uart.write_byte(b);
        }
        Ok(None)
    }

    /// Decodes the bytes waiting on the UART; a frame once a line is complete.
    fn receive(&mut self) -> nb::Result<CanFrame, PortError> {
        while let Some(byte) = self.uart.try_read_byte() {
            match self.decoder.push(byte) {
                None => {}
                Some(Ok(frame)) => return Ok(CanFrame(frame)),
                Some(Err(SlcanError::NotAFrame(b'C'))) => {
                    return Err(nb::Error::Other(PortError::Closed))
                }
                Some(Err(e)) => return Err(nb::Error::Other(PortError::Line(e))),
            }
        }
        Err(nb::Error::WouldBlock)
    }
}

impl BusHealth for SlcanPort {
    /// A simulated bus has no error confinement: never bus-off.
    fn bus_off_count(&mut self) -> u32 {
        0
    }
}
