//! The user LEDs of the MPS2 FPGA I/O block, as `embedded-hal` output pins.

use core::convert::Infallible;

use super::mmio::Reg;

/// FPGA I/O `LED0` register: bits 0 and 1 drive the two user LEDs.
const FPGAIO_LED0: Reg = Reg::at(0x4002_8000, 0x00);

/// One of the two user LEDs (0 or 1).
pub struct Led {
    bit: u32,
}

impl Led {
    /// LED `index` (0 or 1; other values address LED 1), initially off.
    pub fn new(index: u8) -> Self {
        let led = Led {
            bit: 1 << index.min(1),
        };
        FPGAIO_LED0.write(FPGAIO_LED0.read() & !led.bit);
        led
    }

    /// Whether the LED is lit.
    pub fn is_on(&self) -> bool {
        FPGAIO_LED0.read() & self.bit != 0
    }
}

impl embedded_hal::digital::ErrorType for Led {
    type Error = Infallible;
}

impl embedded_hal::digital::OutputPin for Led {
    fn set_low(&mut self) -> Result<(), Infallible> {
        FPGAIO_LED0.write(FPGAIO_LED0.read() & !self.bit);
        Ok(())
    }

    fn set_high(&mut self) -> Result<(), Infallible> {
        FPGAIO_LED0.write(FPGAIO_LED0.read() | self.bit);
        Ok(())
    }
}
