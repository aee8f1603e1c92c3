//! Point-cloud files as a source, on the real files in `tests/data/real/` (written by others):
//! PCD (binary), PLY, LAS and LAZ, one frame per file in name order; LAS coordinates in feet come
//! back in metres.

use sitetwin_edge_agent::source::{FileSource, InputStats, Source, SourceFrame};
use sitetwin_edge_agent::{InputConfig, InputKind};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

/// `tests/data/real/<file>` of the repository; panics naming the file and the folder when it is missing.
fn real(file: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data/real")
        .join(file);
    assert!(
        path.exists(),
        "real test file {} is missing: it ships in tests/data/real (see its README)",
        path.display()
    );
    path
}

fn frames(path: &Path) -> (Vec<SourceFrame>, InputStats) {
    let input = InputConfig {
        kind: InputKind::Files,
        path: path.to_path_buf(),
        files_frame_hz: 10.0,
        files_start_unix_ns: 1_700_000_000_000_000_000,
        ..InputConfig::default()
    };
    let mut source = FileSource::open(&input).unwrap_or_else(|e| panic!("{e}"));
    source.collect_frames().unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_directory_of_real_files_plays_as_frames_in_name_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let files = [
        "livox_frame.pcd",
        "simple.las",
        "simple.laz",
        "small_gicp_source.ply",
    ];
    for (k, f) in files.iter().enumerate() {
        std::fs::copy(real(f), dir.path().join(format!("{k}_{f}"))).expect("copy");
    }
    std::fs::write(dir.path().join("notes.txt"), "not a cloud").expect("write");
    std::fs::write(dir.path().join("9_broken.pcd"), "VERSION 0.7\nFIELDS x\n").expect("write");
    let (frames, stats) = frames(dir.path());
    // Four readable clouds; the broken PCD is counted and skipped, the text file never listed.
    assert_eq!(frames.len(), 4);
    assert_eq!(stats.decode_errors.load(Ordering::Relaxed), 1);
    let counts: Vec<usize> = frames.iter().map(|f| f.cloud.len()).collect();
    assert_eq!(counts[0], 115_385, "livox frame");
    assert_eq!(
        (counts[1], counts[2]),
        (1_065, 1_065),
        "LAS and LAZ of the same sample"
    );
    assert!(counts[3] > 10_000, "{counts:?}");
    let stamps: Vec<i64> = frames.iter().map(|f| f.stamp_ns).collect();
    assert!(
        stamps.windows(2).all(|w| w[1] - w[0] == 100_000_000),
        "{stamps:?}"
    );
    assert!(frames[0].cloud.intensity.is_some());
}

#[test]
fn las_in_international_feet_comes_back_in_metres() {
    // Autzen: NAD83(HARN) Lambert in international feet; the tile spans about 300 m × 300 m
    // horizontally, i.e. ≈ 1 000 ft. In metres its extent must be ≈ 0.3048 × that.
    let loaded = sitetwin_formats::read_cloud(&real("autzen_trim.laz")).expect("laz");
    assert_eq!(loaded.units.as_deref(), Some("international feet"));
    let extent = |xyz: &[[f32; 3]]| {
        let (lo, hi) = xyz
            .iter()
            .fold(([f32::MAX; 2], [f32::MIN; 2]), |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            });
        [f64::from(hi[0] - lo[0]), f64::from(hi[1] - lo[1])]
    };
    let feet = extent(&loaded.cloud.xyz);
    let (frames, _) = frames(&real("autzen_trim.laz"));
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].cloud.len(), 110_000);
    let metres = extent(&frames[0].cloud.xyz);
    for k in 0..2 {
        assert!(
            (metres[k] / feet[k] - 0.3048).abs() < 1e-6,
            "{metres:?} m vs {feet:?} ft"
        );
    }
}

#[test]
fn a_path_without_clouds_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = InputConfig {
        kind: InputKind::Files,
        path: dir.path().to_path_buf(),
        ..InputConfig::default()
    };
    let err = FileSource::open(&input).err().expect("no files");
    assert!(
        err.to_string().contains("no .las, .laz, .ply or .pcd"),
        "{err}"
    );
}

#[test]
fn a_files_site_pose_poses_every_frame() {
    let input = InputConfig {
        kind: InputKind::Files,
        path: real("simple.laz"),
        files_start_unix_ns: 1_772_472_600_000_000_000,
        files_site_pose: Some(sitetwin_edge_agent::FilesSitePose {
            x_m: 10.0,
            yaw_deg: 90.0,
            ..Default::default()
        }),
        ..InputConfig::default()
    };
    let mut source = FileSource::open(&input).unwrap_or_else(|e| panic!("{e}"));
    let (frames, stats) = source.collect_frames().unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].stamp_ns, 1_772_472_600_000_000_000);
    assert_eq!(stats.frames_without_pose.load(Ordering::Relaxed), 0);
    // The pose takes the file's origin in: site = site_from_file · (origin + xyz), in metres.
    let loaded = sitetwin_formats::read_cloud(&real("simple.laz")).expect("laz");
    let scale = sitetwin_edge_agent::source::files::metres_per_unit(loaded.units.as_deref());
    let p0 = loaded.cloud.xyz[0].map(f64::from);
    let world = nalgebra::Vector3::from(std::array::from_fn::<f64, 3, _>(|k| {
        (loaded.origin[k] + p0[k]) * scale
    }));
    let expected = nalgebra::Point3::new(10.0 - world.y, world.x, world.z);
    let pose = frames[0].site_from_machine.expect("posed");
    let got = pose * nalgebra::Point3::from(frames[0].cloud.xyz[0].map(f64::from));
    assert!((got - expected).norm() < 1e-6, "{got} vs {expected}");
}
