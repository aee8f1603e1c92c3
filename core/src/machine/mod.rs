//! A machine's kinematics and collision geometry as data: a serial chain of revolute joints, each with
//! its origin, axis and limits, and the solids on the links they move — what a URDF holds (joints'
//! `<origin>`, `<axis>`, `<limit>`; links' `<collision>`) and what `robot_body_filter` and MoveIt read.
//!
//! Frames: joint `i`'s moving frame is `machine_from_link_i = machine_from_link_{i−1} · parent_from_joint_i ·
//! Rot(axis_i, q_i)` (`machine_from_link_{−1}` the machine frame), URDF's convention. A DH chain
//! (\[Molaei\] eq 6) is the special case `parent_from_joint_i = C_{i−1} · Rot_z(offset_i)`, axis z, with
//! `C_i = Trans_z(d_i) · Trans_x(a_i) · Rot_x(α_i)` and `C_{−1}` the base height ([`MachineDescription::from_dh`]).

mod excavator;
mod reach;
pub use excavator::{ExcavatorModel, JOINT_NAMES};

use crate::kinematics::DhLink;
use crate::selffilter::FilterShape;
use crate::Iso3;
use nalgebra::{Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// A revolute joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's name (a URDF's, or `swing`, `boom`, `arm`, `bucket` for a DH table).
    pub name: String,
    /// The joint frame in the previous link's frame (the machine frame for the first joint) at q = 0.
    pub parent_from_joint: Iso3,
    /// Rotation axis, joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower and upper limit, rad (±∞ for a continuous joint).
    pub limits_rad: (f64, f64),
}

/// A solid's form, in its own frame (URDF's conventions: cylinders and capsules along z, centred).
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A cylinder.
    Cylinder {
        /// Radius, m.
        radius_m: f64,
        /// Length along z, m.
        length_m: f64,
    },
    /// A capsule: a cylinder of `length_m` with hemispherical caps.
    Capsule {
        /// Radius, m.
        radius_m: f64,
        /// Length of the cylindrical part, m.
        length_m: f64,
    },
    /// A box.
    Box {
        /// Edge lengths along x, y, z, m.
        size_m: [f64; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius, m.
        radius_m: f64,
    },
    /// The convex hull of a collision mesh (scaled), as its outward face planes and a holding sphere.
    Hull {
        /// Face planes, solid frame (`core::hull`).
        planes: std::sync::Arc<[crate::hull::Plane]>,
        /// Centre and radius of a sphere holding the hull, solid frame, m.
        bound_m: (Point3<f64>, f64),
    },
}

impl Geometry {
    /// The hull of `vertices_m` (a mesh's, in the solid frame).
    pub fn hull(vertices_m: &[Point3<f64>]) -> Result<Self, crate::hull::HullError> {
        let planes = crate::hull::convex_hull(vertices_m)?;
        let n = vertices_m.len().max(1) as f64;
        let centre = Point3::from(vertices_m.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n);
        let radius = vertices_m
            .iter()
            .map(|p| (p - centre).norm())
            .fold(0.0, f64::max);
        Ok(Self::Hull {
            planes: planes.into(),
            bound_m: (centre, radius),
        })
    }
}

/// A solid on the machine: on the link joint `link` moves (None: the machine body, fixed).
#[derive(Debug, Clone, PartialEq)]
pub struct Solid {
    /// Index into [`MachineDescription::joints`] of the joint that moves it; None: the body.
    pub link: Option<usize>,
    /// The solid's frame in its link's frame.
    pub link_from_solid: Iso3,
    /// Its form.
    pub geometry: Geometry,
}

/// A machine: its serial chain and the solids the self-filter removes.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineDescription {
    /// Name (a preset's, a site file's machine id, a URDF's robot name).
    pub name: String,
    /// The chain from the body outward.
    pub joints: Vec<Joint>,
    /// Collision solids.
    pub solids: Vec<Solid>,
    /// The bucket's cutting edge: a point in the frame of the link joint `.0` moves (a DH chain's last
    /// link end; a URDF's fixed `…tip` link). None: not stated (no bucket-tip attribution or reach).
    pub tip: Option<(usize, Point3<f64>)>,
}

