//! Frames: the envelope every message travels in, and a byte-at-a-time decoder that finds
//! frames in a stream (after noise, a cut frame or a restart of the peer).

use crate::crc::crc32;

/// The two bytes every frame starts with.
pub const SYNC: [u8; 2] = [0xB1, 0xC0];
/// The protocol's version, the frame's third byte: a peer refuses any other.
pub const VERSION: u8 = 3;
/// Bytes before the payload: sync, version, kind, sequence number, length.
pub const HEADER: usize = 8;
/// Bytes after the payload: the CRC.
pub const TRAILER: usize = 4;
/// The largest payload (a configuration with a full rule base is about 1.2 kB, eight turned
/// IMUs' counted input 0.4 kB more).
pub const MAX_PAYLOAD: usize = 2048;
/// The largest frame.
pub const MAX_FRAME: usize = HEADER + MAX_PAYLOAD + TRAILER;

/// What a frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Host to controller: the configuration, once, first.
    Config = 0x01,
    /// Host to controller: one physics step's readings.
    Step = 0x02,
    /// Controller to host: the configuration was taken.
    Ready = 0x81,
    /// Controller to host: the command for a step.
    Reply = 0x82,
    /// Controller to host: a frame was refused (and not acted on).
    Refused = 0xE0,
}

impl Kind {
    /// The kind of a byte, if it names one.
    pub fn of(byte: u8) -> Option<Self> {
        [
            Kind::Config,
            Kind::Step,
            Kind::Ready,
            Kind::Reply,
            Kind::Refused,
        ]
        .into_iter()
        .find(|k| *k as u8 == byte)
    }
}

/// Writes the frame of `kind`, `seq` and `payload` into `out`; returns its length. `None`
/// when the payload is over [`MAX_PAYLOAD`] or `out` is too short.
pub fn encode(kind: Kind, seq: u16, payload: &[u8], out: &mut [u8]) -> Option<usize> {
    let n = HEADER + payload.len() + TRAILER;
    if payload.len() > MAX_PAYLOAD || out.len() < n {
        return None;
    }
    out[..2].copy_from_slice(&SYNC);
    out[2] = VERSION;
    out[3] = kind as u8;
    out[4..6].copy_from_slice(&seq.to_le_bytes());
    out[6..8].copy_from_slice(&(payload.len() as u16).to_le_bytes());
    out[HEADER..HEADER + payload.len()].copy_from_slice(payload);
    let crc = crc32(&out[2..HEADER + payload.len()]);
    out[n - TRAILER..n].copy_from_slice(&crc.to_le_bytes());
    Some(n)
}

/// Why bytes that looked like a frame were not one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The CRC did not match (the sequence number read, which may itself be damaged).
    Crc {
        /// The frame's sequence number as received.
        seq: u16,
    },
    /// Another protocol version.
    Version {
        /// The version the frame gave.
        got: u8,
        /// Its sequence number.
        seq: u16,
    },
    /// A length over [`MAX_PAYLOAD`].
    Length {
        /// Its sequence number.
        seq: u16,
    },
    /// A kind byte that names no kind (the CRC was right).
    Kind {
        /// Its sequence number.
        seq: u16,
    },
}

impl FrameError {
    /// The sequence number of the frame refused.
    pub fn seq(&self) -> u16 {
        match *self {
            FrameError::Crc { seq }
            | FrameError::Version { seq, .. }
            | FrameError::Length { seq }
            | FrameError::Kind { seq } => seq,
        }
    }
}

/// A whole frame, checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received<'a> {
    /// What it carries.
    pub kind: Kind,
    /// Its sequence number.
    pub seq: u16,
    /// Its payload.
    pub payload: &'a [u8],
}

