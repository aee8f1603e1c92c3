//! The solids standing on the terrain: each a shape from `core::raycast` with a material and a bounding
//! sphere (for the angular index of [`super::SceneView`]).

use super::Material;
use nalgebra::{Point3, Vector3};
use sitetwin_core::raycast::{
    ray_box, ray_cylinder, ray_height_surface, ray_sphere, HeightGrid, Ray,
};
use sitetwin_core::Iso3;
use std::sync::Arc;

/// A solid's geometry, site frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A sphere.
    Sphere {
        /// Centre, m.
        center_m: Point3<f64>,
        /// Radius, m.
        radius_m: f64,
    },
    /// A capped cylinder around the segment `a_m → b_m`.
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
        /// Pose of the box centre.
        site_from_box: Iso3,
        /// Half extents along the box axes, m.
        half_m: Vector3<f64>,
    },
    /// A height field sampled at the centres of a grid's cells and interpolated bilinearly between them
    /// (a heap in a vessel; [`HeightGrid`] says exactly which surface); the grid's corner cell starts at
    /// the origin of `site_from_grid`.
    Heap {
        /// Pose of the grid's corner.
        site_from_grid: Iso3,
        /// Cell edge, m.
        cell_m: f64,
        /// Cells along x.
        nx: usize,
        /// Cells along y.
        ny: usize,
        /// Heights at the cell centres, row-major, m.
        heights_m: Arc<[f64]>,
    },
}

/// What a solid is part of: the per-point label that self-filter tests check against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Part {
    /// The ground, or anything not labelled below.
    #[default]
    Other,
    /// Excavator `machine`'s tracks and house.
    MachineBody {
        /// Index of the excavator in the site's list.
        machine: u8,
    },
    /// Excavator `machine`'s link `link` (1 boom, 2 arm, 3 bucket; \[Molaei\] Table 1 numbering).
    MachineLink {
        /// Index of the excavator in the site's list.
        machine: u8,
        /// Link number.
        link: u8,
    },
}

/// A solid and what it is made of.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// Geometry.
    pub shape: Shape,
    /// Surface material.
    pub material: Material,
    /// What it belongs to.
    pub part: Part,
}

impl Object {
    /// A solid of `material`, not part of a machine.
    pub fn new(shape: Shape, material: Material) -> Self {
        Self {
            shape,
            material,
            part: Part::Other,
        }
    }

    /// The same solid labelled as `part`.
    pub fn with_part(self, part: Part) -> Self {
        Self { part, ..self }
    }

    /// Centre and radius of a sphere containing the solid, m.
    pub fn bound(&self) -> (Point3<f64>, f64) {
        match &self.shape {
            Shape::Sphere { center_m, radius_m } => (*center_m, *radius_m),
            Shape::Cylinder { a_m, b_m, radius_m } => (
                nalgebra::center(a_m, b_m),
                0.5 * (b_m - a_m).norm() + radius_m,
            ),
            Shape::Box {
                site_from_box,
                half_m,
            } => (
                Point3::from(site_from_box.translation.vector),
                half_m.norm(),
            ),
            Shape::Heap {
                site_from_grid,
                cell_m,
                nx,
                ny,
                heights_m,
            } => {
                let top = heights_m.iter().copied().fold(0.0, f64::max);
                let half = Vector3::new(
                    0.5 * *nx as f64 * cell_m,
                    0.5 * *ny as f64 * cell_m,
                    0.5 * top,
                );
                (site_from_grid * Point3::from(half), half.norm())
            }
        }
    }

    /// Spheres whose union contains the solid: one for most shapes; a cylinder or box longer than 1 m is
    /// cut along its longest axis into pieces of at most 0.5 m, each with its own sphere.
    pub fn part_bounds(&self) -> Vec<(Point3<f64>, f64)> {
        let split = |a: Point3<f64>, b: Point3<f64>, cross_radius: f64| {
            let length = (b - a).norm();
            let pieces = (length / 0.5).ceil().max(1.0) as usize;
            let half = 0.5 * length / pieces as f64;
            let radius = half.hypot(cross_radius);
            (0..pieces)
                .map(|i| (a + (b - a) * ((i as f64 + 0.5) / pieces as f64), radius))
                .collect::<Vec<_>>()
        };
        match &self.shape {
            Shape::Cylinder { a_m, b_m, radius_m } if (b_m - a_m).norm() > 1.0 => {
                split(*a_m, *b_m, *radius_m)
            }
            Shape::Box {
                site_from_box,
                half_m,
            } if half_m.max() > 0.5 => {
                let axis = half_m.imax();
                let mut along = Vector3::zeros();
                along[axis] = half_m[axis];
                let mut cross = *half_m;
                cross[axis] = 0.0;
                split(
                    site_from_box * Point3::from(-along),
                    site_from_box * Point3::from(along),
                    cross.norm(),
                )
            }
            _ => vec![self.bound()],
        }
    }

