//! Dump trucks: a vessel of known inner geometry that fills with dumped material, and a schedule that drives
//! the truck to the stand, waits and leaves. The vessel's volume over time is the loading analysis' truth.

use nalgebra::{Translation3, UnitQuaternion};
use sitetwin_core::Iso3;

/// Inner geometry of a vessel (a box, as for most rigid and articulated dump trucks).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VesselConfig {
    /// Inner length along the truck, m.
    pub inner_length_m: f64,
    /// Inner width, m.
    pub inner_width_m: f64,
    /// Inner depth from floor to rim, m.
    pub depth_m: f64,
    /// How far a heap may rise above the rim before material spills, m.
    pub heap_above_rim_m: f64,
    /// Rated (struck plus heaped) volume, m³.
    pub rated_volume_m3: f64,
    /// Heap grid spacing, m.
    pub cell_m: f64,
    /// Angle of repose of the dumped material, degrees: no slope of the load is steeper (default 35°,
    /// dry earth and gravel lie at 30–40°).
    pub repose_deg: f64,
}

impl Default for VesselConfig {
    fn default() -> Self {
        // A ~10 m³ articulated hauler.
        Self {
            inner_length_m: 5.0,
            inner_width_m: 2.4,
            depth_m: 0.9,
            heap_above_rim_m: 0.5,
            rated_volume_m3: 12.0,
            cell_m: 0.1,
            repose_deg: 35.0,
        }
    }
}

/// The material in a vessel: a heightfield of fill above the floor, in the vessel frame
/// (x along the truck from the tailgate, y across from the left wall). The fill of each cell is the
/// surface's height at the cell's centre; the surface between centres is their bilinear interpolant, flat
/// across the half-cell strips along the walls ([`sitetwin_core::raycast::HeightGrid`], what the masts see).
#[derive(Debug, Clone, PartialEq)]
pub struct Vessel {
    config: VesselConfig,
    nx: usize,
    ny: usize,
    fill_m: Vec<f64>,
}

/// What a dump did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DumpOutcome {
    /// Volume that stayed in the vessel, m³.
    pub kept_m3: f64,
    /// Volume that spilled over (fell beside the truck), m³.
    pub spilled_m3: f64,
}

impl Vessel {
    /// An empty vessel.
    pub fn new(config: VesselConfig) -> Self {
        let cell = config.cell_m.max(0.01);
        let nx = (config.inner_length_m / cell).round().max(1.0) as usize;
        let ny = (config.inner_width_m / cell).round().max(1.0) as usize;
        Self {
            config,
            nx,
            ny,
            fill_m: vec![0.0; nx * ny],
        }
    }

    /// The vessel's geometry.
    pub fn config(&self) -> &VesselConfig {
        &self.config
    }

    /// The fill grid: cells along the truck, across, and fill heights above the floor (row-major, m).
    pub fn grid(&self) -> (usize, usize, &[f64]) {
        (self.nx, self.ny, &self.fill_m)
    }

    /// Volume of material in the vessel, m³ (the ground truth): the integral of the rendered surface, which
    /// for the clamped bilinear interpolant is exactly `c² Σ fill` (each sample's hat integrates to `c²`).
    pub fn volume_m3(&self) -> f64 {
        self.fill_m.iter().sum::<f64>() * self.config.cell_m * self.config.cell_m
    }

    /// `volume_m3 / rated_volume_m3`.
    pub fn completion(&self) -> f64 {
        self.volume_m3() / self.config.rated_volume_m3.max(1e-9)
    }

