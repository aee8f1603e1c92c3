//! The on-disk side of [`FrameQueue`]: recovery, appends, sealing, eviction and deletion of segments.

use super::segment::{self, Cursor, Found, FLAG_CRITICAL};
use super::{DiskLog, Entry, FrameQueue, Loc, QueueConfig, QueueError, SegmentInfo};
use std::collections::BTreeMap;
use std::fs::{self, OpenOptions};
use std::io::Write;

fn io(path: &std::path::Path, e: std::io::Error) -> QueueError {
    QueueError::Io {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

impl FrameQueue {
    /// Rebuilds the queue from `config.dir`: cursor, then every segment in id order.
    pub(super) fn recover(&mut self, config: &QueueConfig) -> Result<(), QueueError> {
        let dir = config.dir.clone();
        fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
        let cursor = match segment::read_cursor(&dir) {
            Ok(c) => c.unwrap_or_default(),
            Err(e) => {
                // Without a cursor every frame on disk is kept: at worst some are sent twice (the hub
                // deduplicates by seq).
                tracing::warn!("{e}; rebuilding the queue from its segments");
                self.stats.corrupt_records += 1;
                Cursor::default()
            }
        };
        let ids = segment::list_segments(&dir)?;
        self.disk = Some(DiskLog {
            dir: dir.clone(),
            segments: BTreeMap::new(),
            active: None,
            next_id: ids.last().map_or(0, |id| id + 1),
            segment_bytes: config.segment_bytes(),
            fsync_every_append: config.fsync_every_append,
        });
        let mut max_seq = None;
        for id in ids {
            let path = segment::segment_path(&dir, id);
            let scan = segment::scan(&path)?;
            if scan.valid_len < scan.file_len {
                tracing::warn!(
                    file = %path.display(),
                    "torn or corrupt record at byte {} of {}; truncating",
                    scan.valid_len,
                    scan.file_len
                );
                self.stats.corrupt_records += 1;
                OpenOptions::new()
                    .write(true)
                    .open(&path)
                    .and_then(|f| f.set_len(scan.valid_len))
                    .map_err(|e| io(&path, e))?;
            }
            if let Some(disk) = self.disk.as_mut() {
                disk.segments.insert(
                    id,
                    SegmentInfo {
                        len: scan.valid_len,
                        ..SegmentInfo::default()
                    },
                );
            }
            for found in scan.records {
                max_seq = max_seq.max(Some(found.seq));
                if found.seq >= cursor.oldest_held_seq {
                    self.restore(id, found);
                }
            }
        }
        self.next_seq = cursor.next_seq.max(max_seq.map_or(0, |s| s + 1));
        // A cursor from before stream ids (or none, or a corrupt one) keeps the stream drawn at open.
        if cursor.stream_id != 0 {
            self.stream_id = cursor.stream_id;
        }
        self.stats.recovered_frames = self.entries.len() as u64;
        if self.stats.recovered_frames > 0 {
            tracing::info!(
                frames = self.stats.recovered_frames,
                next_seq = self.next_seq,
                "queue recovered from {}",
                dir.display()
            );
        }
        self.collect_garbage()?;
        self.write_cursor(true)
    }

    /// Adds a record found on disk (a later copy of the same seq, re-appended by eviction, wins).
    fn restore(&mut self, segment: u64, found: Found) {
        self.remove(found.seq);
        let entry = Entry {
            payload_len: found.payload_len,
            critical: found.flags & FLAG_CRITICAL != 0,
            loc: Loc::Disk {
                segment,
                offset: found.offset,
            },
        };
        if let Some(info) = self
            .disk
            .as_mut()
            .and_then(|d| d.segments.get_mut(&segment))
        {
            info.live_frames += 1;
            if entry.critical {
                info.live_critical_bytes += entry.record_len();
            }
        }
        self.live_bytes += entry.record_len();
        self.entries.insert(found.seq, entry);
    }

    /// Appends one record to the active segment (starting one when needed); returns (segment, offset).
    pub(super) fn append(
        &mut self,
        seq: u64,
        payload: &[u8],
        critical: bool,
    ) -> Result<(u64, u64), QueueError> {
        let full = self
            .disk
            .as_ref()
            .and_then(|d| d.active.as_ref().map(|(id, _)| (d, *id)))
            .is_some_and(|(d, id)| d.segments.get(&id).map_or(0, |s| s.len) >= d.segment_bytes);
        if full {
            self.seal_active()?;
        }
        let Some(disk) = self.disk.as_mut() else {
            return Err(QueueError::Io {
                path: Default::default(),
                reason: "queue has no directory".into(),
            });
        };
        if disk.active.is_none() {
            let id = disk.next_id;
            let path = segment::segment_path(&disk.dir, id);
            let file = OpenOptions::new()
                .create_new(true)
                .append(true)
                .open(&path)
                .map_err(|e| io(&path, e))?;
            disk.next_id += 1;
            disk.segments.insert(id, SegmentInfo::default());
            disk.active = Some((id, file));
        }
        let record = segment::encode_record(seq, u8::from(critical) * FLAG_CRITICAL, payload);
        let Some((id, file)) = disk.active.as_mut() else {
            return Err(QueueError::Io {
                path: disk.dir.clone(),
                reason: "no active segment".into(),
            });
        };
        let id = *id;
        let path = segment::segment_path(&disk.dir, id);
        let written = file.write_all(&record).and_then(|()| {
            if disk.fsync_every_append {
                file.sync_data()
            } else {
                Ok(())
            }
        });
        if let Err(e) = written {
            // A partial record may be on disk: start the next append in a new segment; recovery
            // truncates this one's tail.
            disk.active = None;
            return Err(io(&path, e));
        }
        let info = disk.segments.entry(id).or_default();
        let offset = info.len;
        info.len += record.len() as u64;
        info.live_frames += 1;
        if critical {
            info.live_critical_bytes += record.len() as u64;
        }
        Ok((id, offset))
    }

    /// fsyncs and closes the active segment; the next append starts a new one.
    pub(super) fn seal_active(&mut self) -> Result<(), QueueError> {
        let Some(disk) = self.disk.as_mut() else {
            return Ok(());
        };
        if let Some((id, file)) = disk.active.take() {
            file.sync_all()
                .map_err(|e| io(&segment::segment_path(&disk.dir, id), e))?;
        }
        Ok(())
    }

    /// Drops the mapping frames of the oldest segment that has any (or acknowledged bytes), moving its
    /// critical frames to the active segment. False when only critical frames are left.
    pub(super) fn evict_oldest_segment(&mut self) -> Result<bool, QueueError> {
        let Some(disk) = self.disk.as_ref() else {
            return Ok(false);
        };
        let active = disk.active.as_ref().map(|(id, _)| *id);
        let reclaimable = |s: &SegmentInfo| s.len > s.live_critical_bytes;
        let candidate = disk
            .segments
            .iter()
            .find(|(id, s)| Some(**id) != active && reclaimable(s))
            .map(|(id, _)| *id);
        let Some(id) = candidate else {
            let active_reclaimable = active
                .and_then(|id| disk.segments.get(&id))
                .is_some_and(reclaimable);
            if active_reclaimable {
                self.seal_active()?;
                return Ok(true);
            }
            return Ok(false);
        };
        let in_segment: Vec<u64> = self
            .entries
            .iter()
            .filter(|(_, e)| matches!(e.loc, Loc::Disk { segment, .. } if segment == id))
            .map(|(s, _)| *s)
            .collect();
        let mut dropped = Vec::new();
        for seq in in_segment {
            let critical = self.entries.get(&seq).is_some_and(|e| e.critical);
            if critical {
                if let Some(payload) = self.read(seq)? {
                    self.remove(seq);
                    self.insert(seq, &payload, true)?;
                }
            } else {
                self.remove(seq);
                dropped.push(seq);
            }
        }
        if let (Some(first), Some(last)) = (dropped.first(), dropped.last()) {
            tracing::warn!(
                frames = dropped.len(),
                first,
                last,
                "queue full: dropped the oldest mapping frames"
            );
        }
        self.stats.dropped_frames += dropped.len() as u64;
        self.delete_segment(id)?;
        Ok(true)
    }

    /// Deletes every sealed segment without a held frame.
    pub(super) fn collect_garbage(&mut self) -> Result<(), QueueError> {
        let Some(disk) = self.disk.as_ref() else {
            return Ok(());
        };
        let active = disk.active.as_ref().map(|(id, _)| *id);
        let empty: Vec<u64> = disk
            .segments
            .iter()
            .filter(|(id, s)| Some(**id) != active && s.live_frames == 0)
            .map(|(id, _)| *id)
            .collect();
        for id in empty {
            self.delete_segment(id)?;
        }
        self.write_cursor(false)
    }

    fn delete_segment(&mut self, id: u64) -> Result<(), QueueError> {
        // The cursor goes first: once the segment is gone it is the only record of next_seq.
        self.write_cursor(true)?;
        let Some(disk) = self.disk.as_mut() else {
            return Ok(());
        };
        let path = segment::segment_path(&disk.dir, id);
        match fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(&path, e)),
        }
        disk.segments.remove(&id);
        Ok(())
    }

    pub(super) fn write_cursor(&self, durable: bool) -> Result<(), QueueError> {
        let Some(disk) = self.disk.as_ref() else {
            return Ok(());
        };
        let cursor = Cursor {
            next_seq: self.next_seq,
            oldest_held_seq: self.oldest_held_seq(),
            stream_id: self.stream_id,
        };
        segment::write_cursor(&disk.dir, cursor, durable)
    }
}
