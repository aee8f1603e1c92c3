//! Crops of maps with known heights: membership by cell centre, edges, aggregation, empty areas, errors.

use super::*;
use crate::elevation::{FusionConfig, ScanFrame, SensorNoise};

/// 10 cm cells in tiles of 4 × 4 cells (0.4 m), so small crops cross tiles and the origin.
const SPEC: GridSpec = GridSpec {
    cell_size_m: 0.1,
    tile_cells: 4,
};
const SIGMA_M: f64 = 0.02;

/// The known surface: height of map cell `(gx, gy)` (global cell indices), m.
fn truth(gx: i32, gy: i32) -> f32 {
    1.0 + 0.01 * gx as f32 + 0.1 * gy as f32
}

/// A map of cells `-8..8` on both axes (x, y ∈ [-0.8, 0.8) m), one point at each centre on [`truth`],
/// plus `extra` points at the same height in the cells listed; σ = 2 cm near-vertical rays.
fn map_of(extra: &[(i32, i32, usize)]) -> ElevationMap {
    let config = FusionConfig {
        noise: SensorNoise {
            range_sigma_m: SIGMA_M,
            range_sigma_per_m: 0.0,
            angular_sigma_rad: 0.0,
        },
        forget_rate_m2_per_s: 0.0,
        ..FusionConfig::default()
    };
    let mut map = ElevationMap::new(SPEC, &config);
    let source = map.source_id("mast").expect("first source");
    let centre = |g: i32| ((f64::from(g) + 0.5) * SPEC.cell_size_m) as f32;
    let mut points = Vec::new();
    for gy in -8..8 {
        for gx in -8..8 {
            points.push([centre(gx), centre(gy), truth(gx, gy)]);
        }
    }
    for &(gx, gy, n) in extra {
        points.extend(std::iter::repeat_n(
            [centre(gx), centre(gy), truth(gx, gy)],
            n,
        ));
    }
    let frame = ScanFrame::new(&points, [0.0, 0.0, 1000.0], 1_000, source);
    let stats = map.insert_frame(&frame).expect("valid frame");
    assert_eq!(stats.fused, points.len() as u64, "every point fused");
    map
}

/// Every observed output cell of a crop: (global output cell x, y) → (height, variance, count).
fn observed(crop: &Crop) -> BTreeMap<(i32, i32), (f32, f32, u32)> {
    let mut cells = BTreeMap::new();
    for (key, tile) in &crop.tiles {
        for i in (0..tile.count.len()).filter(|&i| tile.count[i] > 0) {
            let (x, y) = crop.spec.cell_center_m(*key, i);
            let g = |v: f64| (v / crop.spec.cell_size_m).floor() as i32;
            let values = (tile.height_m[i], tile.variance_m2[i], tile.count[i]);
            cells.insert((g(x), g(y)), values);
        }
    }
    cells
}

fn rect(min_x_m: f64, min_y_m: f64, max_x_m: f64, max_y_m: f64) -> SiteRect {
    SiteRect {
        min_x_m,
        min_y_m,
        max_x_m,
        max_y_m,
    }
}

#[test]
fn a_crop_at_the_map_resolution_holds_exactly_the_cells_whose_centres_lie_in_the_rectangle() {
    let map = map_of(&[]);
    // Corners inside cells, across the origin and several tiles.
    let r = rect(-0.36, -0.12, 0.27, 0.42);
    let crop = crop_map(&map, &r, 0.1).expect("valid crop");
    assert_eq!(crop.spec, SPEC);
    let mut expected = BTreeMap::new();
    for gy in -8..8 {
        for gx in -8..8 {
            let centre = |g: i32| (f64::from(g) + 0.5) * 0.1;
            if r.contains(centre(gx), centre(gy)) {
                expected.insert((gx, gy), truth(gx, gy));
            }
        }
    }
    // x centres -0.35 … 0.25: 7 cells; y -0.05 … 0.35: 5 cells.
    assert_eq!(expected.len(), 7 * 5);
    let got = observed(&crop);
    let heights: BTreeMap<(i32, i32), f32> = got.iter().map(|(&g, &(h, _, _))| (g, h)).collect();
    assert_eq!(heights, expected, "same cells, heights copied bit for bit");
    // Tiles in key order, each with an observed cell; the source table travels along.
    let keys: Vec<TileKey> = crop.tiles.iter().map(|(k, _)| *k).collect();
    assert!(keys.windows(2).all(|w| w[0] < w[1]), "{keys:?}");
    assert!(crop.tiles.iter().all(|(_, t)| t.observed_cells() > 0));
    assert!(crop.tiles.iter().all(|(_, t)| t.source_names == ["mast"]));
}

#[test]
fn rectangle_edges_on_cell_edges_include_the_min_edge_and_exclude_the_max_edge() {
    let map = map_of(&[]);
    // [0, 0.3) × [-0.1, 0): cells x 0, 1, 2 and y -1.
    let got = observed(&crop_map(&map, &rect(0.0, -0.1, 0.3, 0.0), 0.1).expect("crop"));
    let cells: Vec<(i32, i32)> = got.keys().copied().collect();
    assert_eq!(cells, [(0, -1), (1, -1), (2, -1)]);
    // A rectangle narrower than a cell holds the cell whose centre it contains, or none.
    let one = observed(&crop_map(&map, &rect(0.05, 0.05, 0.06, 0.06), 0.1).expect("crop"));
    assert_eq!(one.keys().copied().collect::<Vec<_>>(), [(0, 0)]);
    let none = crop_map(&map, &rect(0.06, 0.06, 0.14, 0.14), 0.1).expect("crop");
    assert!(none.tiles.is_empty());
    // The map's last cells (centres 0.75) are reachable; beyond them nothing is observed.
    let corner = observed(&crop_map(&map, &rect(0.7, 0.7, 5.0, 5.0), 0.1).expect("crop"));
    assert_eq!(corner.keys().copied().collect::<Vec<_>>(), [(7, 7)]);
    assert_eq!(corner.get(&(7, 7)).map(|v| v.0), Some(truth(7, 7)));
}

