//! Exact snapshots of a run in progress: a little-endian binary encoding in
//! which every `f64` is stored by its bits (a resumed run continues from the
//! same bits, so its results are byte-identical), sealed with its length and
//! SHA-256 so that a truncated or corrupted file is refused.

use crate::Vector;
use sha2::{Digest, Sha256};

/// First bytes of every sealed snapshot (format version in the last two).
const MAGIC: &[u8; 8] = b"HSCKPT04";

/// A snapshot that cannot be read back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    #[error("not a hardsoft checkpoint (the file does not start with {expected:?})")]
    Magic { expected: String },
    #[error("checkpoint is truncated or padded: {got} bytes where the header says {expected}")]
    Length { got: usize, expected: usize },
    #[error("checkpoint checksum mismatch (stored SHA-256 {stored}, content {actual}): the file is corrupted")]
    Checksum { stored: String, actual: String },
    #[error("checkpoint content ends early reading {what}")]
    Short { what: &'static str },
    #[error("checkpoint content is inconsistent: {0}")]
    Invalid(String),
}

/// Writes values in order; [`Dec`] reads them back in the same order.
#[derive(Default)]
pub struct Enc {
    buf: Vec<u8>,
}

impl Enc {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn u8(&mut self, x: u8) {
        self.buf.push(x);
    }
    pub fn bool(&mut self, x: bool) {
        self.u8(x as u8);
    }
    pub fn u32(&mut self, x: u32) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn u64(&mut self, x: u64) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn usize(&mut self, x: usize) {
        self.u64(x as u64);
    }
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    pub fn vector<const D: usize>(&mut self, v: &Vector<D>) {
        for k in 0..D {
            self.f64(v[k]);
        }
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.usize(b.len());
        self.buf.extend_from_slice(b);
    }
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
    /// A length, then each element by `f`.
    pub fn seq<T>(&mut self, items: &[T], mut f: impl FnMut(&mut Self, &T)) {
        self.usize(items.len());
        for x in items {
            f(self, x);
        }
    }
    pub fn f64s(&mut self, xs: &[f64]) {
        self.seq(xs, |e, x| e.f64(*x));
    }
    pub fn u64s(&mut self, xs: &[u64]) {
        self.seq(xs, |e, x| e.u64(*x));
    }
    pub fn u32s(&mut self, xs: &[u32]) {
        self.seq(xs, |e, x| e.u32(*x));
    }
    pub fn vectors<const D: usize>(&mut self, xs: &[Vector<D>]) {
        self.seq(xs, |e, x| e.vector(x));
    }
    pub fn strings(&mut self, xs: &[String]) {
        self.seq(xs, |e, s| e.str(s));
    }
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    /// The payload framed for a file: magic, length, payload, SHA-256.
    pub fn seal(self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.buf.len() + 48);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&(self.buf.len() as u64).to_le_bytes());
        out.extend_from_slice(&self.buf);
        let digest = Sha256::digest(&out);
        out.extend_from_slice(&digest);
        out
    }
}

/// Reads what an [`Enc`] wrote.
pub struct Dec<'a> {
    buf: &'a [u8],
    pos: usize,
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

