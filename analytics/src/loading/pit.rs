//! The soil pit (\[OPERA\] §2.3.2): the registered clouds inside its polygon over the last `pit_window_s`,
//! their lowest-point map, and the excavation point within the machine's reach.

use super::config::Pit;
use sitetwin_core::loading::{excavation_point, pit_height_map, CellRule, PitConfig, Reach};
use sitetwin_core::Iso3;
use std::collections::VecDeque;

/// Recent clouds over the pit and the digging machine's last pose.
#[derive(Debug)]
pub(super) struct PitView {
    pit: Pit,
    bounds: [f64; 4],
    frames: VecDeque<(i64, Vec<[f32; 3]>)>,
    site_from_machine: Option<Iso3>,
    /// Capture time at which the next excavation point is due, ns.
    pub(super) next_ns: Option<i64>,
}

/// One cell of the pit's lowest-point map: centre x, y and height, m.
pub type PitCell = (f64, f64, f64);

impl PitView {
    pub(super) fn new(pit: Pit) -> Self {
        let xs = pit.polygon_m.iter().map(|p| p[0]);
        let ys = pit.polygon_m.iter().map(|p| p[1]);
        let bounds = [
            xs.clone().fold(f64::INFINITY, f64::min),
            xs.fold(f64::NEG_INFINITY, f64::max),
            ys.clone().fold(f64::INFINITY, f64::min),
            ys.fold(f64::NEG_INFINITY, f64::max),
        ];
        Self {
            pit,
            bounds,
            frames: VecDeque::new(),
            site_from_machine: None,
            next_ns: None,
        }
    }

    /// The pit's machine.
    pub(super) fn machine(&self) -> &str {
        &self.pit.machine
    }

    /// The digging machine's newest pose (its swing centre is the reach's centre).
    pub(super) fn set_machine_pose(&mut self, site_from_machine: Iso3) {
        self.site_from_machine = Some(site_from_machine);
    }

    /// Whether `(x, y)` is over the pit's bounding box.
    pub(super) fn covers(&self, x: f64, y: f64) -> bool {
        let [x0, x1, y0, y1] = self.bounds;
        (x0..=x1).contains(&x) && (y0..=y1).contains(&y)
    }

    /// Adds a cloud's points over the pit's bounding box; drops clouds older than `window_s`.
    pub(super) fn push(&mut self, stamp_ns: i64, site_xyz: &[[f32; 3]], window_s: f64) {
        let inside: Vec<[f32; 3]> = site_xyz
            .iter()
            .filter(|p| self.covers(f64::from(p[0]), f64::from(p[1])))
            .copied()
            .collect();
        if inside.is_empty() {
            return;
        }
        self.frames.push_back((stamp_ns, inside));
        let newest = self.frames.iter().map(|f| f.0).max().unwrap_or(stamp_ns);
        let oldest = newest - (window_s * 1e9) as i64;
        self.frames.retain(|f| f.0 >= oldest);
    }

    fn points(&self) -> Vec<[f32; 3]> {
        self.frames
            .iter()
            .flat_map(|f| f.1.iter().copied())
            .collect()
    }

    /// The excavation point of the clouds in the window, within reach of the machine's last pose (no
    /// limit before a pose or without `reach_m`).
    pub(super) fn excavation(&self) -> Option<sitetwin_core::loading::ExcavationPoint> {
        let config = PitConfig::default();
        let (grid, mask) = pit_height_map(&self.points(), &self.pit.polygon_m, &config)?;
        let reach = match (self.pit.reach_m, self.site_from_machine) {
            (Some([near, far]), Some(pose)) => Reach {
                centre_m: [pose.translation.x, pose.translation.y],
                min_reach_m: near,
                max_reach_m: far,
            },
            _ => Reach {
                centre_m: [0.0, 0.0],
                min_reach_m: 0.0,
                max_reach_m: f64::INFINITY,
            },
        };
        excavation_point(&grid, &mask, &reach, &config)
    }

    /// The lowest-point map of the window's clouds: every observed cell inside the polygon.
    pub(super) fn cells(&self) -> Vec<PitCell> {
        let config = PitConfig::default();
        let Some((grid, mask)) = pit_height_map(&self.points(), &self.pit.polygon_m, &config)
        else {
            return Vec::new();
        };
        grid.heights(CellRule::Lowest)
            .into_iter()
            .enumerate()
            .filter(|(i, _)| mask[*i])
            .filter_map(|(i, z)| {
                let [x, y] = grid.centre(i);
                z.map(|z| (x, y, z))
            })
            .collect()
    }
}
