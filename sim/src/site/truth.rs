//! Ground truth of a site at the current time: graded cells and area per design, vessel volume per truck,
//! column heights, and the point templates of the trucks.

use super::render;
use super::world::World;
use crate::scene::{Material, Scene, SceneView};
use crate::terrain::{Terrain, TerrainConfig};
use crate::truck::{Vessel, VesselConfig};
use nalgebra::Point3;
use sitetwin_core::grading::{graded_area_m2, graded_cells, roi_mean_of, GradedCell};
use sitetwin_core::Iso3;

/// A truck's true load.
#[derive(Debug, Clone, PartialEq)]
pub struct TruckTruth {
    /// Truck id.
    pub id: String,
    /// Material in the vessel, m³.
    pub volume_m3: f64,
    /// `volume_m3` over the rated volume.
    pub completion: f64,
    /// True while it stands at the stand.
    pub standing: bool,
}

/// A column's true and planned height.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnTruth {
    /// Column id.
    pub id: String,
    /// True height, m.
    pub height_m: f64,
    /// Planned height on the same day, m.
    pub planned_height_m: f64,
}

impl World {
    /// The true graded cells of design `k` on the current surface, with the graded and the design area, m²:
    /// \[Molaei\] §2.3's rule with eq 8's Z_actual, the mean of the true terrain over each point's ROI
    /// ([`roi_mean_of`], 10 × 10 samples a cell), judged by [`graded_cells`]. (The height at the centre alone
    /// differs from the ROI mean by centimetres where a cut's edge crosses the ROI.)
    pub fn graded_truth(&self, k: usize) -> Option<(Vec<GradedCell>, f64, f64)> {
        let d = self.designs.get(k)?;
        let terrain = self.terrain();
        let cells = graded_cells(&d.plane, d.cell_m, d.tolerance_m, |x, y| {
            roi_mean_of(|x, y| terrain.height_at(x, y), x, y, d.cell_m, 10)
        });
        let area = graded_area_m2(&cells, d.cell_m);
        Some((cells, area, d.plane.area_m2()))
    }

    /// Every truck that has arrived, with its load now.
    pub fn truck_truth(&self) -> Vec<TruckTruth> {
        let t = self.t_s();
        self.trucks
            .iter()
            .filter(|k| k.arrive_s.is_some_and(|a| a <= t))
            .map(|k| TruckTruth {
                id: k.id.clone(),
                volume_m3: k.vessel.volume_m3(),
                completion: k.vessel.completion(),
                standing: k.leave_s.is_none_or(|l| l > t),
            })
            .collect()
    }

    /// Every column's height now.
    pub fn column_truth(&self) -> Vec<ColumnTruth> {
        let day = self.day_at(self.t_s());
        self.columns
            .iter()
            .map(|c| ColumnTruth {
                id: c.id.clone(),
                height_m: c.true_height_at(day),
                planned_height_m: c.planned_height_at(day),
            })
            .collect()
    }
}

/// Points on an empty truck's visible surfaces, truck frame (x forward, z up from the ground): what eight
/// viewpoints around it at 4 m height see on a grid of rays, for template registration.
pub fn truck_template_points(vessel: &VesselConfig, rays_per_view: usize) -> Vec<[f32; 3]> {
    let objects = render::truck(&Iso3::identity(), &Vessel::new(*vessel));
    let ground = TerrainConfig {
        amplitude_m: 0.0,
        base_height_m: -50.0,
        extent_m: 200.0,
        resolution_m: 5.0,
        ..TerrainConfig::default()
    };
    let mut scene = Scene::new(Terrain::new(&ground, 0), &[]);
    scene.objects = objects;
    let side = (rays_per_view as f64).sqrt().ceil() as usize;
    let mut points = Vec::new();
    for view in 0..8 {
        let a = view as f64 * std::f64::consts::FRAC_PI_4;
        let eye = Point3::new(10.0 * a.cos(), 10.0 * a.sin(), 4.0);
        let target = Point3::new(0.0, 0.0, 1.5);
        let look = nalgebra::UnitQuaternion::face_towards(&(target - eye), &nalgebra::Vector3::z());
        // face_towards maps +z to the look direction; rays are then spread in the view's x-y.
        let pose = Iso3::from_parts(nalgebra::Translation3::from(eye.coords), look);
        let view_scene = SceneView::new(&scene, &pose);
        for i in 0..side {
            for j in 0..side {
                let (u, v) = (
                    (i as f64 + 0.5) / side as f64 - 0.5,
                    (j as f64 + 0.5) / side as f64 - 0.5,
                );
                let dir = nalgebra::Vector3::new(1.2 * u, 0.8 * v, 1.0).normalize();
                let (az, el) = (dir.y.atan2(dir.x), dir.z.asin());
                if let Some(hit) = view_scene.cast(az, el, dir.into(), 40.0) {
                    if hit.material != Material::Soil {
                        let p = pose * Point3::from(dir * hit.range_m);
                        points.push([p.x as f32, p.y as f32, p.z as f32]);
                    }
                }
            }
        }
    }
    points
}
