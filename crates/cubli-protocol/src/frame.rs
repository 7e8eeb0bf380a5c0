//! Frames: the envelope every message travels in, and how a receiver finds frames in a stream
//! (after noise, a cut frame or a restart of the peer): [`front`] on the bytes it holds, or a
//! byte-at-a-time [`Decoder`] on it.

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
    let room = out.get_mut(HEADER..HEADER + payload.len())?;
    room.copy_from_slice(payload);
    seal(kind, seq, payload.len(), out)
}

/// Makes the `len` bytes already at `out[HEADER..]` a frame of `kind` and `seq`: writes the
/// header before them and the CRC after (a payload encoded in place is not copied); returns the
/// frame's length. `None` when `len` is over [`MAX_PAYLOAD`] or `out` is too short.
pub fn seal(kind: Kind, seq: u16, len: usize, out: &mut [u8]) -> Option<usize> {
    let n = HEADER + len + TRAILER;
    if len > MAX_PAYLOAD || out.len() < n {
        return None;
    }
    out[..2].copy_from_slice(&SYNC);
    out[2] = VERSION;
    out[3] = kind as u8;
    out[4..6].copy_from_slice(&seq.to_le_bytes());
    out[6..8].copy_from_slice(&(len as u16).to_le_bytes());
    let crc = crc32(&out[2..HEADER + len]);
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

/// What the front of a buffer of received bytes holds: a receiver that has its bytes in a
/// buffer (a ring a serial interrupt fills) looks once it has as many as the last answer asked
/// for, so a frame is checked and decoded once, when it is whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Front<'a> {
    /// Too few bytes to tell: look again when there are this many in all.
    Need(usize),
    /// The first this many bytes start no frame (no sync word there): drop them.
    Skip(usize),
    /// The first this many bytes are a frame, or were read as one and refused: a header with
    /// too long a length as soon as it is in, anything else once the whole frame is.
    Frame(usize, Result<Received<'a>, FrameError>),
}

/// What the front of `bytes` holds. Bytes before a sync word are skipped (a first sync byte
/// at the end may start the real frame); another version is believed only once the whole
/// frame is in and its CRC holds, since a stray sync word in noise is followed by any byte.
pub fn front(bytes: &[u8]) -> Front<'_> {
    match span(bytes) {
        Span::Need(n) => Front::Need(n),
        Span::Skip(n) => Front::Skip(n),
        Span::Long { seq } => Front::Frame(HEADER, Err(FrameError::Length { seq })),
        Span::Whole(n) => Front::Frame(n, check(&bytes[..n])),
    }
}

/// How far the frame at the front of some bytes reaches, from its sync word and header alone.
enum Span {
    Need(usize),
    Skip(usize),
    /// A header whose length is over [`MAX_PAYLOAD`].
    Long {
        seq: u16,
    },
    /// A whole frame of this many bytes, not yet checked.
    Whole(usize),
}

fn span(bytes: &[u8]) -> Span {
    let Some(&first) = bytes.first() else {
        return Span::Need(SYNC.len());
    };
    if first != SYNC[0] {
        let n = bytes
            .iter()
            .position(|&b| b == SYNC[0])
            .unwrap_or(bytes.len());
        return Span::Skip(n);
    }
    match bytes.get(1) {
        None => return Span::Need(SYNC.len()),
        Some(&b) if b != SYNC[1] => return Span::Skip(1),
        Some(_) => {}
    }
    if bytes.len() < HEADER {
        return Span::Need(HEADER);
    }
    let length = usize::from(u16::from_le_bytes([bytes[6], bytes[7]]));
    if length > MAX_PAYLOAD {
        return Span::Long {
            seq: u16::from_le_bytes([bytes[4], bytes[5]]),
        };
    }
    let want = HEADER + length + TRAILER;
    if bytes.len() < want {
        Span::Need(want)
    } else {
        Span::Whole(want)
    }
}

/// A whole frame checked: its CRC, then its version and kind.
fn check(frame: &[u8]) -> Result<Received<'_>, FrameError> {
    let n = frame.len();
    let seq = u16::from_le_bytes([frame[4], frame[5]]);
    let crc = u32::from_le_bytes([frame[n - 4], frame[n - 3], frame[n - 2], frame[n - 1]]);
    if crc32(&frame[2..n - TRAILER]) != crc {
        return Err(FrameError::Crc { seq });
    }
    if frame[2] != VERSION {
        return Err(FrameError::Version { got: frame[2], seq });
    }
    let kind = Kind::of(frame[3]).ok_or(FrameError::Kind { seq })?;
    Ok(Received {
        kind,
        seq,
        payload: &frame[HEADER..n - TRAILER],
    })
}

