//! The snapshot file and directory against known maps: exact round trip, corruption, fallback, pruning.

use super::format::{self, FormatError, SnapshotMeta, StreamPos};
use super::store::SnapshotStore;
use super::SnapshotError;
use sitetwin_core::elevation::{ElevationMap, FusionConfig, ScanFrame};
use sitetwin_core::grid::GridSpec;

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// The meta of the test snapshots: times and a stream table for both sources.
fn test_meta() -> SnapshotMeta {
    SnapshotMeta {
        saved_unix_ns: 1_700_000_000_000_000_000,
        data_stamp_ns: 42,
        streams: [("cab", 11, 7), ("mast", 0xfeed_beef, 1 << 40)]
            .map(|(name, stream_id, fused_before_seq)| {
                let pos = StreamPos {
                    stream_id,
                    fused_before_seq,
                };
                (name.to_string(), pos)
            })
            .into(),
    }
}

/// A map fed `frames` frames alternately from a mast and a cab over three tiles: a 0.3 m plane with
/// σ = 1 cm noise (xorshift, uniform of that deviation) and intensity, the last two frames 25 cm higher
/// so some cells hold a terrain-change candidate.
fn noisy_map(frames: i64) -> Result<ElevationMap, Box<dyn std::error::Error>> {
    let mut map = ElevationMap::default();
    let ids = [map.source_id("mast")?, map.source_id("cab")?];
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u32 << 24) as f32
    };
    for k in 0..frames {
        let lift = if k + 2 >= frames { 0.25 } else { 0.0 };
        let mut points = Vec::new();
        let mut intensity = Vec::new();
        for _ in 0..3000 {
            let z = 0.3 + lift + (next() - 0.5) * 0.0346;
            points.push([next() * 9.0 - 1.0, next() * 3.0, z]);
            intensity.push(next() * 100.0);
        }
        let frame = ScanFrame {
            intensity: Some(&intensity),
            ..ScanFrame::new(
                &points,
                [4.0, 1.5, 15.0],
                k * 100_000_000,
                ids[k as usize % 2],
            )
        };
        map.insert_frame(&frame)?;
    }
    Ok(map)
}

#[test]
fn the_file_round_trips_every_layer_of_every_cell_bit_for_bit() -> TestResult {
    let map = noisy_map(8)?;
    let snapshot = map.snapshot();
    let cells = snapshot.tiles.iter().flat_map(|t| &t.cells);
    assert!(
        cells.clone().any(|c| c.change_count > 0),
        "a candidate surface to carry"
    );
    assert!(cells.clone().any(|c| c.last_source == 1) && cells.clone().any(|c| c.count > 1));
    let bytes = format::encode(&snapshot, &test_meta())?;
    let (decoded, meta) = format::decode(&bytes)?;
    assert_eq!(meta, test_meta());
    let restored = ElevationMap::from_snapshot(map.spec(), map.config(), &decoded)?;
    // The body writes every field's bits, so equal bodies mean bit-identical layers (NaNs included).
    assert_eq!(
        format::encode_body(&restored.snapshot(), &test_meta()),
        format::encode_body(&snapshot, &test_meta())
    );
    assert_eq!(restored.source_names(), ["mast", "cab"]);
    assert_eq!(restored.observed_cells(), map.observed_cells());
    Ok(())
}

