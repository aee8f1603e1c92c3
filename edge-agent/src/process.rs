//! The per-frame point pipeline before encoding: range and NaN filter, the kinematic self-filter,
//! voxel downsampling — one keep mask, one gather, so a frame is copied once.

use crate::config::{EdgeConfig, FilterConfig};
use crate::source::SourceFrame;
use sitetwin_core::machine::MachineDescription;
use sitetwin_core::machine::{ExcavatorModel, JOINT_NAMES};
use sitetwin_core::selffilter::{self_filter, FilterShape};
use sitetwin_core::voxel::voxel_thin;
use sitetwin_core::PointCloud;

/// The filters of one agent.
#[derive(Debug, Clone)]
pub struct FrameFilter {
    filter: FilterConfig,
    self_filter: Option<(MachineDescription, f64)>,
    /// The machine that poses the bucket: the self-filter's, else an arm sensor's preset.
    chain: Option<MachineDescription>,
}

/// A frame's points after filtering, with what each filter removed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Filtered {
    /// The points kept, sensor frame.
    pub cloud: PointCloud,
    /// Points outside the range window or not finite.
    pub range_removed: u64,
    /// Points on the machine's boom, arm or bucket.
    pub self_filtered: u64,
    /// Points thinned by the voxel grid.
    pub voxel_removed: u64,
    /// The self-filter is on but the frame has no swing, boom, arm and bucket reading: its machine
    /// points stayed in.
    pub self_filter_unposed: bool,
}

impl FrameFilter {
    /// The filters `config` asks for (the self-filter only with a known machine model).
    pub fn new(config: &EdgeConfig) -> Self {
        let self_filter = match config.self_filter.enabled {
            true => config
                .self_filter
                .description(&config.input.joint_map)
                .ok()
                .map(|m| (m, config.self_filter.padding_m)),
            false => None,
        };
        let chain = self_filter
            .as_ref()
            .map(|(m, _)| m.clone())
            .or_else(|| ExcavatorModel::preset(&config.input.arm_model).map(|m| m.description()));
        Self {
            filter: config.filter,
            self_filter,
            chain,
        }
    }

    /// The bucket's cutting edge in the machine frame at the frame's joint readings (\[Molaei\] eq 7), when
    /// the machine's description states one (a DH chain's end, a URDF's `…tip` link) and all four joints
    /// were read.
    pub fn bucket_tip_machine_m(&self, frame: &SourceFrame) -> Option<[f64; 3]> {
        let machine = self.chain.as_ref()?;
        let q = joint_angles(frame)?;
        let tip = machine.machine_from_tip_m(&q).ok()??;
        Some([tip.x, tip.y, tip.z])
    }