/// Finds frames in a byte stream, one byte at a time, by [`front`]: it looks only when it has
/// as many bytes as the last look asked for.
pub struct Decoder {
    buf: [u8; MAX_FRAME],
    len: usize,
    /// How many bytes the next look needs.
    need: usize,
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
            need: SYNC.len(),
        }
    }

    /// Forgets a partly read frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.need = SYNC.len();
    }

    /// Takes one byte: `None` while a frame is incomplete, else the frame or why it is not
    /// one. The frame borrows the decoder until the next byte.
    pub fn push(&mut self, byte: u8) -> Option<Result<Received<'_>, FrameError>> {
        self.buf[self.len] = byte;
        self.len += 1;
        while self.len >= self.need {
            match span(&self.buf[..self.len]) {
                Span::Need(n) => self.need = n,
                Span::Skip(n) => {
                    self.buf.copy_within(n..self.len, 0);
                    self.len -= n;
                    self.need = SYNC.len();
                }
                Span::Long { seq } => {
                    self.reset();
                    return Some(Err(FrameError::Length { seq }));
                }
                Span::Whole(n) => {
                    self.reset();
                    return Some(check(&self.buf[..n]));
                }
            }
        }
        None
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

    /// Every frame found in `bytes` by [`front`], as a receiver with a buffer finds them: it
    /// takes exactly as many bytes as the last look asked for, `chunk` at most at a time.
    fn decode_by_front(bytes: &[u8], chunk: usize) -> std::vec::Vec<Verdict> {
        let mut buf = [0u8; MAX_FRAME];
        let (mut len, mut need, mut at) = (0, HEADER, 0);
        let mut out = std::vec::Vec::new();
        while at < bytes.len() {
            let take = (need - len).min(chunk).min(bytes.len() - at);
            buf[len..len + take].copy_from_slice(&bytes[at..at + take]);
            (len, at) = (len + take, at + take);
            if len < need {
                continue;
            }
            match front(&buf[..len]) {
                Front::Need(n) => need = n,
                Front::Skip(n) => {
                    buf.copy_within(n..len, 0);
                    (len, need) = (len - n, HEADER);
                }
                Front::Frame(n, verdict) => {
                    assert_eq!(n, len, "a look asks for no more than the frame");
                    out.push(verdict.map(|f| (f.kind, f.seq, f.payload.to_vec())));
                    (len, need) = (0, HEADER);
                }
            }
        }
        out
    }

    #[test]
    fn a_buffered_receiver_finds_what_the_byte_wise_decoder_finds() {
        let mut x = 0x1234_5678_u32;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x
        };
        let mut bytes = std::vec::Vec::new();
        for k in 0..400u16 {
            let len = (next() % 90) as usize;
            let payload: std::vec::Vec<u8> = (0..len).map(|_| next() as u8).collect();
            let mut f = frame(Kind::Step, k, &payload);
            match next() % 8 {
                0 => {
                    let i = (next() as usize) % f.len();
                    f[i] ^= 1 << (next() % 8);
                }
                1 => f.truncate((next() as usize) % f.len()),
                2 => bytes.extend(
                    (0..next() % 12).map(|j| if j % 3 == 0 { SYNC[0] } else { next() as u8 }),
                ),
                _ => {}
            }
            bytes.extend(f);
        }
        let byte_wise = decode(&bytes);
        assert!(byte_wise.iter().filter(|v| v.is_ok()).count() > 250);
        assert!(byte_wise.iter().filter(|v| v.is_err()).count() > 20);
        for chunk in [1, 3, 8, 64, MAX_FRAME] {
            assert_eq!(
                decode_by_front(&bytes, chunk),
                byte_wise,
                "chunks of {chunk}"
            );
        }
    }

    #[test]
    fn too_long_a_payload_is_not_encoded() {
        let mut out = [0u8; MAX_FRAME + 1];
        assert!(encode(Kind::Step, 0, &[0; MAX_PAYLOAD + 1], &mut out).is_none());
        assert!(encode(Kind::Step, 0, &[0; 8], &mut out[..19]).is_none());
    }
}
