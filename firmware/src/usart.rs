//! USART1 by its registers (RM0090 section 30): 8 data bits, no parity, one stop bit, polled.
//! On the STM32F405 its pins are PA9 (TX) and PA10 (RX), alternate function 7.

use core::ptr::{read_volatile, write_volatile};

const RCC: usize = 0x4002_3800;
const RCC_AHB1ENR: usize = RCC + 0x30;
const RCC_APB2ENR: usize = RCC + 0x44;
const GPIOA: usize = 0x4002_0000;
const GPIOA_MODER: usize = GPIOA;
const GPIOA_AFRH: usize = GPIOA + 0x24;
const USART1: usize = 0x4001_1000;
const SR: usize = USART1;
const DR: usize = USART1 + 0x04;
const BRR: usize = USART1 + 0x08;
const CR1: usize = USART1 + 0x0C;
const SR_RXNE: u32 = 1 << 5;
const SR_TXE: u32 = 1 << 7;
const CR1_UE: u32 = 1 << 13;
const CR1_TE: u32 = 1 << 3;
const CR1_RE: u32 = 1 << 2;

fn read(addr: usize) -> u32 {
    // SAFETY: `addr` is one of the RCC, GPIOA and USART1 registers above, which are always
    // mapped on this chip and have no read side effects other than the documented ones.
    unsafe { read_volatile(addr as *const u32) }
}

fn write(addr: usize, value: u32) {
    // SAFETY: as for `read`; this program is the only user of these peripherals.
    unsafe { write_volatile(addr as *mut u32, value) }
}

/// USART1, enabled.
pub struct Usart1;

impl Usart1 {
    /// Clocks GPIOA and USART1, puts PA9/PA10 on the USART and enables it at `baud` from
    /// the APB2 clock `pclk_hz`.
    pub fn new(pclk_hz: u32, baud: u32) -> Self {
        write(RCC_AHB1ENR, read(RCC_AHB1ENR) | 1);
        write(RCC_APB2ENR, read(RCC_APB2ENR) | (1 << 4));
        let moder = read(GPIOA_MODER) & !(0b1111 << 18);
        write(GPIOA_MODER, moder | (0b1010 << 18));
        let afrh = read(GPIOA_AFRH) & !(0xFF << 4);
        write(GPIOA_AFRH, afrh | (0x77 << 4));
        // Oversampling by 16: BRR is the clock over the baud rate, rounded.
        write(BRR, (pclk_hz + baud / 2) / baud);
        write(CR1, CR1_UE | CR1_TE | CR1_RE);
        Usart1
    }

    /// The next byte received (waits for it).
    pub fn read(&mut self) -> u8 {
        // Between polls, a short wait off the bus: an emulator serves each register read under
        // the lock its serial input needs, so a tight loop would slow that input down.
        while read(SR) & SR_RXNE == 0 {
            cortex_m::asm::delay(64);
        }
        read(DR) as u8
    }

    /// Sends `bytes` (waits for room for each).
    pub fn write_all(&mut self, bytes: &[u8]) {
        for &b in bytes {
            while read(SR) & SR_TXE == 0 {}
            write(DR, u32::from(b));
        }
    }
}
