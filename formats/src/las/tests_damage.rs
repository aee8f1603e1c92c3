//! Damaged LAZ against ground truth: autzen_trim.laz (110 000 points in chunks of 50 000)
//! with bytes overwritten in one chunk, in the chunk table, or cut off, read against the intact
//! file; and errors that name the file.

#![allow(clippy::unwrap_used)]

use crate::{read_cloud, read_cloud_bytes, Format, FormatError, LoadedCloud};
use std::io::{Cursor, Seek};

/// A chunk as the `laz` crate's own table reader places it: (offset, bytes, points).
pub(super) type Span = (u64, u64, u64);

pub(super) fn autzen_bytes() -> Vec<u8> {
    std::fs::read(crate::test_data::real_data("autzen_trim.laz")).unwrap()
}

/// The start of the point data and the chunks, read with `laz` directly (no checks of ours).
pub(super) fn layout(bytes: &[u8]) -> (u64, Vec<Span>) {
    let mut cursor = Cursor::new(bytes);
    let header = ::las::Header::new(&mut cursor).unwrap();
    let data_start = cursor.stream_position().unwrap();
    let vlr = header.laz_vlr().unwrap();
    let table = laz::laszip::ChunkTable::read_from(&mut cursor, &vlr).unwrap();
    let (mut offset, mut first) = (data_start + 8, 0);
    let spans = table
        .as_ref()
        .iter()
        .map(|entry| {
            let points = if vlr.uses_variable_size_chunks() {
                entry.point_count
            } else {
                u64::from(vlr.chunk_size()).min(header.number_of_points() - first)
            };
            let span = (offset, entry.byte_count, points);
            offset += entry.byte_count;
            first += points;
            span
        })
        .collect();
    (data_start, spans)
}

/// `bytes` with 16 bytes in the middle of `span` inverted.
pub(super) fn corrupt_middle(bytes: &[u8], span: Span) -> Vec<u8> {
    let mut bad = bytes.to_vec();
    let at = (span.0 + span.1 / 2) as usize;
    bad[at..at + 16].iter_mut().for_each(|b| *b = !*b);
    bad
}

/// `got` holds every point of `intact` except chunk `lost` of `spans`, in order.
pub(super) fn holds_all_but(got: &LoadedCloud, intact: &LoadedCloud, spans: &[Span], lost: usize) {
    let first: u64 = spans[..lost].iter().map(|s| s.2).sum();
    let (first, n) = (first as usize, spans[lost].2 as usize);
    let keep = |v: &[[f32; 3]]| [&v[..first], &v[first + n..]].concat();
    assert_eq!(got.cloud.xyz, keep(&intact.cloud.xyz));
    let i = intact.cloud.intensity.as_ref().unwrap();
    let kept: Vec<f32> = [&i[..first], &i[first + n..]].concat();
    assert_eq!(got.cloud.intensity.as_ref(), Some(&kept));
    assert_eq!((got.origin, &got.crs), (intact.origin, &intact.crs));
}

/// Reading `bad` loses exactly chunk `k` of `spans`, and every other point is intact.
pub(super) fn loses_only_chunk(bad: &[u8], intact: &LoadedCloud, spans: &[Span], k: usize) {
    let got = read_cloud_bytes(bad, Format::Laz).unwrap();
    let damage = got.damage.as_ref().unwrap();
    assert_eq!(damage.lost_chunks.len(), 1, "{damage:?}");
    let loss = &damage.lost_chunks[0];
    let first: u64 = spans[..k].iter().map(|s| s.2).sum();
    assert_eq!(
        (loss.chunk, loss.offset, loss.first_point, loss.points),
        (k, Some(spans[k].0), first, spans[k].2)
    );
    assert_eq!(damage.points_lost, spans[k].2);
    assert_eq!(damage.chunk_count, Some(spans.len()));
    assert!(damage.chunk_table_problem.is_none());
    assert!(!loss.reason.is_empty());
    assert_eq!(
        got.cloud.len() as u64 + damage.points_lost,
        got.source_point_count as u64
    );
    holds_all_but(&got, intact, spans, k);
}

