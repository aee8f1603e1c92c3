//! Kinematic self-filter (\[Molaei\] §2.1.2): remove the points a machine's LiDAR sees on the machine itself.
//!
//! Each link of the arm (boom, arm, bucket) is a cylinder between consecutive joint positions from forward
//! kinematics (eqs 6–7); the body can be a box. A point in the sensor frame is moved to the machine frame by
//! `machine_from_sensor` (eq 3), tested against each shape's bounding sphere, then exactly: inside a cylinder
//! when its projection on the axis falls within the segment and its distance to the axis is at most the radius,
//! both grown by `padding_m`; inside a box when every coordinate in the box frame is within the half extent
//! plus padding.

use crate::{Iso3, PointCloud};
use nalgebra::{Point3, Vector3};

/// A solid whose points are removed, machine frame.
#[derive(Debug, Clone, PartialEq)]
pub enum FilterShape {
    /// A cylinder around the segment `a_m → b_m`.
    Cylinder {
        /// One end of the axis, m.
        a_m: Point3<f64>,
        /// The other end, m.
        b_m: Point3<f64>,
        /// Radius, m.
        radius_m: f64,
    },
    /// An oriented box.
    Box {
        /// Pose of the box centre in the machine frame.
        machine_from_box: Iso3,
        /// Half extents, m.
        half_m: Vector3<f64>,
    },
    /// A convex hull (a collision mesh's), its face planes in its own frame.
    Hull {
        /// Pose of the hull's frame in the machine frame.
        machine_from_hull: Iso3,
        /// Outward face planes, hull frame (`core::hull`).
        planes: std::sync::Arc<[crate::hull::Plane]>,
        /// A sphere holding the hull, hull frame: centre and radius, m.
        bound_m: (Point3<f64>, f64),
    },
}

impl FilterShape {
    /// Bounding sphere grown by `padding_m`: centre and squared radius.
    fn bound(&self, padding_m: f64) -> (Point3<f64>, f64) {
        let (c, r) = match self {
            FilterShape::Cylinder { a_m, b_m, radius_m } => (
                nalgebra::center(a_m, b_m),
                0.5 * (b_m - a_m).norm() + radius_m,
            ),
            FilterShape::Box {
                machine_from_box,
                half_m,
            } => (
                Point3::from(machine_from_box.translation.vector),
                half_m.norm(),
            ),
            FilterShape::Hull {
                machine_from_hull,
                bound_m,
                ..
            } => (machine_from_hull * bound_m.0, bound_m.1),
        };
        (c, (r + padding_m).powi(2))
    }

    /// Exact containment of `p` (machine frame) in the shape grown by `padding_m`.
    pub fn contains(&self, p: &Point3<f64>, padding_m: f64) -> bool {
        match self {
            FilterShape::Cylinder { a_m, b_m, radius_m } => {
                let axis = b_m - a_m;
                let length = axis.norm();
                if length < 1e-12 {
                    return (p - a_m).norm() <= radius_m + padding_m;
                }
                let along = (p - a_m).dot(&axis) / length;
                if along < -padding_m || along > length + padding_m {
                    return false;
                }
                let off = (p - a_m) - axis * (along / length);
                off.norm_squared() <= (radius_m + padding_m).powi(2)
            }
            FilterShape::Box {
                machine_from_box,
                half_m,
            } => {
                let q = machine_from_box.inverse_transform_point(p);
                (0..3).all(|k| q[k].abs() <= half_m[k] + padding_m)
            }
            FilterShape::Hull {
                machine_from_hull,
                planes,
                ..
            } => crate::hull::hull_contains(
                planes,
                &machine_from_hull.inverse_transform_point(p),
                padding_m,
            ),
        }
    }
}

/// Which points survive, and how many each shape removed (the first shape that contains a point gets it).
#[derive(Debug, Clone, PartialEq)]
pub struct FilterResult {
    /// One flag per input point: true = kept.
    pub keep: Vec<bool>,
    /// Points removed by each shape, in the order given.
    pub removed_per_shape: Vec<u64>,
}

impl FilterResult {
    /// Share of the points removed.
    pub fn removed_share(&self) -> f64 {
        let removed: u64 = self.removed_per_shape.iter().sum();
        removed as f64 / self.keep.len().max(1) as f64
    }
}

/// Tests every point of `cloud` (sensor frame) against `shapes` (machine frame) grown by `padding_m`.
pub fn self_filter(
    cloud: &PointCloud,
    machine_from_sensor: &Iso3,
    shapes: &[FilterShape],
    padding_m: f64,
) -> FilterResult {
    let bounds: Vec<(Point3<f64>, f64)> = shapes.iter().map(|s| s.bound(padding_m)).collect();
    let mut removed_per_shape = vec![0u64; shapes.len()];
    let keep = cloud
        .xyz
        .iter()
        .map(|p| {
            let q = machine_from_sensor
                * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let hit = shapes.iter().zip(&bounds).position(|(shape, (c, r2))| {
                (q - c).norm_squared() <= *r2 && shape.contains(&q, padding_m)
            });
            match hit {
                Some(k) => {
                    removed_per_shape[k] += 1;
                    false
                }
                None => true,
            }
        })
        .collect();
    FilterResult {
        keep,
        removed_per_shape,
    }
}

/// The link cylinders of a \[Molaei\] excavator: boom, arm and bucket between consecutive link ends
/// (`machine_from_links` from forward kinematics: swing end, boom tip, arm tip, bucket edge), with radii
/// `link_radius_m[1..4]`.
pub fn excavator_links(
    machine_from_links: &[Iso3; 4],
    link_radius_m: &[f64; 4],
) -> [FilterShape; 3] {
    let joint = |k: usize| Point3::from(machine_from_links[k].translation.vector);
    [1, 2, 3].map(|k| FilterShape::Cylinder {
        a_m: joint(k - 1),
        b_m: joint(k),
        radius_m: link_radius_m[k],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_inside_a_padded_link_or_box_are_removed_and_counted() {
        let shapes = [
            FilterShape::Cylinder {
                a_m: Point3::new(0.0, 0.0, 1.0),
                b_m: Point3::new(4.0, 0.0, 1.0),
                radius_m: 0.3,
            },
            FilterShape::Box {
                machine_from_box: Iso3::translation(-1.0, 0.0, 1.0),
                half_m: Vector3::new(0.5, 0.5, 0.5),
            },
        ];
        // Sensor 1 m above the machine origin.
        let machine_from_sensor = Iso3::translation(0.0, 0.0, 1.0);
        let cloud = PointCloud::from_xyz(vec![
            [2.0, 0.25, 0.0],  // inside the cylinder
            [2.0, 0.38, 0.0],  // in the padding (0.1 m)
            [2.0, 0.45, 0.0],  // outside
            [4.05, 0.0, 0.0],  // past the end, within the padding
            [4.2, 0.0, 0.0],   // past the end and the padding
            [-1.2, 0.3, 0.3],  // inside the box
            [-1.0, 0.0, -1.0], // below everything (ground)
        ]);
        let result = self_filter(&cloud, &machine_from_sensor, &shapes, 0.1);
        assert_eq!(
            result.keep,
            vec![false, false, true, false, true, false, true]
        );
        assert_eq!(result.removed_per_shape, vec![3, 1]);
        assert!((result.removed_share() - 4.0 / 7.0).abs() < 1e-12);
    }
}
