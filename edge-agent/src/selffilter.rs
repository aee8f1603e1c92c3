//! Applying the kinematic self-filter (`core::selffilter`, \[Molaei\] §2.1.2) to a source frame: the
//! machine's description (`core::machine`: a preset, a DH table with link radii, or a URDF with its
//! `<collision>` solids), posed by the frame's joint readings, removes the points on the machine.

use crate::source::{JointMap, SourceFrame};
use sitetwin_core::kinematics::DhLink;
use sitetwin_core::machine::MachineDescription;
use sitetwin_core::machine::{ExcavatorModel, JOINT_NAMES};
use sitetwin_core::selffilter::self_filter;
use sitetwin_core::PointCloud;
use std::path::PathBuf;

/// Self-filter settings (`[self_filter]` of the edge config).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelfFilterConfig {
    /// Remove the points the LiDAR sees on its own boom, arm and bucket.
    pub enabled: bool,
    /// Excavator model preset (`pc138us`, `zx200`), used when neither `urdf` nor `dh` is given.
    pub machine: String,
    /// A URDF of the machine: its joints (the `[input] joint_map` names, in chain order), limits and
    /// `<collision>` solids. Empty: none.
    pub urdf: PathBuf,
    /// The machine as a DH table with link radii (no URDF, no preset).
    pub dh: Option<DhMachine>,
    /// Padding around each link: extrinsic error, joint noise and range noise, m.
    pub padding_m: f64,
}

impl Default for SelfFilterConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            machine: "pc138us".into(),
            urdf: PathBuf::new(),
            dh: None,
            padding_m: 0.15,
        }
    }
}

/// A machine's \[Molaei\] chain as a site file gives it (`sim record` writes the same keys): swing, boom,
/// arm and bucket, each a DH link and a cylinder radius.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhMachine {
    /// Height of the swing base above the machine frame, m.
    pub base_height_m: f64,
    /// `a_i`, m.
    pub dh_a_m: Vec<f64>,
    /// `α_i`, rad.
    pub dh_alpha_rad: Vec<f64>,
    /// `d_i`, m (default 0).
    #[serde(default)]
    pub dh_d_m: Vec<f64>,
    /// Joint-angle offsets, rad (default 0).
    #[serde(default)]
    pub dh_theta_offset_rad: Vec<f64>,
    /// Radius of the cylinder round each link, m (the swing's is not used).
    pub link_radius_m: Vec<f64>,
    /// `[lower, upper]` per joint, rad (default none).
    #[serde(default)]
    pub limits_rad: Vec<[f64; 2]>,
}

impl DhMachine {
    /// The description, or which key is wrong.
    pub fn description(&self, name: &str) -> Result<MachineDescription, String> {
        let four = |key: &str, v: &[f64], optional: bool| match v.len() {
            4 => Ok(v.to_vec()),
            0 if optional => Ok(vec![0.0; 4]),
            n => Err(format!(
                "{name}: {key} has {n} values; the chain has 4 (swing, boom, arm, bucket)"
            )),
        };
        let a = four("dh_a_m", &self.dh_a_m, false)?;
        let alpha = four("dh_alpha_rad", &self.dh_alpha_rad, false)?;
        let d = four("dh_d_m", &self.dh_d_m, true)?;
        let offset = four("dh_theta_offset_rad", &self.dh_theta_offset_rad, true)?;
        let radius = four("link_radius_m", &self.link_radius_m, false)?;
        if !matches!(self.limits_rad.len(), 0 | 4) {
            return Err(format!(
                "{name}: limits_rad has {} pairs, not 4",
                self.limits_rad.len()
            ));
        }
        let links: Vec<DhLink> = (0..4)
            .map(|i| DhLink {
                a_m: a[i],
                alpha_rad: alpha[i],
                d_m: d[i],
                theta_offset_rad: offset[i],
            })
            .collect();
        let limits: Vec<(f64, f64)> = self.limits_rad.iter().map(|[lo, hi]| (*lo, *hi)).collect();
        let description = MachineDescription::from_dh(
            name,
            &JOINT_NAMES,
            self.base_height_m,
            &links,
            &limits,
            &radius,
        );
        description.validate().map_err(|e| e.to_string())?;
        Ok(description)
    }
}

impl SelfFilterConfig {
    fn check_padding(&self) -> Result<(), String> {
        if self.padding_m.is_nan() || self.padding_m < 0.0 {
            return Err(format!(
                "self_filter.padding_m = {} must be ≥ 0",
                self.padding_m
            ));
        }
        Ok(())
    }