#[test]
fn a_coarser_resolution_takes_the_inverse_variance_weighted_mean_of_its_cells() {
    // Cell (0, 0) gets 4 more points: variance σ²/5 against σ² for its three neighbours in output cell (0, 0).
    let map = map_of(&[(0, 0, 4)]);
    let crop = crop_map(&map, &rect(-0.8, -0.8, 0.8, 0.8), 0.2).expect("crop");
    assert_eq!(crop.spec.cell_size_m, 0.2);
    let got = observed(&crop);
    assert_eq!(got.len(), 8 * 8, "16 × 16 map cells in 2 × 2 blocks");
    let var = (SIGMA_M * SIGMA_M) as f32;
    for (&(ox, oy), &(height, variance, count)) in &got {
        // Ground truth: the four map cells of the block, with the weights their point counts give.
        let block = [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(dx, dy)| (2 * ox + dx, 2 * oy + dy));
        let weight = |g: (i32, i32)| if g == (0, 0) { 5.0 } else { 1.0 };
        let w: f64 = block.iter().map(|&g| weight(g)).sum();
        let h: f64 = block
            .iter()
            .map(|&g| weight(g) * f64::from(truth(g.0, g.1)))
            .sum::<f64>()
            / w;
        assert!(
            (f64::from(height) - h).abs() < 1e-5,
            "{ox},{oy}: {height} vs {h}"
        );
        let expected_var = var / w as f32;
        assert!(
            (variance / expected_var - 1.0).abs() < 1e-4,
            "{variance} vs {expected_var}"
        );
        assert_eq!(count, if (ox, oy) == (0, 0) { 8 } else { 4 });
    }
    // Min and max span the block: the lowest cell (2ox, 2oy) and the highest (2ox+1, 2oy+1).
    let (key, i) = crop.spec.locate(0.3, 0.5);
    let tile = crop.tiles.iter().find(|(k, _)| *k == key).map(|(_, t)| t);
    let (min_m, max_m) = tile.map_or((f32::NAN, f32::NAN), |t| (t.min_m[i], t.max_m[i]));
    assert_eq!((min_m, max_m), (truth(2, 4), truth(3, 5)));
}

#[test]
fn a_coarse_crop_takes_whole_output_cells_by_their_centres() {
    let map = map_of(&[]);
    // Output cells of 0.4 m: centres ±0.2, ±0.6; [0.1, 0.3) × [0.1, 0.3) holds only the one centred (0.2, 0.2),
    // with all 16 map cells of [0, 0.4)², including those outside the rectangle.
    let got = observed(&crop_map(&map, &rect(0.1, 0.1, 0.3, 0.3), 0.4).expect("crop"));
    assert_eq!(got.keys().copied().collect::<Vec<_>>(), [(0, 0)]);
    assert_eq!(got.get(&(0, 0)).map(|v| v.2), Some(16));
    let mean = (0..4)
        .flat_map(|y| (0..4).map(move |x| f64::from(truth(x, y))))
        .sum::<f64>()
        / 16.0;
    let height = got.get(&(0, 0)).map_or(f64::NAN, |v| f64::from(v.0));
    assert!(
        (height - mean).abs() < 1e-5,
        "equal variances: the plain mean"
    );
}

#[test]
fn an_unobserved_area_gives_an_empty_crop() {
    let map = map_of(&[]);
    let crop = crop_map(&map, &rect(10.0, 10.0, 20.0, 20.0), 0.5).expect("crop");
    assert!(crop.tiles.is_empty());
    let empty = ElevationMap::new(SPEC, &FusionConfig::default());
    assert!(crop_map(&empty, &rect(-1.0, -1.0, 1.0, 1.0), 0.1)
        .expect("crop")
        .tiles
        .is_empty());
}

#[test]
fn bad_rectangles_and_resolutions_are_typed_errors() {
    let map = map_of(&[]);
    let ok = rect(0.0, 0.0, 1.0, 1.0);
    for r in [
        rect(1.0, 0.0, 0.0, 1.0),
        rect(0.0, 0.0, 0.0, 1.0),
        rect(f64::NAN, 0.0, 1.0, 1.0),
        rect(0.0, 0.0, 1.0, f64::INFINITY),
    ] {
        let err = crop_map(&map, &r, 0.1);
        assert!(matches!(err, Err(CropError::BadRect(_))), "{r:?}: {err:?}");
    }
    for resolution_m in [0.0, -0.1, 0.05, 0.15, 0.1001, f64::NAN, 1e9] {
        let err = crop_map(&map, &ok, resolution_m);
        assert!(
            matches!(err, Err(CropError::BadResolution { .. })),
            "{resolution_m}: {err:?}"
        );
    }
    // 0.3 is 3 cells even though 0.3 / 0.1 is not exactly 3 in floating point.
    assert_eq!(resample_factor(0.1, 0.3), Ok(3));
    let huge = crop_map(&map, &rect(0.0, 0.0, 1000.0, 1000.0), 0.1);
    assert!(matches!(huge, Err(CropError::TooLarge { .. })), "{huge:?}");
    let message = CropError::BadRect(rect(1.0, 0.0, 0.0, 1.0)).to_string();
    assert!(message.contains("x [1, 0)"), "{message}");
}
