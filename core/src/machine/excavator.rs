//! Excavator models: the DH chain of \[Molaei\] Table 1 with lengths, joint limits and link radii, and the
//! named presets (`pc138us`, `zx200`) — machine data the simulator, the self-filter and the analyses
//! share ([`ExcavatorModel::description`] is the chain as a [`super::MachineDescription`]).

use crate::kinematics::{forward_kinematics, DhLink};
use crate::Iso3;
use std::f64::consts::{FRAC_PI_2, PI};

/// The joints of an excavator's chain in chain order, as OPERA's ZX200 publishes them (a `JointState`'s
/// names unless a joint map says otherwise).
pub const JOINT_NAMES: [&str; 4] = ["swing", "boom", "arm", "bucket"];

/// An excavator's kinematic chain: swing, boom, arm, bucket (4 links, `d_i = 0`, `a_i = l_1..l_4`,
/// `α_1 = 90°`, other twists 0). In a config file a `[sim.machine]` table must give every field (no silent
/// mix of a preset's name with another machine's lengths); leaving the table out selects `pc138us`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExcavatorModel {
    /// Preset name.
    pub name: String,
    /// Height of the swing base (chain origin) above the machine frame (ground under the swing centre), m.
    pub base_height_m: f64,
    /// DH links in [`JOINT_NAMES`] order.
    pub links: [DhLink; 4],
    /// Joint limits `(min, max)`, rad, in [`JOINT_NAMES`] order.
    pub limits_rad: [(f64, f64); 4],
    /// Radius of the cylinder that renders and pads each link, m.
    pub link_radius_m: [f64; 4],
}

fn chain(l: [f64; 4]) -> [DhLink; 4] {
    let link = |a_m, alpha_rad| DhLink {
        a_m,
        alpha_rad,
        ..DhLink::default()
    };
    [
        link(l[0], FRAC_PI_2),
        link(l[1], 0.0),
        link(l[2], 0.0),
        link(l[3], 0.0),
    ]
}

impl ExcavatorModel {
    /// A ~13 t excavator like the Komatsu PC138US: boom ≈ 4.6 m, arm ≈ 2.3 m, bucket ≈ 1.0 m.
    pub fn pc138us() -> Self {
        Self {
            name: "pc138us".into(),
            base_height_m: 1.6,
            links: chain([0.15, 4.6, 2.3, 1.0]),
            limits_rad: [(-PI, PI), (-0.9, 1.05), (-2.7, -0.45), (-2.4, 0.9)],
            link_radius_m: [0.6, 0.35, 0.25, 0.55],
        }
    }

    /// A ~20 t excavator like the Hitachi ZX200: boom ≈ 5.7 m, arm ≈ 2.9 m, bucket ≈ 1.3 m.
    pub fn zx200() -> Self {
        Self {
            name: "zx200".into(),
            base_height_m: 1.9,
            links: chain([0.05, 5.68, 2.91, 1.3]),
            limits_rad: [(-PI, PI), (-0.9, 1.1), (-2.8, -0.5), (-2.5, 0.9)],
            link_radius_m: [0.7, 0.4, 0.3, 0.65],
        }
    }

    /// A preset by name (`pc138us`, `zx200`).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "pc138us" => Some(Self::pc138us()),
            "zx200" => Some(Self::zx200()),
            _ => None,
        }
    }

    /// Joint angles clamped to the limits.
    pub fn clamp(&self, joints_rad: [f64; 4]) -> [f64; 4] {
        let mut out = joints_rad;
        for (q, (lo, hi)) in out.iter_mut().zip(self.limits_rad) {
            *q = q.clamp(lo, hi);
        }
        out
    }

    /// Poses of the four link ends (swing, boom tip, arm tip, bucket edge) in the machine frame.
    pub fn machine_from_links(&self, joints_rad: [f64; 4]) -> [Iso3; 4] {
        let base = Iso3::translation(0.0, 0.0, self.base_height_m);
        let frames = forward_kinematics(&base, &self.links, &self.clamp(joints_rad));
        [frames[0], frames[1], frames[2], frames[3]]
    }
}

impl ExcavatorModel {
    /// The arm's own frame at its root (the boom tip), machine frame: x along the arm, z the arm joint's axis.
    /// (DH frame 2 sits at the arm's end; this is that frame moved back by the arm's length.)
    pub fn machine_from_arm(&self, joints_rad: [f64; 4]) -> Iso3 {
        self.machine_from_links(joints_rad)[2] * Iso3::translation(-self.links[2].a_m, 0.0, 0.0)
    }
}

impl ExcavatorModel {
    /// The model as a machine description (`core::machine`): its DH chain, limits and link cylinders.
    pub fn description(&self) -> super::MachineDescription {
        let limits: Vec<(f64, f64)> = self.limits_rad.to_vec();
        super::MachineDescription::from_dh(
            &self.name,
            &JOINT_NAMES,
            self.base_height_m,
            &self.links,
            &limits,
            &self.link_radius_m,
        )
    }
}

impl Default for ExcavatorModel {
    fn default() -> Self {
        Self::pc138us()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_the_documented_lengths_and_round_trip_by_name() {
        for model in [ExcavatorModel::pc138us(), ExcavatorModel::zx200()] {
            assert_eq!(ExcavatorModel::preset(&model.name).as_ref(), Some(&model));
            let reach: f64 = model.links.iter().map(|l| l.a_m).sum();
            assert!(
                (8.0..10.5).contains(&reach),
                "{}: reach {reach}",
                model.name
            );
        }
        assert_eq!(ExcavatorModel::preset("d11"), None);
    }

    #[test]
    fn the_description_s_third_link_frame_is_the_arm_s_root() {
        for model in [ExcavatorModel::pc138us(), ExcavatorModel::zx200()] {
            let q = [0.4, 0.3, -1.4, -0.2];
            let links = model.description().machine_from_links(&q).expect("four");
            let d = links[2].inverse() * model.machine_from_arm(q);
            assert!(
                d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-12,
                "{}",
                model.name
            );
        }
    }

    #[test]
    fn the_bucket_reaches_below_ground_within_limits_so_it_can_dig() {
        let model = ExcavatorModel::pc138us();
        let digging = model.machine_from_links([0.0, 0.0, -1.0, -1.0]);
        let edge = digging[3].translation.vector;
        assert!(edge.z < 0.0 && edge.x > 3.0, "bucket edge at {edge:?}");
        let clamped = model.clamp([0.0, 5.0, 0.0, -9.0]);
        assert_eq!(clamped, [0.0, 1.05, -0.45, -2.4]);
    }
}
