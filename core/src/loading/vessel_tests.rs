//! The vessel's frame, volume and loading point on synthetic loads seen from above with range noise.

use super::height_grid::{CellRule, HeightGrid};
use super::vessel::{loaded_volume, loading_point, VesselConfig, VesselModel};
use crate::registration::rng::SplitMix64;
use crate::Iso3;
use nalgebra::{Point3, UnitQuaternion};

/// A 3.6 × 2.1 m vessel, floor at z 1.5, rim at 2.2 (the simulator's loading truck), corners
/// counter-clockwise from the tailgate's left.
fn model() -> VesselModel {
    let corners = [
        [-4.2, -1.05, 2.2],
        [-0.6, -1.05, 2.2],
        [-0.6, 1.05, 2.2],
        [-4.2, 1.05, 2.2],
    ];
    VesselModel::new(corners, 1.5, 6.0).expect("a rectangle")
}

/// Load height above the floor at vessel-frame `(x, y)`: two cones of 0.8 m, or flat at 0.5 m.
fn load(x: f64, y: f64, flat: bool) -> f64 {
    if flat {
        return 0.5;
    }
    let cone = |cx: f64, cy: f64| (0.8 - 1.2 * (x - cx).hypot(y - cy)).max(0.0);
    cone(1.0, 1.05).max(cone(2.6, 1.05))
}

/// Exact volume of `load` over the vessel (fine quadrature).
fn true_volume(m: &VesselModel, flat: bool) -> f64 {
    let n = 720;
    let (dx, dy) = (m.length_m / n as f64, m.width_m / n as f64);
    (0..n * n)
        .map(|k| {
            load(
                (k % n) as f64 * dx + 0.5 * dx,
                (k / n) as f64 * dy + 0.5 * dy,
                flat,
            )
        })
        .sum::<f64>()
        * dx
        * dy
}

