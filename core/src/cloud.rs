//! Point clouds as plain data.

use crate::Iso3;

/// Points in one frame, as parallel arrays.
///
/// `xyz` is in metres in the frame named by whoever holds the cloud. Non-finite coordinates are allowed
/// (a non-dense sensor frame) and mark invalid returns; [`PointCloud::is_valid`] tells them apart.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Point positions in metres.
    pub xyz: Vec<[f32; 3]>,
    /// Per-point intensity in the sensor's own units, or `None` when the source has none.
    pub intensity: Option<Vec<f32>>,
}

impl PointCloud {
    /// A cloud of positions only.
    pub fn from_xyz(xyz: Vec<[f32; 3]>) -> Self {
        Self {
            xyz,
            intensity: None,
        }
    }

    /// Number of points, valid or not.
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    /// True when the cloud holds no points.
    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    /// True when point `i` has three finite coordinates.
    pub fn is_valid(&self, i: usize) -> bool {
        self.xyz[i].iter().all(|c| c.is_finite())
    }

    /// Number of points with finite coordinates.
    pub fn valid_count(&self) -> usize {
        self.xyz
            .iter()
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .count()
    }

    /// Axis-aligned bounds `(min, max)` of the valid points, or `None` if there are none.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let mut valid = self.xyz.iter().filter(|p| p.iter().all(|c| c.is_finite()));
        let first = *valid.next()?;
        Some(valid.fold((first, first), |(mut lo, mut hi), p| {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
            (lo, hi)
        }))
    }
}

/// Applies `target_from_source` to every point; invalid points stay invalid.
pub fn transform_cloud(target_from_source: &Iso3, cloud: &PointCloud) -> PointCloud {
    let m = target_from_source.to_homogeneous();
    let xyz = cloud
        .xyz
        .iter()
        .map(|p| {
            let (x, y, z) = (f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            [
                (m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)] * z + m[(0, 3)]) as f32,
                (m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)] * z + m[(1, 3)]) as f32,
                (m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)] * z + m[(2, 3)]) as f32,
            ]
        })
        .collect();
    PointCloud {
        xyz,
        intensity: cloud.intensity.clone(),
    }
}

/// At most `max` indexes of `0..len`, spread evenly (all of them when `len <= max`): `⌊k·len/max⌋` for
/// `k` in `0..max`, so a thinned scan keeps its shape instead of its first rows.
pub fn even_indices(len: usize, max: usize) -> impl Iterator<Item = usize> {
    let kept = len.min(max);
    (0..kept).map(move |k| match len > max {
        true => (k as u128 * len as u128 / max as u128) as usize,
        false => k,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn transform_matches_nalgebra_point_transform() {
        let site_from_sensor = Iso3::from_parts(
            Translation3::new(5.0, -2.0, 1.5),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 1.3),
        );
        let cloud = PointCloud::from_xyz(vec![[1.0, 2.0, 3.0], [f32::NAN, 0.0, 0.0]]);
        let out = transform_cloud(&site_from_sensor, &cloud);
        let expected = site_from_sensor * nalgebra::Point3::new(1.0, 2.0, 3.0);
        for k in 0..3 {
            assert!((f64::from(out.xyz[0][k]) - expected[k]).abs() < 1e-5);
        }
        assert!(!out.is_valid(1));
    }

    #[test]
    fn bounds_skip_invalid_points() {
        let cloud = PointCloud::from_xyz(vec![
            [1.0, 5.0, -1.0],
            [f32::NAN, 9.0, 9.0],
            [-2.0, 0.0, 3.0],
        ]);
        assert_eq!(cloud.bounds(), Some(([-2.0, 0.0, -1.0], [1.0, 5.0, 3.0])));
        assert_eq!(cloud.valid_count(), 2);
        assert_eq!(PointCloud::default().bounds(), None);
    }

    #[test]
    fn even_indices_spread_over_the_whole_range_and_keep_short_ranges_whole() {
        assert_eq!(even_indices(5, 10).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
        assert_eq!(even_indices(10, 4).collect::<Vec<_>>(), [0, 2, 5, 7]);
        assert_eq!(even_indices(7, 0).count(), 0);
        let picked: Vec<usize> = even_indices(1_000_003, 1000).collect();
        assert_eq!(picked.len(), 1000);
        assert!(picked.windows(2).all(|w| w[0] < w[1]) && picked[999] > 998_000);
    }
}
