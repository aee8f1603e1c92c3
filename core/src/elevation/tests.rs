//! Ground-truth tests of the map: noisy scans of known surfaces, digging, late and scrambled frames.

use super::*;
use crate::grid::{GridSpec, TileKey};

const S: i64 = 1_000_000_000;

/// Deterministic standard normal samples (xorshift64* and Box–Muller), so tests need no RNG crate.
struct Gauss(u64);

impl Gauss {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// A noise model whose measurement variance is `sigma_m²` for the near-vertical rays of [`scan`].
fn vertical_noise(sigma_m: f64) -> FusionConfig {
    FusionConfig {
        noise: SensorNoise {
            range_sigma_m: sigma_m,
            range_sigma_per_m: 0.0,
            angular_sigma_rad: 0.0,
        },
        ..FusionConfig::default()
    }
}

/// Sensor 1 km above the origin: every ray over the 3.2 m test tile is within 0.2° of vertical.
const ABOVE: [f64; 3] = [1.6, 1.6, 1000.0];

/// `per_cell` points at uniform positions in every cell of tile (0, 0), on `surface` plus N(0, σ²).
fn scan(
    spec: GridSpec,
    per_cell: usize,
    sigma_m: f64,
    rng: &mut Gauss,
    surface: &dyn Fn(f64, f64) -> f64,
) -> Vec<[f32; 3]> {
    let key = TileKey { ix: 0, iy: 0 };
    let cells = (spec.tile_cells * spec.tile_cells) as usize;
    let half = spec.cell_size_m / 2.0;
    let mut points = Vec::with_capacity(cells * per_cell);
    for cell in 0..cells {
        let (cx, cy) = spec.cell_center_m(key, cell);
        for _ in 0..per_cell {
            let x = cx + (rng.uniform() * 2.0 - 1.0) * half * 0.999;
            let y = cy + (rng.uniform() * 2.0 - 1.0) * half * 0.999;
            let z = surface(x, y) + sigma_m * rng.normal();
            points.push([x as f32, y as f32, z as f32]);
        }
    }
    points
}

fn plane(x: f64, y: f64) -> f64 {
    0.5 + 0.05 * x + 0.02 * y
}

/// Heights of every cell of tile (0, 0) (NaN where unobserved).
fn heights(map: &ElevationMap) -> Vec<f32> {
    map.tile_cells(TileKey { ix: 0, iy: 0 })
        .map(|cells| cells.iter().map(|c| c.height_m).collect())
        .unwrap_or_default()
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), e| (s + e * e, n + 1));
    (sum / n as f64).sqrt()
}

#[test]
fn noisy_plane_fuses_to_truth_with_error_sigma_over_sqrt_n_and_matching_variance() {
    // 16 frames at 10 Hz, one point per cell each, σ = 2 cm, no forgetting: error ≈ 2 cm / 4 = 5 mm.
    let spec = GridSpec::default();
    let config = FusionConfig {
        forget_rate_m2_per_s: 0.0,
        ..vertical_noise(0.02)
    };
    let mut map = ElevationMap::new(spec, &config);
    let src = map.source_id("mast").expect("first source");
    let mut rng = Gauss(7);
    let mut total = FuseStats::default();
    for f in 0..16 {
        let pts = scan(spec, 1, 0.02, &mut rng, &plane);
        let stats = map.insert_frame(&ScanFrame::new(&pts, ABOVE, f * S / 10, src));
        total.add(&stats.expect("valid frame"));
    }
    let cells = map.tile_cells(TileKey { ix: 0, iy: 0 }).expect("tile");
    let key = TileKey { ix: 0, iy: 0 };
    let errors = cells.iter().enumerate().map(|(i, c)| {
        let (x, y) = spec.cell_center_m(key, i);
        f64::from(c.height_m) - plane(x, y)
    });
    let rms_m = rms(errors);
    // 4096 cells: the RMS itself is known to ≈ 1 %; the plane's slope adds < 0.2 mm.
    assert!(
        (rms_m - 0.005).abs() < 0.00025,
        "RMS error {rms_m} m, expected 5 mm ± 5 %"
    );
    // Reported variance: σ_m²/count (equal variances), and the gate let through all but a few points.
    for c in cells.iter() {
        let expected = 0.0004 / c.count as f32;
        assert!(
            (c.variance_m2 / expected - 1.0).abs() < 1e-3,
            "{} vs {expected}",
            c.variance_m2
        );
    }
    assert_eq!(total.points, 16 * 4096);
    assert!(total.gated < total.points / 100, "{total:?}");
    // Mean reported σ agrees with the measured error: the estimate is consistent.
    let mean_var = cells.iter().map(|c| f64::from(c.variance_m2)).sum::<f64>() / 4096.0;
    assert!(
        (mean_var.sqrt() / rms_m - 1.0).abs() < 0.06,
        "σ {} vs RMS {rms_m}",
        mean_var.sqrt()
    );
}