    /// The rendered surface over the fill grid (vessel frame, origin at the floor's corner).
    pub fn surface(&self) -> sitetwin_core::raycast::HeightGrid<'_> {
        sitetwin_core::raycast::HeightGrid {
            cell_m: self.config.cell_m,
            nx: self.nx,
            ny: self.ny,
            heights_m: &self.fill_m,
        }
    }

    /// Fill height of the cell holding a vessel-frame position, m (0 outside).
    pub fn fill_at(&self, x_m: f64, y_m: f64) -> f64 {
        let (ix, iy) = (
            (x_m / self.config.cell_m).floor(),
            (y_m / self.config.cell_m).floor(),
        );
        if ix < 0.0 || iy < 0.0 || ix as usize >= self.nx || iy as usize >= self.ny {
            return 0.0;
        }
        self.fill_m[iy as usize * self.nx + ix as usize]
    }

    /// Levels the load flat (the bucket pressing the heaps down), keeping its volume.
    pub fn level(&mut self) {
        let mean = self.fill_m.iter().sum::<f64>() / self.fill_m.len().max(1) as f64;
        self.fill_m.iter_mut().for_each(|h| *h = mean);
    }

    /// Dumps `volume_m3` as a cone of `radius_m` centred at `(x_m, y_m)` (vessel frame). Material landing on
    /// a cell at the heap limit rolls to the nearest cells with room; what falls outside the walls, or finds
    /// the whole vessel full, spills. `kept + spilled = volume` exactly.
    pub fn dump(&mut self, x_m: f64, y_m: f64, radius_m: f64, volume_m3: f64) -> DumpOutcome {
        let area = self.config.cell_m * self.config.cell_m;
        let limit = self.config.depth_m + self.config.heap_above_rim_m;
        let r = radius_m.max(self.config.cell_m);
        // Cone weights over every cell of the disc, inside the vessel or not.
        let span = (r / self.config.cell_m).ceil() as i64 + 1;
        let (cx, cy) = (
            (x_m / self.config.cell_m).floor() as i64,
            (y_m / self.config.cell_m).floor() as i64,
        );
        let mut targets = Vec::new();
        for iy in cy - span..=cy + span {
            for ix in cx - span..=cx + span {
                let (x, y) = (
                    (ix as f64 + 0.5) * self.config.cell_m,
                    (iy as f64 + 0.5) * self.config.cell_m,
                );
                let d = (x - x_m).hypot(y - y_m);
                if d <= r {
                    targets.push((ix, iy, 1.0 - d / r + 1e-6));
                }
            }
        }
        let total: f64 = targets.iter().map(|t| t.2).sum();
        let mut kept = 0.0;
        let mut rolling = 0.0;
        for (ix, iy, w) in targets {
            let share = volume_m3.max(0.0) * w / total;
            if ix < 0 || iy < 0 || ix as usize >= self.nx || iy as usize >= self.ny {
                continue; // falls outside the walls
            }
            let cell = &mut self.fill_m[iy as usize * self.nx + ix as usize];
            let added = (share / area).min((limit - *cell).max(0.0));
            *cell += added;
            kept += added * area;
            rolling += share - added * area;
        }
        // What lands on a full cell rolls down the heap to the nearest cells with room; only what finds
        // none spills over.
        if rolling > 0.0 {
            let mut order: Vec<usize> = (0..self.fill_m.len()).collect();
            let distance = |i: usize| {
                let (x, y) = (
                    ((i % self.nx) as f64 + 0.5) * self.config.cell_m,
                    ((i / self.nx) as f64 + 0.5) * self.config.cell_m,
                );
                (x - x_m).hypot(y - y_m)
            };
            order.sort_by(|&a, &b| distance(a).total_cmp(&distance(b)));
            for i in order {
                if rolling <= 0.0 {
                    break;
                }
                let added = (rolling / area).min((limit - self.fill_m[i]).max(0.0));
                self.fill_m[i] += added;
                kept += added * area;
                rolling -= added * area;
            }
        }
        self.settle();
        DumpOutcome {
            kept_m3: kept,
            spilled_m3: volume_m3.max(0.0) - kept,
        }
    }

    /// Lets material slide down wherever the load between two neighbouring cell centres is steeper than
    /// the angle of repose: each pass moves a fifth of every such pair's excess downhill (the walls hold
    /// it in), until no slope exceeds it by more than 1 mm a cell. Volume is kept exactly, and no cell
    /// rises above its highest neighbour, so the heap limit holds.
    fn settle(&mut self) {
        let step = self.config.repose_deg.clamp(1.0, 89.0).to_radians().tan() * self.config.cell_m;
        let (nx, ny) = (self.nx, self.ny);
        let mut flow = vec![0.0; self.fill_m.len()];
        for _ in 0..5000 {
            flow.iter_mut().for_each(|f| *f = 0.0);
            let mut worst: f64 = 0.0;
            for i in 0..self.fill_m.len() {
                let (ix, iy) = (i % nx, i / nx);
                for j in [(ix + 1 < nx).then(|| i + 1), (iy + 1 < ny).then(|| i + nx)]
                    .into_iter()
                    .flatten()
                {
                    let d = self.fill_m[i] - self.fill_m[j];
                    let excess = d.abs() - step;
                    if excess > 0.0 {
                        worst = worst.max(excess);
                        let m = 0.2 * excess * d.signum();
                        flow[i] -= m;
                        flow[j] += m;
                    }
                }
            }
            if worst < 1e-3 {
                break;
            }
            self.fill_m.iter_mut().zip(&flow).for_each(|(h, f)| *h += f); // a cell gives at most 4 × 0.2 of its height: never below 0
        }
    }
}

