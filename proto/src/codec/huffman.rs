//! Static canonical Huffman codes, one table per context, built per frame.
//!
//! Code lengths come from Moffat and Katajainen's in-place algorithm (*In-place calculation of
//! minimum-redundancy codes*, WADS 1995), limited to [`MAX_CODE_LEN`] bits by halving the counts until the
//! longest code fits. Codes are assigned canonically (RFC 1951 §3.2.2) and stored bit-reversed for the
//! LSB-first bit writer; only the code lengths travel, as nibbles. Decoding is one lookup in a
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
    #[inline(always)]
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

/// Appends a family of tables over one alphabet: a bitmap of the symbols any table uses, then per table the
/// 4-bit lengths of those symbols only (unused levels of an 8-bit intensity cost nothing per table).
pub fn write_family(out: &mut Vec<u8>, family: &[Vec<u8>], alphabet: usize) {
    let present: Vec<bool> = (0..alphabet)
        .map(|s| family.iter().any(|t| t[s] > 0))
        .collect();
    let mut mask = vec![0u8; alphabet.div_ceil(8)];
    for s in (0..alphabet).filter(|&s| present[s]) {
        mask[s / 8] |= 1 << (s % 8);
    }
    out.extend(&mask);
    for lengths in family {
        let used: Vec<u8> = (0..alphabet)
            .filter(|&s| present[s])
            .map(|s| lengths[s])
            .collect();
        for pair in used.chunks(2) {
            out.push(pair[0] | pair.get(1).copied().unwrap_or(0) << 4);
        }
    }
}

/// Reads `count` tables written by [`write_family`].
pub fn read_family(
    buf: &mut &[u8],
    count: usize,
    alphabet: usize,
) -> Result<Vec<Vec<u8>>, CodecError> {
    let truncated = || CodecError::Corrupt("truncated code tables".into());
    let mask = buf.get(..alphabet.div_ceil(8)).ok_or_else(truncated)?;
    let present: Vec<usize> = (0..alphabet)
        .filter(|&s| mask[s / 8] & (1 << (s % 8)) != 0)
        .collect();
    *buf = &buf[mask.len()..];
    let per_table = present.len().div_ceil(2);
    let mut family = Vec::with_capacity(count);
    for _ in 0..count {
        let bytes = buf.get(..per_table).ok_or_else(truncated)?;
        *buf = &buf[per_table..];
        let mut lengths = vec![0u8; alphabet];
        for (i, &s) in present.iter().enumerate() {
            lengths[s] = (bytes[i / 2] >> (4 * (i % 2))) & 0xf;
        }
        family.push(lengths);
    }
    Ok(family)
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
        let family = vec![lengths.clone(), vec![0; 76], lengths.clone()];
        let mut packed = Vec::new();
        write_family(&mut packed, &family, 76);
        let mut cursor = packed.as_slice();
        assert_eq!(read_family(&mut cursor, 3, 76).ok(), Some(family));
        assert!(cursor.is_empty());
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