#[test]
fn a_flipped_byte_or_a_cut_anywhere_is_a_typed_error() -> TestResult {
    let bytes = format::encode(&noisy_map(3)?.snapshot(), &test_meta())?;
    for at in [0, 5, 12, 20, 26, 30, 32, bytes.len() / 2, bytes.len() - 1] {
        let mut bad = bytes.clone();
        bad[at] ^= 0x10;
        let err = format::decode(&bad).err();
        let expected = match at {
            0 => matches!(err, Some(FormatError::BadMagic(_))),
            _ => matches!(err, Some(FormatError::Crc { .. })),
        };
        assert!(expected, "byte {at}: {err:?}");
    }
    for len in [0, 10, 31, 32, 33, bytes.len() - 1] {
        let err = format::decode(&bytes[..len]).err();
        assert!(
            matches!(err, Some(FormatError::Truncated { .. })),
            "{len} bytes: {err:?}"
        );
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(
        format::decode(&longer).err(),
        Some(FormatError::TrailingBytes(1))
    );
    // A future version with a valid header CRC is refused by its number.
    let mut v4 = bytes.clone();
    v4[4] = 4;
    let crc = crc32fast::hash(&v4[..28]);
    v4[28..32].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(
        format::decode(&v4).err(),
        Some(FormatError::UnsupportedVersion { found: 4 })
    );
    Ok(())
}

fn restore_from(dir: &std::path::Path) -> Result<super::store::Restored, SnapshotError> {
    let store = SnapshotStore::open(dir, 2)?;
    Ok(store.restore(GridSpec::default(), &FusionConfig::default()))
}

#[test]
fn a_corrupt_newest_snapshot_falls_back_to_the_previous_good_one() -> TestResult {
    let dir = tempfile::tempdir()?;
    let mut store = SnapshotStore::open(dir.path(), 2)?;
    let (older, newer) = (noisy_map(3)?, noisy_map(6)?);
    store.write(&format::encode(&older.snapshot(), &test_meta())?)?;
    let newest = store.write(&format::encode(&newer.snapshot(), &test_meta())?)?;
    let mut bytes = std::fs::read(&newest)?;
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&newest, &bytes)?;

    let restored = restore_from(dir.path())?;
    let Some((map, path, _)) = restored.map else {
        return Err("the older snapshot restores".into());
    };
    assert_ne!(path, newest);
    let body = |m: &ElevationMap| format::encode_body(&m.snapshot(), &test_meta());
    assert_eq!(body(&map), body(&older));
    assert!(matches!(
        restored.errors.as_slice(),
        [SnapshotError::Format {
            source: FormatError::Crc {
                part: "payload",
                ..
            },
            ..
        }]
    ));
    // Set aside, so the next save keeps the good one (keep = 2).
    let mut store = SnapshotStore::open(dir.path(), 2)?;
    assert_eq!(store.list()?, vec![path.clone()]);
    store.write(&format::encode(&newer.snapshot(), &test_meta())?)?;
    assert_eq!(store.list()?.len(), 2);
    assert!(store.list()?.contains(&path));
    assert!(dir
        .path()
        .read_dir()?
        .flatten()
        .any(|e| e.file_name().to_string_lossy().ends_with(".rejected")));
    Ok(())
}

#[test]
fn a_truncated_only_snapshot_or_another_grid_starts_empty_with_the_error() -> TestResult {
    let dir = tempfile::tempdir()?;
    let mut store = SnapshotStore::open(dir.path(), 2)?;
    let bytes = format::encode(&noisy_map(3)?.snapshot(), &test_meta())?;
    let path = store.write(&bytes)?;
    std::fs::write(&path, &bytes[..bytes.len() - 100])?;
    let restored = restore_from(dir.path())?;
    assert!(restored.map.is_none());
    assert!(matches!(
        restored.errors.as_slice(),
        [SnapshotError::Format {
            source: FormatError::Truncated { .. },
            ..
        }]
    ));

    let coarse = GridSpec {
        cell_size_m: 0.1,
        ..GridSpec::default()
    };
    let mut map = ElevationMap::new(coarse, &FusionConfig::default());
    let id = map.source_id("mast")?;
    map.insert_frame(&ScanFrame::new(&[[1.0, 1.0, 0.5]], [0.0, 0.0, 5.0], 1, id))?;
    store.write(&format::encode(&map.snapshot(), &test_meta())?)?;
    let restored = restore_from(dir.path())?;
    assert!(restored.map.is_none());
    assert!(matches!(
        restored.errors.as_slice(),
        [SnapshotError::Map { .. }]
    ));
    Ok(())
}

