//! Applying the kinematic self-filter (`core::selffilter`, \[Molaei\] §2.1.2) to a source frame: the links of
//! the configured excavator model, posed by the frame's joint readings, remove the points on the machine.

use crate::source::SourceFrame;
use sitetwin_core::selffilter::{excavator_links, self_filter};
use sitetwin_core::PointCloud;
use sitetwin_sim::{ExcavatorModel, JOINT_NAMES};

/// Self-filter settings (`[self_filter]` of the edge config).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelfFilterConfig {
    /// Remove the points the LiDAR sees on its own boom, arm and bucket.
    pub enabled: bool,
    /// Excavator model whose link lengths and radii pose the filter (`pc138us`, `zx200`).
    pub machine: String,
    /// Padding around each link: extrinsic error, joint noise and range noise, m.
    pub padding_m: f64,
}

impl Default for SelfFilterConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            machine: "pc138us".into(),
            padding_m: 0.15,
        }
    }
}

impl SelfFilterConfig {
    /// The model, or why the settings cannot be used.
    pub fn model(&self) -> Result<ExcavatorModel, String> {
        if self.padding_m.is_nan() || self.padding_m < 0.0 {
            return Err(format!(
                "self_filter.padding_m = {} must be ≥ 0",
                self.padding_m
            ));
        }
        ExcavatorModel::preset(&self.machine).ok_or_else(|| {
            format!(
                "self_filter.machine = {:?} is not a known model (pc138us, zx200)",
                self.machine
            )
        })
    }
}

/// The frame's cloud without the points on the machine's links, and how many were removed. A frame without
/// all four joint readings (a mast) passes unchanged.
pub fn filter_frame(
    frame: &SourceFrame,
    model: &ExcavatorModel,
    padding_m: f64,
) -> (PointCloud, u64) {
    let joint = |name: &str| {
        frame
            .joints
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, a)| *a)
    };
    let angles: Option<Vec<f64>> = JOINT_NAMES.iter().map(|n| joint(n)).collect();
    let Some([swing, boom, arm, bucket]) = angles.and_then(|a| <[f64; 4]>::try_from(a).ok()) else {
        return (frame.cloud.clone(), 0);
    };
    let links = excavator_links(
        &model.machine_from_links([swing, boom, arm, bucket]),
        &model.link_radius_m,
    );
    let result = self_filter(&frame.cloud, &frame.machine_from_sensor, &links, padding_m);
    let removed = result.removed_per_shape.iter().sum();
    let pick = |i: usize| result.keep[i];
    let cloud = PointCloud {
        xyz: (0..frame.cloud.xyz.len())
            .filter(|&i| pick(i))
            .map(|i| frame.cloud.xyz[i])
            .collect(),
        intensity: frame
            .cloud
            .intensity
            .as_ref()
            .map(|v| (0..v.len()).filter(|&i| pick(i)).map(|i| v[i]).collect()),
    };
    (cloud, removed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::SiteSource;

    #[test]
    fn a_cab_frame_loses_its_arm_and_a_mast_frame_passes() {
        let sim = sitetwin_sim::ScenarioConfig {
            seed: 5,
            duration_s: 30.0,
            ..Default::default()
        };
        let mut cab = SiteSource::new("grading", "excavator1", &sim).expect("source");
        let frame = std::iter::from_fn(|| cab.next_frame())
            .nth(250)
            .expect("frame 250");
        let model = SelfFilterConfig::default().model().expect("pc138us");
        let (cloud, removed) = filter_frame(&frame, &model, 0.15);
        assert!(removed > 100, "the arm is in view: {removed}");
        assert_eq!(cloud.len() as u64 + removed, frame.cloud.len() as u64);
        assert_eq!(cloud.intensity.as_ref().map(Vec::len), Some(cloud.len()));
        let mut mast = SiteSource::new("loading", "mast_pit1", &sim).expect("source");
        let frame = mast.next_frame().expect("frame");
        assert_eq!(
            filter_frame(&frame, &model, 0.15).1,
            0,
            "no joints, nothing removed"
        );
        let bad = SelfFilterConfig {
            machine: "d11".into(),
            ..SelfFilterConfig::default()
        };
        assert!(bad.model().is_err_and(|e| e.contains("d11")));
    }
}
