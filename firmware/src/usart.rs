//! USART1 through the peripheral access crate (RM0090 section 30): 8 data bits, no parity,
//! one stop bit. Bytes received are taken by the interrupt into a ring; the main loop sleeps
//! (WFI) while the ring is empty, which on an emulator also leaves its I/O thread free to
//! deliver the next byte. Bytes sent go into a second ring that the interrupt empties, one byte
//! each time the data register is free (TXE), so the main loop does not wait on the line. A
//! USART that raises no transmit interrupt (QEMU's models only the receive one) is found at
//! start and written by waiting on TXE instead. On the STM32F405 its pins are PA9 (TX) and
//! PA10 (RX), alternate function 7.

use core::sync::atomic::{AtomicU8, AtomicUsize, Ordering};

use cortex_m::peripheral::NVIC;
use stm32f4::stm32f405::{GPIOA, Interrupt, RCC, USART1, interrupt};

/// The receive ring: written by the interrupt only (HEAD), read by the main loop only (TAIL).
const RING: usize = 512;
static BYTES: [AtomicU8; RING] = [const { AtomicU8::new(0) }; RING];
static HEAD: AtomicUsize = AtomicUsize::new(0);
static TAIL: AtomicUsize = AtomicUsize::new(0);

/// The transmit ring: written by the main loop only (TX_HEAD), read by the interrupt only
/// (TX_TAIL); a reply frame is at most 133 bytes.
const TX_RING: usize = 256;
static TX_BYTES: [AtomicU8; TX_RING] = [const { AtomicU8::new(0) }; TX_RING];
static TX_HEAD: AtomicUsize = AtomicUsize::new(0);
static TX_TAIL: AtomicUsize = AtomicUsize::new(0);
/// Reads of the NVIC's pending bit while waiting for the probe's interrupt (it comes within a
/// few cycles).
const PROBE_READS: u32 = 10_000;

/// USART1, enabled.
pub struct Usart1 {
    usart: USART1,
    /// Whether the transmit interrupt works (else TXE is waited on).
    by_interrupt: bool,
}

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
        // The probe: only the transmit interrupt enabled, TXE set and nothing to send, with
        // USART1's line masked in the NVIC: on the chip the interrupt is pending at once; on a
        // USART that raises none (QEMU's) it never is. (A byte received meanwhile waits in
        // RXNE, or is lost and sent again by the host: the probe takes microseconds.)
        usart
            .cr1()
            .write(|w| w.ue().set_bit().te().set_bit().re().set_bit().txeie().set_bit());
        let by_interrupt = (0..PROBE_READS).any(|_| NVIC::is_pending(Interrupt::USART1));
        usart.cr1().modify(|_, w| w.txeie().clear_bit());
        NVIC::unpend(Interrupt::USART1);
        // Then the receive interrupt: a byte already waiting raises it now.
        usart.cr1().modify(|_, w| w.rxneie().set_bit());
        // SAFETY: the handler below touches only the rings and USART1's registers, as the
        // main loop does with interrupts masked where the two meet.
        unsafe { NVIC::unmask(Interrupt::USART1) };
        Usart1 {
            usart,
            by_interrupt,
        }
    }

    /// Whether bytes are sent by the transmit interrupt (else by waiting on TXE).
    pub fn sends_by_interrupt(&self) -> bool {
        self.by_interrupt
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

    /// Sends `bytes`: queued for the transmit interrupt (waiting only while the queue is
    /// full), or written as TXE allows where there is no transmit interrupt.
    pub fn write_all(&mut self, bytes: &[u8]) {
        if !self.by_interrupt {
            for &b in bytes {
                while self.usart.sr().read().txe().bit_is_clear() {}
                self.usart.dr().write(|w| w.dr().set(u16::from(b)));
            }
            return;
        }
        for &b in bytes {
            let head = TX_HEAD.load(Ordering::Relaxed);
            while head.wrapping_sub(TX_TAIL.load(Ordering::Acquire)) >= TX_RING {}
            TX_BYTES[head % TX_RING].store(b, Ordering::Relaxed);
            TX_HEAD.store(head.wrapping_add(1), Ordering::Release);
            // With interrupts masked: the handler clears TXEIE when the ring runs dry, and
            // this read-modify-write must not undo that after a byte it did not see.
            cortex_m::interrupt::free(|_| self.usart.cr1().modify(|_, w| w.txeie().set_bit()));
        }
    }
}

/// USART1's interrupt: moves the received byte into the ring (dropped if the ring is full:
/// the frame's CRC then fails and the host sends it again).
#[interrupt]
fn USART1() {
    // SAFETY: the interrupt reads the status and data registers and clears TXEIE; the main
    // loop writes the data register only where there is no transmit interrupt, and sets
    // TXEIE with interrupts masked.
    let usart = unsafe { USART1::steal() };
    while usart.sr().read().rxne().bit_is_set() {
        let b = usart.dr().read().dr().bits() as u8;
        let head = HEAD.load(Ordering::Relaxed);
        if head.wrapping_sub(TAIL.load(Ordering::Acquire)) < RING {
            BYTES[head % RING].store(b, Ordering::Relaxed);
            HEAD.store(head.wrapping_add(1), Ordering::Release);
        }
    }
    if usart.cr1().read().txeie().bit_is_set() && usart.sr().read().txe().bit_is_set() {
        let tail = TX_TAIL.load(Ordering::Relaxed);
        if tail == TX_HEAD.load(Ordering::Acquire) {
            usart.cr1().modify(|_, w| w.txeie().clear_bit());
        } else {
            let b = TX_BYTES[tail % TX_RING].load(Ordering::Relaxed);
            usart.dr().write(|w| w.dr().set(u16::from(b)));
            TX_TAIL.store(tail.wrapping_add(1), Ordering::Release);
        }
    }
}