/// Finds frames in a byte stream, one byte at a time: bytes before a sync word are skipped;
/// a header with too long a length is reported as soon as it is read, another version only
/// once the whole frame is in and its CRC holds.
pub struct Decoder {
    buf: [u8; MAX_FRAME],
    len: usize,
    /// The length of the frame being read, once its header is in.
    want: Option<usize>,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_FRAME],
            len: 0,
            want: None,
        }
    }

    /// Forgets a partly read frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.want = None;
    }

    /// Takes one byte: `None` while a frame is incomplete, else the frame or why it is not
    /// one. The frame borrows the decoder until the next byte.
    pub fn push(&mut self, byte: u8) -> Option<Result<Received<'_>, FrameError>> {
        if self.len < 2 {
            if byte == SYNC[self.len] {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                // A first sync byte may be the start of the real frame.
                self.len = usize::from(byte == SYNC[0]);
            }
            return None;
        }
        self.buf[self.len] = byte;
        self.len += 1;
        if self.len == HEADER {
            let seq = u16::from_le_bytes([self.buf[4], self.buf[5]]);
            let length = usize::from(u16::from_le_bytes([self.buf[6], self.buf[7]]));
            if length > MAX_PAYLOAD {
                self.reset();
                return Some(Err(FrameError::Length { seq }));
            }
            self.want = Some(HEADER + length + TRAILER);
            return None;
        }
        let want = self.want?;
        if self.len < want {
            return None;
        }
        self.reset();
        let body = &self.buf[2..want - TRAILER];
        let seq = u16::from_le_bytes([self.buf[4], self.buf[5]]);
        let crc = u32::from_le_bytes([
            self.buf[want - 4],
            self.buf[want - 3],
            self.buf[want - 2],
            self.buf[want - 1],
        ]);
        if crc32(body) != crc {
            return Some(Err(FrameError::Crc { seq }));
        }
        // Only a frame whose CRC holds says which version its peer speaks: a stray sync word
        // in noise is followed by any byte.
        if self.buf[2] != VERSION {
            return Some(Err(FrameError::Version {
                got: self.buf[2],
                seq,
            }));
        }
        let Some(kind) = Kind::of(self.buf[3]) else {
            return Some(Err(FrameError::Kind { seq }));
        };
        Some(Ok(Received {
            kind,
            seq,
            payload: &self.buf[HEADER..want - TRAILER],
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(kind: Kind, seq: u16, payload: &[u8]) -> std::vec::Vec<u8> {
        let mut out = [0u8; MAX_FRAME];
        let n = encode(kind, seq, payload, &mut out).unwrap();
        out[..n].to_vec()
    }

    /// A frame as (kind, seq, payload), or why it is not one.
    type Verdict = Result<(Kind, u16, std::vec::Vec<u8>), FrameError>;

    /// Every frame found in `bytes`.
    fn decode(bytes: &[u8]) -> std::vec::Vec<Verdict> {
        let mut d = Decoder::new();
        let mut out = std::vec::Vec::new();
        for &b in bytes {
            if let Some(r) = d.push(b) {
                out.push(r.map(|f| (f.kind, f.seq, f.payload.to_vec())));
            }
        }
        out
    }

    #[test]
    fn frames_round_trip_after_noise() {
        let mut bytes = std::vec![0x00, 0xB1, 0x17, 0xB1];
        bytes.extend(frame(Kind::Step, 7, &[1, 2, 3]));
        bytes.extend(frame(Kind::Reply, 65535, &[]));
        let got = decode(&bytes);
        assert_eq!(
            got,
            std::vec![
                Ok((Kind::Step, 7, std::vec![1, 2, 3])),
                Ok((Kind::Reply, 65535, std::vec![]))
            ]
        );
    }

    #[test]
    fn a_flipped_bit_anywhere_after_the_sync_is_refused() {
        let good = frame(Kind::Config, 3, &[9; 40]);
        for i in 2..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0x10;
            let got = decode(&bad);
            assert!(got.iter().all(|r| r.is_err()), "byte {i}: {got:?}");
            // A longer length waits for bytes that do not come (the peer's timeout ends it).
            let len = |f: &[u8]| u16::from_le_bytes([f[6], f[7]]);
            let grew = len(&bad) > len(&good) && usize::from(len(&bad)) <= MAX_PAYLOAD;
            assert_eq!(got.is_empty(), grew, "byte {i}: {got:?}");
        }
    }

    #[test]
    fn a_version_is_believed_from_a_whole_frame_only_and_a_length_at_the_header() {
        let mut v = frame(Kind::Step, 5, &[0; 4]);
        v[2] = VERSION + 1;
        let n = v.len();
        let crc = crc32(&v[2..n - TRAILER]);
        v[n - TRAILER..].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(decode(&v[..HEADER]), std::vec![]);
        assert_eq!(
            decode(&v),
            std::vec![Err(FrameError::Version {
                got: VERSION + 1,
                seq: 5
            })]
        );
        // Sync words and noise: no version is read from them.
        let mut noise = std::vec::Vec::new();
        let mut x = 0x2545_f491_u32;
        for k in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            noise.push(if k % 7 < 2 { SYNC[k % 7] } else { x as u8 });
        }
        noise.extend(SYNC.iter().cycle().take(4000));
        assert!(
            decode(&noise)
                .iter()
                .all(|r| !matches!(r, Err(FrameError::Version { .. }) | Ok(_))),
        );
        let mut l = frame(Kind::Step, 6, &[]);
        l[6..8].copy_from_slice(&((MAX_PAYLOAD + 1) as u16).to_le_bytes());
        assert_eq!(
            decode(&l[..HEADER]),
            std::vec![Err(FrameError::Length { seq: 6 })]
        );
    }

    #[test]
    fn too_long_a_payload_is_not_encoded() {
        let mut out = [0u8; MAX_FRAME + 1];
        assert!(encode(Kind::Step, 0, &[0; MAX_PAYLOAD + 1], &mut out).is_none());
        assert!(encode(Kind::Step, 0, &[0; 8], &mut out[..19]).is_none());
    }
}
