//! The cube's controller on an STM32F405 (Cortex-M4F): the control crate's estimator, laws and
//! allocation in f32, behind the step protocol (crates/cubli-protocol/PROTOCOL.md) on USART1 at
//! 115200 baud (`CUBLI_BAUD` at build time for another rate). The host sends the configuration,
//! then one frame per physics step; each is answered at once. Each reply carries the core clock
//! cycles of its computation, from the DWT's cycle counter where it counts (a board), else from
//! SysTick at the core clock (QEMU, which models no DWT, where with `-icount` its ticks are
//! instructions).
//!
//! The chip's registers are the `stm32f4` peripheral access crate's (`stm32f405`), its
//! interrupt vector too: USART1's receive interrupt is `#[interrupt] fn USART1` (`usart`).
//!
//! The replies' telemetry reports the deepest the stack has gone (`stack`), read every 64
//! frames, outside the counted computation.
//!
//! At start the core is brought to 168 MHz through the PLL from the 16 MHz internal
//! oscillator (every board has it, whatever its crystal), the flash at five wait states with
//! its prefetch and caches (`clock`); where the PLL does not lock (QEMU does not model the
//! clock tree) it stays at 16 MHz. The ready frame reports the clock reached.

#![no_std]
#![no_main]

mod clock;
mod option;
mod stack;
mod usart;

use core::panic::PanicInfo;

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{DWT, SYST};
use cortex_m_rt::entry;
use cubli_protocol::message::Ready;
use cubli_protocol::{Front, HEADER, Onboard, front};

/// The serial line's speed, baud: 115 200, or `CUBLI_BAUD` when the firmware is built (up to
/// 2 000 000 with the PLL locked: USART1 on APB2 at 84 MHz, oversampling by 16; 1 000 000 at
/// most on the 16 MHz oscillator).
const BAUD: u32 = match option_env!("CUBLI_BAUD") {
    Some(text) => option::number(text),
    None => 115_200,
};
const _: () = assert!(
    BAUD >= 9600 && BAUD <= 2_000_000,
    "CUBLI_BAUD: 9600 to 2000000 baud"
);
/// Whether the replies carry the telemetry when the configuration asks for it: yes, unless the
/// firmware is built with `CUBLI_TELEMETRY=0` (the shortest replies, for 1 kHz at 2 Mbaud).
const TELEMETRY: bool = match option_env!("CUBLI_TELEMETRY") {
    Some(text) => option::number(text) != 0,
    None => true,
};
/// SysTick's counter is 24 bits wide.
const SYST_MASK: u32 = 0x00FF_FFFF;
/// Frames between two readings of the stack's depth (each reads up to its 32 kB window).
const STACK_EVERY: u32 = 64;

#[entry]
fn main() -> ! {
    let mut stack = stack::Stack::paint();
    let (Some(mut core), Some(chip)) = (
        cortex_m::Peripherals::take(),
        stm32f4::stm32f405::Peripherals::take(),
    ) else {
        halt()
    };
    let clocks = clock::to_168_mhz(&chip.RCC, &chip.PWR, &chip.FLASH);
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(SYST_MASK);
    core.SYST.clear_current();
    core.SYST.enable_counter();
    core.DCB.enable_trace();
    core.DWT.enable_cycle_counter();
    let dwt = cycles_count();
    let mut serial = usart::Usart1::new(chip.USART1, &chip.RCC, &chip.GPIOA, clocks.apb2_hz, BAUD);
    let flags = if serial.sends_by_interrupt() {
        Ready::BY_INTERRUPT
    } else {
        0
    };
    let mut board = Onboard::new(Ready::new(1, flags, clocks.core_hz));
    if !TELEMETRY {
        board = board.without_telemetry();
    }
    let mut frames = 0u32;
    // How many bytes the next look at the received ones needs (a header, then the whole
    // frame), so a frame is checked and decoded once, when it is whole.
    let mut need = HEADER;
    loop {
        serial.wait_for(need);
        let (n, frame) = match front(serial.received()) {
            Front::Need(n) => {
                need = n;
                continue;
            }
            Front::Skip(n) => {
                serial.take(n);
                need = HEADER;
                continue;
            }
            Front::Frame(n, frame) => (n, frame),
        };
        if frames.is_multiple_of(STACK_EVERY) {
            board.note_stack(stack.deepest());
        }
        frames = frames.wrapping_add(1);
        let out = board.handle(frame, |compute| {
            if dwt {
                let start = DWT::cycle_count();
                compute();
                DWT::cycle_count().wrapping_sub(start)
            } else {
                let start = SYST::get_current();
                compute();
                start.wrapping_sub(SYST::get_current()) & SYST_MASK
            }
        });
        serial.take(n);
        serial.write_all(out);
        need = HEADER;
    }
}

/// Whether the DWT's cycle counter runs: it moves over a few instructions on a Cortex-M4 that
/// has one (reads as zero where it is not modelled).
fn cycles_count() -> bool {
    if !DWT::has_cycle_counter() {
        return false;
    }
    let start = DWT::cycle_count();
    cortex_m::asm::delay(100);
    DWT::cycle_count() != start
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
