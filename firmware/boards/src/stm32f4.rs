//! STM32F407 (e.g. the STM32F4-Discovery board) as a two-bus interposer
//! through `stm32f4xx-hal`:
//!
//! | bus | controller | RX | TX |
//! |---|---|---|---|
//! | controller bus | bxCAN1 (master) | PB8 | PB9 |
//! | vehicle bus | bxCAN2 (slave, shares CAN1's filter banks) | PB12 | PB13 |
//!
//! Each needs its own transceiver (e.g. an SN65HVD230 per bus). The
//! intervention indicator is PD12 (the Discovery's green LED), SysTick is
//! the millisecond clock, and the independent watchdog (IWDG, its own
//! 32 kHz LSI oscillator) resets the chip when the service loop stops
//! feeding it.
//!
//! Built with `raw-uart` (the MAVLink gateway) the two links are USARTs
//! instead, raw bytes at [`LINK_BAUD`], 8N1, through `stm32f4xx-hal`'s
//! polled serial driver (`Serial`, which implements the `embedded-hal-nb`
//! serial traits the gateway uses):
//!
//! | link | USART | TX | RX |
//! |---|---|---|---|
//! | controller link (companion computer) | USART2 | PA2 | PA3 |
//! | vehicle link (autopilot, e.g. TELEM2) | USART3 | PD8 | PD9 |
//!
//! 3.3 V logic levels (a companion computer's UART or an autopilot's
//! TELEM port directly, TX to RX, RX to TX, common ground). The receive
//! side has a one-byte holding register and is polled: the service loop
//! must come back to each USART within one byte time (87 µs at
//! 115 200 baud), or the byte is lost (an overrun, counted as a receive
//! error). Not measured on a board; an interrupt- or DMA-driven receive
//! ring is the sturdier design for a busy link.
//!
//! Clocks: 8 MHz HSE (the Discovery's crystal; CAN needs a crystal's
//! accuracy), SYSCLK 168 MHz, APB1 42 MHz; both buses at 500 kbit/s.
//!
//! Bus-off: bxCAN's automatic bus-off management (`MCR.ABOM`, which
//! `bxcan`'s `enable` sets) takes a controller that went bus-off back
//! on the bus after 128 × 11 recessive bits, without software. The ports
//! watch `ESR.BOFF` and count every bus-off they see ([`BusHealth`]).

use embedded_can::Id;
use stm32f4xx_hal::gpio::{Output, PushPull, PD12};
use stm32f4xx_hal::rcc::Config;
use stm32f4xx_hal::watchdog::IndependentWatchdog;
use stm32f4xx_hal::{pac, prelude::*};

use crate::can::{BusHealth, CanFrame};
use crate::clock::Clock;

/// SYSCLK.
pub const CORE_HZ: u32 = 168_000_000;
/// bxCAN bit timing for 500 kbit/s from a 42 MHz APB1: prescaler 6,
/// BS1 = 11 tq, BS2 = 2 tq, SJW = 1 (sample point 85.7 %).
#[cfg(not(feature = "raw-uart"))]
const BTR_500K_AT_42MHZ: u32 = 0x001a_0005;
/// The first filter bank of CAN2: banks 0-13 filter CAN1, 14-27 CAN2.
#[cfg(not(feature = "raw-uart"))]
const CAN2_FIRST_BANK: u8 = 14;

/// The baud rate of both USART links of the `raw-uart` build (both sides
/// must run at the same rate: the gateway does not buffer a rate change).
#[cfg(feature = "raw-uart")]
pub const LINK_BAUD: u32 = 115_200;

/// The peripherals the raw-byte (MAVLink) gateway uses.
#[cfg(feature = "raw-uart")]
pub struct Parts {
    /// The controller link (companion computer): USART2.
    pub controller: stm32f4xx_hal::serial::Serial<pac::USART2>,
    /// The vehicle link (autopilot): USART3.
    pub vehicle: stm32f4xx_hal::serial::Serial<pac::USART3>,
    /// The intervention indicator.
    pub led: PD12<Output<PushPull>>,
    /// The millisecond clock.
    pub clock: Clock,
    /// The independent watchdog, not started yet ([`Watchdog::start`]).
    pub watchdog: Watchdog,
}

