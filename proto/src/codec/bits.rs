//! LSB-first bit packing with a 64-bit accumulator (the layout of DEFLATE, RFC 1951 §3.1.1).
//!
//! The (test) writer flushes 32 bits at a time; the reader refills whole bytes into a 64-bit window so a code of up to
//! 32 bits can be peeked without a branch per bit (the "bit buffer" of Fabian Giesen's *Reading bits in far too
//! many ways*, variant 4). Reading past the end yields zero bits and is reported by [`BitReader::overran`], so a
//! truncated payload is an error, never a panic.

/// Appends bit fields, least significant bit first (the reference writer of the tests; the encoder's own is
/// in `fused.rs`).
#[cfg(test)]
#[derive(Debug, Default)]
pub struct BitWriter {
    out: Vec<u8>,
    acc: u64,
    used: u32,
}

#[cfg(test)]
impl BitWriter {
    /// Appends the low `count` bits of `bits`; `count ≤ 32` and `bits < 2^count`.
    #[inline(always)]
    pub fn put(&mut self, bits: u64, count: u32) {
        debug_assert!(count <= 32 && bits >> count == 0);
        self.acc |= bits << self.used;
        self.used += count;
        if self.used >= 32 {
            self.out.extend_from_slice(&(self.acc as u32).to_le_bytes());
            self.acc >>= 32;
            self.used -= 32;
        }
    }

    /// Appends the low `count ≤ 64` bits of `bits`.
    #[inline(always)]
    pub fn put_long(&mut self, bits: u64, count: u32) {
        if count > 32 {
            self.put(bits & 0xffff_ffff, 32);
            self.put(bits >> 32, count - 32);
        } else {
            self.put(bits, count);
        }
    }

    /// The packed bytes; the last byte is zero-padded.
    pub fn finish(mut self) -> Vec<u8> {
        let bytes = self.used.div_ceil(8) as usize;
        self.out.extend_from_slice(&self.acc.to_le_bytes()[..bytes]);
        self.out
    }
}

/// Reads LSB-first bit fields (as written by the encoder in `fused.rs`).
#[derive(Debug)]
pub struct BitReader<'a> {
    buf: &'a [u8],
    /// Bytes moved into the window so far, counting zero padding past the end.
    fetched: usize,
    window: u64,
    avail: u32,
}

impl<'a> BitReader<'a> {
    /// A reader over `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        let mut reader = Self {
            buf,
            fetched: 0,
            window: 0,
            avail: 0,
        };
        reader.refill();
        reader
    }

    /// Tops the window up to at least 57 bits.
    #[inline(always)]
    fn refill(&mut self) {
        if let Some(chunk) = self.buf.get(self.fetched..self.fetched + 8) {
            let mut word = [0u8; 8];
            word.copy_from_slice(chunk);
            self.window |= u64::from_le_bytes(word) << self.avail;
            let bytes = (63 - self.avail) / 8;
            self.fetched += bytes as usize;
            self.avail += bytes * 8;
        } else {
            while self.avail <= 56 {
                let byte = self.buf.get(self.fetched).copied().unwrap_or(0);
                self.window |= u64::from(byte) << self.avail;
                self.fetched += 1;
                self.avail += 8;
            }
        }
    }

    /// The next `count ≤ 32` bits without consuming them.
    #[inline(always)]
    pub fn peek(&mut self, count: u32) -> u64 {
        if self.avail < count {
            self.refill();
        }
        self.window & ((1u64 << count) - 1)
    }

    /// Drops `count` bits already peeked.
    #[inline(always)]
    pub fn consume(&mut self, count: u32) {
        self.window >>= count;
        self.avail -= count;
    }

    /// Reads `count ≤ 64` bits.
    #[inline(always)]
    pub fn get(&mut self, count: u32) -> u64 {
        if count > 32 {
            let low = self.get(32);
            return low | (self.get(count - 32) << 32);
        }
        let bits = self.peek(count);
        self.consume(count);
        bits
    }

    /// True when more bits were consumed than the buffer holds.
    pub fn overran(&self) -> bool {
        self.fetched * 8 - self.avail as usize > self.buf.len() * 8
    }

    /// Unconsumed whole bytes left in the buffer (trailing garbage check).
    pub fn bytes_left(&self) -> usize {
        let consumed_bits = self.fetched * 8 - self.avail as usize;
        self.buf.len().saturating_sub(consumed_bits.div_ceil(8))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_round_trip_and_overrun_is_flagged() {
        let fields: Vec<(u64, u32)> = (0..500u64)
            .map(|i| {
                let count = (i * 7 % 65) as u32;
                let bits = if count == 64 {
                    i.wrapping_mul(0x9e37_79b9_7f4a_7c15)
                } else {
                    i.wrapping_mul(0x9e37_79b9_7f4a_7c15) & ((1u64 << count) - 1)
                };
                (bits, count)
            })
            .collect();
        let mut writer = BitWriter::default();
        for &(bits, count) in &fields {
            writer.put_long(bits, count);
        }
        let bytes = writer.finish();
        let mut reader = BitReader::new(&bytes);
        for &(bits, count) in &fields {
            assert_eq!(reader.get(count), bits, "field of {count} bits");
        }
        assert!(!reader.overran());
        assert_eq!(reader.bytes_left(), 0);
        reader.get(9);
        assert!(reader.overran());
    }
}
