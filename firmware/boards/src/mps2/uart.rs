//! The CMSDK APB UART: polled, byte-wise, with `embedded-io` traits and
//! the non-blocking `embedded-hal-nb` serial traits (the MAVLink gateway's
//! raw byte links).
//!
//! QEMU connects UART0 to the first `-serial` character device. The receive
//! side holds one byte; QEMU only delivers the next byte once the firmware
//! has read the previous one, so no input is lost however slowly the
//! firmware polls.

use core::convert::Infallible;

use super::mmio::Reg;

const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const BAUDDIV: usize = 0x10;

const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;
const CTRL_TX_EN: u32 = 1 << 0;
const CTRL_RX_EN: u32 = 1 << 1;

/// A CMSDK APB UART.
pub struct Uart {
    base: usize,
}

impl Uart {
    /// Enables transmitter and receiver of the UART at `base` with baud
    /// divider `core_hz / baud` (at least 16, as the CMSDK UART requires).
    pub fn new(base: usize, core_hz: u32, baud: u32) -> Self {
        let uart = Uart { base };
        let div = (core_hz / baud.max(1)).max(16);
        uart.reg(BAUDDIV).write(div);
        uart.reg(CTRL).write(CTRL_TX_EN | CTRL_RX_EN);
        uart
    }

    fn reg(&self, offset: usize) -> Reg {
        Reg::at(self.base, offset)
    }

    /// The next received byte, if one is waiting.
    pub fn try_read_byte(&mut self) -> Option<u8> {
        if self.reg(STATE).read() & STATE_RX_FULL != 0 {
            Some(self.reg(DATA).read() as u8)
        } else {
            None
        }
    }

    /// Sends one byte if the transmit buffer has room (`false`: full, try
    /// again later).
    pub fn try_write_byte(&mut self, byte: u8) -> bool {
        if self.reg(STATE).read() & STATE_TX_FULL != 0 {
            return false;
        }
        self.reg(DATA).write(byte as u32);
        true
    }

    /// Sends one byte, waiting while the transmit buffer is full.
    pub fn write_byte(&mut self, byte: u8) {
        while self.reg(STATE).read() & STATE_TX_FULL != 0 {
            core::hint::spin_loop();
        }
        self.reg(DATA).write(byte as u32);
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = Infallible;
}

impl embedded_io::Read for Uart {
    /// Blocks until at least one byte arrived, then returns what is waiting.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        if buf.is_empty() {
            return Ok(0);
        }
        let mut n = 0;
        while n < buf.len() {
            match self.try_read_byte() {
                Some(b) => {
                    buf[n] = b;
                    n += 1;
                }
                None if n > 0 => break,
                None => core::hint::spin_loop(),
            }
        }
        Ok(n)
    }
}

impl embedded_io::ReadReady for Uart {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(self.reg(STATE).read() & STATE_RX_FULL != 0)
    }
}

impl embedded_io::Write for Uart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        for &b in buf {
            self.write_byte(b);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        while self.reg(STATE).read() & STATE_TX_FULL != 0 {
            core::hint::spin_loop();
        }
        Ok(())
    }
}

impl embedded_hal_nb::serial::ErrorType for Uart {
    type Error = core::convert::Infallible;
}

impl embedded_hal_nb::serial::Read<u8> for Uart {
    /// The next received byte, or `WouldBlock` when none is waiting.
    fn read(&mut self) -> nb::Result<u8, Infallible> {
        self.try_read_byte().ok_or(nb::Error::WouldBlock)
    }
}

impl embedded_hal_nb::serial::Write<u8> for Uart {
    /// Queues one byte, or `WouldBlock` while the transmit buffer is full.
    fn write(&mut self, byte: u8) -> nb::Result<(), Infallible> {
        if self.try_write_byte(byte) {
            Ok(())
        } else {
            Err(nb::Error::WouldBlock)
        }
    }

    fn flush(&mut self) -> nb::Result<(), Infallible> {
        if self.reg(STATE).read() & STATE_TX_FULL != 0 {
            Err(nb::Error::WouldBlock)
        } else {
            Ok(())
        }
    }
}