/// Brings up clocks, USART2 and USART3 at [`LINK_BAUD`], the LED and
/// SysTick. `None` if the device peripherals were already taken (or a
/// USART refused its configuration, which cannot happen at this baud rate).
#[cfg(feature = "raw-uart")]
pub fn init(core: cortex_m::Peripherals) -> Option<Parts> {
    use stm32f4xx_hal::serial::{config::Config as SerialConfig, SerialExt};
    let dp = pac::Peripherals::take()?;
    let mut rcc = dp
        .RCC
        .freeze(Config::hse(8.MHz()).sysclk(CORE_HZ.Hz()).pclk1(42.MHz()));
    let gpioa = dp.GPIOA.split(&mut rcc);
    let gpiod = dp.GPIOD.split(&mut rcc);
    let config = SerialConfig::default().baudrate(LINK_BAUD.bps());
    let controller = dp
        .USART2
        .serial((gpioa.pa2, gpioa.pa3), config, &mut rcc)
        .ok()?;
    let vehicle = dp
        .USART3
        .serial((gpiod.pd8, gpiod.pd9), config, &mut rcc)
        .ok()?;
    Some(Parts {
        controller,
        vehicle,
        led: gpiod.pd12.into_push_pull_output(),
        clock: Clock::start(core.SYST, CORE_HZ),
        watchdog: Watchdog {
            iwdg: IndependentWatchdog::new(dp.IWDG),
        },
    })
}

/// The peripherals the gateway uses.
#[cfg(not(feature = "raw-uart"))]
pub struct Parts {
    /// The controller bus: bxCAN1.
    pub controller: BxCanPort<pac::CAN1>,
    /// The vehicle bus: bxCAN2.
    pub vehicle: BxCanPort<pac::CAN2>,
    /// The intervention indicator.
    pub led: PD12<Output<PushPull>>,
    /// The millisecond clock.
    pub clock: Clock,
    /// The independent watchdog, not started yet ([`Watchdog::start`]).
    pub watchdog: Watchdog,
}

/// Brings up clocks, CAN1 and CAN2 (both accepting every frame), the LED
/// and SysTick. `None` if the device peripherals were already taken.
#[cfg(not(feature = "raw-uart"))]
pub fn init(core: cortex_m::Peripherals) -> Option<Parts> {
    let dp = pac::Peripherals::take()?;
    let mut rcc = dp
        .RCC
        .freeze(Config::hse(8.MHz()).sysclk(CORE_HZ.Hz()).pclk1(42.MHz()));
    let gpiob = dp.GPIOB.split(&mut rcc);
    let gpiod = dp.GPIOD.split(&mut rcc);
    // CAN1 first: CAN2 is a slave of CAN1 (its filters and its clock
    // depend on CAN1 being enabled).
    let can1 = dp.CAN1.can((gpiob.pb9, gpiob.pb8), &mut rcc);
    let can2 = dp.CAN2.can((gpiob.pb13, gpiob.pb12), &mut rcc);
    let mut can1 = bxcan::Can::builder(can1)
        .set_bit_timing(BTR_500K_AT_42MHZ)
        .enable();
    let can2 = bxcan::Can::builder(can2)
        .set_bit_timing(BTR_500K_AT_42MHZ)
        .enable();
    {
        let mut filters = can1.modify_filters();
        filters.set_split(CAN2_FIRST_BANK);
        filters.enable_bank(0, bxcan::Fifo::Fifo0, bxcan::filter::Mask32::accept_all());
        filters.slave_filters().enable_bank(
            CAN2_FIRST_BANK,
            bxcan::Fifo::Fifo0,
            bxcan::filter::Mask32::accept_all(),
        );
    }
    Some(Parts {
        controller: BxCanPort::new(can1),
        vehicle: BxCanPort::new(can2),
        led: gpiod.pd12.into_push_pull_output(),
        clock: Clock::start(core.SYST, CORE_HZ),
        watchdog: Watchdog {
            iwdg: IndependentWatchdog::new(dp.IWDG),
        },
    })
}