/// When a truck is where: it approaches the stand along its heading, waits, and drives on.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruckSchedule {
    /// Arrival at the stand, s of scenario time.
    pub arrive_s: f64,
    /// Departure from the stand, s.
    pub leave_s: f64,
    /// Stand position, site frame, m.
    pub stand_m: [f64; 2],
    /// Heading at the stand, rad (x of the truck frame along it).
    pub heading_rad: f64,
    /// Driving speed, m/s.
    pub speed_m_s: f64,
}

impl TruckSchedule {
    /// The truck's pose at `t_s` (on flat ground at `ground_m`): before arrival it is behind the stand on
    /// its heading, after departure ahead of it.
    pub fn site_from_truck(&self, t_s: f64, ground_m: f64) -> Iso3 {
        let offset = if t_s < self.arrive_s {
            -(self.arrive_s - t_s) * self.speed_m_s
        } else if t_s > self.leave_s {
            (t_s - self.leave_s) * self.speed_m_s
        } else {
            0.0
        };
        let (c, s) = (self.heading_rad.cos(), self.heading_rad.sin());
        Iso3::from_parts(
            Translation3::new(
                self.stand_m[0] + offset * c,
                self.stand_m[1] + offset * s,
                ground_m,
            ),
            UnitQuaternion::from_euler_angles(0.0, 0.0, self.heading_rad),
        )
    }

