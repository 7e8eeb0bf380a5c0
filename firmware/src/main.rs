//! The cube's controller on an STM32F405 (Cortex-M4F): the control crate's estimator, laws
//! and allocation in f32, behind the step protocol (crates/cubli-protocol/PROTOCOL.md) on
//! USART1 at 115200 baud. The host sends the configuration, then one frame per physics step;
//! each is answered at once. Each reply carries the SysTick count of its computation: core
//! clock cycles on a board, virtual-clock ticks under QEMU.
//!
//! The chip runs from its 16 MHz internal oscillator as it comes out of reset (no PLL set-up:
//! boards differ in their crystals); the cycle counts do not depend on the clock.

#![no_std]
#![no_main]

mod usart;

use core::panic::PanicInfo;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use cubli_protocol::message::Ready;
use cubli_protocol::{Decoder, Onboard};

/// The core and APB2 clock out of reset, Hz.
const CLOCK_HZ: u32 = 16_000_000;
/// The serial line's speed, baud.
const BAUD: u32 = 115_200;
/// SysTick's counter is 24 bits wide.
const SYST_MASK: u32 = 0x00FF_FFFF;

#[entry]
fn main() -> ! {
    let Some(mut core) = cortex_m::Peripherals::take() else {
        halt()
    };
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(SYST_MASK);
    core.SYST.clear_current();
    core.SYST.enable_counter();
    let mut serial = usart::Usart1::new(CLOCK_HZ, BAUD);
    let mut decoder = Decoder::new();
    let mut board = Onboard::new(Ready {
        ticks: 1,
        reserved: 0,
        clock_hz: CLOCK_HZ,
    });
    loop {
        let byte = serial.read();
        if let Some(frame) = decoder.push(byte) {
            let out = board.handle(frame, |compute| {
                let start = SYST::get_current();
                compute();
                start.wrapping_sub(SYST::get_current()) & SYST_MASK
            });
            serial.write_all(out);
        }
    }
}

/// Every interrupt lands here (no device crate names them): USART1's is the only one enabled.
#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    if irqn == usart::IRQ {
        usart::on_interrupt();
    }
}

fn halt() -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

/// A panic stops the board: it answers no more, and the host reports it as stopped.
#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    halt()
}
