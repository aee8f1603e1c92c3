//! Damaged bags made from a valid one: every cut, a flipped byte in a chunk, a damaged length.
//! The truth comes from the `mcap` crate's indexed reader on the intact file.

use crate::ros2::*;
use std::io::Cursor;

/// (topic, log time, bytes) of a message.
type Msg = (String, i64, Vec<u8>);

/// A bag of several chunks: clouds of noise (which zstd cannot shrink) and joint states.
fn bag() -> Vec<u8> {
    let mut bag = BagWriter::new(Cursor::new(Vec::new())).expect("bag");
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / 16_777_216.0
    };
    for i in 0..120i64 {
        let t = 1_000_000_000 + i * 100_000_000;
        let xyz: Vec<[f32; 3]> = (0..3000).map(|_| [noise(), noise(), noise()]).collect();
        let cloud =
            PointCloud2::from_xyzi(Header::new(t, "lidar"), &xyz, None, None).expect("cloud");
        bag.write("/lidar/points", t, &cloud).expect("cloud");
        let joints = JointState {
            header: Header::new(t + 1, ""),
            name: vec!["boom".into()],
            position: vec![i as f64],
            ..JointState::default()
        };
        bag.write("/joint_states", t + 1, &joints).expect("joints");
    }
    bag.finish().expect("finish").into_inner()
}

/// Per chunk of the intact bag: its byte range and its messages, from the summary's index.
fn chunks(bytes: &[u8]) -> Vec<(u64, u64, Vec<Msg>)> {
    let summary = ::mcap::Summary::read(bytes)
        .expect("summary")
        .expect("has one");
    summary
        .chunk_indexes
        .iter()
        .map(|index| {
            let messages = summary
                .stream_chunk(bytes, index)
                .expect("chunk")
                .map(|m| {
                    let m = m.expect("message");
                    (m.channel.topic.clone(), m.log_time as i64, m.data.to_vec())
                })
                .collect();
            let start = index.chunk_start_offset;
            (start, start + index.chunk_length, messages)
        })
        .collect()
}

/// Every message of the intact bag except chunk `k`'s.
fn all_but(chunks: &[(u64, u64, Vec<Msg>)], k: usize) -> Vec<Msg> {
    chunks
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != k)
        .flat_map(|(_, c)| c.2.clone())
        .collect()
}

fn read(bytes: &[u8]) -> (Vec<Msg>, BagRead) {
    let mut out = Vec::new();
    let report = BagReader::from_bytes(bytes.to_vec())
        .for_each(
            |_| true,
            |m| {
                out.push((m.topic, m.log_time_ns, m.data));
                std::ops::ControlFlow::Continue(())
            },
        )
        .expect("a damaged bag still reads");
    (out, report)
}

