//! Everything a LiDAR ray can hit: the terrain and the solids standing on it (calibration spheres on poles,
//! machines, trucks, columns, scaffolding, workers), each with a material that sets the return's intensity.
//!
//! [`Scene::raycast_from`] tests every solid (the reference); [`SceneView`] bins the solids by direction from
//! one sensor pose so a ray tests only those in its direction (what the LiDAR models use).

use crate::terrain::Terrain;
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use sitetwin_core::raycast::Ray;
use sitetwin_core::Iso3;

mod objects;
mod view;

pub use objects::{box_in, upright, Object, Part, Shape};
pub use view::SceneView;

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Material {
    /// Ground.
    Soil,
    /// Galvanised poles.
    Steel,
    /// White-painted targets and marks.
    Paint,
    /// Cast concrete.
    Concrete,
    /// Timber formwork and boards.
    Wood,
    /// Painted machine and truck bodies.
    Machine,
    /// Tyres and tracks.
    Rubber,
    /// People in high-visibility clothing (retro-reflective stripes).
    Worker,
}

impl Material {
    /// Mean return intensity at short range (0–255 scale, as Livox reports reflectivity).
    pub fn intensity(self) -> f64 {
        match self {
            Material::Soil => 55.0,
            Material::Steel => 120.0,
            Material::Paint => 210.0,
            Material::Concrete => 95.0,
            Material::Wood => 70.0,
            Material::Machine => 150.0,
            Material::Rubber => 12.0,
            Material::Worker => 235.0,
        }
    }
}

/// A ray's first hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray, m.
    pub range_m: f64,
    /// Surface material.
    pub material: Material,
    /// What the surface belongs to.
    pub part: Part,
}

/// A calibration sphere on a pole, as placed in a config: position on the ground, centre height above it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereConfig {
    /// Target id, as the surveyor labels it.
    pub id: String,
    /// Site x of the pole, m.
    pub x_m: f64,
    /// Site y of the pole, m.
    pub y_m: f64,
    /// Height of the sphere's centre above the ground, m.
    pub height_m: f64,
    /// Sphere radius, m (0.15–0.5).
    pub radius_m: f64,
}

/// A calibration sphere in the site frame (ground truth).
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSphere {
    /// Target id.
    pub id: String,
    /// True centre, site frame, m.
    pub center_m: Point3<f64>,
    /// Radius, m.
    pub radius_m: f64,
    /// Where the pole meets the ground, m.
    pub pole_foot_m: Point3<f64>,
}

/// Pole radius of calibration targets, m.
pub const POLE_RADIUS_M: f64 = 0.025;

/// The scene the LiDARs see.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The ground.
    pub terrain: Terrain,
    /// Calibration targets (ground truth; their solids are in `objects`).
    pub spheres: Vec<CalibrationSphere>,
    /// Every solid on the terrain; the sphere targets and their poles come first.
    pub objects: Vec<Object>,
}

impl Scene {
    /// Places the configured spheres on the terrain.
    pub fn new(terrain: Terrain, spheres: &[SphereConfig]) -> Self {
        let spheres = spheres
            .iter()
            .map(|s| {
                let ground = terrain.height_at(s.x_m, s.y_m);
                CalibrationSphere {
                    id: s.id.clone(),
                    center_m: Point3::new(s.x_m, s.y_m, ground + s.height_m),
                    radius_m: s.radius_m,
                    pole_foot_m: Point3::new(s.x_m, s.y_m, ground),
                }
            })
            .collect();
        let mut scene = Self {
            terrain,
            spheres,
            objects: Vec::new(),
        };
        scene.objects = scene.sphere_objects();
        scene
    }

    /// The solids of the calibration targets: a painted sphere on a steel pole each.
    pub fn sphere_objects(&self) -> Vec<Object> {
        let mut objects = Vec::new();
        for s in &self.spheres {
            objects.push(Object::new(
                Shape::Sphere {
                    center_m: s.center_m,
                    radius_m: s.radius_m,
                },
                Material::Paint,
            ));
            objects.push(Object::new(
                Shape::Cylinder {
                    a_m: s.pole_foot_m,
                    b_m: s.center_m - Vector3::new(0.0, 0.0, s.radius_m),
                    radius_m: POLE_RADIUS_M,
                },
                Material::Steel,
            ));
        }
        objects
    }

    /// The first thing the unit ray `site_from_sensor · (0, dir_sensor·t)` hits within `max_range_m`, testing
    /// every solid.
    pub fn raycast_from(
        &self,
        site_from_sensor: &Iso3,
        dir_sensor: [f64; 3],
        max_range_m: f64,
    ) -> Option<Hit> {
        let origin = Point3::from(site_from_sensor.translation.vector);
        let dir = site_from_sensor.rotation * Vector3::from(dir_sensor);
        let mut best = self
            .terrain
            .raycast(
                [origin.x, origin.y, origin.z],
                [dir.x, dir.y, dir.z],
                max_range_m,
            )
            .map(|range_m| Hit {
                range_m,
                material: Material::Soil,
                part: Part::Other,
            });
        let ray = Ray { origin, dir };
        for object in &self.objects {
            if let Some(range_m) = object.intersect(&ray).filter(|&t| t <= max_range_m) {
                if best.is_none_or(|b| range_m < b.range_m) {
                    best = Some(Hit {
                        range_m,
                        material: object.material,
                        part: object.part,
                    });
                }
            }
        }
        best
    }

    /// The spheres' centres as a total station would report them: truth plus isotropic survey noise of
    /// `sigma_m` (1σ per axis).
    pub fn survey<R: Rng>(&self, sigma_m: f64, rng: &mut R) -> Vec<(String, Point3<f64>)> {
        let noise = Normal::new(0.0, sigma_m.max(0.0)).ok();
        let mut draw = || noise.map_or(0.0, |n| n.sample(rng));
        self.spheres
            .iter()
            .map(|s| {
                (
                    s.id.clone(),
                    s.center_m + Vector3::new(draw(), draw(), draw()),
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::TerrainConfig;
    use rand::SeedableRng;

    fn scene() -> Scene {
        let sphere = SphereConfig {
            id: "S1".into(),
            x_m: 8.0,
            y_m: 0.0,
            height_m: 1.5,
            radius_m: 0.25,
        };
        Scene::new(Terrain::new(&TerrainConfig::default(), 3), &[sphere])
    }

    #[test]
    fn a_ray_at_the_sphere_hits_paint_before_the_ground() {
        let scene = scene();
        let c = scene.spheres[0].center_m;
        let eye = Point3::new(0.0, 0.0, c.z);
        let sensor = Iso3::translation(eye.x, eye.y, eye.z);
        let hit = scene
            .raycast_from(&sensor, [1.0, 0.0, 0.0], 50.0)
            .expect("hits the sphere");
        assert_eq!(hit.material, Material::Paint);
        assert!((hit.range_m - (8.0 - 0.25)).abs() < 1e-9);
        // Aimed at the pole just below the sphere: steel.
        let down = (Point3::new(8.0, 0.0, c.z - 0.6) - eye).normalize();
        let pole = scene
            .raycast_from(&sensor, [down.x, down.y, down.z], 50.0)
            .expect("hits the pole");
        assert_eq!(pole.material, Material::Steel);
    }

    #[test]
    fn survey_noise_is_deterministic_and_of_the_stated_size() {
        let scene = scene();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let a = scene.survey(0.002, &mut rng);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        assert_eq!(a, scene.survey(0.002, &mut rng));
        let err = (a[0].1 - scene.spheres[0].center_m).norm();
        assert!(err < 0.002 * 5.0, "survey error {err}");
    }
}
