//! USART1 through the peripheral access crate (RM0090 section 30): 8 data bits, no parity, one stop bit. Bytes
//! received are taken by the interrupt into a ring; the main loop sleeps (WFI) while the ring
//! is empty, which on an emulator also leaves its I/O thread free to deliver the next byte.
//! On the STM32F405 its pins are PA9 (TX) and PA10 (RX), alternate function 7.

use core::sync::atomic::{AtomicU8, AtomicUsize, Ordering};

use cortex_m::peripheral::NVIC;
use stm32f4::stm32f405::{GPIOA, Interrupt, RCC, USART1, interrupt};

/// The receive ring: written by the interrupt only (HEAD), read by the main loop only (TAIL).
const RING: usize = 512;
static BYTES: [AtomicU8; RING] = [const { AtomicU8::new(0) }; RING];
static HEAD: AtomicUsize = AtomicUsize::new(0);
static TAIL: AtomicUsize = AtomicUsize::new(0);

/// USART1, enabled.
pub struct Usart1(USART1);

impl Usart1 {
    /// Clocks GPIOA and USART1, puts PA9/PA10 on the USART and enables it at `baud` from
    /// the APB2 clock `pclk_hz`, its receive interrupt unmasked.
    pub fn new(usart: USART1, rcc: &RCC, gpioa: &GPIOA, pclk_hz: u32, baud: u32) -> Self {
        rcc.ahb1enr().modify(|_, w| w.gpioaen().set_bit());
        rcc.apb2enr().modify(|_, w| w.usart1en().set_bit());
        gpioa
            .moder()
            .modify(|_, w| w.moder9().alternate().moder10().alternate());
        gpioa.afrh().modify(|_, w| w.afrh9().af7().afrh10().af7());
        // Oversampling by 16: BRR is the clock over the baud rate, rounded (mantissa and
        // fraction in sixteenths together).
        let div = (pclk_hz + baud / 2) / baud;
        usart.brr().write(|w| {
            w.div_mantissa()
                .set((div >> 4) as u16)
                .div_fraction()
                .set((div & 0xF) as u8)
        });
        usart.cr1().write(|w| {
            w.ue()
                .set_bit()
                .te()
                .set_bit()
                .re()
                .set_bit()
                .rxneie()
                .set_bit()
        });
        // SAFETY: the handler below touches only the ring and USART1's receive side, which
        // nothing else reads.
        unsafe { NVIC::unmask(Interrupt::USART1) };
        Usart1(usart)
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
            while self.0.sr().read().txe().bit_is_clear() {}
            self.0.dr().write(|w| w.dr().set(u16::from(b)));
        }
    }
}

/// USART1's interrupt: moves the received byte into the ring (dropped if the ring is full:
/// the frame's CRC then fails and the host sends it again).
#[interrupt]
fn USART1() {
    // SAFETY: the interrupt reads USART1's status and data registers only; the main loop
    // writes the data register (transmit) and reads nothing of the receive side.
    let usart = unsafe { USART1::steal() };
    while usart.sr().read().rxne().bit_is_set() {
        let b = usart.dr().read().dr().bits() as u8;
        let head = HEAD.load(Ordering::Relaxed);
        if head.wrapping_sub(TAIL.load(Ordering::Acquire)) < RING {
            BYTES[head % RING].store(b, Ordering::Relaxed);
            HEAD.store(head.wrapping_add(1), Ordering::Release);
        }
    }
}
