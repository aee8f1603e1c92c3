//! The embedded simulator as a source: the foundation loop, or one sensor of a named site scenario.

use super::{InputStats, Source, SourceError, SourceFrame};
use sitetwin_sim::site::{SensorFrame, SiteSim};
use sitetwin_sim::{Scenario, ScenarioConfig, JOINT_NAMES, LIDAR_FRAME_ID};
use std::sync::atomic::Ordering;

/// The foundation loop: one simulated excavator with a cab LiDAR.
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

    /// The next frame, or `None` at the end of the scenario.
    pub fn next_frame(&mut self) -> Option<SourceFrame> {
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
            ..SourceFrame::default()
        })
    }
}

/// A simulator that yields frames one at a time.
trait Simulated: Send + 'static {
    fn next(&mut self) -> Option<SourceFrame>;
    fn total(&self) -> u64;
}

impl<T: Simulated> Source for T {
    fn produce(
        &mut self,
        stats: &InputStats,
        sink: &mut dyn FnMut(SourceFrame) -> bool,
    ) -> Result<(), SourceError> {
        while let Some(frame) = self.next() {
            stats.frames.fetch_add(1, Ordering::Relaxed);
            if !sink(frame) {
                break;
            }
        }
        Ok(())
    }

    fn len_hint(&self) -> Option<u64> {
        Some(self.total())
    }
}

impl Simulated for SimSource {
    fn next(&mut self) -> Option<SourceFrame> {
        self.next_frame()
    }
    fn total(&self) -> u64 {
        self.scenario.frame_count()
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
        let frame = sitetwin_core::crs::SiteFrameTables {
            site_crs: sim.site_crs,
            site_calibration: sim.site_calibration,
        };
        let site = SiteSim::named_in(scenario, sim.seed, Some(sim.duration_s), &frame)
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

    /// The next frame, or `None` at the end of the scenario.
    pub fn next_frame(&mut self) -> Option<SourceFrame> {
        let f = self.sim.next_frame()?;
        Some(Self::frame(f, self.frame_id.clone()).0)
    }

    /// A simulator frame as the agent sees it, and its per-point times apart: the simulator casts
    /// a frame's rays from one pose, so those times carry no motion smear and de-skewing with them
    /// would add one; the source leaves them out on purpose.
    pub fn frame(f: SensorFrame, frame_id: String) -> (SourceFrame, Vec<f32>) {
        let frame = SourceFrame {
            stamp_ns: f.stamp_ns,
            frame_id,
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
            time_offset_s: None,
            imu: f.imu,
            gnss: f.gnss,
            pose_covariance: None,
        };
        (frame, f.time_offset_s)
    }
}

impl Simulated for SiteSource {
    fn next(&mut self) -> Option<SourceFrame> {
        self.next_frame()
    }
    fn total(&self) -> u64 {
        self.sim.frame_count()
    }
}
