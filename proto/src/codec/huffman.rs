//! Static canonical Huffman codes, one table per context, built per frame.
//!
//! Code lengths come from Moffat and Katajainen's in-place algorithm (*In-place calculation of
//! minimum-redundancy codes*, WADS 1995), limited to [`MAX_CODE_LEN`] bits by halving the counts until the
//! longest code fits. Codes are assigned canonically (RFC 1951 §3.2.2) and stored bit-reversed for the
//! LSB-first [`BitWriter`]; only the code lengths travel, as nibbles. Decoding is one lookup in a
//! `2^max_len` table per symbol.

use super::bits::BitReader;
use super::CodecError;

/// Longest code, bits; bounds the decode table at 4096 entries.
pub const MAX_CODE_LEN: u32 = 12;

/// One context's code: per symbol `(reversed code, length)`, and its decode table.
#[derive(Debug, Clone)]
pub struct HuffmanTable {
    /// `code | len << 16` per symbol; length 0 marks an unused symbol.
    encode: Vec<u32>,
    /// Indexed by the next `table_bits` bits: `symbol << 4 | len`, or 0 for a bit pattern no code starts with.
    decode: Vec<u16>,
    table_bits: u32,
}

/// Code lengths for `counts` (0 for unused symbols), each at most [`MAX_CODE_LEN`].
pub fn code_lengths(counts: &[u32]) -> Vec<u8> {
    let mut lengths = vec![0u8; counts.len()];
    let mut scaled: Vec<u32> = counts.to_vec();
    loop {
        let mut order: Vec<(u32, usize)> = scaled
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(s, &c)| (c, s))
            .collect();
        match order.len() {
            0 => return lengths,
            1 => {
                lengths[order[0].1] = 1;
                return lengths;
            }
            _ => {}
        }
        order.sort_unstable();
        let mut work: Vec<u32> = order.iter().map(|&(c, _)| c).collect();
        minimum_redundancy_in_place(&mut work);
        if work.iter().all(|&l| l <= MAX_CODE_LEN) {
            for (&(_, symbol), &len) in order.iter().zip(&work) {
                lengths[symbol] = len as u8;
            }
            return lengths;
        }
        for c in scaled.iter_mut().filter(|c| **c > 0) {
            *c = (*c >> 1).max(1);
        }
    }
}

/// Moffat–Katajainen: `weights` sorted ascending become code lengths (longest first), in place.
fn minimum_redundancy_in_place(a: &mut [u32]) {
    let n = a.len();
    // Phase 1, left to right: combine the two lightest items, leaving parent pointers behind.
    a[0] += a[1];
    let (mut root, mut leaf) = (0usize, 2usize);
    for next in 1..n - 1 {
        if leaf >= n || a[root] < a[leaf] {
            a[next] = a[root];
            a[root] = next as u32;
            root += 1;
        } else {
            a[next] = a[leaf];
            leaf += 1;
        }
        if leaf >= n || (root < next && a[root] < a[leaf]) {
            a[next] += a[root];
            a[root] = next as u32;
            root += 1;
        } else {
            a[next] += a[leaf];
            leaf += 1;
        }
    }
    // Phase 2, right to left: depths of internal nodes.
    a[n - 2] = 0;
    for next in (0..n - 2).rev() {
        a[next] = a[a[next] as usize] + 1;
    }
    // Phase 3, right to left: depths of leaves.
    let (mut avail, mut used, mut depth) = (1i64, 0i64, 0u32);
    let (mut root, mut next) = (n as isize - 2, n as isize - 1);
    while avail > 0 {
        while root >= 0 && a[root as usize] == depth {
            used += 1;
            root -= 1;
        }
        while avail > used {
            a[next as usize] = depth;
            next -= 1;
            avail -= 1;
        }
        avail = 2 * used;
        depth += 1;
        used = 0;
    }
}

impl HuffmanTable {
    /// Builds the canonical code for `lengths`; rejects an over-subscribed set (Kraft sum above 1).
    pub fn from_lengths(lengths: &[u8]) -> Result<Self, CodecError> {
        let max_len = u32::from(lengths.iter().copied().max().unwrap_or(0));
        if max_len > MAX_CODE_LEN {
            return Err(CodecError::Corrupt(format!("code length {max_len}")));
        }
        let mut per_len = [0u32; MAX_CODE_LEN as usize + 1];
        for &l in lengths.iter().filter(|&&l| l > 0) {
            per_len[l as usize] += 1;
        }
        let kraft: u64 = (1..=max_len)
            .map(|l| u64::from(per_len[l as usize]) << (MAX_CODE_LEN - l))
            .sum();
        if kraft > 1u64 << MAX_CODE_LEN {
            return Err(CodecError::Corrupt("over-subscribed code lengths".into()));
        }
        let mut next_code = [0u32; MAX_CODE_LEN as usize + 2];
        for l in 1..=max_len as usize {
            next_code[l + 1] = (next_code[l] + per_len[l]) << 1;
        }
        let table_bits = max_len;
        let mut encode = vec![0u32; lengths.len()];
        let mut decode = vec![0u16; 1usize << table_bits];
        for (symbol, &len) in lengths.iter().enumerate().filter(|(_, &l)| l > 0) {
            let len = u32::from(len);
            let code = next_code[len as usize];
            next_code[len as usize] += 1;
            let reversed = code.reverse_bits() >> (32 - len);
            encode[symbol] = reversed | len << 16;
            let entry = (symbol as u16) << 4 | len as u16;
            let mut slot = reversed as usize;
            while slot < decode.len() {
                decode[slot] = entry;
                slot += 1 << len;
            }
        }
        Ok(Self {
            encode,
            decode,
            table_bits,
        })
    }

