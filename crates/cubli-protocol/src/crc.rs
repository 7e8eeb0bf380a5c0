//! CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320): zlib's `crc32`, so a peer in any
//! language has it in its standard library.
//!
//! Taken eight bytes at a time ("slicing by 8": eight tables of 256 words, 8 kB of flash on the
//! board, computed at compile time): two word loads and eight table look-ups per eight bytes,
//! against a look-up and a shift for each byte of the byte-wise algorithm, which does the rest.

/// `TABLES[k][b]`: the CRC register's change from byte `b` followed by `k` zero bytes.
const TABLES: [[u32; 256]; 8] = {
    let mut t = [[0u32; 256]; 8];
    let mut n = 0;
    while n < 256 {
        let mut c = n as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        t[0][n] = c;
        n += 1;
    }
    let mut k = 1;
    while k < 8 {
        let mut n = 0;
        while n < 256 {
            let prev = t[k - 1][n];
            t[k][n] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
            n += 1;
        }
        k += 1;
    }
    t
};

/// The CRC-32 of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    let mut chunks = bytes.chunks_exact(8);
    for b in &mut chunks {
        let lo = c ^ u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let hi = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
        let t = |k: usize, x: u32, shift: u32| TABLES[k][((x >> shift) & 0xFF) as usize];
        c = t(7, lo, 0)
            ^ t(6, lo, 8)
            ^ t(5, lo, 16)
            ^ t(4, lo, 24)
            ^ t(3, hi, 0)
            ^ t(2, hi, 8)
            ^ t(1, hi, 16)
            ^ t(0, hi, 24);
    }
    for &b in chunks.remainder() {
        c = TABLES[0][((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8);
    }
    !c
}

#[cfg(test)]
mod tests {
    /// The definition, a bit at a time.
    fn bitwise(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    #[test]
    fn check_value_of_the_standard() {
        // The CRC-32 check value: the CRC of the ASCII digits 1 to 9.
        assert_eq!(super::crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(super::crc32(b""), 0);
    }

    #[test]
    fn eight_at_a_time_is_the_definition_at_every_length_and_offset() {
        let mut bytes = [0u8; 300];
        let mut x = 0x9E37_79B9_u32;
        for b in bytes.iter_mut() {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            *b = x as u8;
        }
        for start in 0..9 {
            for end in start..bytes.len() {
                let s = &bytes[start..end];
                assert_eq!(super::crc32(s), bitwise(s), "bytes {start}..{end}");
            }
        }
    }
}