#[test]
fn grazing_far_points_are_rejected_by_the_variance_bound_and_allocate_nothing() {
    // Default noise (1 mrad): at 150 m a grazing ray has σ ≈ 15 cm > 10 cm; at 20 m, 2 cm.
    let mut map = ElevationMap::default();
    let src = map.source_id("cab").expect("first source");
    let pts = [[150.0, 0.0, 0.0], [20.0, 0.0, 0.0], [150.0, 0.2, 0.0]];
    let stats = map.insert_frame(&ScanFrame::new(&pts, [0.0, 0.0, 2.0], S, src));
    let stats = stats.expect("valid frame");
    assert_eq!((stats.rejected_variance, stats.fused), (2, 1));
    assert_eq!(map.tile_count(), 1, "only the tile of the accepted point");
    assert!(map.height_at(150.0, 0.0).is_none());
}

/// Ground of a site patch at 1.0 m; `dug` lowers x, y ∈ [1, 2) by 30 cm.
fn ground(dug: bool) -> impl Fn(f64, f64) -> f64 {
    move |x, y| {
        let in_pit = (1.0..2.0).contains(&x) && (1.0..2.0).contains(&y);
        if dug && in_pit {
            0.7
        } else {
            1.0
        }
    }
}

/// Mean height over the pit's cells and over the rest of the tile.
fn pit_and_rest(map: &ElevationMap) -> (f64, f64) {
    let spec = map.spec();
    let key = TileKey { ix: 0, iy: 0 };
    let (mut pit, mut rest) = ((0.0, 0), (0.0, 0));
    for (i, h) in heights(map).iter().enumerate() {
        let (x, y) = spec.cell_center_m(key, i);
        let acc = if ground(true)(x, y) < 0.9 {
            &mut pit
        } else {
            &mut rest
        };
        acc.0 += f64::from(*h);
        acc.1 += 1;
    }
    (pit.0 / f64::from(pit.1), rest.0 / f64::from(rest.1))
}

#[test]
fn a_single_outlier_frame_point_does_not_move_its_cell() {
    let spec = GridSpec::default();
    let config = vertical_noise(0.02);
    let (mut clean, mut spiked) = (
        ElevationMap::new(spec, &config),
        ElevationMap::new(spec, &config),
    );
    let mut rng = Gauss(11);
    for f in 0..20 {
        let mut pts = scan(spec, 2, 0.02, &mut rng, &ground(false));
        for map in [&mut clean, &mut spiked] {
            let src = map.source_id("cab").expect("source");
            map.insert_frame(&ScanFrame::new(&pts, ABOVE, f * S / 10, src))
                .expect("frame");
        }
        if f == 10 {
            pts.truncate(1);
            pts[0][2] += 0.5; // a bird, a dust return: one point 50 cm up
            let src = spiked.source_id("cab").expect("source");
            let stats = spiked.insert_frame(&ScanFrame::new(&pts, ABOVE, f * S / 10, src));
            assert_eq!(stats.expect("frame").gated, 1);
        }
    }
    let bits = |m: &ElevationMap| heights(m).iter().map(|h| h.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&clean),
        bits(&spiked),
        "identical heights: the outlier was never fused"
    );
}