    /// The preset model, or why the settings cannot be used (for the bucket chain of a preset machine).
    pub fn model(&self) -> Result<ExcavatorModel, String> {
        self.check_padding()?;
        ExcavatorModel::preset(&self.machine).ok_or_else(|| {
            format!(
                "self_filter.machine = {:?} is not a known model (pc138us, zx200)",
                self.machine
            )
        })
    }

    /// The machine the filter removes: the URDF if given (its movable joints must be `joints`' names in
    /// chain order), else the DH table, else the preset.
    pub fn description(&self, joints: &JointMap) -> Result<MachineDescription, String> {
        self.check_padding()?;
        if !self.urdf.as_os_str().is_empty() {
            return sitetwin_formats::urdf::read_urdf(&self.urdf, &joints.names())
                .map_err(|e| format!("self_filter.urdf {}: {e}", self.urdf.display()));
        }
        if let Some(dh) = &self.dh {
            return dh
                .description(&self.machine)
                .map_err(|e| format!("self_filter.dh: {e}"));
        }
        Ok(self.model()?.description())
    }
}

/// The frame's cloud without the points on the machine, and how many were removed. A frame without all
/// four joint readings (a mast) passes unchanged.
pub fn filter_frame(
    frame: &SourceFrame,
    machine: &MachineDescription,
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
    let Some(shapes) = angles.and_then(|q| machine.filter_shapes(&q).ok()) else {
        return (frame.cloud.clone(), 0);
    };
    let result = self_filter(&frame.cloud, &frame.machine_from_sensor, &shapes, padding_m);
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

    /// Frame 250 of the grading excavator's cab LiDAR (seed 5): the arm is in view.
    fn cab_frame() -> SourceFrame {
        let sim = sitetwin_sim::ScenarioConfig {
            seed: 5,
            duration_s: 30.0,
            ..Default::default()
        };
        let mut cab = SiteSource::new("grading", "excavator1", &sim).expect("source");
        std::iter::from_fn(|| cab.next_frame())
            .nth(250)
            .expect("frame 250")
    }

    #[test]
    fn a_cab_frame_loses_its_arm_and_a_mast_frame_passes() {
        let frame = cab_frame();
        let machine = SelfFilterConfig::default()
            .description(&JointMap::default())
            .expect("pc138us");
        let (cloud, removed) = filter_frame(&frame, &machine, 0.15);
        assert!(removed > 100, "the arm is in view: {removed}");
        assert_eq!(cloud.len() as u64 + removed, frame.cloud.len() as u64);
        assert_eq!(cloud.intensity.as_ref().map(Vec::len), Some(cloud.len()));
        let sim = sitetwin_sim::ScenarioConfig {
            seed: 5,
            ..Default::default()
        };
        let mut mast = SiteSource::new("loading", "mast_pit1", &sim).expect("source");
        let frame = mast.next_frame().expect("frame");
        assert_eq!(
            filter_frame(&frame, &machine, 0.15).1,
            0,
            "no joints, nothing removed"
        );
        let bad = SelfFilterConfig {
            machine: "d11".into(),
            ..SelfFilterConfig::default()
        };
        assert!(bad
            .description(&JointMap::default())
            .is_err_and(|e| e.contains("d11")));
    }

    #[test]
    fn the_preset_written_as_a_dh_table_filters_the_same_points() {
        let frame = cab_frame();
        let preset = ExcavatorModel::pc138us();
        let dh = SelfFilterConfig {
            machine: "ex1".into(),
            dh: Some(DhMachine {
                base_height_m: preset.base_height_m,
                dh_a_m: preset.links.iter().map(|l| l.a_m).collect(),
                dh_alpha_rad: preset.links.iter().map(|l| l.alpha_rad).collect(),
                dh_d_m: Vec::new(),
                dh_theta_offset_rad: Vec::new(),
                link_radius_m: preset.link_radius_m.to_vec(),
                limits_rad: preset.limits_rad.iter().map(|(a, b)| [*a, *b]).collect(),
            }),
            ..SelfFilterConfig::default()
        };
        let joints = JointMap::default();
        let a = filter_frame(
            &frame,
            &SelfFilterConfig::default()
                .description(&joints)
                .expect("preset"),
            0.15,
        );
        let b = filter_frame(&frame, &dh.description(&joints).expect("dh"), 0.15);
        assert_eq!(a, b);
        let mut short = dh.clone();
        if let Some(t) = short.dh.as_mut() {
            t.dh_a_m.pop();
        }
        assert!(short
            .description(&joints)
            .is_err_and(|e| e.contains("dh_a_m has 3 values")));
    }
}
