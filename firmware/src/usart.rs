//! USART1 by its registers (RM0090 section 30): 8 data bits, no parity, one stop bit. Bytes
//! received are taken by the interrupt into a ring; the main loop sleeps (WFI) while the ring
//! is empty, which on an emulator also leaves its I/O thread free to deliver the next byte.
//! On the STM32F405 its pins are PA9 (TX) and PA10 (RX), alternate function 7.

use core::sync::atomic::{AtomicU8, AtomicUsize, Ordering};

use crate::mmio::{RCC, read, write};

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
const CR1_RXNEIE: u32 = 1 << 5;
/// USART1's interrupt number, and the NVIC's set-enable register for interrupts 32 to 63.
pub const IRQ: i16 = 37;
const NVIC_ISER1: usize = 0xE000_E104;

/// The receive ring: written by the interrupt only (HEAD), read by the main loop only (TAIL).
const RING: usize = 512;
static BYTES: [AtomicU8; RING] = [const { AtomicU8::new(0) }; RING];
static HEAD: AtomicUsize = AtomicUsize::new(0);
static TAIL: AtomicUsize = AtomicUsize::new(0);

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
        write(CR1, CR1_UE | CR1_TE | CR1_RE | CR1_RXNEIE);
        write(NVIC_ISER1, 1 << (IRQ - 32));
        Usart1
    }

    /// The next byte received (sleeps until there is one).
    pub fn read(&mut self) -> u8 {
        loop {
            // With interrupts masked, a byte cannot arrive between the check and the sleep
            // unnoticed: a pending interrupt wakes WFI even when masked, and runs on unmasking.
            cortex_m::interrupt::disable();
            let tail = TAIL.load(Ordering::Relaxed);
            if tail != HEAD.load(Ordering::Acquire) {
                // SAFETY: re-enables what was disabled just above.
                unsafe { cortex_m::interrupt::enable() };
                let b = BYTES[tail % RING].load(Ordering::Relaxed);
                TAIL.store(tail.wrapping_add(1), Ordering::Release);
                return b;
            }
            cortex_m::asm::wfi();
            // SAFETY: as above.
            unsafe { cortex_m::interrupt::enable() };
        }
    }

    /// Sends `bytes` (waits for room for each).
    pub fn write_all(&mut self, bytes: &[u8]) {
        for &b in bytes {
            while read(SR) & SR_TXE == 0 {}
            write(DR, u32::from(b));
        }
    }
}

/// USART1's interrupt: moves the received byte into the ring (dropped if the ring is full:
/// the frame's CRC then fails and the host sends it again).
pub fn on_interrupt() {
    while read(SR) & SR_RXNE != 0 {
        let b = read(DR) as u8;
        let head = HEAD.load(Ordering::Relaxed);
        if head.wrapping_sub(TAIL.load(Ordering::Acquire)) < RING {
            BYTES[head % RING].store(b, Ordering::Relaxed);
            HEAD.store(head.wrapping_add(1), Ordering::Release);
        }
    }
}