#[test]
fn digging_30_cm_takes_over_within_the_persistence_window_and_a_passing_object_does_not() {
    let spec = GridSpec::default();
    let config = vertical_noise(0.02); // change after ≥ 3 points spanning 0.5 s
    let mut map = ElevationMap::new(spec, &config);
    let src = map.source_id("cab").expect("source");
    let mut rng = Gauss(5);
    let mut frame = |map: &mut ElevationMap, t_ns: i64, surface: &dyn Fn(f64, f64) -> f64| {
        let pts = scan(spec, 2, 0.02, &mut rng, surface);
        map.insert_frame(&ScanFrame::new(&pts, ABOVE, t_ns, src))
            .expect("frame")
    };
    // 3 s of the undisturbed ground at 10 Hz.
    for f in 0..30 {
        frame(&mut map, f * S / 10, &ground(false));
    }
    // An object 40 cm tall over the pit area for 0.3 s (a worker passing): held as disagreement, then gone.
    let object =
        |x: f64, y: f64| ground(false)(x, y) + if ground(true)(x, y) < 0.9 { 0.4 } else { 0.0 };
    for f in 30..33 {
        frame(&mut map, f * S / 10, &object);
    }
    for f in 33..40 {
        frame(&mut map, f * S / 10, &ground(false));
    }
    let (pit, rest) = pit_and_rest(&map);
    assert!(
        (pit - 1.0).abs() < 0.003 && (rest - 1.0).abs() < 0.003,
        "pit {pit}, rest {rest}"
    );
    // The dig: from t = 4.0 s the pit is 30 cm lower. Frames at 4.0 … 4.4 s span < 0.5 s: still 1.0 m.
    for f in 40..45 {
        let stats = frame(&mut map, f * S / 10, &ground(true));
        assert_eq!(stats.changed, 0, "frame {f}");
    }
    let (pit, _) = pit_and_rest(&map);
    assert!((pit - 1.0).abs() < 0.003, "before the window ends: {pit}");
    // t = 4.5 s completes the window: every pit cell is reset to the new surface.
    let stats = frame(&mut map, 45 * S / 10, &ground(true));
    let pit_cells = 20 * 20;
    assert!(stats.changed >= pit_cells * 95 / 100, "{stats:?}");
    for f in 46..50 {
        frame(&mut map, f * S / 10, &ground(true));
    }
    let (pit, rest) = pit_and_rest(&map);
    assert!((pit - 0.7).abs() < 0.003, "after the window: {pit}");
    assert!((rest - 1.0).abs() < 0.003, "outside the pit: {rest}");
}

/// Frames `(stamp_ns, source, points)` of the static ground seen by two sources over 3 s at 10 Hz.
fn two_source_frames(
    spec: GridSpec,
    surface: &dyn Fn(f64, f64) -> f64,
) -> Vec<(i64, usize, Vec<[f32; 3]>)> {
    let mut rng = Gauss(3);
    (0..60)
        .map(|k| {
            (
                (k / 2) as i64 * S / 10 + (k % 2) as i64 * 7_000_000,
                k % 2,
                scan(spec, 1, 0.02, &mut rng, surface),
            )
        })
        .collect()
}

fn fuse_all(
    spec: GridSpec,
    frames: &[(i64, usize, Vec<[f32; 3]>)],
    order: &[usize],
) -> ElevationMap {
    let mut map = ElevationMap::new(spec, &vertical_noise(0.02));
    let ids = [
        map.source_id("cab").expect("a"),
        map.source_id("mast").expect("b"),
    ];
    for &k in order {
        let (t, s, pts) = &frames[k];
        map.insert_frame(&ScanFrame::new(pts, ABOVE, *t, ids[*s]))
            .expect("frame");
    }
    map
}

