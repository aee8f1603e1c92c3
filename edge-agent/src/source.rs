//! Where frames come from. Every source yields [`SourceFrame`]s on its own thread.

use sitetwin_core::{Iso3, PointCloud};
use sitetwin_sim::site::SiteSim;
use sitetwin_sim::{Scenario, ScenarioConfig, JOINT_NAMES, LIDAR_FRAME_ID};

/// One sensor frame with the machine state at its capture time.
#[derive(Debug, Clone)]
pub struct SourceFrame {
    /// Capture time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Sensor frame id.
    pub frame_id: String,
    /// Machine pose at capture time, if the source knows it.
    pub site_from_machine: Option<Iso3>,
    /// Sensor extrinsic on the machine.
    pub machine_from_sensor: Iso3,
    /// Joint names and angles (rad).
    pub joints: Vec<(String, f64)>,
    /// Points in the sensor frame.
    pub cloud: PointCloud,
}

/// A blocking producer of frames (file reader, driver, simulator). Runs on its own thread.
pub trait Source: Send + 'static {
    /// The next frame, or `None` at the end of the data.
    fn next_frame(&mut self) -> Option<SourceFrame>;
    /// Total frames, when known in advance.
    fn len_hint(&self) -> Option<u64>;
}

/// The embedded simulator as a source.
pub struct SimSource {
    scenario: Scenario,
}

impl SimSource {
    /// A simulated excavator with a cab LiDAR.
    pub fn new(config: ScenarioConfig) -> Self {
        Self {
            scenario: Scenario::new(config),
        }
    }
}

impl Source for SimSource {
    fn next_frame(&mut self) -> Option<SourceFrame> {
        let f = self.scenario.next_frame()?;
        Some(SourceFrame {
            stamp_ns: f.stamp_ns,
            frame_id: LIDAR_FRAME_ID.to_string(),
            site_from_machine: Some(f.site_from_machine),
            // What a real machine knows: its configured extrinsic and the joint sensors' readings.
            machine_from_sensor: f.machine_from_sensor_nominal,
            joints: JOINT_NAMES
                .iter()
                .zip(f.joints_measured_rad)
                .map(|(n, a)| (n.to_string(), a))
                .collect(),
            cloud: f.cloud,
        })
    }

    fn len_hint(&self) -> Option<u64> {
        Some(self.scenario.frame_count())
    }
}

/// One sensor of a named site scenario (its own copy of the world; see `sitetwin_sim::site`).
pub struct SiteSource {
    sim: SiteSim,
    frame_id: String,
}

impl SiteSource {
    /// The sensor whose source name is `source` in scenario `scenario`, with `sim.seed` and
    /// `sim.duration_s`.
    pub fn new(
        scenario: &str,
        source: &str,
        sim: &ScenarioConfig,
    ) -> Result<Self, crate::EdgeError> {
        let error = |e: sitetwin_sim::SimError| crate::EdgeError::Source {
            source_name: source.to_string(),
            reason: e.to_string(),
        };
        let site = SiteSim::named(scenario, sim.seed, Some(sim.duration_s))
            .and_then(|s| s.only(&[source]))
            .map_err(error)?;
        let frame_id = site
            .sensors()
            .iter()
            .find(|s| s.source == source)
            .map_or_else(|| LIDAR_FRAME_ID.to_string(), |s| s.frame_id.clone());
        Ok(Self {
            sim: site,
            frame_id,
        })
    }
}

impl Source for SiteSource {
    fn next_frame(&mut self) -> Option<SourceFrame> {
        let f = self.sim.next_frame()?;
        Some(SourceFrame {
            stamp_ns: f.stamp_ns,
            frame_id: self.frame_id.clone(),
            // A mast's pose is its surveyed position until the hub registers it (issue #5).
            site_from_machine: Some(f.site_from_machine),
            // What the machine knows: its nominal mount (through FK of the measured joints on the arm).
            machine_from_sensor: f.machine_from_sensor_nominal,
            joints: f.joints.last().map_or_else(Vec::new, |j| {
                JOINT_NAMES
                    .iter()
                    .zip(j.measured_rad)
                    .map(|(n, a)| (n.to_string(), a))
                    .collect()
            }),
            cloud: f.cloud,
        })
    }

    fn len_hint(&self) -> Option<u64> {
        Some(self.sim.frame_count())
    }
}

/// Keeps points whose range from the sensor is within `[min_range_m, max_range_m]` and finite.
pub fn range_filter(cloud: &PointCloud, min_range_m: f64, max_range_m: f64) -> PointCloud {
    let keep: Vec<bool> = cloud
        .xyz
        .iter()
        .map(|p| {
            let r = f64::from(p[0])
                .hypot(f64::from(p[1]))
                .hypot(f64::from(p[2]));
            r.is_finite() && r >= min_range_m && r <= max_range_m
        })
        .collect();
    PointCloud {
        xyz: cloud
            .xyz
            .iter()
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|(p, _)| *p)
            .collect(),
        intensity: cloud.intensity.as_ref().map(|v| {
            v.iter()
                .zip(&keep)
                .filter(|(_, &k)| k)
                .map(|(x, _)| *x)
                .collect()
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_filter_drops_near_far_and_nan() {
        let cloud = PointCloud {
            xyz: vec![
                [0.1, 0.0, 0.0],
                [5.0, 0.0, 0.0],
                [500.0, 0.0, 0.0],
                [f32::NAN, 0.0, 0.0],
            ],
            intensity: Some(vec![1.0, 2.0, 3.0, 4.0]),
        };
        let kept = range_filter(&cloud, 0.5, 120.0);
        assert_eq!(kept.xyz, vec![[5.0, 0.0, 0.0]]);
        assert_eq!(kept.intensity, Some(vec![2.0]));
    }
}