    /// True while the truck stands at the stand.
    pub fn at_stand(&self, t_s: f64) -> bool {
        (self.arrive_s..=self.leave_s).contains(&t_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dumped_volume_is_kept_or_spilled_never_lost() {
        let mut vessel = Vessel::new(VesselConfig::default());
        let mut dumped = 0.0;
        let mut spilled = 0.0;
        for k in 0..12 {
            // Buckets of 0.8 m³ dropped along the vessel, the last ones near the tailgate edge.
            let x = 0.5 + 0.4 * f64::from(k);
            let out = vessel.dump(x, 1.2, 0.7, 0.8);
            dumped += 0.8;
            spilled += out.spilled_m3;
        }
        assert!(
            (vessel.volume_m3() + spilled - dumped).abs() < 1e-9,
            "volume is conserved"
        );
        assert!(
            vessel.completion() > 0.5,
            "completion {}",
            vessel.completion()
        );
        // A dump centred on the side wall loses what falls outside it.
        let edge = vessel.dump(2.5, 0.0, 0.7, 1.0);
        assert!(
            edge.spilled_m3 > 0.3,
            "spill over the wall {}",
            edge.spilled_m3
        );
    }

    #[test]
    fn no_slope_of_the_load_is_steeper_than_the_angle_of_repose() {
        let config = VesselConfig::default();
        let mut vessel = Vessel::new(config);
        let mut dumped = 0.0;
        for k in 0..8 {
            let out = vessel.dump(1.0 + 0.4 * f64::from(k % 3), 1.2, 0.6, 1.2);
            dumped += out.kept_m3;
        }
        assert!(
            (vessel.volume_m3() - dumped).abs() < 1e-9,
            "settling keeps the volume"
        );
        let step = config.repose_deg.to_radians().tan() * config.cell_m + 1e-3;
        let (nx, ny, fill) = vessel.grid();
        for i in 0..nx * ny {
            let right = (i % nx + 1 < nx).then(|| fill[i + 1]);
            let up = (i / nx + 1 < ny).then(|| fill[i + nx]);
            for h in [right, up].into_iter().flatten() {
                assert!(
                    (fill[i] - h).abs() <= step,
                    "cell {i}: {} next to {h}",
                    fill[i]
                );
            }
        }
        let limit = config.depth_m + config.heap_above_rim_m;
        assert!(fill.iter().all(|&h| (0.0..=limit + 1e-12).contains(&h)));
    }

    #[test]
    fn the_true_volume_is_the_integral_of_the_rendered_surface() {
        let mut vessel = Vessel::new(VesselConfig::default());
        vessel.dump(1.3, 0.8, 0.9, 1.5);
        vessel.dump(4.6, 2.2, 0.7, 0.8); // against a corner
        let surface = vessel.surface();
        let k = 4; // sub-cells of c/4 never straddle a bilinear patch's edge: the midpoint rule is exact
        let h = surface.cell_m / k as f64;
        let mut integral = 0.0;
        for j in 0..surface.ny * k {
            for i in 0..surface.nx * k {
                integral += surface.surface_at((i as f64 + 0.5) * h, (j as f64 + 0.5) * h) * h * h;
            }
        }
        assert!(
            (integral - vessel.volume_m3()).abs() < 1e-9,
            "{integral} vs {}",
            vessel.volume_m3()
        );
    }

    #[test]
    fn heaps_stop_at_the_heap_limit() {
        let config = VesselConfig::default();
        let mut vessel = Vessel::new(config);
        let out = vessel.dump(2.5, 1.2, 0.3, 50.0);
        let limit = config.depth_m + config.heap_above_rim_m;
        assert!(vessel.fill_at(2.5, 1.2) <= limit + 1e-12);
        // What lands on the full peak rolls outwards until the whole vessel is at the limit, then spills.
        let capacity = config.inner_length_m * config.inner_width_m * limit;
        assert!(
            (vessel.volume_m3() - capacity).abs() < 1e-6,
            "{}",
            vessel.volume_m3()
        );
        assert!((out.spilled_m3 - (50.0 - capacity)).abs() < 1e-6);
        assert!(
            (vessel.fill_at(0.05, 0.05) - limit).abs() < 1e-12,
            "full to the corner"
        );
    }

    #[test]
    fn trucks_arrive_wait_and_leave_along_their_heading() {
        let s = TruckSchedule {
            arrive_s: 10.0,
            leave_s: 40.0,
            stand_m: [5.0, -3.0],
            heading_rad: 0.0,
            speed_m_s: 2.0,
        };
        assert_eq!(s.site_from_truck(5.0, 0.0).translation.vector.x, -5.0);
        assert_eq!(s.site_from_truck(20.0, 0.0).translation.vector.x, 5.0);
        assert_eq!(s.site_from_truck(45.0, 0.0).translation.vector.x, 15.0);
        assert!(s.at_stand(10.0) && s.at_stand(40.0) && !s.at_stand(40.1));
    }
}