#[test]
fn capture_order_and_late_scrambled_arrival_give_the_same_heights() {
    let spec = GridSpec::default();
    let frames = two_source_frames(spec, &plane);
    let in_order: Vec<usize> = (0..frames.len()).collect();
    // Store-and-forward replay: source 1 (the mast) arrives only after all of source 0, in reverse,
    // and source 0's frames are shuffled by a fixed permutation.
    let mut late: Vec<usize> = (0..30).map(|i| 2 * ((i * 17) % 30)).collect();
    late.extend((0..30).rev().map(|i| 2 * i + 1));
    let (a, b) = (
        fuse_all(spec, &frames, &in_order),
        fuse_all(spec, &frames, &late),
    );
    let (ha, hb) = (heights(&a), heights(&b));
    let diff = rms(ha.iter().zip(&hb).map(|(x, y)| f64::from(x - y)));
    let worst = ha
        .iter()
        .zip(&hb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max);
    // 60 points per cell, σ = 2 cm. The orders weigh the same points differently: in capture order forgetting
    // discounts older points through the estimate; late, each point is discounted by its own age (≤ 3 s ·
    // 1e-5 m²/s against σ_m² = 4e-4), and a few gate calls differ. Tolerance: RMS 1.5 mm (0.6 σ/√60).
    assert!(diff < 0.0015, "RMS difference {diff} m");
    let key = TileKey { ix: 0, iy: 0 };
    let truth_rms = |h: &[f32]| {
        rms(h.iter().enumerate().map(|(i, z)| {
            let (x, y) = spec.cell_center_m(key, i);
            f64::from(*z) - plane(x, y)
        }))
    };
    let (ea, eb) = (truth_rms(&ha), truth_rms(&hb));
    // The ideal, the plain mean of 60 points, is σ/√60 = 2.6 mm; forgetting costs in-order fusion ≈ 10 %.
    assert!(ea < 0.0032 && eb < 0.0032, "errors vs truth {ea}, {eb}");
    // The worst of 4096 cells: in capture order a point nearer a pending change candidate joins it and is
    // fused back as one measurement once the candidate is outvoted, which late points (fused stale) never
    // do; 9 mm is 3.5 σ/√60.
    assert!(worst < 0.009, "largest difference {worst} m, RMS {diff}");
    // Last-update times are the newest fused capture times in both orders: late frames never move them back.
    // (A cell's newest point may have been gated, so a few cells end one frame earlier.)
    let newest_ns = 29 * S / 10 + 7_000_000;
    for m in [&a, &b] {
        let cells: Vec<Cell> = m
            .tile_cells(key)
            .map(|c| c.iter().copied().collect())
            .unwrap_or_default();
        let at_newest = cells
            .iter()
            .filter(|c| c.last_update_ns == newest_ns)
            .count();
        assert!(
            at_newest >= cells.len() * 99 / 100,
            "{at_newest} of {}",
            cells.len()
        );
        assert!(cells
            .iter()
            .all(|c| c.last_update_ns >= newest_ns - 3 * S / 10));
    }
}

#[test]
fn a_stale_frame_of_the_old_surface_arriving_after_a_dig_does_not_bring_it_back() {
    let spec = GridSpec::default();
    let mut map = ElevationMap::new(spec, &vertical_noise(0.02));
    let (cab, mast) = (
        map.source_id("cab").expect("a"),
        map.source_id("mast").expect("b"),
    );
    let mut rng = Gauss(9);
    // The cab sees the ground from 0 to 3 s, the pit dug at 3 s, then the new surface until 5 s.
    for f in 0..50 {
        let pts = scan(spec, 2, 0.02, &mut rng, &ground(f >= 30));
        map.insert_frame(&ScanFrame::new(&pts, ABOVE, f * S / 10, cab))
            .expect("frame");
    }
    let (pit, _) = pit_and_rest(&map);
    assert!((pit - 0.7).abs() < 0.003, "dug: {pit}");
    let before: Vec<i64> = map
        .tile_cells(TileKey { ix: 0, iy: 0 })
        .map(|c| c.iter().map(|c| c.last_update_ns).collect())
        .unwrap_or_default();
    // The mast's queue replays 0–3 s of the old surface after a link outage.
    let mut stale = FuseStats::default();
    for f in 0..30 {
        let pts = scan(spec, 2, 0.02, &mut rng, &ground(false));
        stale.add(
            &map.insert_frame(&ScanFrame::new(&pts, ABOVE, f * S / 10, mast))
                .expect("frame"),
        );
    }
    let (pit, rest) = pit_and_rest(&map);
    assert!((pit - 0.7).abs() < 0.003, "the pit stays dug: {pit}");
    assert!((rest - 1.0).abs() < 0.003, "{rest}");
    assert!(
        stale.stale_gated >= 20 * 20 * 2 * 30 * 99 / 100,
        "{stale:?}"
    );
    assert_eq!((stale.fused, stale.changed), (0, 0), "{stale:?}");
    let after: Vec<i64> = map
        .tile_cells(TileKey { ix: 0, iy: 0 })
        .map(|c| c.iter().map(|c| c.last_update_ns).collect())
        .unwrap_or_default();
    assert_eq!(before, after, "late frames never move last_update_ns");
}