    /// Distance along `ray` to the solid, if it is hit.
    pub fn intersect(&self, ray: &Ray) -> Option<f64> {
        let (center, radius) = self.bound();
        if misses_sphere(ray, &center, radius) {
            return None;
        }
        self.intersect_shape(ray)
    }

    /// [`Object::intersect`] without the bounding-sphere test (for callers that did it already).
    pub fn intersect_shape(&self, ray: &Ray) -> Option<f64> {
        match &self.shape {
            Shape::Sphere { center_m, radius_m } => ray_sphere(ray, center_m, *radius_m),
            Shape::Cylinder { a_m, b_m, radius_m } => ray_cylinder(ray, a_m, b_m, *radius_m),
            Shape::Box {
                site_from_box,
                half_m,
            } => ray_box(ray, site_from_box, half_m),
            Shape::Heap {
                site_from_grid,
                cell_m,
                nx,
                ny,
                heights_m,
            } => {
                let origin = site_from_grid.inverse_transform_point(&ray.origin);
                let dir = site_from_grid.inverse_transform_vector(&ray.dir);
                let grid = HeightGrid {
                    cell_m: *cell_m,
                    nx: *nx,
                    ny: *ny,
                    heights_m,
                };
                ray_height_surface(&origin, &dir, &grid)
            }
        }
    }
}

/// True when `ray` certainly misses the sphere (`center`, `radius_m`): two dot products.
#[inline]
pub fn misses_sphere(ray: &Ray, center: &Point3<f64>, radius_m: f64) -> bool {
    let oc = center - ray.origin;
    let along = oc.dot(&ray.dir);
    let d2 = oc.norm_squared();
    let r2 = radius_m * radius_m;
    d2 - along * along > r2 || (along < 0.0 && d2 > r2)
}

/// A vertical cylinder from `(x, y, z0)` up by `height_m`.
pub fn upright(x_m: f64, y_m: f64, z0_m: f64, height_m: f64, radius_m: f64) -> Shape {
    Shape::Cylinder {
        a_m: Point3::new(x_m, y_m, z0_m),
        b_m: Point3::new(x_m, y_m, z0_m + height_m),
        radius_m,
    }
}

/// A box of `size_m` whose centre is at `center` in the frame `site_from_frame`.
pub fn box_in(site_from_frame: &Iso3, center: [f64; 3], size_m: [f64; 3]) -> Shape {
    Shape::Box {
        site_from_box: site_from_frame * Iso3::translation(center[0], center[1], center[2]),
        half_m: Vector3::from(size_m) * 0.5,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bound_contains_the_hits_on_its_solid() {
        let pose = Iso3::new(Vector3::new(3.0, 1.0, 0.5), Vector3::new(0.0, 0.0, 0.7));
        let objects = [
            Object::new(upright(4.0, 0.0, 0.0, 2.0, 0.3), Material::Concrete),
            Object::new(box_in(&pose, [0.0; 3], [2.0, 1.0, 1.0]), Material::Machine),
            Object::new(
                Shape::Heap {
                    site_from_grid: pose,
                    cell_m: 0.5,
                    nx: 4,
                    ny: 2,
                    heights_m: vec![0.2, 0.4, 0.6, 0.8, 0.1, 0.0, 0.3, 0.9].into(),
                },
                Material::Soil,
            ),
        ];
        for object in &objects {
            let (c, r) = object.bound();
            let mut hits = 0;
            for k in 0..400 {
                let a = f64::from(k) * 0.05;
                let origin = c + Vector3::new(10.0 * a.cos(), 10.0 * a.sin(), 3.0);
                let target = c + Vector3::new(0.3 * (3.0 * a).sin(), 0.2, -0.3);
                let ray = Ray {
                    origin,
                    dir: (target - origin).normalize(),
                };
                if let Some(t) = object.intersect(&ray) {
                    hits += 1;
                    let p = ray.origin + ray.dir * t;
                    assert!((p - c).norm() <= r + 1e-9, "{object:?}: hit outside bound");
                }
            }
            assert!(hits > 100, "{:?} hit {hits} times", object.material);
            // Every hit also lies in one of its parts' spheres.
            let parts = object.part_bounds();
            for k in 0..400 {
                let a = f64::from(k) * 0.05;
                let origin = c + Vector3::new(10.0 * a.cos(), 10.0 * a.sin(), 3.0);
                let ray = Ray {
                    origin,
                    dir: (c - origin).normalize(),
                };
                if let Some(t) = object.intersect(&ray) {
                    let p = ray.origin + ray.dir * t;
                    assert!(parts.iter().any(|(q, r)| (p - q).norm() <= r + 1e-9));
                }
            }
        }
    }
}
