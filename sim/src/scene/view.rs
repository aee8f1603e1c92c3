//! A scene as seen from one sensor pose: the objects binned by the directions they cover, so a ray only
//! tests the few solids in its direction.
//!
//! Each object's bounding sphere, seen from the sensor at distance `d` with radius `r`, covers the cone of
//! half-angle `θ = asin(r / d)` around its centre's direction. The cone spans elevations `el_c ± θ` and
//! azimuths `az_c ± asin(sin θ / cos el_c)` (the azimuth extent of a spherical cap); the object is listed in
//! every 2° × 2° bin of that rectangle plus one bin of margin. A solid around the sensor is tested always.

use super::objects::misses_sphere;
use super::{Hit, Material, Part, Scene};
use crate::terrain::floor_i64;
use nalgebra::{Point3, Vector3};
use sitetwin_core::raycast::Ray;
use sitetwin_core::Iso3;
use std::f64::consts::{FRAC_PI_2, PI};

const BIN_RAD: f64 = 2.0 * PI / 180.0;
const AZ_BINS: usize = 180;
const EL_BINS: usize = 90;

/// The scene from one sensor pose (see the module docs).
#[derive(Debug)]
pub struct SceneView<'a> {
    scene: &'a Scene,
    site_from_sensor: Iso3,
    /// CSR index: objects of bin `b` are `items[offsets[b]..offsets[b + 1]]`.
    offsets: Vec<u32>,
    items: Vec<u32>,
    always: Vec<u32>,
    /// Bounding sphere of every object (computed once per view).
    bounds: Vec<(Point3<f64>, f64)>,
}

fn az_bin(az: f64) -> i64 {
    floor_i64((az + PI) / BIN_RAD)
}

fn el_bin(el: f64) -> usize {
    (floor_i64((el + FRAC_PI_2) / BIN_RAD).max(0) as usize).min(EL_BINS - 1)
}

/// The bins (elevation range, azimuth start and count) of the cone a sphere of `radius` at `c` (sensor
/// frame, distance `d > radius`) covers, with one bin of margin.
fn cone_rect(c: &Point3<f64>, d: f64, radius: f64) -> (std::ops::Range<usize>, (i64, i64)) {
    let theta = (radius / d).asin();
    let el_c = (c.z / d).clamp(-1.0, 1.0).asin();
    let (el_lo, el_hi) = (el_c - theta, el_c + theta);
    let els = el_bin(el_lo).saturating_sub(1)..(el_bin(el_hi) + 2).min(EL_BINS);
    let cos_el = el_c.cos();
    let azs = if el_lo <= -FRAC_PI_2 || el_hi >= FRAC_PI_2 || theta.sin() >= cos_el {
        (0, AZ_BINS as i64)
    } else {
        let half = (theta.sin() / cos_el).asin();
        let az_c = c.y.atan2(c.x);
        let first = az_bin(az_c - half) - 1;
        let count = (az_bin(az_c + half) + 2 - first).min(AZ_BINS as i64);
        (first, count)
    };
    (els, azs)
}

