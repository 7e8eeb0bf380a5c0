//! USART1 through the peripheral access crate (RM0090 section 30): 8 data bits, no parity, one stop
//! bit. The receive interrupt only stores each byte in a buffer; the main loop sleeps (WFI) until
//! the buffer holds as many bytes as it waits for (a frame's header, then the rest of the frame),
//! which on an emulator also leaves its I/O thread free to deliver the next byte, and reads the
//! frame where it lies. Bytes sent go into a ring that the interrupt empties, one byte each time
//! the data register is free (TXE), so the main loop does not wait on the line. A USART that raises
//! no transmit interrupt (QEMU's models only the receive one) is found at start and written by
//! waiting on TXE instead. On the STM32F405 its pins are PA9 (TX) and PA10 (RX), alternate
//! function 7.

use core::cell::UnsafeCell;
use core::sync::atomic::{AtomicBool, AtomicU8, AtomicUsize, Ordering, compiler_fence};

use cortex_m::peripheral::NVIC;
use cubli_protocol::MAX_FRAME;
use stm32f4::stm32f405::{GPIOA, Interrupt, RCC, USART1, interrupt};

/// The receive buffer: the interrupt appends each byte at `len`; the main loop reads the bytes
/// below `len` where they lie and, once it has taken them all, rewinds the buffer to empty with
/// interrupts masked. The host sends one frame and waits for the answer, so every frame lands
/// at the buffer's start and is checked and decoded in place, never copied. A power of two
/// (the interrupt wraps its index with a mask, not a test) over twice the longest frame, so a
/// frame always fits behind what is left of another; a host that floods it past its end makes
/// the main loop drop what it holds (those frames are sent again).
const RX_LEN: usize = 8192;
const _: () = assert!(RX_LEN.is_power_of_two() && RX_LEN >= 2 * MAX_FRAME);
#[repr(C)]
struct Rx {
    /// Bytes in the buffer.
    len: AtomicUsize,
    /// Whether the transmit interrupt is on (the interrupt has a byte to send on TXE); beside
    /// `len`, so the interrupt reads both from one address.
    tx_by_interrupt: AtomicBool,
    bytes: UnsafeCell<[u8; RX_LEN]>,
}
// SAFETY: the interrupt writes one byte at a time at `len`, where the main loop does not read
// until `len` has moved past it, and the main loop moves bytes or rewinds `len` only with
// interrupts masked (the core is the only one: compiler fences order the two).
unsafe impl Sync for Rx {}
static RX: Rx = Rx {
    len: AtomicUsize::new(0),
    tx_by_interrupt: AtomicBool::new(false),
    bytes: UnsafeCell::new([0; RX_LEN]),
};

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
    /// Bytes at the start of the receive buffer already taken.
    taken: usize,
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
        usart.cr1().write(|w| {
            w.ue()
                .set_bit()
                .te()
                .set_bit()
                .re()
                .set_bit()
                .txeie()
                .set_bit()
        });
        let by_interrupt = (0..PROBE_READS).any(|_| NVIC::is_pending(Interrupt::USART1));
        usart.cr1().modify(|_, w| w.txeie().clear_bit());
        NVIC::unpend(Interrupt::USART1);
        // Then the receive interrupt: a byte already waiting raises it now.
        usart.cr1().modify(|_, w| w.rxneie().set_bit());
        RX.tx_by_interrupt.store(by_interrupt, Ordering::Relaxed);
        // SAFETY: the handler below touches only the rings and USART1's registers, as the
        // main loop does with interrupts masked where the two meet.
        unsafe { NVIC::unmask(Interrupt::USART1) };
        Usart1 {
            usart,
            taken: 0,
            by_interrupt,
        }
    }

    /// Whether bytes are sent by the transmit interrupt (else by waiting on TXE).
    pub fn sends_by_interrupt(&self) -> bool {
        self.by_interrupt
    }

    /// Sleeps (WFI) until at least `n` bytes received are not yet taken: one look at the
    /// buffer per byte that arrives.
    pub fn wait_for(&mut self, n: usize) {
        loop {
            // With interrupts masked, a byte cannot arrive between the check and the sleep
            // unnoticed: a pending interrupt wakes WFI even when masked, and runs on unmasking.
            cortex_m::interrupt::disable();
            let len = RX.len.load(Ordering::Relaxed);
            if len > RX_LEN {
                // Flooded past the end: what it holds has been written over.
                RX.len.store(0, Ordering::Relaxed);
                self.taken = 0;
            } else if len - self.taken >= n {
                // SAFETY: re-enables what was disabled just above.
                unsafe { cortex_m::interrupt::enable() };
                compiler_fence(Ordering::Acquire);
                return;
            }
            cortex_m::asm::wfi();
            // SAFETY: as above.
            unsafe { cortex_m::interrupt::enable() };
        }
    }

    /// The bytes received and not yet taken, where they lie.
    pub fn received(&self) -> &[u8] {
        // (Past RX_LEN only when flooded since `wait_for`: the bytes are then garbage, but in
        // the buffer.)
        let len = RX.len.load(Ordering::Relaxed).min(RX_LEN);
        compiler_fence(Ordering::Acquire);
        // SAFETY: the bytes below `len` are written and published by the interrupt, which
        // writes only at `len` and beyond; they stay until `take` (which needs `&mut self`).
        unsafe {
            let all = core::slice::from_raw_parts(RX.bytes.get().cast::<u8>(), len);
            &all[self.taken..]
        }
    }

    /// Takes the first `n` bytes of `received`: the buffer is rewound when none are left, and
    /// what is left moved to its start when it passes the buffer's middle.
    pub fn take(&mut self, n: usize) {
        self.taken += n;
        cortex_m::interrupt::free(|_| {
            let len = RX.len.load(Ordering::Relaxed);
            if self.taken >= len || len > RX_LEN {
                // All taken, or flooded past the end (what it holds has been written over).
                RX.len.store(0, Ordering::Relaxed);
                self.taken = 0;
            } else if self.taken > RX_LEN / 2 {
                // SAFETY: interrupts are masked: nothing else touches the buffer meanwhile.
                unsafe { (*RX.bytes.get()).copy_within(self.taken..len, 0) };
                RX.len.store(len - self.taken, Ordering::Relaxed);
                self.taken = 0;
            }
        });
        compiler_fence(Ordering::Release);
    }

    /// Sends `bytes`: queued for the transmit interrupt (waiting only while the queue is
    /// full), or written as TXE allows where there is no transmit interrupt.
    pub fn write_all(&mut self, bytes: &[u8]) {
        if !self.by_interrupt {
            let put = |b: u8| {
                while self.usart.sr().read().txe().bit_is_clear() {}
                self.usart.dr().write(|w| w.dr().set(u16::from(b)));
            };
            // Four to a turn: the loop's own count and branch once per four bytes.
            let mut quads = bytes.chunks_exact(4);
            for q in &mut quads {
                put(q[0]);
                put(q[1]);
                put(q[2]);
                put(q[3]);
            }
            quads.remainder().iter().for_each(|&b| put(b));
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

/// USART1's interrupt: stores the received byte in the ring, nothing more (the main loop
/// finds the frames); sends the next queued byte when the transmit interrupt is on.
#[interrupt]
fn USART1() {
    // SAFETY: the interrupt reads the status and data registers and clears TXEIE; the main
    // loop writes the data register only where there is no transmit interrupt, and sets
    // TXEIE with interrupts masked.
    let usart = unsafe { USART1::steal() };
    // Reading the status then the data register clears an overrun as well as RXNE.
    let sr = usart.sr().read();
    if sr.rxne().bit_is_set() {
        let b = usart.dr().read().dr().bits() as u8;
        let len = RX.len.load(Ordering::Relaxed);
        // SAFETY: the main loop reads only below `len` (see `Rx`), and none past RX_LEN.
        unsafe { RX.bytes.get().cast::<u8>().add(len % RX_LEN).write(b) };
        compiler_fence(Ordering::Release);
        RX.len.store(len.wrapping_add(1), Ordering::Relaxed);
    }
    if RX.tx_by_interrupt.load(Ordering::Relaxed) {
        send_next(&usart, sr.txe().bit_is_set());
    }
}

/// The transmit interrupt's part: the next queued byte into the data register when it is free
/// (`txe`), or TXEIE cleared when the queue is empty.
#[inline(never)]
fn send_next(usart: &USART1, txe: bool) {
    if !txe || usart.cr1().read().txeie().bit_is_clear() {
        return;
    }
    let tail = TX_TAIL.load(Ordering::Relaxed);
    if tail == TX_HEAD.load(Ordering::Acquire) {
        usart.cr1().modify(|_, w| w.txeie().clear_bit());
    } else {
        let b = TX_BYTES[tail % TX_RING].load(Ordering::Relaxed);
        usart.dr().write(|w| w.dr().set(u16::from(b)));
        TX_TAIL.store(tail.wrapping_add(1), Ordering::Release);
    }
}