#[test]
fn only_the_newest_keep_files_stay_and_a_crash_temporary_is_deleted_on_open() -> TestResult {
    let dir = tempfile::tempdir()?;
    let bytes = format::encode(&noisy_map(2)?.snapshot(), &test_meta())?;
    let mut store = SnapshotStore::open(dir.path(), 2)?;
    let written: Vec<_> = (0..4)
        .map(|_| store.write(&bytes))
        .collect::<Result<_, _>>()?;
    assert_eq!(store.list()?, vec![written[3].clone(), written[2].clone()]);
    let tmp = dir.path().join(".map-00000000000000000004.snap.tmp");
    std::fs::write(&tmp, &bytes[..40])?;
    let mut store = SnapshotStore::open(dir.path(), 2)?;
    assert!(!tmp.exists());
    let next = store.write(&bytes)?;
    assert!(
        next.ends_with("map-00000000000000000004.snap"),
        "{}",
        next.display()
    );
    Ok(())
}

#[test]
fn a_version_1_file_restores_its_map_with_no_stream_table() -> TestResult {
    let snapshot = noisy_map(4)?.snapshot();
    let mut v1_meta = test_meta();
    v1_meta.streams.clear();
    let mut raw = format::encode_body_as(&snapshot, &v1_meta, format::VERSION_1);
    // Version 1 ends after the last tile: drop the empty stream table's count.
    raw.truncate(raw.len() - 4);
    let (decoded, read_meta) = format::decode(&format::wrap(&raw, format::VERSION_1)?)?;
    assert_eq!(read_meta, v1_meta);
    // Every field but the pending candidates' votes (not in version 1) comes back.
    let mut no_votes = snapshot.clone();
    no_votes
        .tiles
        .iter_mut()
        .flat_map(|t| t.cells.iter_mut())
        .for_each(|c| (c.change_agree, c.change_other) = (0, 0));
    assert_eq!(
        format::encode_body(&decoded, &v1_meta),
        format::encode_body(&no_votes, &v1_meta)
    );
    // The same bytes labelled version 2 lack the stream table: refused, not guessed at.
    assert!(matches!(
        format::decode(&format::wrap(&raw, format::VERSION_2)?),
        Err(FormatError::Body { .. })
    ));
    Ok(())
}

#[test]
fn a_repeated_source_in_the_stream_table_is_refused() -> TestResult {
    let snapshot = noisy_map(2)?.snapshot();
    let mut one = test_meta();
    one.streams = [("cab".to_string(), StreamPos::default())].into();
    let mut raw = format::encode_body(&snapshot, &one);
    // Count 2, and the one entry twice.
    let entry = raw[raw.len() - (2 + 3 + 8 + 8)..].to_vec();
    let count_at = raw.len() - entry.len() - 4;
    raw[count_at..count_at + 4].copy_from_slice(&2u32.to_le_bytes());
    raw.extend_from_slice(&entry);
    assert!(matches!(
        format::decode(&format::wrap(&raw, format::VERSION)?),
        Err(FormatError::Body {
            reason: "a source repeated in the stream table",
            ..
        })
    ));
    Ok(())
}

#[test]
fn a_version_2_file_restores_everything_but_the_candidates_votes() -> TestResult {
    let snapshot = noisy_map(4)?.snapshot();
    let meta = test_meta();
    let raw = format::encode_body_as(&snapshot, &meta, format::VERSION_2);
    let (decoded, read_meta) = format::decode(&format::wrap(&raw, format::VERSION_2)?)?;
    assert_eq!(read_meta, meta);
    let mut no_votes = snapshot.clone();
    no_votes
        .tiles
        .iter_mut()
        .flat_map(|t| t.cells.iter_mut())
        .for_each(|c| (c.change_agree, c.change_other) = (0, 0));
    assert_eq!(
        format::encode_body(&decoded, &meta),
        format::encode_body(&no_votes, &meta)
    );
    Ok(())
}
