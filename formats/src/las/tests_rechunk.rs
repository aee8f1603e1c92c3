//! Chunk layouts autzen_trim.laz does not have: its points re-compressed with the `laz` crate
//! into chunks of variable size and into small fixed-size chunks, and written by the `las`
//! crate as LAS 1.4 point format 6 (layered chunks); read intact and with one chunk corrupt.

#![allow(clippy::unwrap_used)]

use super::tests_damage::{autzen_bytes, corrupt_middle, layout, loses_only_chunk};
use crate::{read_cloud_bytes, Format};
use laz::{LasZipCompressor, LasZipDecompressor, LazVlr, LazVlrBuilder};
use std::io::{Cursor, Seek, SeekFrom};

/// `bytes` (a LAZ file) with its points re-compressed: in chunks of `sizes` points when
/// `fixed` is `None` (variable-size chunks), else in fixed chunks of `fixed` points.
fn rechunk(bytes: &[u8], sizes: &[usize], fixed: Option<u32>) -> Vec<u8> {
    let mut cursor = Cursor::new(bytes);
    let header = ::las::Header::new(&mut cursor).unwrap();
    let data_start = cursor.stream_position().unwrap() as usize;
    let old = header.laz_vlr().unwrap();
    let record_len = old.items_size() as usize;
    let mut records = vec![0u8; header.number_of_points() as usize * record_len];
    LasZipDecompressor::new(&mut cursor, old.clone())
        .unwrap()
        .decompress_many(&mut records)
        .unwrap();
    let builder = LazVlrBuilder::new(old.items().clone());
    let vlr = match fixed {
        Some(size) => builder.with_fixed_chunk_size(size),
        None => builder.with_variable_chunk_size(),
    }
    .build();
    // The laszip VLR's record data has the same length whatever the chunk size: splice it in.
    let (mut old_data, mut new_data) = (Vec::new(), Vec::new());
    old.write_to(&mut old_data).unwrap();
    vlr.write_to(&mut new_data).unwrap();
    let mut head = bytes[..data_start].to_vec();
    let at = head
        .windows(old_data.len())
        .position(|w| w == old_data.as_slice())
        .unwrap();
    head[at..at + new_data.len()].copy_from_slice(&new_data);
    let mut out = Cursor::new(head);
    out.seek(SeekFrom::End(0)).unwrap();
    let mut compressor = LasZipCompressor::new(out, vlr).unwrap();
    match fixed {
        Some(_) => compressor.compress_many(&records).unwrap(),
        None => {
            let mut start = 0;
            for (i, &n) in sizes.iter().enumerate() {
                let end = start + n * record_len;
                compressor.compress_many(&records[start..end]).unwrap();
                if i + 1 < sizes.len() {
                    compressor.finish_current_chunk().unwrap();
                }
                start = end;
            }
        }
    }
    compressor.done().unwrap();
    compressor.into_inner().into_inner()
}

#[test]
fn variable_size_chunks_are_read_and_a_corrupt_one_is_skipped() {
    let intact = read_cloud_bytes(&autzen_bytes(), Format::Laz).unwrap();
    let bytes = rechunk(&autzen_bytes(), &[30_000, 45_000, 1, 34_999], None);
    let (_, spans) = layout(&bytes);
    let points: Vec<u64> = spans.iter().map(|s| s.2).collect();
    assert_eq!(points, [30_000, 45_000, 1, 34_999]);
    let got = read_cloud_bytes(&bytes, Format::Laz).unwrap();
    assert_eq!((&got.cloud, got.damage.as_ref()), (&intact.cloud, None));
    for k in [1, 3] {
        loses_only_chunk(&corrupt_middle(&bytes, spans[k]), &intact, &spans, k);
    }
    // Without their table, chunks of variable size cannot be found: a located error.
    let mut bad = bytes.clone();
    let table_at = spans.last().map(|s| s.0 + s.1).unwrap() as usize;
    bad[table_at + 4] ^= 0x5a;
    let e = read_cloud_bytes(&bad, Format::Laz).unwrap_err();
    assert!(
        matches!(&e, crate::FormatError::LazChunkTable { offset, .. } if *offset == table_at as u64),
        "{e}"
    );
}

#[test]
fn small_fixed_chunks_are_read_and_a_corrupt_one_is_skipped() {
    let intact = read_cloud_bytes(&autzen_bytes(), Format::Laz).unwrap();
    let bytes = rechunk(&autzen_bytes(), &[], Some(20_000));
    let (_, spans) = layout(&bytes);
    assert_eq!(spans.len(), 6);
    let got = read_cloud_bytes(&bytes, Format::Laz).unwrap();
    assert_eq!((&got.cloud, got.damage.as_ref()), (&intact.cloud, None));
    for k in [1, 4, 5] {
        loses_only_chunk(&corrupt_middle(&bytes, spans[k]), &intact, &spans, k);
    }
    // Cut in chunk 4: chunks 0 to 3 kept, 4 and 5 lost.
    let cut = &bytes[..(spans[4].0 + spans[4].1 / 3) as usize];
    let got = read_cloud_bytes(cut, Format::Laz).unwrap();
    let damage = got.damage.unwrap();
    let lost: Vec<_> = damage.lost_chunks.iter().map(|c| c.chunk).collect();
    assert_eq!((lost, damage.points_lost), (vec![4, 5], 30_000));
    assert_eq!(got.cloud.xyz, intact.cloud.xyz[..80_000]);
}

/// The VLR describes what `rechunk` wrote.
#[test]
fn rechunked_files_say_what_they_hold() {
    let bytes = rechunk(&autzen_bytes(), &[60_000, 50_000], None);
    let header = ::las::Header::new(Cursor::new(&bytes)).unwrap();
    let vlr: LazVlr = header.laz_vlr().unwrap();
    assert!(vlr.uses_variable_size_chunks());
    assert_eq!(header.number_of_points(), 110_000);
}

/// `bytes` (a format 3 LAZ) rewritten as LAS 1.4 LAZ with point format 6 (layered chunks).
fn as_layered(bytes: &[u8]) -> Vec<u8> {
    let mut reader = ::las::Reader::new(Cursor::new(bytes.to_vec())).unwrap();
    let mut builder = ::las::Builder::from((1, 4));
    builder.point_format = ::las::point::Format::new(6).unwrap();
    builder.point_format.is_compressed = true;
    builder.transforms = *reader.header().transforms();
    let mut writer =
        ::las::Writer::new(Cursor::new(Vec::new()), builder.into_header().unwrap()).unwrap();
    for point in reader.read_all().unwrap().points() {
        let mut point = point.unwrap();
        point.color = None;
        writer.write_point(point).unwrap();
    }
    writer.into_inner().unwrap().into_inner()
}

#[test]
fn layered_chunks_are_read_and_a_corrupt_one_is_skipped() {
    let intact = read_cloud_bytes(&autzen_bytes(), Format::Laz).unwrap();
    let bytes = as_layered(&autzen_bytes());
    let (_, spans) = layout(&bytes);
    assert_eq!(spans.len(), 3);
    let got = read_cloud_bytes(&bytes, Format::Laz).unwrap();
    assert_eq!(got.damage, None);
    assert_eq!(got.cloud.len(), 110_000);
    assert_eq!(got.cloud.intensity, intact.cloud.intensity);
    for k in [1, 2] {
        // The layered file has its own origin (its bounds are recomputed): compare against
        // its own intact reading.
        loses_only_chunk(&corrupt_middle(&bytes, spans[k]), &got, &spans, k);
    }
}
