//! The queue's contract: append/read/ack/compact, torn-tail recovery, the bound under both policies and
//! sequence numbers that continue across a restart.

use super::*;
use std::fs;

fn disk_config(dir: &std::path::Path, max_bytes: u64) -> QueueConfig {
    QueueConfig {
        dir: dir.to_path_buf(),
        max_bytes,
        ..QueueConfig::default()
    }
}

fn frame(seq: u64, len: usize) -> Vec<u8> {
    (0..len).map(|i| (seq as usize * 31 + i) as u8).collect()
}

fn push(q: &mut FrameQueue, len: usize, critical: bool) -> Push {
    let seq = q.next_seq();
    q.push(&frame(seq, len), critical)
        .unwrap_or_else(|e| panic!("push: {e}"))
}

fn held(q: &FrameQueue) -> Vec<u64> {
    q.seqs_from(0).collect()
}

fn segment_files(dir: &std::path::Path) -> usize {
    segment::list_segments(dir).map_or(0, |ids| ids.len())
}

#[test]
fn frames_read_back_by_seq_until_acknowledged_in_memory_and_on_disk() -> Result<(), QueueError> {
    let dir = tempfile::tempdir().map_err(segment_io)?;
    for config in [QueueConfig::default(), disk_config(dir.path(), 1 << 20)] {
        let mut q = FrameQueue::open(&config)?;
        for _ in 0..10 {
            assert!(matches!(push(&mut q, 1000, false), Push::Queued { .. }));
        }
        assert_eq!(held(&q), (0..10).collect::<Vec<_>>());
        for seq in 0..10 {
            assert_eq!(q.read(seq)?, Some(frame(seq, 1000)), "seq {seq}");
        }
        assert_eq!(q.ack(4, &[(6, 7)])?, 6);
        assert_eq!(held(&q), [4, 5, 8, 9]);
        assert_eq!(q.read(6)?, None);
        assert_eq!(q.oldest_held_seq(), 4);
        assert_eq!(q.ack(10, &[])?, 4);
        assert!(q.is_empty());
        assert_eq!((q.oldest_held_seq(), q.next_seq()), (10, 10));
        assert_eq!(q.stats().bytes, 0, "nothing waits");
        assert_eq!(q.stats().acked_frames, 10);
    }
    Ok(())
}

fn segment_io(e: std::io::Error) -> QueueError {
    QueueError::Io {
        path: Default::default(),
        reason: e.to_string(),
    }
}

#[test]
fn acknowledged_segments_are_deleted_and_seq_continues_after_restart() -> Result<(), QueueError> {
    let dir = tempfile::tempdir().map_err(segment_io)?;
    let config = disk_config(dir.path(), 1 << 20); // 128 KiB segments
    let mut q = FrameQueue::open(&config)?;
    for _ in 0..100 {
        push(&mut q, 10_000, false);
    }
    let segments = segment_files(dir.path());
    assert!(segments >= 7, "1 MB in 128 KiB segments: {segments}");
    q.ack(60, &[])?;
    assert!(
        segment_files(dir.path()) < segments,
        "acknowledged segments deleted"
    );
    q.close()?;

    let mut q = FrameQueue::open(&config)?;
    assert_eq!(
        held(&q),
        (60..100).collect::<Vec<_>>(),
        "the cursor skips acked frames"
    );
    assert_eq!(q.read(77)?, Some(frame(77, 10_000)));
    assert_eq!(push(&mut q, 10, false), Push::Queued { seq: 100 });
    q.ack(101, &[])?;
    drop(q); // no close: as if killed

    let q = FrameQueue::open(&config)?;
    assert!(q.is_empty());
    assert_eq!(
        q.next_seq(),
        101,
        "seq survives even with every segment gone"
    );
    assert_eq!(
        segment_files(dir.path()),
        0,
        "fully acknowledged segments are deleted at open"
    );
    Ok(())
}

