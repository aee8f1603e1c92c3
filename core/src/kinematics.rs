//! Serial-chain forward kinematics in the Denavit–Hartenberg convention (\[Molaei\] §2.1.2, Table 1).
//!
//! An excavator is four revolute links — swing, boom, arm, bucket — with `d_i = 0`, `a_i = l_1..l_4`,
//! `α_1 = 90°` and the other twists 0. Link `i` contributes (\[Molaei\] eq 6)
//!
//! `T_i(θ_i) = Rot_z(θ_i + offset_i) · Trans_z(d_i) · Trans_x(a_i) · Rot_x(α_i)`
//!
//! and the pose of link `n`'s end in the chain's base frame is their product (eq 7),
//! `base_from_link_n = T_1 · T_2 ⋯ T_n`.

use crate::Iso3;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

/// One DH link.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DhLink {
    /// Link length `a_i` along the new x axis, m.
    pub a_m: f64,
    /// Link twist `α_i` about the new x axis, rad.
    pub alpha_rad: f64,
    /// Link offset `d_i` along the previous z axis, m.
    pub d_m: f64,
    /// Constant added to the joint angle, rad (zero of the sensor vs zero of the chain).
    pub theta_offset_rad: f64,
}

impl Default for DhLink {
    fn default() -> Self {
        Self {
            a_m: 0.0,
            alpha_rad: 0.0,
            d_m: 0.0,
            theta_offset_rad: 0.0,
        }
    }
}

/// `T_i(θ) = Rot_z(θ + offset) · Trans_z(d) · Trans_x(a) · Rot_x(α)` (\[Molaei\] eq 6).
pub fn dh_transform(link: &DhLink, theta_rad: f64) -> Iso3 {
    let rot_z =
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta_rad + link.theta_offset_rad);
    let rot_x = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), link.alpha_rad);
    // Rot_z · Trans_z(d) · Trans_x(a) = translation R_z·(a, 0, d), rotation R_z; then Rot_x.
    let t = rot_z * Vector3::new(link.a_m, 0.0, link.d_m);
    Iso3::from_parts(Translation3::from(t), rot_z * rot_x)
}

/// Poses of every link end in the frame of `parent_from_base`'s parent (\[Molaei\] eq 7):
/// element `i` is `parent_from_base · T_1(θ_1) ⋯ T_{i+1}(θ_{i+1})`. Extra angles or links are ignored.
pub fn forward_kinematics(
    parent_from_base: &Iso3,
    links: &[DhLink],
    thetas_rad: &[f64],
) -> Vec<Iso3> {
    links
        .iter()
        .zip(thetas_rad)
        .scan(*parent_from_base, |acc, (link, &theta)| {
            *acc *= dh_transform(link, theta);
            Some(*acc)
        })
        .collect()
}