#[test]
fn a_bag_cut_anywhere_gives_every_chunk_before_the_cut_and_none_after() {
    let bytes = bag();
    let chunks = chunks(&bytes);
    assert!(chunks.len() >= 4, "{} chunks", chunks.len());
    let all: Vec<Msg> = chunks.iter().flat_map(|c| c.2.clone()).collect();
    assert_eq!(read(&bytes).0, all);
    assert!(read(&bytes).1.complete && !read(&bytes).1.is_damaged());

    let cuts = (0..300)
        .step_by(3)
        .chain((300..bytes.len()).step_by(4099))
        .chain(
            // Right at, and one byte either side of, every chunk's end.
            chunks
                .iter()
                .flat_map(|c| [c.1 - 1, c.1, c.1 + 1].map(|x| x as usize)),
        );
    let mut tested = 0;
    for cut in cuts.filter(|&c| c < bytes.len()) {
        let head = &bytes[..cut];
        if cut < 8 {
            assert!(BagReader::from_bytes(head.to_vec()).messages().is_err());
            continue;
        }
        let (got, report) = read(head);
        let whole: Vec<Msg> = chunks
            .iter()
            .filter(|c| c.1 <= cut as u64)
            .flat_map(|c| c.2.clone())
            .collect();
        assert_eq!(got.len(), whole.len(), "cut at {cut}");
        assert!(got == whole, "cut at {cut}: other messages");
        assert_eq!(report.messages, whole.len() as u64, "cut at {cut}");
        assert!(!report.complete, "cut at {cut}");
        // At most one damaged region: the torn record, running to the cut.
        assert!(
            report.damage.len() <= 1,
            "cut at {cut}: {:?}",
            report.damage
        );
        if let Some(d) = report.damage.first() {
            assert_eq!(d.kind, DamageKind::Truncated, "cut at {cut}");
            assert_eq!(d.offset + d.bytes, cut as u64, "cut at {cut}");
            // A torn chunk tells its time span once its header is there.
            if let Some(torn) = chunks
                .iter()
                .find(|c| c.0 + 30 < cut as u64 && cut as u64 <= c.1)
            {
                if d.offset == torn.0 {
                    let times = (torn.2[0].1 as u64, torn.2.last().expect("msg").1 as u64);
                    assert_eq!(d.span_ns, Some(times), "cut at {cut}");
                }
            }
        }
        tested += 1;
    }
    assert!(tested > 200, "{tested}");
}

#[test]
fn a_flipped_byte_drops_its_chunk_and_the_chunks_around_it_read() {
    let bytes = bag();
    let chunks = chunks(&bytes);
    for k in [0, 1, chunks.len() - 1] {
        let (start, end, lost) = &chunks[k];
        let mut bad = bytes.clone();
        bad[((start + end) / 2) as usize] ^= 0x10;
        let (got, report) = read(&bad);
        let kept = all_but(&chunks, k);
        assert!(
            got == kept,
            "chunk {k}: {} of {} read",
            got.len(),
            kept.len()
        );
        assert_eq!(report.damage.len(), 1, "chunk {k}: {:?}", report.damage);
        let d = &report.damage[0];
        assert!(matches!(d.kind, DamageKind::BadChunk { .. }), "{d}");
        assert_eq!((d.offset, d.offset + d.bytes), (*start, *end));
        assert_eq!(d.messages, Some(lost.len() as u64), "{d}");
        assert_eq!(report.messages_lost(), lost.len() as u64);
        assert!(report.loss_is_counted() && report.complete);
        let times = (lost[0].1 as u64, lost.last().expect("msg").1 as u64);
        assert_eq!(d.span_ns, Some(times));
        assert!(
            report.describe().contains(&format!("offset {start}")),
            "{}",
            report.describe()
        );

        // The same without the summary: the dropped chunk's message indexes count its loss.
        let next = chunks.get(k + 1).map_or(bad.len(), |c| c.0 as usize);
        let (_, report) = read(&bad[..next]);
        assert_eq!(
            report.damage[0].messages,
            Some(lost.len() as u64),
            "chunk {k}"
        );
        assert_eq!(report.messages_lost(), lost.len() as u64);
    }
}

#[test]
fn a_damaged_length_field_resumes_at_the_next_chunk() {
    let bytes = bag();
    let chunks = chunks(&bytes);
    let k = 1;
    let mut bad = bytes.clone();
    // The length's top byte: the chunk now claims ~2^62 bytes.
    bad[chunks[k].0 as usize + 8] = 0x40;
    let (got, report) = read(&bad);
    let kept = all_but(&chunks, k);
    assert!(got == kept, "{} of {} read", got.len(), kept.len());
    let d = &report.damage[0];
    assert!(matches!(d.kind, DamageKind::BadLength { .. }), "{d}");
    assert_eq!(d.offset, chunks[k].0);
    // Skipped to the next chunk: the lost chunk and its message indexes.
    assert_eq!(d.offset + d.bytes, chunks[k + 1].0);
    assert_eq!(report.messages_lost(), chunks[k].2.len() as u64);
}

