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

/// Code lengths for `counts` (0 for unused symbols), each at most [`MAX_CODE_LEN`].
#[cfg(test)]
pub fn code_lengths(counts: &[u32]) -> Vec<u8> {
    let mut lengths = vec![0u8; counts.len()];
    LengthBuilder::default().build(counts, &mut lengths);
    lengths
}

/// Builds code lengths for many tables with reused scratch (no allocation per table once warm).
#[derive(Debug, Default)]
pub struct LengthBuilder {
    /// `count << 16 | symbol` of the used symbols; sorting it sorts by count, then symbol.
    order: Vec<u64>,
    work: Vec<u32>,
}

impl LengthBuilder {
    /// Writes the code length of every symbol of `counts` (≤ 65 536 symbols) into `lengths`: Moffat–Katajainen
    /// on the used symbols sorted by count, and while the longest code exceeds [`MAX_CODE_LEN`] the counts are
    /// halved (keeping every used symbol at least 1) and the lengths rebuilt.
    pub fn build(&mut self, counts: &[u32], lengths: &mut [u8]) {
        lengths.fill(0);
        self.order.clear();
        let used = counts.iter().enumerate().filter(|(_, &c)| c > 0);
        self.order
            .extend(used.map(|(s, &c)| u64::from(c) << 16 | s as u64));
        match self.order.as_slice() {
            [] => return,
            [only] => {
                lengths[(only & 0xffff) as usize] = 1;
                return;
            }
            _ => {}
        }
        loop {
            self.order.sort_unstable();
            self.work.clear();
            self.work
                .extend(self.order.iter().map(|&e| (e >> 16) as u32));
            minimum_redundancy_in_place(&mut self.work);
            if self.work.iter().all(|&l| l <= MAX_CODE_LEN) {
                for (&e, &len) in self.order.iter().zip(&self.work) {
                    lengths[(e & 0xffff) as usize] = len as u8;
                }
                return;
            }
            for e in self.order.iter_mut() {
                let count = ((*e >> 16) >> 1).max(1);
                *e = count << 16 | (*e & 0xffff);
            }
        }
    }
}

/// The canonical code (RFC 1951 §3.2.2) of code lengths built by [`LengthBuilder`], bit-reversed for the
/// LSB-first writer: calls `put(symbol, reversed code, length)` for every used symbol, in symbol order.
pub fn canonical_codes(lengths: &[u8], mut put: impl FnMut(usize, u32, u32)) {
    let mut per_len = [0u32; MAX_CODE_LEN as usize + 2];
    for &l in lengths {
        per_len[usize::from(l).min(MAX_CODE_LEN as usize + 1)] += 1;
    }
    per_len[0] = 0;
    let mut next_code = [0u32; MAX_CODE_LEN as usize + 2];
    for l in 1..=MAX_CODE_LEN as usize {
        next_code[l + 1] = (next_code[l] + per_len[l]) << 1;
    }
    for (symbol, &len) in lengths.iter().enumerate().filter(|(_, &l)| l > 0) {
        let len = u32::from(len).min(MAX_CODE_LEN);
        let code = next_code[len as usize];
        next_code[len as usize] += 1;
        put(symbol, code.reverse_bits() >> (32 - len), len);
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

/// Every context's decode table in one flat array: one allocation per frame and one indirection per symbol.
/// A table of longest code `L` has `2^L` entries indexed by the next `L` bits, each `symbol << 4 | length`, or 0
/// for a bit pattern no code starts with.
#[derive(Debug, Default)]
pub struct DecodeTables {
    entries: Vec<u16>,
    /// Per table: offset of its first entry and `2^L − 1`.
    info: Vec<(u32, u32)>,
}

impl DecodeTables {
    /// Appends the canonical code of `lengths` as the next table; rejects a length above [`MAX_CODE_LEN`] and an
    /// over-subscribed set (Kraft sum above 1).
    pub fn push(&mut self, lengths: &[u8]) -> Result<(), CodecError> {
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
        let offset = self.entries.len();
        let size = 1usize << max_len;
        self.info.push((offset as u32, size as u32 - 1));
        self.entries.resize(offset + size, 0);
        let table = &mut self.entries[offset..];
        canonical_codes(lengths, |symbol, reversed, len| {
            let entry = (symbol as u16) << 4 | len as u16;
            for slot in table.iter_mut().skip(reversed as usize).step_by(1 << len) {
                *slot = entry;
            }
        });
        Ok(())
    }

    /// Reads one symbol of table `table`; a bit pattern that starts no code is corruption.
    #[inline(always)]
    pub fn get(&self, table: usize, input: &mut BitReader) -> Result<usize, CodecError> {
        let invalid = || CodecError::Corrupt("invalid Huffman code".into());
        let &(offset, mask) = self.info.get(table).ok_or_else(invalid)?;
        let bits = input.peek(MAX_CODE_LEN) as u32 & mask;
        let entry = self
            .entries
            .get((offset + bits) as usize)
            .copied()
            .unwrap_or(0);
        let len = u32::from(entry & 0xf);
        if len == 0 {
            return Err(invalid());
        }
        input.consume(len);
        Ok(usize::from(entry >> 4))
    }
}

/// Appends a family of tables over one alphabet, given as their code lengths laid end to end (`alphabet` per
/// table): a bitmap of the symbols any table uses, then per table the 4-bit lengths of those symbols only
/// (unused levels of an 8-bit intensity cost nothing per table).
pub fn write_family(out: &mut Vec<u8>, family: &[u8], alphabet: usize) {
    let mut present = vec![false; alphabet];
    for table in family.chunks_exact(alphabet) {
        for (p, &l) in present.iter_mut().zip(table) {
            *p |= l > 0;
        }
    }
    let mut mask = vec![0u8; alphabet.div_ceil(8)];
    for s in (0..alphabet).filter(|&s| present[s]) {
        mask[s / 8] |= 1 << (s % 8);
    }
    out.extend(&mask);
    let used: Vec<usize> = (0..alphabet).filter(|&s| present[s]).collect();
    for table in family.chunks_exact(alphabet) {
        for pair in used.chunks(2) {
            let high = pair.get(1).map_or(0, |&s| table[s]);
            out.push(table[pair[0]] | high << 4);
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
        assert!(DecodeTables::default().push(&lengths).is_ok());
    }

    #[test]
    fn symbols_round_trip_through_the_tables() {
        let counts: Vec<u32> = (0..76u32).map(|s| 1000 / (s + 1) + (s % 3)).collect();
        let lengths = code_lengths(&counts);
        let family = vec![lengths.clone(), vec![0; 76], lengths.clone()];
        let mut packed = Vec::new();
        write_family(&mut packed, &family.concat(), 76);
        let mut cursor = packed.as_slice();
        assert_eq!(read_family(&mut cursor, 3, 76).ok(), Some(family));
        assert!(cursor.is_empty());
        let mut tables = DecodeTables::default();
        tables.push(&[1, 2]).unwrap_or_default();
        assert!(tables.push(&lengths).is_ok());
        let mut codes = vec![(0, 0); 76];
        canonical_codes(&lengths, |s, code, len| codes[s] = (code, len));
        let mut writer = BitWriter::default();
        for &(code, len) in &codes {
            writer.put(u64::from(code), len);
        }
        let bytes = writer.finish();
        let mut reader = BitReader::new(&bytes);
        for s in 0..76 {
            assert_eq!(tables.get(1, &mut reader).ok(), Some(s));
        }
        assert!(tables.push(&[1, 1, 1]).is_err(), "Kraft sum 1.5");
        assert!(tables.push(&[13, 1]).is_err(), "too long");
    }
}