#[test]
fn tiles_are_allocated_only_where_observed_so_two_points_a_km_apart_cost_two_tiles() {
    let mut map = ElevationMap::default();
    let src = map.source_id("mast").expect("source");
    // Two masts 1 km apart, each seeing the ground below it (and an invalid return).
    for (x, z) in [(0.0, 1.0), (1000.0, 2.0)] {
        let pts = [[x, 0.0, z], [f32::NAN, 0.0, 0.0], [x, f32::INFINITY, z]];
        let origin = [f64::from(x) + 5.0, 0.0, 10.0];
        let stats = map
            .insert_frame(&ScanFrame::new(&pts, origin, S, src))
            .expect("frame");
        assert_eq!((stats.fused, stats.skipped), (1, 2));
    }
    assert_eq!((map.tile_count(), map.observed_cells()), (2, 2));
    assert_eq!(map.take_dirty().len(), 2);
    assert!(map.take_dirty().is_empty(), "reported once");
    assert_eq!(map.height_at(1000.0, 0.0), Some(2.0));
}

#[test]
fn masked_points_are_never_fused() {
    let mut map = ElevationMap::default();
    let src = map.source_id("cab").expect("source");
    let pts = [[0.0, 0.0, 1.0], [0.01, 0.01, 5.0], [10.0, 10.0, 1.0]];
    let keep = [true, false, false]; // the edge's self-filter flagged the bucket and the boom
    let frame = ScanFrame {
        keep: Some(&keep),
        ..ScanFrame::new(&pts, [0.0, 0.0, 3.0], S, src)
    };
    let stats = map.insert_frame(&frame).expect("frame");
    assert_eq!((stats.fused, stats.skipped), (1, 2));
    assert_eq!(
        map.cell_at(0.0, 0.0).map(|c| (c.max_m, c.count)),
        Some((1.0, 1))
    );
    assert_eq!(map.tile_count(), 1);
}

#[test]
fn intensity_is_averaged_and_the_newest_source_is_recorded() {
    let mut map = ElevationMap::default();
    let (a, b) = (
        map.source_id("cab").expect("a"),
        map.source_id("mast").expect("b"),
    );
    assert_eq!(map.source_id("cab"), Ok(a), "ids are stable");
    let p = [[0.01, 0.01, 1.0]];
    for (t, src, i) in [(2, b, 30.0), (1, a, 10.0), (3, a, 20.0)] {
        let intensity = [i];
        let frame = ScanFrame {
            intensity: Some(&intensity),
            ..ScanFrame::new(&p, [0.0, 0.0, 5.0], t * S, src)
        };
        map.insert_frame(&frame).expect("frame");
    }
    let cell = map.cell_at(0.01, 0.01).copied().expect("observed");
    assert!((cell.intensity - 20.0).abs() < 1e-5, "{}", cell.intensity);
    assert_eq!(
        (cell.last_source, cell.last_update_ns, cell.count),
        (a.0, 3 * S, 3)
    );
    let tile = map
        .export_tile(map.spec().locate(0.01, 0.01).0)
        .expect("tile");
    assert_eq!(tile.source_names[usize::from(tile.last_source[0])], "cab");
}

