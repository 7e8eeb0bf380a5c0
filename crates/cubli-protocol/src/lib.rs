//! The step protocol: how the simulator talks to a controller outside it, a firmware on a
//! board (emulated or real) or any program over its standard input and output.
//!
//! One configuration frame at the start, answered by a ready frame; then, every physics
//! step, one step frame answered by one reply frame, in lockstep. Every frame is
//!
//! ```text
//!   sync B1 C0 | version u8 | kind u8 | seq u16 | length u16 | payload | crc32 u32
//! ```
//!
//! little-endian, the CRC-32 (IEEE, as zlib's `crc32`) taken over version .. payload. A bad
//! frame is answered with a [`Refusal`], never acted on; a step frame that repeats the last
//! sequence number gets the last reply again, unrecomputed, so a lost reply can be asked for
//! twice without stepping the controller twice. The payloads are in [`message`]; PROTOCOL.md
//! beside this crate is the reference for writing a peer in another language.
//!
//! `#![no_std]`, no allocation, no `unsafe`: the firmware and the simulator share this code.

#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(test)]
extern crate std;

mod crc;
mod frame;
pub mod message;
#[cfg(feature = "onboard")]
mod onboard;

pub use crc::crc32;
pub use frame::{
    Decoder, FrameError, Front, HEADER, Kind, MAX_FRAME, MAX_PAYLOAD, Received, SYNC, TRAILER,
    VERSION, encode, front,
};
pub use message::{Refusal, RefusalCode};
#[cfg(feature = "onboard")]
pub use onboard::{BadConfig, Onboard};