    /// Filters `frame`'s cloud. The self-filter needs all four joint readings (a mast has none and
    /// passes unchanged); voxels are taken over the points that survived the other filters.
    pub fn apply(&self, frame: &SourceFrame) -> Filtered {
        let (min_r, max_r) = (self.filter.min_range_m, self.filter.max_range_m);
        let (min2, max2) = (min_r * min_r, max_r * max_r);
        let mut keep: Vec<bool> = frame
            .cloud
            .xyz
            .iter()
            .map(|p| {
                let r2 = p.iter().map(|v| f64::from(*v) * f64::from(*v)).sum::<f64>();
                r2.is_finite() && r2 >= min2 && r2 <= max2
            })
            .collect();
        let range_removed = keep.iter().filter(|k| !**k).count() as u64;
        let mut self_filtered = 0;
        let links = self.links(frame);
        let self_filter_unposed = self.self_filter.is_some() && links.is_none();
        if let Some(links) = links {
            let result = self_filter(&frame.cloud, &frame.machine_from_sensor, &links.0, links.1);
            for (k, on_machine) in keep.iter_mut().zip(result.keep.iter().map(|k| !k)) {
                if *k && on_machine {
                    *k = false;
                    self_filtered += 1;
                }
            }
        }
        let before = keep.iter().filter(|k| **k).count();
        voxel_thin(&frame.cloud.xyz, self.filter.voxel_m, &mut keep);
        let voxel_removed = (before - keep.iter().filter(|k| **k).count()) as u64;
        let gather = |v: &[f32]| -> Vec<f32> {
            v.iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(x, _)| *x)
                .collect()
        };
        Filtered {
            cloud: PointCloud {
                xyz: frame
                    .cloud
                    .xyz
                    .iter()
                    .zip(&keep)
                    .filter(|(_, k)| **k)
                    .map(|(p, _)| *p)
                    .collect(),
                intensity: frame.cloud.intensity.as_deref().map(gather),
            },
            range_removed,
            self_filtered,
            voxel_removed,
            self_filter_unposed,
        }
    }

    /// The machine's solids at the frame's joint angles, with the padding, if the self-filter applies.
    fn links(&self, frame: &SourceFrame) -> Option<(Vec<FilterShape>, f64)> {
        let (machine, padding_m) = self.self_filter.as_ref()?;
        let q = joint_angles(frame)?;
        Some((machine.filter_shapes(&q).ok()?, *padding_m))
    }
}

/// The frame's four joint angles in [`JOINT_NAMES`] order, if all were read.
fn joint_angles(frame: &SourceFrame) -> Option<[f64; 4]> {
    let angle = |name: &str| {
        frame
            .joints
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, a)| *a)
    };
    let q: Vec<f64> = JOINT_NAMES
        .iter()
        .map(|n| angle(n))
        .collect::<Option<_>>()?;
    q.try_into().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_then_voxel_each_counted() {
        let config = EdgeConfig {
            filter: FilterConfig {
                voxel_m: 0.5,
                ..FilterConfig::default()
            },
            ..EdgeConfig::default()
        };
        let frame = SourceFrame {
            cloud: PointCloud {
                xyz: vec![
                    [0.1, 0.0, 0.0],      // too near
                    [5.0, 0.0, 0.0],      // kept
                    [5.1, 0.1, 0.0],      // same 0.5 m voxel
                    [f32::NAN, 0.0, 0.0], // not finite
                    [7.0, 0.0, 0.0],      // kept
                ],
                intensity: Some(vec![1.0, 2.0, 3.0, 4.0, 5.0]),
            },
            ..SourceFrame::default()
        };
        let out = FrameFilter::new(&config).apply(&frame);
        assert_eq!(out.cloud.xyz, vec![[5.0, 0.0, 0.0], [7.0, 0.0, 0.0]]);
        assert_eq!(out.cloud.intensity, Some(vec![2.0, 5.0]));
        assert_eq!(
            (out.range_removed, out.self_filtered, out.voxel_removed),
            (2, 0, 1)
        );
    }

    #[test]
    fn a_self_filtered_frame_without_joint_readings_is_flagged() {
        let config = EdgeConfig {
            self_filter: crate::SelfFilterConfig {
                enabled: true,
                ..crate::SelfFilterConfig::default()
            },
            ..EdgeConfig::default()
        };
        let filter = FrameFilter::new(&config);
        let mut frame = SourceFrame {
            cloud: PointCloud::from_xyz(vec![[5.0, 0.0, 0.0]]),
            ..SourceFrame::default()
        };
        assert!(filter.apply(&frame).self_filter_unposed, "no joints");
        frame.joints = JOINT_NAMES.iter().map(|n| (n.to_string(), 0.1)).collect();
        assert!(!filter.apply(&frame).self_filter_unposed, "all four");
        frame.joints.pop();
        assert!(filter.apply(&frame).self_filter_unposed, "no bucket");
        let off = FrameFilter::new(&EdgeConfig::default());
        assert!(!off.apply(&SourceFrame::default()).self_filter_unposed);
    }
}
