//! The clock tree (RM0090 sections 6 and 3), by the peripheral access crate's registers: the core
//! to 168 MHz through the PLL from the 16 MHz internal oscillator (HSI, on every board, whatever
//! its crystal), or from the board's crystal (HSE) when the firmware is built with `CUBLI_HSE_HZ`
//! (a whole number of MHz, 4 to 26; the HSI if the crystal does not start), the flash at five wait
//! states with prefetch and both ART caches on, APB1 at 42 MHz and APB2 at 84 MHz.
//!
//! Every wait on a ready flag is bounded: a chip (or an emulator, such as QEMU's
//! netduinoplus2, which does not model the RCC) whose PLL does not lock keeps running from
//! the HSI at 16 MHz, and [`Clocks`] says which clock was reached.

use stm32f4::stm32f405::{FLASH, PWR, RCC};

/// The PLL: 1 MHz into the VCO (PLLM, the source's MHz), x 336 (PLLN), / 2 for the core
/// (PLLP: 168 MHz), / 7 for USB (PLLQ: 48 MHz).
const PLLN: u16 = 336;
const PLLQ: u8 = 7;

/// The board's crystal, Hz (0: none asked for).
const HSE_HZ: u32 = match option_env!("CUBLI_HSE_HZ") {
    Some(text) => crate::option::number(text),
    None => 0,
};
const _: () = assert!(
    HSE_HZ == 0 || (HSE_HZ % 1_000_000 == 0 && HSE_HZ >= 4_000_000 && HSE_HZ <= 26_000_000),
    "CUBLI_HSE_HZ: a whole number of MHz from 4 to 26"
);

/// Reads of a ready flag before giving up: a PLL locks in some 100 us, a few thousand reads.
const READY_READS: u32 = 200_000;

/// The HSI, Hz.
pub const HSI_HZ: u32 = 16_000_000;
/// The core clock through the PLL, Hz.
pub const PLL_HZ: u32 = 168_000_000;

/// The clocks the chip runs at, Hz.
#[derive(Clone, Copy)]
pub struct Clocks {
    /// The core (and SysTick's).
    pub core_hz: u32,
    /// APB2's, which clocks USART1.
    pub apb2_hz: u32,
}

/// Whether `done` held within [`READY_READS`] reads.
fn wait(done: impl Fn() -> bool) -> bool {
    (0..READY_READS).any(|_| done())
}

/// Brings the core to 168 MHz from the HSI; stays on the HSI at 16 MHz if the PLL does not
/// lock or the switch does not take.
pub fn to_168_mhz(rcc: &RCC, pwr: &PWR, flash: &FLASH) -> Clocks {
    let hsi = Clocks {
        core_hz: HSI_HZ,
        apb2_hz: HSI_HZ,
    };
    rcc.apb1enr().modify(|_, w| w.pwren().set_bit());
    // Regulator scale 1, which 168 MHz needs.
    pwr.cr().modify(|_, w| w.vos().scale1());
    // The wait states before the faster clock (five: 168 MHz at 2.7 to 3.6 V), prefetch and
    // both caches, read back: the flash must not be read faster than it answers.
    flash.acr().write(|w| {
        w.latency()
            .ws5()
            .prften()
            .set_bit()
            .icen()
            .set_bit()
            .dcen()
            .set_bit()
    });
    if !flash.acr().read().latency().is_ws5() {
        return hsi;
    }
    rcc.cfgr()
        .modify(|_, w| w.hpre().div1().ppre1().div4().ppre2().div2());
    let hse = HSE_HZ > 0 && {
        rcc.cr().modify(|_, w| w.hseon().set_bit());
        wait(|| rcc.cr().read().hserdy().bit_is_set())
    };
    let source_mhz = (if hse { HSE_HZ } else { HSI_HZ } / 1_000_000) as u8;
    rcc.pllcfgr().modify(|_, w| {
        let w = if hse {
            w.pllsrc().hse()
        } else {
            w.pllsrc().hsi()
        };
        // SAFETY: PLLM 4 to 26 (the source's MHz, checked at compile time for a crystal, 16
        // for the HSI) within its 6 bits and the 2 to 63 RM0090 allows; PLLN 336 within its
        // 9 bits and 50 to 432; PLLQ 7 within its 4 bits and 2 to 15.
        unsafe {
            w.pllm()
                .bits(source_mhz)
                .plln()
                .bits(PLLN)
                .pllq()
                .bits(PLLQ)
        }
        .pllp()
        .div2()
    });
    rcc.cr().modify(|_, w| w.pllon().set_bit());
    if !wait(|| rcc.cr().read().pllrdy().bit_is_set()) {
        return hsi;
    }
    rcc.cfgr().modify(|_, w| w.sw().pll());
    if !wait(|| rcc.cfgr().read().sws().is_pll()) {
        return hsi;
    }
    Clocks {
        core_hz: PLL_HZ,
        apb2_hz: PLL_HZ / 2,
    }
}