impl<'a> Dec<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    /// Checks the frame written by [`Enc::seal`] and returns a reader of the
    /// payload.
    pub fn unseal(file: &'a [u8]) -> Result<Self, CheckpointError> {
        if file.len() < 16 || &file[..8] != MAGIC {
            return Err(CheckpointError::Magic { expected: String::from_utf8_lossy(MAGIC).into() });
        }
        let len = u64::from_le_bytes(file[8..16].try_into().expect("8 bytes"));
        let expected = usize::try_from(len).ok().and_then(|l| l.checked_add(16 + 32)).unwrap_or(usize::MAX);
        if file.len() != expected {
            return Err(CheckpointError::Length { got: file.len(), expected });
        }
        let (body, stored) = file.split_at(file.len() - 32);
        let actual = Sha256::digest(body);
        if actual.as_slice() != stored {
            return Err(CheckpointError::Checksum { stored: hex(stored), actual: hex(&actual) });
        }
        Ok(Self { buf: &body[16..], pos: 0 })
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CheckpointError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len()).ok_or(CheckpointError::Short { what })?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub fn u8(&mut self) -> Result<u8, CheckpointError> {
        Ok(self.take(1, "a byte")?[0])
    }
    pub fn bool(&mut self) -> Result<bool, CheckpointError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(CheckpointError::Invalid(format!("flag byte {b}"))),
        }
    }
    pub fn u32(&mut self) -> Result<u32, CheckpointError> {
        Ok(u32::from_le_bytes(self.take(4, "a u32")?.try_into().expect("4 bytes")))
    }
    pub fn u64(&mut self) -> Result<u64, CheckpointError> {
        Ok(u64::from_le_bytes(self.take(8, "a u64")?.try_into().expect("8 bytes")))
    }
    pub fn usize(&mut self) -> Result<usize, CheckpointError> {
        let x = self.u64()?;
        usize::try_from(x).map_err(|_| CheckpointError::Invalid(format!("count {x}")))
    }
    pub fn f64(&mut self) -> Result<f64, CheckpointError> {
        Ok(f64::from_bits(self.u64()?))
    }
    pub fn vector<const D: usize>(&mut self) -> Result<Vector<D>, CheckpointError> {
        let mut v = Vector::<D>::zeros();
        for k in 0..D {
            v[k] = self.f64()?;
        }
        Ok(v)
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], CheckpointError> {
        let n = self.usize()?;
        self.take(n, "a byte string")
    }
    pub fn string(&mut self) -> Result<String, CheckpointError> {
        String::from_utf8(self.bytes()?.to_vec()).map_err(|_| CheckpointError::Invalid("text is not UTF-8".into()))
    }
    /// A length, then each element by `f`. The length is checked against
    /// the bytes left (each element takes at least `min_size`), so a bad
    /// count cannot make it allocate without bound.
    pub fn seq<T>(
        &mut self,
        min_size: usize,
        mut f: impl FnMut(&mut Self) -> Result<T, CheckpointError>,
    ) -> Result<Vec<T>, CheckpointError> {
        let n = self.usize()?;
        if n.saturating_mul(min_size.max(1)) > self.buf.len() - self.pos {
            return Err(CheckpointError::Short { what: "a sequence" });
        }
        (0..n).map(|_| f(self)).collect()
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>, CheckpointError> {
        self.seq(8, |d| d.f64())
    }
    pub fn u64s(&mut self) -> Result<Vec<u64>, CheckpointError> {
        self.seq(8, |d| d.u64())
    }
    pub fn u32s(&mut self) -> Result<Vec<u32>, CheckpointError> {
        self.seq(4, |d| d.u32())
    }
    pub fn vectors<const D: usize>(&mut self) -> Result<Vec<Vector<D>>, CheckpointError> {
        self.seq(8 * D, |d| d.vector())
    }
    pub fn strings(&mut self) -> Result<Vec<String>, CheckpointError> {
        self.seq(8, |d| d.string())
    }
    /// Fails unless every byte was read: a reader and writer out of step.
    pub fn finish(&self) -> Result<(), CheckpointError> {
        if self.pos == self.buf.len() {
            Ok(())
        } else {
            Err(CheckpointError::Invalid(format!("{} bytes left over", self.buf.len() - self.pos)))
        }
    }
}

/// An engine whose complete state can be written and read back, so that a
/// resumed engine takes the same steps bit for bit.
pub trait Checkpoint: Sized {
    fn save(&self, enc: &mut Enc);
    fn load(dec: &mut Dec) -> Result<Self, CheckpointError>;

    /// The state alone, sealed as a file's bytes.
    fn sealed(&self) -> Vec<u8> {
        let mut e = Enc::new();
        self.save(&mut e);
        e.seal()
    }

    /// Reads what [`Checkpoint::sealed`] wrote, every byte of it.
    fn from_sealed(file: &[u8]) -> Result<Self, CheckpointError> {
        let mut d = Dec::unseal(file)?;
        let x = Self::load(&mut d)?;
        d.finish()?;
        Ok(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_come_back_bit_for_bit() {
        let mut e = Enc::new();
        e.f64(-0.0);
        e.f64(f64::NAN);
        e.f64(f64::NEG_INFINITY);
        e.f64(0.1 + 0.2);
        e.u32(7);
        e.str("τ = 1");
        e.vectors::<3>(&[Vector::<3>::new(1.0, 2.0, 3.5)]);
        let file = e.seal();
        let mut d = Dec::unseal(&file).unwrap();
        assert_eq!(d.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert!(d.f64().unwrap().is_nan());
        assert_eq!(d.f64().unwrap(), f64::NEG_INFINITY);
        assert_eq!(d.f64().unwrap().to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(d.u32().unwrap(), 7);
        assert_eq!(d.string().unwrap(), "τ = 1");
        assert_eq!(d.vectors::<3>().unwrap(), vec![Vector::<3>::new(1.0, 2.0, 3.5)]);
        d.finish().unwrap();
    }

    #[test]
    fn every_truncation_and_every_flipped_bit_is_refused() {
        let mut e = Enc::new();
        e.f64s(&[1.0, 2.0, 3.0]);
        let file = e.seal();
        for len in 0..file.len() {
            assert!(Dec::unseal(&file[..len]).is_err(), "truncated to {len}");
        }
        for byte in 0..file.len() {
            for bit in 0..8 {
                let mut f = file.clone();
                f[byte] ^= 1 << bit;
                assert!(Dec::unseal(&f).is_err(), "bit {bit} of byte {byte}");
            }
        }
    }

    #[test]
    fn a_huge_count_is_refused_without_allocating() {
        let mut e = Enc::new();
        e.u64(u64::MAX / 2);
        let file = e.seal();
        let mut d = Dec::unseal(&file).unwrap();
        assert!(d.f64s().is_err());
    }
}
