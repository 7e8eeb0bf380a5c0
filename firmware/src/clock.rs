//! The clock tree (RM0090 sections 6 and 3): the core to 168 MHz through the PLL from the
//! 16 MHz internal oscillator (HSI, on every board, whatever its crystal), or from the board's
//! crystal (HSE) when the firmware is built with `CUBLI_HSE_HZ` (a whole number of MHz, 4 to
//! 26; the HSI if the crystal does not start), the flash at five wait states with prefetch and
//! both ART caches on, APB1 at 42 MHz and APB2 at 84 MHz.
//!
//! Every wait on a ready flag is bounded: a chip (or an emulator, such as QEMU's
//! netduinoplus2, which does not model the RCC) whose PLL does not lock keeps running from
//! the HSI at 16 MHz, and [`Clocks`] says which clock was reached.

use crate::mmio::{RCC, read, write};

const RCC_CR: usize = RCC;
const RCC_PLLCFGR: usize = RCC + 0x04;
const RCC_CFGR: usize = RCC + 0x08;
const RCC_APB1ENR: usize = RCC + 0x40;
const PWR_CR: usize = 0x4000_7000;
const FLASH_ACR: usize = 0x4002_3C00;

const CR_HSEON: u32 = 1 << 16;
const CR_HSERDY: u32 = 1 << 17;
const CR_PLLON: u32 = 1 << 24;
const CR_PLLRDY: u32 = 1 << 25;
const APB1ENR_PWREN: u32 = 1 << 28;
/// Regulator scale 1, which 168 MHz needs.
const PWR_CR_VOS: u32 = 1 << 14;
/// Five wait states (168 MHz at 2.7 to 3.6 V), prefetch, instruction and data caches.
const ACR_LATENCY_5WS: u32 = 5;
const ACR_PRFTEN: u32 = 1 << 8;
const ACR_ICEN: u32 = 1 << 9;
const ACR_DCEN: u32 = 1 << 10;
/// SW and SWS: the system clock's source, asked for and in use (0 HSI, 2 PLL).
const CFGR_SW_PLL: u32 = 0b10;
const CFGR_SWS_MASK: u32 = 0b11 << 2;
const CFGR_SWS_PLL: u32 = 0b10 << 2;
/// AHB /1, APB1 /4, APB2 /2.
const CFGR_PPRE1_DIV4: u32 = 0b101 << 10;
const CFGR_PPRE2_DIV2: u32 = 0b100 << 13;
/// 1 MHz into the VCO (PLLM: the source's MHz), x 336, / 2 for the core (PLLP = 0: 168 MHz),
/// / 7 for USB (48 MHz); PLLSRC (bit 22) set for the HSE.
const fn pllcfgr(source_hz: u32, hse: bool) -> u32 {
    (source_hz / 1_000_000) | (336 << 6) | (7 << 24) | ((hse as u32) << 22)
}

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
pub fn to_168_mhz() -> Clocks {
    let hsi = Clocks {
        core_hz: HSI_HZ,
        apb2_hz: HSI_HZ,
    };
    write(RCC_APB1ENR, read(RCC_APB1ENR) | APB1ENR_PWREN);
    write(PWR_CR, read(PWR_CR) | PWR_CR_VOS);
    // The wait states before the faster clock, and read back: the flash must not be read
    // faster than it answers.
    write(FLASH_ACR, ACR_LATENCY_5WS | ACR_PRFTEN | ACR_ICEN | ACR_DCEN);
    if read(FLASH_ACR) & 0b111 != ACR_LATENCY_5WS {
        return hsi;
    }
    write(RCC_CFGR, (read(RCC_CFGR) & !(0xFFFF_u32 << 4)) | CFGR_PPRE1_DIV4 | CFGR_PPRE2_DIV2);
    let hse = HSE_HZ > 0 && {
        write(RCC_CR, read(RCC_CR) | CR_HSEON);
        wait(|| read(RCC_CR) & CR_HSERDY != 0)
    };
    write(
        RCC_PLLCFGR,
        if hse {
            pllcfgr(HSE_HZ, true)
        } else {
            pllcfgr(HSI_HZ, false)
        },
    );
    write(RCC_CR, read(RCC_CR) | CR_PLLON);
    if !wait(|| read(RCC_CR) & CR_PLLRDY != 0) {
        return hsi;
    }
    write(RCC_CFGR, (read(RCC_CFGR) & !0b11) | CFGR_SW_PLL);
    if !wait(|| read(RCC_CFGR) & CFGR_SWS_MASK == CFGR_SWS_PLL) {
        return hsi;
    }
    Clocks {
        core_hz: PLL_HZ,
        apb2_hz: PLL_HZ / 2,
    }
}