    /// Per symbol `reversed code | length << 16` (length 0: unused), for a caller's flat code array.
    pub fn codes(&self) -> &[u32] {
        &self.encode
    }

    /// Reads one symbol; a bit pattern that starts no code is corruption.
    #[inline]
    pub fn get(&self, input: &mut BitReader) -> Result<usize, CodecError> {
        let bits = input.peek(self.table_bits) as usize;
        let entry = self.decode.get(bits).copied().unwrap_or(0);
        let len = u32::from(entry & 0xf);
        if len == 0 {
            return Err(CodecError::Corrupt("invalid Huffman code".into()));
        }
        input.consume(len);
        Ok(usize::from(entry >> 4))
    }
}

/// Appends `lengths` as `u16 used | nibbles`, where `used` is one past the last nonzero length.
pub fn write_lengths(out: &mut Vec<u8>, lengths: &[u8]) {
    let used = lengths.iter().rposition(|&l| l > 0).map_or(0, |i| i + 1);
    out.extend((used as u16).to_le_bytes());
    for pair in lengths[..used].chunks(2) {
        out.push(pair[0] | pair.get(1).copied().unwrap_or(0) << 4);
    }
}

/// Reads lengths written by [`write_lengths`] for an alphabet of `alphabet` symbols.
pub fn read_lengths(buf: &mut &[u8], alphabet: usize) -> Result<Vec<u8>, CodecError> {
    let corrupt = |what: &str| CodecError::Corrupt(what.to_string());
    let (head, rest) = buf
        .split_first_chunk::<2>()
        .ok_or_else(|| corrupt("truncated code table"))?;
    let used = usize::from(u16::from_le_bytes(*head));
    if used > alphabet {
        return Err(corrupt("code table larger than the alphabet"));
    }
    let bytes = rest
        .get(..used.div_ceil(2))
        .ok_or_else(|| corrupt("truncated code table"))?;
    *buf = &rest[bytes.len()..];
    let mut lengths = vec![0u8; alphabet];
    for (i, slot) in lengths[..used].iter_mut().enumerate() {
        *slot = (bytes[i / 2] >> (4 * (i % 2))) & 0xf;
    }
    Ok(lengths)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::bits::BitWriter;

    #[test]
    fn lengths_are_optimal_on_a_textbook_case_and_limited_on_a_skewed_one() {
        // Weights 1,1,2,4,8: optimal lengths 4,4,3,2,1.
        assert_eq!(code_lengths(&[8, 4, 2, 1, 1]), vec![1, 2, 3, 4, 4]);
        let fibonacci: Vec<u32> = (0..30)
            .scan((1u32, 1u32), |s, _| {
                *s = (s.1, s.0 + s.1);
                Some(s.0)
            })
            .collect();
        let lengths = code_lengths(&fibonacci);
        assert!(lengths
            .iter()
            .all(|&l| (1..=MAX_CODE_LEN as u8).contains(&l)));
        assert!(HuffmanTable::from_lengths(&lengths).is_ok());
    }

    #[test]
    fn symbols_round_trip_through_the_tables() {
        let counts: Vec<u32> = (0..76u32).map(|s| 1000 / (s + 1) + (s % 3)).collect();
        let lengths = code_lengths(&counts);
        let mut packed = Vec::new();
        write_lengths(&mut packed, &lengths);
        let mut cursor = packed.as_slice();
        assert_eq!(read_lengths(&mut cursor, 76).ok(), Some(lengths.clone()));
        let table = HuffmanTable::from_lengths(&lengths).expect("valid lengths");
        let mut writer = BitWriter::default();
        for s in 0..76 {
            let code = table.codes()[s];
            writer.put(u64::from(code & 0xffff), code >> 16);
        }
        let bytes = writer.finish();
        let mut reader = BitReader::new(&bytes);
        for s in 0..76 {
            assert_eq!(table.get(&mut reader).ok(), Some(s));
        }
        assert!(
            HuffmanTable::from_lengths(&[1, 1, 1]).is_err(),
            "Kraft sum 1.5"
        );
    }
}