impl<'a> SceneView<'a> {
    /// Indexes `scene`'s objects for rays from `site_from_sensor`.
    pub fn new(scene: &'a Scene, site_from_sensor: &Iso3) -> Self {
        let sensor_from_site = site_from_sensor.inverse();
        let mut always = Vec::new();
        // (object, el bins, az bins as a start and a count that may wrap), one per part of an object
        let mut rects = Vec::with_capacity(scene.objects.len());
        let bounds: Vec<(Point3<f64>, f64)> = scene.objects.iter().map(|o| o.bound()).collect();
        for (k, object) in scene.objects.iter().enumerate() {
            // A long solid is binned part by part, so one whose bounding sphere holds the sensor (the
            // machine's own boom seen from its cab) is tested only in the directions it covers.
            let parts = object.part_bounds();
            let mut own = Vec::with_capacity(parts.len());
            let mut around_sensor = false;
            for (center, radius) in parts {
                let c = sensor_from_site * center;
                let d = c.coords.norm();
                if d <= radius * 1.001 + 1e-6 {
                    around_sensor = true;
                    break;
                }
                own.push(cone_rect(&c, d, radius));
            }
            if around_sensor {
                always.push(k as u32);
            } else {
                rects.extend(own.into_iter().map(|(els, azs)| (k as u32, els, azs)));
            }
        }
        let mut counts = vec![0u32; AZ_BINS * EL_BINS + 1];
        let bins = |els: &std::ops::Range<usize>, (first, count): (i64, i64)| {
            els.clone().flat_map(move |e| {
                (first..first + count)
                    .map(move |a| e * AZ_BINS + a.rem_euclid(AZ_BINS as i64) as usize)
            })
        };
        // An object's parts overlap: list it once per bin (`stamp` remembers the last object per bin).
        let mut stamp = vec![u32::MAX; AZ_BINS * EL_BINS];
        for (k, els, azs) in &rects {
            for b in bins(els, *azs) {
                if stamp[b] != *k {
                    stamp[b] = *k;
                    counts[b + 1] += 1;
                }
            }
        }
        for b in 1..counts.len() {
            counts[b] += counts[b - 1];
        }
        let mut items = vec![0u32; counts[AZ_BINS * EL_BINS] as usize];
        let mut fill = counts.clone();
        stamp.fill(u32::MAX);
        for (k, els, azs) in &rects {
            for b in bins(els, *azs) {
                if stamp[b] != *k {
                    stamp[b] = *k;
                    items[fill[b] as usize] = *k;
                    fill[b] += 1;
                }
            }
        }
        Self {
            scene,
            site_from_sensor: *site_from_sensor,
            offsets: counts,
            items,
            always,
            bounds,
        }
    }

    /// The first hit of the ray whose sensor-frame direction is `dir_sensor`, at azimuth `az_rad` (from +x
    /// towards +y) and elevation `el_rad` (the angles [`crate::LidarModel::ray_angles`] gives).
    pub fn cast(
        &self,
        az_rad: f64,
        el_rad: f64,
        dir_sensor: [f64; 3],
        max_range_m: f64,
    ) -> Option<Hit> {
        let origin = Point3::from(self.site_from_sensor.translation.vector);
        let dir = self.site_from_sensor.rotation * Vector3::from(dir_sensor);
        // Solids first: the nearest one shortens the terrain walk that follows.
        let bin = el_bin(el_rad) * AZ_BINS + az_bin(az_rad).rem_euclid(AZ_BINS as i64) as usize;
        let (lo, hi) = (self.offsets[bin] as usize, self.offsets[bin + 1] as usize);
        let candidates = self.items[lo..hi].iter().chain(&self.always);
        let ray = Ray { origin, dir };
        let mut best: Option<Hit> = None;
        let mut reach_m = max_range_m;
        for &k in candidates {
            let (center, radius) = &self.bounds[k as usize];
            if misses_sphere(&ray, center, *radius) {
                continue;
            }
            let object = &self.scene.objects[k as usize];
            if let Some(range_m) = object.intersect_shape(&ray).filter(|&t| t <= reach_m) {
                if best.is_none_or(|b| range_m < b.range_m) {
                    best = Some(Hit {
                        range_m,
                        material: object.material,
                        part: object.part,
                    });
                    reach_m = range_m;
                }
            }
        }
        let ground = self.scene.terrain.raycast(
            [origin.x, origin.y, origin.z],
            [dir.x, dir.y, dir.z],
            reach_m,
        );
        if let Some(range_m) = ground.filter(|&t| best.is_none_or(|b| t < b.range_m)) {
            best = Some(Hit {
                range_m,
                material: Material::Soil,
                part: Part::Other,
            });
        }
        best
    }
}