/// The independent watchdog (IWDG). Once started it cannot be stopped;
/// it resets the chip when not fed within its period.
pub struct Watchdog {
    iwdg: IndependentWatchdog,
}

impl Watchdog {
    /// Starts the watchdog with a period of `period_ms` milliseconds.
    pub fn start(&mut self, period_ms: u32) {
        self.iwdg.start(period_ms.millis());
    }

    /// Restarts the count.
    pub fn feed(&mut self) {
        self.iwdg.feed();
    }
}

/// A bxCAN instance the port can read the error status register of.
pub trait ErrorStatus {
    /// Whether the controller is bus-off now (`ESR.BOFF`).
    fn bus_off() -> bool;
}

impl ErrorStatus for pac::CAN1 {
    fn bus_off() -> bool {
        // SAFETY: a read of CAN1's error status register, which has no
        // side effects; the `bxcan` driver owning CAN1 never writes ESR
        // fields other than LEC, so the read races with nothing it does.
        unsafe { (*pac::CAN1::ptr()).esr().read().boff().bit_is_set() }
    }
}

impl ErrorStatus for pac::CAN2 {
    fn bus_off() -> bool {
        // SAFETY: as for CAN1: a side-effect-free read of CAN2's ESR.
        unsafe { (*pac::CAN2::ptr()).esr().read().boff().bit_is_set() }
    }
}

/// A bxCAN instance as an `embedded-can` port of [`CanFrame`]s.
pub struct BxCanPort<I>
where
    I: stm32f4xx_hal::can::Instance,
    stm32f4xx_hal::can::Can<I>: bxcan::Instance,
{
    can: bxcan::Can<stm32f4xx_hal::can::Can<I>>,
    /// Whether the last poll saw the controller bus-off.
    was_off: bool,
    /// Bus-off entries seen.
    bus_offs: u32,
}

impl<I> BxCanPort<I>
where
    I: stm32f4xx_hal::can::Instance,
    stm32f4xx_hal::can::Can<I>: bxcan::Instance,
{
    #[cfg_attr(feature = "raw-uart", allow(dead_code))] // CAN builds only
    fn new(can: bxcan::Can<stm32f4xx_hal::can::Can<I>>) -> Self {
        BxCanPort {
            can,
            was_off: false,
            bus_offs: 0,
        }
    }
}

impl<I: ErrorStatus> BusHealth for BxCanPort<I>
where
    I: stm32f4xx_hal::can::Instance,
    stm32f4xx_hal::can::Can<I>: bxcan::Instance,
{
    fn bus_off_count(&mut self) -> u32 {
        let off = I::bus_off();
        if off && !self.was_off {
            self.bus_offs = self.bus_offs.wrapping_add(1);
        }
        self.was_off = off;
        self.bus_offs
    }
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

impl<I> embedded_can::nb::Can for BxCanPort<I>
where
    I: stm32f4xx_hal::can::Instance,
    stm32f4xx_hal::can::Can<I>: bxcan::Instance,
{
    type Frame = CanFrame;
    type Error = PortError;

    /// Puts `frame` into a free mailbox, or into the mailbox of a pending
    /// frame of lower priority, which is then returned (`Ok(Some(..))`):
    /// the caller must queue it again, it has not been sent.
    fn transmit(&mut self, frame: &CanFrame) -> nb::Result<Option<CanFrame>, PortError> {
        let f: bxcan::Frame = convert(frame).ok_or(nb::Error::Other(PortError::BadFrame))?;
        match self.can.transmit(&f) {
            Ok(status) => Ok(status.dequeued_frame().and_then(convert)),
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