#[test]
fn autzen_has_several_chunks() {
    let (_, spans) = layout(&autzen_bytes());
    let points: Vec<u64> = spans.iter().map(|s| s.2).collect();
    assert_eq!(points, [50_000, 50_000, 10_000]);
}

#[test]
fn a_corrupt_chunk_costs_its_points_and_nothing_else() {
    let bytes = autzen_bytes();
    let intact = read_cloud_bytes(&bytes, Format::Laz).unwrap();
    assert_eq!(intact.damage, None);
    let (_, spans) = layout(&bytes);
    for k in 0..spans.len() {
        loses_only_chunk(&corrupt_middle(&bytes, spans[k]), &intact, &spans, k);
    }
    // The first bytes of a chunk (its first point is stored raw) and a single flipped byte.
    let mut bad = bytes.clone();
    let start = spans[1].0 as usize;
    bad[start..start + 40].fill(0xa5);
    loses_only_chunk(&bad, &intact, &spans, 1);
    let mut bad = bytes.clone();
    bad[(spans[2].0 + 100) as usize] ^= 0x10;
    loses_only_chunk(&bad, &intact, &spans, 2);
    // Two chunks out of three.
    let bad = corrupt_middle(&corrupt_middle(&bytes, spans[0]), spans[2]);
    let got = read_cloud_bytes(&bad, Format::Laz).unwrap();
    let damage = got.damage.unwrap();
    let lost: Vec<usize> = damage.lost_chunks.iter().map(|c| c.chunk).collect();
    assert_eq!((lost, damage.points_lost), (vec![0, 2], 60_000));
    assert_eq!(got.cloud.xyz, intact.cloud.xyz[50_000..100_000]);
}

#[test]
fn every_chunk_lost_is_an_error_naming_a_chunk() {
    let bytes = autzen_bytes();
    let (_, spans) = layout(&bytes);
    let bad = spans.iter().fold(bytes, |b, &s| corrupt_middle(&b, s));
    let e = read_cloud_bytes(&bad, Format::Laz).unwrap_err();
    assert!(
        matches!(&e, FormatError::LazChunk { chunk: 0, offset, .. } if *offset == spans[0].0),
        "{e}"
    );
    assert!(e.to_string().contains("every one of the 3 chunks"), "{e}");
}

#[test]
fn a_corrupt_chunk_table_falls_back_to_reading_in_sequence() {
    let bytes = autzen_bytes();
    let intact = read_cloud_bytes(&bytes, Format::Laz).unwrap();
    let (data_start, spans) = layout(&bytes);
    let table_at = spans.last().map(|s| s.0 + s.1).unwrap() as usize;
    let offset_at = data_start as usize;
    // (bytes, whether the damage must be noticed): a flipped byte the table's decoder never
    // reaches changes nothing.
    let mut cases: Vec<(Vec<u8>, bool)> = Vec::new();
    // The table's offset pointing nowhere, backwards, past the end; the count; the entries.
    for offset in [-1i64, 0, 5, 1 << 40, table_at as i64 - 3] {
        let mut bad = bytes.clone();
        bad[offset_at..offset_at + 8].copy_from_slice(&offset.to_le_bytes());
        cases.push((bad, true));
    }
    for at in [table_at + 4, table_at + 8, table_at + 10, bytes.len() - 2] {
        let mut bad = bytes.clone();
        bad[at] ^= 0x5a;
        cases.push((bad, at < bytes.len() - 2));
    }
    let mut bad = bytes.clone();
    bad[table_at..].fill(0xff);
    cases.push((bad, true));
    for (case, (bad, noticed)) in cases.iter().enumerate() {
        let got = read_cloud_bytes(bad, Format::Laz).unwrap();
        assert_eq!(got.cloud, intact.cloud, "case {case}");
        match got.damage {
            None => assert!(!noticed, "case {case} went unnoticed"),
            Some(damage) => {
                assert!(damage.lost_chunks.is_empty(), "case {case}: {damage:?}");
                assert!(damage.chunk_table_problem.is_some(), "case {case}");
            }
        }
    }
    // A broken table and a corrupt chunk: the chunks after it cannot be found, so the file is
    // a located error (or, when the damage decodes silently, points of the corrupt chunk).
    let mut bad = corrupt_middle(&bytes, spans[1]);
    bad[table_at..].fill(0xff);
    match read_cloud_bytes(&bad, Format::Laz) {
        Err(FormatError::LazChunk { chunk, offset, .. }) => {
            assert!(chunk >= 1 && offset >= spans[1].0, "{chunk} {offset}")
        }
        other => panic!("expected a located chunk error, got {other:?}"),
    }
}

