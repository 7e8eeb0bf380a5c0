//! The fields' encoding: little-endian `f32`, `u8`, `u16`, `u32`, written and read in order,
//! and why a payload could not be read.

/// Why a payload could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Malformed {
    /// It ended before its last field.
    Short,
    /// Bytes were left after its last field.
    Trailing,
    /// A tag or count with no meaning: the field, and the value it had.
    Tag {
        /// The field ("input", "law", "terms", "recovery", "flags").
        field: &'static str,
        /// Its value.
        value: u8,
    },
}

/// Writes fields into a payload buffer.
pub struct Writer<'a> {
    out: &'a mut [u8],
    len: usize,
}

impl<'a> Writer<'a> {
    /// A writer at the start of `out`.
    pub fn new(out: &'a mut [u8]) -> Self {
        Self { out, len: 0 }
    }

    /// The bytes written (`None` if they did not fit).
    pub fn finish(self) -> Option<&'a [u8]> {
        (self.len <= self.out.len()).then(|| &self.out[..self.len])
    }

    fn bytes(&mut self, b: &[u8]) {
        if let Some(dst) = self.out.get_mut(self.len..self.len + b.len()) {
            dst.copy_from_slice(b);
        }
        self.len += b.len();
    }

    /// One byte.
    pub fn u8(&mut self, x: u8) {
        self.bytes(&[x]);
    }
    /// A u16.
    pub fn u16(&mut self, x: u16) {
        self.bytes(&x.to_le_bytes());
    }
    /// A u32.
    pub fn u32(&mut self, x: u32) {
        self.bytes(&x.to_le_bytes());
    }
    /// i16 values.
    pub fn i16s(&mut self, xs: &[i16]) {
        for x in xs {
            self.bytes(&x.to_le_bytes());
        }
    }
    /// i32 values.
    pub fn i32s(&mut self, xs: &[i32]) {
        for x in xs {
            self.bytes(&x.to_le_bytes());
        }
    }
    /// f32 values.
    pub fn f32s(&mut self, xs: &[f32]) {
        for x in xs {
            self.bytes(&x.to_le_bytes());
        }
    }
}

/// Reads fields from a payload.
pub struct Reader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, at: 0 }
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], Malformed> {
        let b = self
            .data
            .get(self.at..self.at + N)
            .ok_or(Malformed::Short)?;
        self.at += N;
        let mut out = [0; N];
        out.copy_from_slice(b);
        Ok(out)
    }

    /// One byte.
    pub fn u8(&mut self) -> Result<u8, Malformed> {
        Ok(self.take::<1>()?[0])
    }
    /// A u16.
    pub fn u16(&mut self) -> Result<u16, Malformed> {
        Ok(u16::from_le_bytes(self.take()?))
    }
    /// A u32.
    pub fn u32(&mut self) -> Result<u32, Malformed> {
        Ok(u32::from_le_bytes(self.take()?))
    }
    /// `N` i16 values.
    pub fn i16s<const N: usize>(&mut self) -> Result<[i16; N], Malformed> {
        let mut out = [0; N];
        for x in out.iter_mut() {
            *x = i16::from_le_bytes(self.take()?);
        }
        Ok(out)
    }
    /// `N` i32 values.
    pub fn i32s<const N: usize>(&mut self) -> Result<[i32; N], Malformed> {
        let mut out = [0; N];
        for x in out.iter_mut() {
            *x = i32::from_le_bytes(self.take()?);
        }
        Ok(out)
    }
    /// `N` f32 values.
    pub fn f32s<const N: usize>(&mut self) -> Result<[f32; N], Malformed> {
        let mut out = [0.0; N];
        for x in out.iter_mut() {
            *x = f32::from_le_bytes(self.take()?);
        }
        Ok(out)
    }

    /// Whether every byte has been read.
    pub fn at_end(&self) -> bool {
        self.at == self.data.len()
    }

    /// Refuses bytes left over.
    pub fn end(self) -> Result<(), Malformed> {
        if self.at == self.data.len() {
            Ok(())
        } else {
            Err(Malformed::Trailing)
        }
    }
}

impl Malformed {
    /// A `value` of `field` with no meaning.
    pub fn tag(field: &'static str, value: u8) -> Self {
        Malformed::Tag { field, value }
    }
}

impl core::fmt::Display for Malformed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Malformed::Short => write!(f, "it ends before its last field"),
            Malformed::Trailing => write!(f, "bytes follow its last field"),
            Malformed::Tag { field, value } => {
                write!(f, "its {field} is {value}, which means nothing")
            }
        }
    }
}
