//! How deep the stack has gone: the RAM below the stack pointer is painted with a pattern at
//! start, and the lowest word no longer holding it marks the deepest the stack has reached
//! (a frame that reserves words without writing them all is counted from its lowest written
//! word, so the figure can fall short by such a gap, never exceed the truth).

use core::ptr::{read_volatile, write_volatile};

/// The pattern painted.
const PAINT: u32 = 0xC0BE_C0BE;
/// How far below the stack pointer at start the paint reaches, bytes: the scan's cost is this
/// window, not the whole RAM; a stack deeper than it reads as the whole window.
const WINDOW: usize = 32 * 1024;
/// Bytes just below the stack pointer left unpainted: the painting function's own calls.
const MARGIN: usize = 256;
/// Painted words in a row below the deepest written one that end a scan (1 kB).
const RUN: usize = 256;

unsafe extern "C" {
    /// The top of the stack (the end of RAM), from cortex-m-rt's linker script.
    static _stack_start: u32;
    /// The end of the static data, below which the stack must not go.
    static _stack_end: u32;
}

/// The painted window.
pub struct Stack {
    top: usize,
    bottom: usize,
    deepest: usize,
}

impl Stack {
    /// Paints the window below the current stack pointer. Call once, early, with interrupts
    /// off: nothing else may use the RAM below the stack pointer meanwhile.
    pub fn paint() -> Self {
        let top = (&raw const _stack_start) as usize;
        let floor = (&raw const _stack_end) as usize;
        let sp = cortex_m::register::msp::read() as usize;
        let bottom = sp.saturating_sub(WINDOW).max(floor).next_multiple_of(4);
        let end = (sp - MARGIN) & !3;
        for addr in (bottom..end).step_by(4) {
            // SAFETY: [bottom, end) lies between the static data and the stack pointer, in
            // RAM no variable lives in; no interrupt is enabled yet to push a frame there.
            unsafe { write_volatile(addr as *mut u32, PAINT) };
        }
        Stack {
            top,
            bottom,
            deepest: top - sp,
        }
    }

    /// The deepest the stack has been so far, bytes below its top. The stack grows down, so a
    /// new depth shows as written words below the deepest so far: the scan goes down from
    /// there and stops after [`RUN`] painted words in a row, so its cost is its growth and the
    /// run, not the window (a word beyond an unwritten gap that long is missed: the figure can
    /// fall short by such gaps, never exceed the truth).
    pub fn deepest(&mut self) -> u32 {
        let mut lowest = self.top - self.deepest;
        let mut probe = lowest;
        let mut painted = 0;
        while probe >= self.bottom + 4 && painted < RUN {
            probe -= 4;
            // SAFETY: a word of RAM in the painted window, read only.
            if unsafe { read_volatile(probe as *const u32) } != PAINT {
                lowest = probe;
                painted = 0;
            } else {
                painted += 1;
            }
        }
        self.deepest = self.top - lowest;
        self.deepest as u32
    }
}