#[test]
fn a_bag_on_disk_cut_short_lists_its_channels_and_counts() {
    let bytes = bag();
    let chunks = chunks(&bytes);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("cut.mcap");
    let cut = (chunks[2].0 + chunks[2].1) / 2;
    std::fs::write(&path, &bytes[..cut as usize]).expect("write");
    let reader = BagReader::open(&path).expect("open");
    assert_eq!(reader.profile().expect("profile"), "ros2");
    let topics: Vec<String> = reader
        .channels()
        .expect("channels from the records")
        .into_iter()
        .map(|c| c.topic)
        .collect();
    assert_eq!(topics, ["/joint_states", "/lidar/points"]);
    let whole: Vec<&Msg> = chunks[..2].iter().flat_map(|c| &c.2).collect();
    let clouds = whole.iter().filter(|m| m.0 == "/lidar/points").count() as u64;
    assert_eq!(
        reader.message_counts().expect("counts")["/lidar/points"],
        clouds
    );
    let (channels, counts) = reader.overview().expect("one pass");
    assert_eq!(channels.len(), 2);
    assert_eq!(counts["/lidar/points"], clouds);
    let inspection = reader.inspect().expect("inspect");
    assert_eq!(inspection.topics["/lidar/points"].messages, clouds);
    assert_eq!(inspection.read.damage.len(), 1);
    assert_eq!(inspection.read.bytes_lost(), cut - chunks[2].0);
}

#[test]
fn a_torn_uncompressed_chunk_gives_every_message_before_the_cut() {
    // rosbag2 and `rosbags` write uncompressed chunks by default.
    let mut writer = ::mcap::WriteOptions::new()
        .profile("ros2")
        .compression(None)
        .chunk_size(Some(64 * 1024))
        .create(Cursor::new(Vec::new()))
        .expect("writer");
    let channel = writer
        .add_channel(0, "/scan", "cdr", &Default::default())
        .expect("channel");
    let payloads: Vec<Vec<u8>> = (0..200u32)
        .map(|i| {
            let mut p = format!("message {i:05} ").into_bytes();
            p.resize(1500 + (i as usize * 37) % 900, (i % 251) as u8);
            p
        })
        .collect();
    for (i, p) in payloads.iter().enumerate() {
        let header = ::mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: 1_000 + i as u64,
            publish_time: 1_000 + i as u64,
        };
        writer.write_to_known_channel(&header, p).expect("write");
    }
    writer.finish().expect("finish");
    let bytes = writer.into_inner().into_inner();
    // Uncompressed, each payload lies in the file as written: where it ends is its truth.
    let ends: Vec<usize> = payloads
        .iter()
        .map(|p| {
            let at = bytes
                .windows(p.len())
                .position(|w| w == p.as_slice())
                .expect("payload in the file");
            at + p.len()
        })
        .collect();
    for cut in (8..bytes.len()).step_by(613) {
        let (got, report) = read(&bytes[..cut]);
        let want: Vec<&Vec<u8>> = payloads
            .iter()
            .zip(&ends)
            .filter(|(_, end)| **end <= cut)
            .map(|(p, _)| p)
            .collect();
        assert_eq!(got.len(), want.len(), "cut at {cut}");
        assert!(
            got.iter().zip(&want).all(|(g, w)| &g.2 == *w),
            "cut at {cut}"
        );
        if let Some(d) = report.damage.first() {
            let in_chunks: u64 = report.damage.iter().map(|d| d.salvaged).sum();
            assert!(in_chunks <= got.len() as u64, "{d}");
            if d.salvaged > 0 {
                // The torn chunk's header spans the messages salvaged from it.
                let last = 1_000 + got.len() as u64 - 1;
                let (a, b) = d.span_ns.expect("the header is there");
                assert!(a <= last && last <= b, "cut at {cut}: {d}");
            }
        }
    }
}