#[test]
fn a_torn_tail_is_truncated_and_the_frames_before_it_survive() -> Result<(), QueueError> {
    let dir = tempfile::tempdir().map_err(segment_io)?;
    let config = disk_config(dir.path(), 1 << 20);
    let mut q = FrameQueue::open(&config)?;
    for _ in 0..5 {
        push(&mut q, 500, false);
    }
    drop(q);
    let ids = segment::list_segments(dir.path())?;
    let path = segment::segment_path(dir.path(), ids[ids.len() - 1]);
    // A crash in the middle of appending seq 5: header and half the payload.
    let torn = segment::encode_record(5, 0, &frame(5, 500));
    let mut bytes = fs::read(&path).map_err(segment_io)?;
    let good_len = bytes.len();
    bytes.extend_from_slice(&torn[..torn.len() / 2]);
    fs::write(&path, &bytes).map_err(segment_io)?;

    let mut q = FrameQueue::open(&config)?;
    assert_eq!(held(&q), [0, 1, 2, 3, 4]);
    assert_eq!(q.stats().corrupt_records, 1);
    assert_eq!(q.next_seq(), 5);
    assert_eq!(
        fs::metadata(&path).map_err(segment_io)?.len(),
        good_len as u64
    );
    assert_eq!(push(&mut q, 500, false), Push::Queued { seq: 5 });
    drop(q);

    // A flipped payload byte in the middle: the record and those after it in that segment are cut.
    let mut bytes = fs::read(&path).map_err(segment_io)?;
    let second = (segment::HEADER + 500) as usize;
    bytes[second + segment::HEADER as usize + 10] ^= 0xff;
    fs::write(&path, &bytes).map_err(segment_io)?;
    let q = FrameQueue::open(&config)?;
    assert_eq!(held(&q), [0, 5], "seq 5 lives in the newer segment");
    assert_eq!(q.stats().corrupt_records, 1);
    Ok(())
}

#[test]
fn a_corrupt_cursor_is_counted_and_the_segments_are_kept() -> Result<(), QueueError> {
    let dir = tempfile::tempdir().map_err(segment_io)?;
    let config = disk_config(dir.path(), 1 << 20);
    let mut q = FrameQueue::open(&config)?;
    for _ in 0..3 {
        push(&mut q, 100, false);
    }
    q.close()?;
    fs::write(dir.path().join("cursor"), b"garbage").map_err(segment_io)?;
    let q = FrameQueue::open(&config)?;
    assert_eq!((held(&q), q.next_seq()), (vec![0, 1, 2], 3));
    assert_eq!(q.stats().corrupt_records, 1);
    Ok(())
}

#[test]
fn when_full_the_oldest_mapping_frames_go_and_critical_ones_stay() -> Result<(), QueueError> {
    let dir = tempfile::tempdir().map_err(segment_io)?;
    for config in [
        QueueConfig {
            max_bytes: 100_000,
            ..QueueConfig::default()
        },
        disk_config(dir.path(), 100_000),
    ] {
        let mut q = FrameQueue::open(&config)?;
        // Every fifth frame is critical; 400 frames of 1 kB into 100 kB.
        for i in 0..400 {
            assert!(matches!(
                push(&mut q, 1000, i % 5 == 0),
                Push::Queued { .. }
            ));
            assert!(
                q.stats().file_bytes <= 100_000,
                "bound holds: {:?}",
                q.stats()
            );
        }
        let kept = held(&q);
        assert!(kept.contains(&399) && kept.contains(&398), "newest kept");
        let critical: Vec<u64> = (0..400).filter(|s| s % 5 == 0).collect();
        let kept_critical: Vec<u64> = kept.iter().copied().filter(|s| s % 5 == 0).collect();
        let stats = q.stats();
        assert_eq!(
            stats.dropped_frames + stats.frames,
            400,
            "every frame is held or counted as dropped"
        );
        // Critical frames are kept until only critical frames are left, then the source is blocked.
        if kept_critical.len() < critical.len() {
            panic!("critical frames dropped: kept {kept_critical:?}");
        }
        for seq in [0, 5, 200] {
            assert_eq!(
                q.read(seq)?,
                Some(frame(seq, 1000)),
                "critical seq {seq} intact"
            );
        }
    }
    Ok(())
}

