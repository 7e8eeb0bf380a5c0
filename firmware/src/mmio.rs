//! The chip's memory-mapped registers, read and written by address (RM0090's register maps;
//! the addresses are the callers' constants).

use core::ptr::{read_volatile, write_volatile};

/// The reset and clock control registers' base.
pub const RCC: usize = 0x4002_3800;

/// The register at `addr`.
pub fn read(addr: usize) -> u32 {
    // SAFETY: callers pass only the RCC, PWR, FLASH interface, GPIOA and USART1 registers
    // named in their modules, always mapped on this chip and without read side effects other
    // than the documented ones.
    unsafe { read_volatile(addr as *const u32) }
}

/// Writes `value` to the register at `addr`.
pub fn write(addr: usize, value: u32) {
    // SAFETY: as for `read`; this program is the only user of these peripherals.
    unsafe { write_volatile(addr as *mut u32, value) }
}