/// Joint angles that put the last link's end (the bucket edge) of a \[Molaei\] excavator chain at `tip` in the
/// chain's base frame, with the last link pointing at `tip_pitch_rad` (its angle from horizontal in the
/// swing plane: `θ_2 + θ_3 + θ_4`), elbow down (`θ_3 ≤ 0`).
///
/// Planar two-link inverse: the swing is `atan2(y, x)`, the wrist `W = tip − l_4·(cos φ, sin φ)` in the swing
/// plane relative to the boom pivot, `cos θ_3 = (|W|² − l_2² − l_3²) / (2 l_2 l_3)` and
/// `θ_2 = atan2(W_z, W_r) − atan2(l_3 sin θ_3, l_2 + l_3 cos θ_3)`. `None` when the wrist is out of reach or
/// the chain is not \[Molaei\]'s 4-link shape (`d_i = 0`, `α_1 = 90°`, other twists 0, no offsets).
pub fn excavator_ik(links: &[DhLink; 4], tip: [f64; 3], tip_pitch_rad: f64) -> Option<[f64; 4]> {
    let seed_shape = links
        .iter()
        .all(|l| l.d_m == 0.0 && l.theta_offset_rad == 0.0)
        && (links[0].alpha_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12
        && links[1..].iter().all(|l| l.alpha_rad == 0.0);
    if !seed_shape {
        return None;
    }
    let [l1, l2, l3, l4] = [links[0].a_m, links[1].a_m, links[2].a_m, links[3].a_m];
    let swing = tip[1].atan2(tip[0]);
    let r = tip[0].hypot(tip[1]);
    let (wr, wz) = (
        r - l1 - l4 * tip_pitch_rad.cos(),
        tip[2] - l4 * tip_pitch_rad.sin(),
    );
    let cos3 = (wr * wr + wz * wz - l2 * l2 - l3 * l3) / (2.0 * l2 * l3);
    if !(-1.0..=1.0).contains(&cos3) {
        return None;
    }
    let theta3 = -cos3.acos();
    let theta2 = wz.atan2(wr) - (l3 * theta3.sin()).atan2(l2 + l3 * theta3.cos());
    Some([swing, theta2, theta3, tip_pitch_rad - theta2 - theta3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// \[Molaei\] Table 1 with l = (0.2, 4.6, 2.3, 1.0) m.
    fn excavator() -> [DhLink; 4] {
        let link = |a_m, alpha_rad| DhLink {
            a_m,
            alpha_rad,
            ..DhLink::default()
        };
        [
            link(0.2, FRAC_PI_2),
            link(4.6, 0.0),
            link(2.3, 0.0),
            link(1.0, 0.0),
        ]
    }

    fn tip(thetas: [f64; 4]) -> Vector3<f64> {
        let frames = forward_kinematics(&Iso3::identity(), &excavator(), &thetas);
        frames[3].translation.vector
    }

    fn close(a: Vector3<f64>, b: [f64; 3]) -> bool {
        (a - Vector3::from(b)).norm() < 1e-12
    }

    #[test]
    fn zero_angles_stretch_the_chain_along_x() {
        assert!(close(tip([0.0; 4]), [8.1, 0.0, 0.0]));
    }

    #[test]
    fn raising_the_boom_lifts_everything_after_it() {
        // Positive boom angle turns about the pivot axis (−y of the base) towards +z.
        assert!(close(tip([0.0, FRAC_PI_2, 0.0, 0.0]), [0.2, 0.0, 7.9]));
        // Arm folded down by −90° from a level boom: the arm and bucket hang below the boom tip.
        assert!(close(tip([0.0, 0.0, -FRAC_PI_2, 0.0]), [4.8, 0.0, -3.3]));
    }

    #[test]
    fn swing_turns_the_whole_chain_about_z() {
        assert!(close(tip([FRAC_PI_2, 0.0, 0.0, 0.0]), [0.0, 8.1, 0.0]));
    }

    #[test]
    fn inverse_kinematics_reaches_the_tip_it_was_asked_for() {
        let links = excavator();
        for (tip_target, pitch) in [
            ([5.0, 1.0, -1.0], -1.6),
            ([3.5, -2.0, 0.5], -2.2),
            ([6.5, 0.0, 2.0], -0.3),
        ] {
            let q = excavator_ik(&links, tip_target, pitch).expect("reachable");
            assert!(close(tip(q), tip_target), "{tip_target:?}: {:?}", tip(q));
            assert!(q[2] <= 0.0, "elbow down");
            assert!((q[1] + q[2] + q[3] - pitch).abs() < 1e-12);
        }
        assert_eq!(
            excavator_ik(&links, [20.0, 0.0, 0.0], 0.0),
            None,
            "out of reach"
        );
    }

    #[test]
    fn the_base_pose_is_applied_first() {
        let base = Iso3::translation(1.0, 2.0, 1.5);
        let frames = forward_kinematics(&base, &excavator(), &[0.0; 4]);
        assert!(close(frames[0].translation.vector, [1.2, 2.0, 1.5]));
        assert!(close(frames[3].translation.vector, [9.1, 2.0, 1.5]));
    }
}