#[test]
fn bad_frames_are_refused_with_a_typed_error() {
    let mut map = ElevationMap::default();
    let src = map.source_id("cab").expect("source");
    let pts = [[0.0, 0.0, 1.0]; 3];
    let frame = ScanFrame {
        intensity: Some(&[1.0, 2.0]),
        ..ScanFrame::new(&pts, [0.0; 3], S, src)
    };
    assert_eq!(
        map.insert_frame(&frame),
        Err(ElevationError::LengthMismatch {
            field: "intensity",
            len: 2,
            points: 3
        })
    );
    let frame = ScanFrame::new(&pts, [0.0; 3], S, SourceId(7));
    assert_eq!(
        map.insert_frame(&frame),
        Err(ElevationError::UnknownSource(7))
    );
    assert_eq!(map.tile_count(), 0);
}

#[test]
fn batch_insert_equals_point_by_point_insert_across_tiles() {
    let spec = GridSpec {
        cell_size_m: 0.5,
        tile_cells: 2,
    };
    let pts: Vec<[f32; 3]> = (0..200)
        .map(|i| {
            let f = i as f32;
            if i % 17 == 0 {
                [f32::NAN, 0.0, 0.0]
            } else {
                [(f * 0.37).sin() * 3.0, (f * 0.11).cos() * 3.0, f * 0.01]
            }
        })
        .collect();
    let mut batch = ElevationMap::new(spec, &FusionConfig::default());
    let mut single = batch.clone();
    let src = batch.source_id("cab").expect("source");
    single.source_id("cab").expect("source");
    let stats = batch
        .insert_frame(&ScanFrame::new(&pts, [0.0, 0.0, 5.0], S, src))
        .expect("frame");
    assert_eq!(stats.points + stats.skipped, 200);
    for p in &pts {
        single
            .insert_frame(&ScanFrame::new(
                std::slice::from_ref(p),
                [0.0, 0.0, 5.0],
                S,
                src,
            ))
            .expect("frame");
    }
    assert_eq!(batch.tile_count(), single.tile_count());
    for (key, cells) in single.tiles() {
        let bits = |c: TileCells| {
            c.iter()
                .map(|c| (c.count, c.height_m.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(batch.tile_cells(key).map(bits), Some(bits(cells)));
    }
    assert_eq!(batch.take_dirty(), single.take_dirty());
}

#[test]
fn the_config_is_validated_field_by_field() {
    assert_eq!(FusionConfig::default().validate(), Ok(()));
    let bad = FusionConfig {
        gate_sigma: f64::NAN,
        ..FusionConfig::default()
    };
    assert!(matches!(
        bad.validate(),
        Err(ElevationError::Config {
            field: "gate_sigma",
            ..
        })
    ));
    let bad = FusionConfig {
        change_min_points: 0,
        ..FusionConfig::default()
    };
    assert!(bad.validate().is_err());
}

#[test]
fn exported_tiles_and_cell_reads_are_row_major_whatever_the_storage_order() {
    let spec = GridSpec::default();
    let mut map = ElevationMap::default();
    let src = map.source_id("cab").expect("source");
    // Cell (row 9, col 17) of tile (0, 0), in the middle of a storage block.
    let (x, y) = spec.cell_center_m(TileKey { ix: 0, iy: 0 }, 9 * 64 + 17);
    let pts = [[x as f32, y as f32, 0.42]];
    map.insert_frame(&ScanFrame::new(&pts, [x, y, 5.0], S, src))
        .expect("frame");
    let tile = map.export_tile(TileKey { ix: 0, iy: 0 }).expect("tile");
    let observed: Vec<usize> = (0..tile.count.len())
        .filter(|&i| tile.count[i] > 0)
        .collect();
    assert_eq!(observed, vec![9 * 64 + 17]);
    assert_eq!(tile.height_m[9 * 64 + 17], 0.42);
    let cells = map.tile_cells(TileKey { ix: 0, iy: 0 }).expect("cells");
    assert_eq!(cells.get(9 * 64 + 17).map(|c| c.count), Some(1));
    assert_eq!(cells.iter().position(Cell::is_observed), Some(9 * 64 + 17));
    assert_eq!(map.height_at(x, y), Some(0.42));
}
