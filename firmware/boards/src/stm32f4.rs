//! STM32F407 (e.g. the STM32F4-Discovery board) with bxCAN1 on PB8 (RX) /
//! PB9 (TX) through `stm32f4xx-hal`, the intervention indicator on PD12
//! (the Discovery's green LED) and SysTick as the millisecond clock.
//!
//! Clocks: 8 MHz HSE (the Discovery's crystal; CAN needs a crystal's
//! accuracy), SYSCLK 168 MHz, APB1 42 MHz; CAN at 500 kbit/s.

use embedded_can::Id;
use stm32f4xx_hal::gpio::{Output, PushPull, PD12};
use stm32f4xx_hal::rcc::Config;
use stm32f4xx_hal::{pac, prelude::*};

use crate::can::CanFrame;
use crate::clock::Clock;

/// SYSCLK.
pub const CORE_HZ: u32 = 168_000_000;
/// bxCAN bit timing for 500 kbit/s from a 42 MHz APB1: prescaler 6,
/// BS1 = 11 tq, BS2 = 2 tq, SJW = 1 (sample point 85.7 %).
const BTR_500K_AT_42MHZ: u32 = 0x001a_0005;

/// The peripherals the gateway uses.
pub struct Parts {
    /// bxCAN1.
    pub can: BxCanPort,
    /// The intervention indicator.
    pub led: PD12<Output<PushPull>>,
    /// The millisecond clock.
    pub clock: Clock,
}

/// Brings up clocks, CAN1 (accepting every frame), the LED and SysTick.
/// `None` if the device peripherals were already taken.
pub fn init(core: cortex_m::Peripherals) -> Option<Parts> {
    let dp = pac::Peripherals::take()?;
    let mut rcc = dp
        .RCC
        .freeze(Config::hse(8.MHz()).sysclk(CORE_HZ.Hz()).pclk1(42.MHz()));
    let gpiob = dp.GPIOB.split(&mut rcc);
    let gpiod = dp.GPIOD.split(&mut rcc);
    let can = dp.CAN1.can((gpiob.pb9, gpiob.pb8), &mut rcc);
    let mut can = bxcan::Can::builder(can)
        .set_bit_timing(BTR_500K_AT_42MHZ)
        .enable();
    can.modify_filters()
        .enable_bank(0, bxcan::Fifo::Fifo0, bxcan::filter::Mask32::accept_all());
    Some(Parts {
        can: BxCanPort { can },
        led: gpiod.pd12.into_push_pull_output(),
        clock: Clock::start(core.SYST, CORE_HZ),
    })
}

/// bxCAN1 as an `embedded-can` port of [`CanFrame`]s.
pub struct BxCanPort {
    can: bxcan::Can<stm32f4xx_hal::can::Can<pac::CAN1>>,
}

/// What can go wrong on bxCAN.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortError {
    /// A receive FIFO overran: frames were lost.
    Overrun,
    /// A frame bxCAN cannot represent (never happens for a valid `CanFrame`).
    BadFrame,
}

impl embedded_can::Error for PortError {
    fn kind(&self) -> embedded_can::ErrorKind {
        match self {
            PortError::Overrun => embedded_can::ErrorKind::Overrun,
            PortError::BadFrame => embedded_can::ErrorKind::Other,
        }
    }
}

/// Re-builds a frame in another `embedded-can` frame type.
fn convert<A: embedded_can::Frame, B: embedded_can::Frame>(f: &A) -> Option<B> {
    let id: Id = f.id();
    if f.is_remote_frame() {
        B::new_remote(id, f.dlc())
    } else {
        B::new(id, f.data())
    }
}

impl embedded_can::nb::Can for BxCanPort {
    type Frame = CanFrame;
    type Error = PortError;

    fn transmit(&mut self, frame: &CanFrame) -> nb::Result<Option<CanFrame>, PortError> {
        let f: bxcan::Frame = convert(frame).ok_or(nb::Error::Other(PortError::BadFrame))?;
        match self.can.transmit(&f) {
            Ok(status) => Ok(status.dequeued_frame().and_then(|d| convert(d))),
            Err(nb::Error::WouldBlock) => Err(nb::Error::WouldBlock),
            Err(nb::Error::Other(never)) => match never {},
        }
    }

    fn receive(&mut self) -> nb::Result<CanFrame, PortError> {
        match self.can.receive() {
            Ok(f) => convert(&f).ok_or(nb::Error::Other(PortError::BadFrame)),
            Err(nb::Error::WouldBlock) => Err(nb::Error::WouldBlock),
            Err(nb::Error::Other(_)) => Err(nb::Error::Other(PortError::Overrun)),
        }
    }
}
