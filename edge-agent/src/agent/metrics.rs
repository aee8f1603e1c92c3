//! The agent's counters: live ([`EdgeMetrics`]) and at the end of a run ([`EdgeReport`]).

use sitetwin_core::stats::LogHistogram;
use std::sync::atomic::{AtomicI64, AtomicU64};
use std::sync::Mutex;

/// Live counters, readable while the agent runs.
#[derive(Debug, Default)]
pub struct EdgeMetrics {
    /// Frames encoded and queued for the hub (each seq once, however often it is sent).
    pub frames: AtomicU64,
    /// Points of the queued frames.
    pub points: AtomicU64,
    /// Encoded bytes of the queued frames.
    pub cloud_bytes: AtomicU64,
    /// Frames the hub has acknowledged.
    pub acked_frames: AtomicU64,
    /// Frames put again because no acknowledgement came in time.
    pub resent_frames: AtomicU64,
    /// The longest resend interval a frame in flight is at now (it doubles per attempt), ms.
    pub resend_backoff_ms: AtomicU64,
    /// Frames dropped by the queue's policy when full (logged at WARN).
    pub dropped_frames: AtomicU64,
    /// Frames waiting in the queue for an acknowledgement.
    pub queue_frames: AtomicU64,
    /// Bytes of the frames waiting in the queue.
    pub queue_bytes: AtomicU64,
    /// Bytes the queue occupies (segment files; what `queue.max_bytes` bounds).
    pub queue_file_bytes: AtomicU64,
    /// Torn or corrupt queue records found (and skipped).
    pub corrupt_records: AtomicU64,
    /// Every seq below this is acknowledged by the hub (or dropped).
    pub acked_below_seq: AtomicU64,
    /// The seq the next queued frame gets (it continues across restarts with an on-disk queue).
    pub next_seq: AtomicU64,
    /// Frames the source produced that failed to encode (counted, skipped).
    pub encode_errors: AtomicU64,
    /// Points the sources produced (before any filter).
    pub points_in: AtomicU64,
    /// Points removed by the self-filter.
    pub self_filtered_points: AtomicU64,
    /// Frames the self-filter could not pose, for want of a swing, boom, arm or bucket reading at
    /// their time: they went out with the machine's own points in them (logged at WARN).
    pub self_filter_unposed_frames: AtomicU64,
    /// Points thinned by the voxel grid.
    pub voxel_removed_points: AtomicU64,
    /// Points outside the range window or not finite.
    pub range_removed_points: AtomicU64,
    /// Frames published before any pose was known (no MachinePose, no site_from_sensor).
    pub frames_without_pose: AtomicU64,
    /// Frames with per-point times that could not be de-skewed (published as captured).
    pub deskew_errors: AtomicU64,
    /// Calibrations from the hub applied to the frames' `site_from_sensor`.
    pub calibrations_applied: AtomicU64,
    /// Calibration messages refused (undecodable, foreign or not finite; logged at WARN).
    pub calibrations_refused: AtomicU64,
    /// Stamp of the calibration the frames carry, ns (0: none).
    pub calibration_stamp_ns: AtomicI64,
    pub(crate) encode_ms: Mutex<LogHistogram>,
}

/// What a finished run did.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeReport {
    /// Frames queued for the hub (after a normal end: all acknowledged).
    pub frames: u64,
    /// Points of those frames.
    pub points: u64,
    /// All bytes this agent put on the wire (clouds, poses, joints, health).
    pub bytes_on_wire: u64,
    /// Encoded cloud bytes.
    pub cloud_bytes: u64,
    /// Frames that failed to encode.
    pub encode_errors: u64,
    /// Points the self-filter removed.
    pub self_filtered_points: u64,
    /// Frames the self-filter could not pose (no joint readings at their time).
    pub self_filter_unposed_frames: u64,
    /// Input messages or files that could not be decoded (skipped).
    pub input_errors: u64,
    /// Frames whose machine pose was unknown at their time.
    pub frames_without_pose: u64,
    /// What a damaged input file lost.
    pub input_loss: crate::source::InputLoss,
    /// Frames put again because no acknowledgement came in time.
    pub resent_frames: u64,
    /// Times the session's link to its router closed, and came back.
    pub transport_closures: u64,
    /// Times it came back.
    pub transport_reopens: u64,
    /// Wall time of the run.
    pub wall_s: f64,
    /// Capture time of the last frame read from the input, ns (`None`: no frame).
    pub last_stamp_ns: Option<i64>,
}