/// What a description refuses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MachineError {
    /// Joint angles for another number of joints.
    #[error("{machine}: {given} joint angles for {joints} joints")]
    JointCount {
        /// Machine name.
        machine: String,
        /// Angles given.
        given: usize,
        /// Joints of the chain.
        joints: usize,
    },
    /// A number that must be finite and positive is not.
    #[error("{machine}: {what} is {value}, not a positive finite number")]
    BadSize {
        /// Machine name.
        machine: String,
        /// Which value.
        what: String,
        /// The value.
        value: f64,
    },
}

impl MachineDescription {
    /// The \[Molaei\] chain of a DH table (eq 6) above a base at `base_height_m`: joint `i` rotates about
    /// z after `C_{i−1} · Rot_z(offset_i)`; link `i ≥ 1` (boom, arm, bucket) is a cylinder of
    /// `link_radius_m[i]` from its joint to the next (`(a_i, 0, d_i)` in its frame), as
    /// [`crate::selffilter::excavator_links`] draws them.
    pub fn from_dh(
        name: &str,
        joint_names: &[&str],
        base_height_m: f64,
        links: &[DhLink],
        limits_rad: &[(f64, f64)],
        link_radius_m: &[f64],
    ) -> Self {
        let constant = |l: &DhLink| {
            Iso3::from_parts(
                Translation3::new(l.a_m, 0.0, l.d_m),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), l.alpha_rad),
            )
        };
        let mut previous = Iso3::translation(0.0, 0.0, base_height_m);
        let mut joints = Vec::new();
        let mut solids = Vec::new();
        for (i, link) in links.iter().enumerate() {
            joints.push(Joint {
                name: joint_names
                    .get(i)
                    .map_or_else(|| format!("joint{i}"), |n| n.to_string()),
                parent_from_joint: previous
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), link.theta_offset_rad),
                axis: Vector3::z_axis(),
                limits_rad: limits_rad
                    .get(i)
                    .copied()
                    .unwrap_or((f64::NEG_INFINITY, f64::INFINITY)),
            });
            let end = Vector3::new(link.a_m, 0.0, link.d_m);
            if i > 0 && end.norm() > 0.0 {
                let along =
                    UnitQuaternion::rotation_between(&Vector3::z(), &end).unwrap_or_else(|| {
                        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
                    });
                solids.push(Solid {
                    link: Some(i),
                    link_from_solid: Iso3::from_parts(Translation3::from(end / 2.0), along),
                    geometry: Geometry::Cylinder {
                        radius_m: link_radius_m.get(i).copied().unwrap_or(0.0),
                        length_m: end.norm(),
                    },
                });
            }
            previous = constant(link);
        }
        let tip = links
            .last()
            .map(|l| (links.len() - 1, Point3::new(l.a_m, 0.0, l.d_m)));
        Self {
            name: name.to_string(),
            joints,
            solids,
            tip,
        }
    }

    /// Every link's frame in the machine frame at joint angles `q_rad` (one per joint, clamped to the
    /// limits).
    pub fn machine_from_links(&self, q_rad: &[f64]) -> Result<Vec<Iso3>, MachineError> {
        if q_rad.len() != self.joints.len() {
            return Err(MachineError::JointCount {
                machine: self.name.clone(),
                given: q_rad.len(),
                joints: self.joints.len(),
            });
        }
        let mut at = Iso3::identity();
        Ok(self
            .joints
            .iter()
            .zip(q_rad)
            .map(|(j, &q)| {
                let q = q.clamp(j.limits_rad.0, j.limits_rad.1);
                at = at * j.parent_from_joint * UnitQuaternion::from_axis_angle(&j.axis, q);
                at
            })
            .collect())
    }

    /// The solids at `q_rad` as the self-filter's shapes, machine frame. A capsule becomes the cylinder
    /// that holds it (its length plus both caps), a sphere a cylinder of no length.
    pub fn filter_shapes(&self, q_rad: &[f64]) -> Result<Vec<FilterShape>, MachineError> {
        let links = self.machine_from_links(q_rad)?;
        Ok(self
            .solids
            .iter()
            .map(|s| {
                let machine_from_solid = s
                    .link
                    .and_then(|k| links.get(k))
                    .copied()
                    .unwrap_or_else(Iso3::identity)
                    * s.link_from_solid;
                let axis = |half: f64| {
                    (
                        machine_from_solid * Point3::new(0.0, 0.0, -half),
                        machine_from_solid * Point3::new(0.0, 0.0, half),
                    )
                };
                match s.geometry {
                    Geometry::Hull {
                        ref planes,
                        bound_m,
                    } => FilterShape::Hull {
                        machine_from_hull: machine_from_solid,
                        planes: std::sync::Arc::clone(planes),
                        bound_m,
                    },
                    Geometry::Cylinder { radius_m, length_m } => {
                        let (a_m, b_m) = axis(length_m / 2.0);
                        FilterShape::Cylinder { a_m, b_m, radius_m }
                    }
                    Geometry::Capsule { radius_m, length_m } => {
                        let (a_m, b_m) = axis(length_m / 2.0 + radius_m);
                        FilterShape::Cylinder { a_m, b_m, radius_m }
                    }
                    Geometry::Sphere { radius_m } => {
                        let (a_m, b_m) = axis(0.0);
                        FilterShape::Cylinder { a_m, b_m, radius_m }
                    }
                    Geometry::Box { size_m } => FilterShape::Box {
                        machine_from_box: machine_from_solid,
                        half_m: Vector3::from(size_m) / 2.0,
                    },
                }
            })
            .collect())
    }

    /// Checks every size is positive and finite and every pose finite.
    pub fn validate(&self) -> Result<(), MachineError> {
        let bad = |what: String, value: f64| MachineError::BadSize {
            machine: self.name.clone(),
            what,
            value,
        };
        for (k, s) in self.solids.iter().enumerate() {
            let sizes: Vec<(&str, f64)> = match s.geometry {
                Geometry::Cylinder { radius_m, length_m }
                | Geometry::Capsule { radius_m, length_m } => {
                    vec![("radius", radius_m), ("length", length_m)]
                }
                Geometry::Box { size_m } => vec![
                    ("x size", size_m[0]),
                    ("y size", size_m[1]),
                    ("z size", size_m[2]),
                ],
                Geometry::Sphere { radius_m } => vec![("radius", radius_m)],
                Geometry::Hull { bound_m, .. } => vec![("hull's radius", bound_m.1)],
            };
            for (what, v) in sizes {
                if !(v.is_finite() && (v > 0.0 || (what == "length" && v == 0.0))) {
                    return Err(bad(format!("solid {k}'s {what}"), v));
                }
            }
            if !s
                .link_from_solid
                .translation
                .vector
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(bad(format!("solid {k}'s origin"), f64::NAN));
            }
        }
        for j in &self.joints {
            if !j
                .parent_from_joint
                .translation
                .vector
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(bad(format!("joint {}'s origin", j.name), f64::NAN));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::forward_kinematics;
    use crate::selffilter::excavator_links;
    use std::f64::consts::FRAC_PI_2;

    fn pc138us_links() -> [DhLink; 4] {
        let link = |a_m, alpha_rad| DhLink {
            a_m,
            alpha_rad,
            ..DhLink::default()
        };
        [
            link(0.15, FRAC_PI_2),
            link(4.6, 0.0),
            link(2.3, 0.0),
            link(1.0, 0.0),
        ]
    }

    #[test]
    fn a_dh_table_as_a_description_poses_the_links_as_the_dh_chain_does() {
        let links = pc138us_links();
        let radius = [0.6, 0.35, 0.25, 0.55];
        let d = MachineDescription::from_dh(
            "pc138us",
            &["swing", "boom", "arm", "bucket"],
            1.6,
            &links,
            &[],
            &radius,
        );
        assert_eq!(d.joints.len(), 4);
        assert_eq!(d.solids.len(), 3);
        for q in [
            [0.0, 0.0, -1.0, -1.0],
            [0.7, 0.4, -2.0, 0.5],
            [-2.5, -0.8, -0.6, -2.2],
        ] {
            let base = Iso3::translation(0.0, 0.0, 1.6);
            let ends = forward_kinematics(&base, &links, &q);
            let ends: [Iso3; 4] = [ends[0], ends[1], ends[2], ends[3]];
            let want = excavator_links(&ends, &radius);
            let got = d.filter_shapes(&q).expect("four angles");
            for (g, w) in got.iter().zip(&want) {
                let (
                    FilterShape::Cylinder { a_m, b_m, radius_m },
                    FilterShape::Cylinder {
                        a_m: wa,
                        b_m: wb,
                        radius_m: wr,
                    },
                ) = (g, w)
                else {
                    panic!("cylinders expected");
                };
                assert!(
                    (a_m - wa).norm() < 1e-9 && (b_m - wb).norm() < 1e-9,
                    "{q:?}: {a_m} {b_m} vs {wa} {wb}"
                );
                assert_eq!(radius_m, wr);
            }
        }
    }

    #[test]
    fn joints_are_clamped_and_counted() {
        let d = MachineDescription::from_dh(
            "m",
            &["a"],
            0.0,
            &pc138us_links()[..1],
            &[(-0.5, 0.5)],
            &[0.1],
        );
        let at = d.machine_from_links(&[2.0]).expect("one angle");
        let (_, angle) = at[0].rotation.axis_angle().expect("rotated");
        assert!((angle - 0.5).abs() < 1e-12);
        assert!(matches!(
            d.machine_from_links(&[0.0, 1.0]),
            Err(MachineError::JointCount {
                given: 2,
                joints: 1,
                ..
            })
        ));
    }

    #[test]
    fn boxes_capsules_and_spheres_become_filter_shapes_in_the_machine_frame() {
        let d = MachineDescription {
            name: "t".into(),
            joints: vec![Joint {
                name: "swing".into(),
                parent_from_joint: Iso3::translation(0.0, 0.0, 1.0),
                axis: Vector3::z_axis(),
                limits_rad: (f64::NEG_INFINITY, f64::INFINITY),
            }],
            solids: vec![
                Solid {
                    link: Some(0),
                    link_from_solid: Iso3::translation(2.0, 0.0, 0.0),
                    geometry: Geometry::Box {
                        size_m: [1.0, 2.0, 0.5],
                    },
                },
                Solid {
                    link: None,
                    link_from_solid: Iso3::identity(),
                    geometry: Geometry::Capsule {
                        radius_m: 0.5,
                        length_m: 1.0,
                    },
                },
                Solid {
                    link: Some(0),
                    link_from_solid: Iso3::identity(),
                    geometry: Geometry::Sphere { radius_m: 0.3 },
                },
            ],
            tip: None,
        };
        assert_eq!(d.validate(), Ok(()));
        let shapes = d.filter_shapes(&[FRAC_PI_2]).expect("one angle");
        // The box turned with the swing: its centre at (0, 2, 1).
        assert!(shapes[0].contains(&Point3::new(0.0, 2.0, 1.0), 0.0));
        assert!(
            shapes[0].contains(&Point3::new(0.9, 2.0, 1.0), 0.0),
            "2 m wide along x after the turn"
        );
        assert!(!shapes[0].contains(&Point3::new(2.0, 0.0, 1.0), 0.0));
        // The capsule's cap reaches 1 m from its centre along z; the sphere sits at the joint.
        assert!(shapes[1].contains(&Point3::new(0.0, 0.0, 0.95), 0.0));
        assert!(shapes[2].contains(&Point3::new(0.0, 0.2, 1.0), 0.0));
        let mut bad = d.clone();
        bad.solids[0].geometry = Geometry::Box {
            size_m: [1.0, -2.0, 0.5],
        };
        assert!(bad
            .validate()
            .is_err_and(|e| e.to_string().contains("y size")));
    }
}