/// Surface points at 3 cm spacing with 2 cm vertical noise, in the site frame of a truck at `site_from_template`,
/// with the strip `y < hidden_m` of the vessel unseen (the near wall's shadow), and the walls' rims.
fn scan(m: &VesselModel, site_from_template: &Iso3, flat: bool, hidden_m: f64) -> Vec<[f32; 3]> {
    let site_from_vessel = m.site_from_vessel(site_from_template);
    let mut rng = SplitMix64::new(3);
    let mut out = Vec::new();
    let step = 0.03;
    let (nx, ny) = ((m.length_m / step) as usize, (m.width_m / step) as usize);
    for i in 0..nx {
        for j in 0..ny {
            let (x, y) = (i as f64 * step + 0.01, j as f64 * step + 0.01);
            if y < hidden_m {
                continue;
            }
            let z = load(x, y, flat)
                + 0.07 * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
            let p = site_from_vessel * Point3::new(x, y, z);
            out.push([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    // Rim tops just outside the outline, and one wall's inner face at the outline.
    for i in 0..nx {
        let x = i as f64 * step;
        for (y, z) in [
            (-0.04, m.depth_m),
            (m.width_m + 0.04, m.depth_m),
            (m.width_m, 0.9 * m.depth_m),
        ] {
            let p = site_from_vessel * Point3::new(x, y, z);
            out.push([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    out
}

fn truck_pose() -> Iso3 {
    Iso3::from_parts(
        nalgebra::Translation3::new(1.3, 7.2, 0.05),
        UnitQuaternion::from_euler_angles(0.01, -0.02, 0.15),
    )
}

#[test]
fn the_volume_of_heaps_and_of_a_flat_load_is_within_one_percent() {
    let m = model();
    let config = VesselConfig::default();
    let pose = truck_pose();
    for flat in [false, true] {
        let truth = true_volume(&m, flat);
        let mut grid: HeightGrid = m.grid(&config);
        let binned = m.bin(
            &mut grid,
            &m.site_from_vessel(&pose),
            &scan(&m, &pose, flat, 0.0),
            &config,
        );
        assert!(binned > 5000, "{binned} points binned");
        let v = loaded_volume(&m, &grid, &grid.heights(CellRule::Mean), 0.0);
        let err = (v.volume_m3 - truth).abs() / truth;
        assert!(
            err <= 0.01,
            "flat {flat}: {:.3} vs {truth:.3} m³ ({:.2} %)",
            v.volume_m3,
            err * 100.0
        );
        assert!(v.observed_share > 0.95 && v.unfilled_share == 0.0, "{v:?}");
    }
}

#[test]
fn a_hidden_strip_is_padded_and_reported() {
    let m = model();
    let config = VesselConfig::default();
    let pose = truck_pose();
    let truth = true_volume(&m, true);
    let mut grid = m.grid(&config);
    m.bin(
        &mut grid,
        &m.site_from_vessel(&pose),
        &scan(&m, &pose, true, 0.6),
        &config,
    );
    let v = loaded_volume(&m, &grid, &grid.heights(CellRule::Mean), 0.0);
    assert!((v.observed_share - (1.5 / 2.1)).abs() < 0.05, "{v:?}");
    assert!(
        (v.volume_m3 - truth).abs() / truth <= 0.01,
        "{v:?} vs {truth}"
    );
    assert!((v.confidence - v.observed_share).abs() < 1e-12);
}

/// Points at 3 cm spacing with 2 cm vertical noise wherever `surface` gives a height (vessel frame), in the
/// site frame of a truck at `site_from_template`.
fn points_of(
    m: &VesselModel,
    site_from_template: &Iso3,
    surface: impl Fn(f64, f64) -> Option<f64>,
) -> Vec<[f32; 3]> {
    let site_from_vessel = m.site_from_vessel(site_from_template);
    let mut rng = SplitMix64::new(5);
    let step = 0.03;
    let (nx, ny) = ((m.length_m / step) as usize, (m.width_m / step) as usize);
    let mut out = Vec::new();
    for i in 0..nx {
        for j in 0..ny {
            let (x, y) = (i as f64 * step + 0.01, j as f64 * step + 0.01);
            if let Some(z) = surface(x, y) {
                let noise = 0.07 * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                let p = site_from_vessel * Point3::new(x, y, z + noise);
                out.push([p.x as f32, p.y as f32, p.z as f32]);
            }
        }
    }
    out
}

/// A load sloping down at 0.25 toward the tailgate (x = 0): 0.1 m there, 1.0 m at the front wall.
fn slope(x: f64) -> f64 {
    0.1 + 0.25 * x
}

#[test]
fn hidden_cells_of_a_load_sloping_into_the_walls_shadow_follow_its_slope() {
    // Regression: the seed's padding carried the shadow's edge (0.25 m at x = 0.6) flat to the wall, 2.6 %
    // over the volume; the local plane follows the slope down.
    let m = model();
    let config = VesselConfig::default();
    let pose = truck_pose();
    let truth = m.width_m * (0.1 * m.length_m + 0.125 * m.length_m * m.length_m);
    let mut grid = m.grid(&config);
    let points = points_of(&m, &pose, |x, _| (x >= 0.6).then(|| slope(x)));
    m.bin(&mut grid, &m.site_from_vessel(&pose), &points, &config);
    let v = loaded_volume(&m, &grid, &grid.heights(CellRule::Mean), 0.0);
    assert!(v.observed_share < 0.85, "{v:?}");
    let err = (v.volume_m3 - truth) / truth;
    assert!(
        err.abs() <= 0.003,
        "{:.3} vs {truth:.3} m³ ({:+.2} %)",
        v.volume_m3,
        err * 100.0
    );
}

#[test]
fn a_bucket_waiting_over_the_load_is_not_load() {
    // Regression: a bucket held 0.9 m over the load (in every scan of a full truck) mixed into its cells'
    // means, +6 % here.
    let m = model();
    let config = VesselConfig::default();
    let pose = truck_pose();
    let truth = m.width_m * (0.1 * m.length_m + 0.125 * m.length_m * m.length_m);
    let bucket = |x: f64, y: f64| (1.2..1.9).contains(&x) && (0.6..1.4).contains(&y);
    let mut points = points_of(&m, &pose, |x, _| Some(slope(x)));
    // The bucket's underside and the load beside it, as a mast sees both in the cells under its edge.
    points.extend(points_of(&m, &pose, |x, y| {
        bucket(x, y).then(|| slope(x) + 0.9)
    }));
    let mut grid = m.grid(&config);
    m.bin(&mut grid, &m.site_from_vessel(&pose), &points, &config);
    let v = loaded_volume(&m, &grid, &grid.heights(CellRule::Mean), 0.0);
    let err = (v.volume_m3 - truth) / truth;
    assert!(
        err.abs() <= 0.003,
        "{:.3} vs {truth:.3} m³ ({:+.2} %)",
        v.volume_m3,
        err * 100.0
    );
}

#[test]
fn the_loading_point_is_the_low_ground_between_the_heaps() {
    let m = model();
    let config = VesselConfig::default();
    let pose = truck_pose();
    let mut grid = m.grid(&config);
    let site_from_vessel = m.site_from_vessel(&pose);
    m.bin(
        &mut grid,
        &site_from_vessel,
        &scan(&m, &pose, false, 0.0),
        &config,
    );
    let highest = grid.heights(CellRule::Highest);
    let p = loading_point(&m, &grid, &highest, &site_from_vessel, &config).expect("observed");
    let local = site_from_vessel.inverse_transform_point(&Point3::new(p[0], p[1], p[2]));
    // The two cones leave the floor bare at both ends and along both long walls; the margin keeps the point
    // 0.5 m inside, where the floor is still bare only at the ends and across from the heaps' saddle.
    assert!(local.z < 0.1, "{local:?}");
    assert!(local.x >= 0.5 && local.x <= m.length_m - 0.5, "{local:?}");
    assert!(load(local.x, local.y, false) < 0.1, "{local:?}");
}

#[test]
fn corners_in_either_order_give_the_same_outline_and_a_skew_quad_is_refused() {
    let a = model();
    let mut reversed = a.corners_m;
    reversed.reverse();
    let b = VesselModel::new(reversed, 1.5, 6.0).expect("clockwise is fine");
    assert!((a.length_m - b.length_m).abs() < 1e-9 || (a.length_m - b.width_m).abs() < 1e-9);
    assert!((a.depth_m - 0.7).abs() < 1e-9 && (b.depth_m - 0.7).abs() < 1e-9);
    // Points inside the rim land in both grids; the same load gives the same volume.
    let config = VesselConfig::default();
    let pose = truck_pose();
    let points = scan(&a, &pose, true, 0.0);
    let volumes: Vec<f64> = [&a, &b]
        .iter()
        .map(|m| {
            let mut g = m.grid(&config);
            m.bin(&mut g, &m.site_from_vessel(&pose), &points, &config);
            loaded_volume(m, &g, &g.heights(CellRule::Mean), 0.0).volume_m3
        })
        .collect();
    assert!(
        (volumes[0] - volumes[1]).abs() < 0.01 * volumes[0],
        "{volumes:?}"
    );
    let skew = [
        [0.0, 0.0, 1.0],
        [3.0, 0.0, 1.0],
        [3.5, 2.0, 1.0],
        [0.0, 2.0, 1.0],
    ];
    assert!(VesselModel::new(skew, 0.0, 5.0).is_err());
    assert!(
        VesselModel::new(a.corners_m, 3.0, 5.0).is_err(),
        "floor above the rim"
    );
}