#[test]
fn a_queue_of_critical_frames_blocks_instead_of_dropping() -> Result<(), QueueError> {
    let dir = tempfile::tempdir().map_err(segment_io)?;
    for (config, critical) in [
        (
            QueueConfig {
                max_bytes: 100_000,
                ..QueueConfig::default()
            },
            true,
        ),
        (disk_config(dir.path(), 100_000), true),
        (
            QueueConfig {
                max_bytes: 100_000,
                policy_when_full: FullPolicy::Block,
                ..QueueConfig::default()
            },
            false,
        ),
    ] {
        let mut q = FrameQueue::open(&config)?;
        let mut queued = 0;
        while let Push::Queued { .. } = push(&mut q, 1000, critical) {
            queued += 1;
            assert!(queued < 1000, "the bound must stop the queue");
        }
        assert!(queued >= 90, "{queued} frames of 1 kB fit in 100 kB");
        assert_eq!(q.stats().dropped_frames, 0);
        assert_eq!(q.next_seq(), queued, "a refused frame takes no seq");
        q.ack(10, &[])?;
        assert!(
            matches!(push(&mut q, 1000, critical), Push::Queued { .. })
                || q.stats().file_bytes > 90_000
        );
    }
    Ok(())
}

#[test]
fn a_disk_queue_keeps_its_stream_and_a_memory_queue_draws_a_new_one() -> Result<(), QueueError> {
    let dir = tempfile::tempdir().map_err(segment_io)?;
    let config = disk_config(dir.path(), 1 << 20);
    let mut q = FrameQueue::open(&config)?;
    let stream = q.stream_id();
    assert_ne!(stream, 0);
    push(&mut q, 100, false);
    drop(q); // no close: the cursor written at open already holds the stream
    let q = FrameQueue::open(&config)?;
    assert_eq!((q.stream_id(), q.next_seq()), (stream, 1));

    // In memory, seqs start again at 0 at every open: the stream must differ, or a hub that saw the last
    // run would take the new frames for resends of old ones.
    let memory: Vec<u64> = (0..3)
        .map(|_| FrameQueue::open(&QueueConfig::default()).map(|q| q.stream_id()))
        .collect::<Result<_, _>>()?;
    assert!(
        memory[0] != memory[1] && memory[1] != memory[2] && memory[0] != memory[2],
        "{memory:x?}"
    );
    Ok(())
}

#[test]
fn a_cursor_from_before_stream_ids_is_read_and_rewritten_with_one() -> Result<(), QueueError> {
    let dir = tempfile::tempdir().map_err(segment_io)?;
    // STQ1: magic, next_seq 42, oldest_held_seq 40, CRC-32 of the first 20 bytes.
    let mut v1 = b"STQ1".to_vec();
    v1.extend_from_slice(&42u64.to_le_bytes());
    v1.extend_from_slice(&40u64.to_le_bytes());
    let crc = crc::Crc32::new().update(&v1).finish();
    v1.extend_from_slice(&crc.to_le_bytes());
    fs::write(dir.path().join("cursor"), &v1).map_err(segment_io)?;
    let config = disk_config(dir.path(), 1 << 20);
    let q = FrameQueue::open(&config)?;
    assert_eq!((q.next_seq(), q.stats().corrupt_records), (42, 0));
    let stream = q.stream_id();
    drop(q);
    let cursor = segment::read_cursor(dir.path())?;
    assert_eq!(
        cursor.map(|c| (c.next_seq, c.stream_id)),
        Some((42, stream)),
        "rewritten as STQ2 with the stream drawn at open"
    );
    Ok(())
}