#[test]
fn a_laz_cut_in_its_last_chunk_keeps_the_earlier_chunks() {
    let bytes = autzen_bytes();
    let intact = read_cloud_bytes(&bytes, Format::Laz).unwrap();
    let (_, spans) = layout(&bytes);
    let last = spans.len() - 1;
    let cut = &bytes[..(spans[last].0 + spans[last].1 / 2) as usize];
    let got = read_cloud_bytes(cut, Format::Laz).unwrap();
    let damage = got.damage.as_ref().unwrap();
    assert!(damage
        .chunk_table_problem
        .as_ref()
        .unwrap()
        .contains("truncated"));
    let loss = &damage.lost_chunks[..];
    assert_eq!(loss.len(), 1, "{damage:?}");
    assert_eq!(
        (loss[0].chunk, loss[0].offset, loss[0].points),
        (last, Some(spans[last].0), 10_000)
    );
    holds_all_but(&got, &intact, &spans, last);
    // Cut in chunk 1: chunk 1 is lost where it starts, chunk 2 past the end of the file.
    let cut = &bytes[..(spans[1].0 + 1000) as usize];
    let damage = read_cloud_bytes(cut, Format::Laz).unwrap().damage.unwrap();
    let lost: Vec<_> = damage
        .lost_chunks
        .iter()
        .map(|c| (c.chunk, c.offset))
        .collect();
    assert_eq!(lost, [(1, Some(spans[1].0)), (2, None)]);
    assert_eq!(damage.points_lost, 60_000);
    // Cut in chunk 0: nothing to keep.
    let cut = &bytes[..(spans[0].0 + 1000) as usize];
    let e = read_cloud_bytes(cut, Format::Laz).unwrap_err();
    assert!(matches!(e, FormatError::LazChunk { chunk: 0, .. }), "{e}");
}

#[test]
fn errors_of_read_cloud_name_the_file_the_place_and_the_cause() {
    let dir = tempfile::tempdir().unwrap();
    // Uncompressed LAS cut short: points and bytes expected and present.
    let las = std::fs::read(crate::test_data::real_data("simple.las")).unwrap();
    let path = dir.path().join("cut.las");
    std::fs::write(&path, &las[..las.len() - 100]).unwrap();
    let e = read_cloud(&path).unwrap_err();
    let text = e.to_string();
    assert!(text.starts_with(&path.display().to_string()), "{text}");
    assert!(
        matches!(
            e.inner(),
            FormatError::PointsTruncated {
                declared: 1065,
                complete: 1062,
                ..
            }
        ),
        "{text}"
    );
    assert!(
        text.contains("1065 points") && text.contains("1062 whole points"),
        "{text}"
    );
    // A LAZ whose only chunk is corrupt: the file, the chunk and its byte offset.
    let laz = std::fs::read(crate::test_data::real_data("simple.laz")).unwrap();
    let (_, spans) = layout(&laz);
    let path = dir.path().join("bad.laz");
    std::fs::write(&path, corrupt_middle(&laz, spans[0])).unwrap();
    let text = read_cloud(&path).unwrap_err().to_string();
    let place = format!("LAZ chunk 0 at byte {}", spans[0].0);
    assert!(
        text.starts_with(&path.display().to_string()) && text.contains(&place),
        "{text}"
    );
    // PCD keeps its message, now with the file.
    let cloud = sitetwin_core::PointCloud::from_xyz(vec![[1.0, 2.0, 3.0]; 10]);
    let pcd = crate::write_pcd_binary(&cloud);
    let path = dir.path().join("cut.pcd");
    std::fs::write(&path, &pcd[..pcd.len() - 5]).unwrap();
    let e = read_cloud(&path).unwrap_err();
    assert!(matches!(e.inner(), FormatError::Truncated { .. }), "{e}");
    assert!(
        e.to_string().contains("cut.pcd: data section truncated"),
        "{e}"
    );
}
