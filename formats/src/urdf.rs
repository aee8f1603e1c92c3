//! URDF machine descriptions (read with `urdf-rs`, the openrr project's parser): the serial chain of a
//! machine's revolute joints — origins, axes, limits — and its links' `<collision>` solids, as
//! [`MachineDescription`], what `robot_body_filter` and MoveIt read from the same file.
//!
//! Fixed joints fold into the next movable joint's origin (and carry the solids of the links they hold:
//! a cab, a counterweight). A fixed link whose name ends in `tip` (`bucket_tip`, `ex1_bucket_tip`) on a
//! moving link is the bucket's cutting edge, for bucket-tip attribution and reach. A `<mesh>` collision
//! (STL or OBJ, `package://` or relative paths, its `scale`) becomes the convex hull of its vertices.
//!
//! A chain that branches into two movable joints, a joint other than revolute, continuous or fixed, a
//! mesh that does not read or spans no volume, or movable joints that are not the ones named (in the
//! site file's joint order) are errors naming the joint or link.

use nalgebra::{Translation3, Unit, UnitQuaternion, Vector3};
use sitetwin_core::machine::{Geometry, Joint, MachineDescription, Solid};
use sitetwin_core::Iso3;
use std::collections::HashMap;
use std::path::Path;
use urdf_rs::{JointType, Robot};

/// What a URDF can be refused for.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read or is not URDF.
    #[error("{path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// Not one root link, or a branch into two movable chains.
    #[error("not a serial chain: {0}")]
    NotSerial(String),
    /// A joint the self-filter cannot move.
    #[error("joint {joint:?} is {kind}: only revolute, continuous and fixed joints are read")]
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// A collision mesh that cannot be read or spans no volume.
    #[error("link {link:?}: collision mesh {file}: {reason}")]
    Mesh {
        /// Link name.
        link: String,
        /// The mesh file as the URDF names it.
        file: String,
        /// Why.
        reason: String,
    },
    /// The chain's movable joints are not the configured ones.
    #[error("{0}")]
    Joints(String),
    /// A value the description refuses (an axis of zero length, a negative size).
    #[error("{0}")]
    Invalid(String),
}

fn iso(pose: &urdf_rs::Pose) -> Iso3 {
    let [x, y, z] = pose.xyz.0;
    let [roll, pitch, yaw] = pose.rpy.0;
    // URDF's rpy: fixed axes x, y, z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll).
    Iso3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

fn geometry(link: &str, g: &urdf_rs::Geometry, base_dir: &Path) -> Result<Geometry, UrdfError> {
    Ok(match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box { size_m: size.0 },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius_m: *radius,
            length_m: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius_m: *radius,
            length_m: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius_m: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let error = |reason: String| UrdfError::Mesh {
                link: link.to_string(),
                file: filename.clone(),
                reason,
            };
            let path = crate::mesh::resolve_mesh(filename, base_dir).map_err(error)?;
            let [sx, sy, sz] = scale.as_ref().map_or([1.0; 3], |s| s.0);
            let vertices: Vec<nalgebra::Point3<f64>> = crate::mesh::mesh_vertices(&path)
                .map_err(error)?
                .into_iter()
                .map(|p| nalgebra::Point3::new(p.x * sx, p.y * sy, p.z * sz))
                .collect();
            Geometry::hull(&vertices).map_err(|e| error(e.to_string()))?
        }
    })
}

/// Reads the URDF at `path`; `joint_names` are the chain's movable joints in order (the site file's
/// swing, boom, arm and bucket names).
pub fn read_urdf(path: &Path, joint_names: &[&str]) -> Result<MachineDescription, UrdfError> {
    let text = std::fs::read_to_string(path).map_err(|e| UrdfError::Read {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    let base_dir = path.parent().unwrap_or(Path::new("."));
    parse_urdf_in(&text, joint_names, base_dir).map_err(|e| match e {
        UrdfError::Read { reason, .. } => UrdfError::Read {
            path: path.display().to_string(),
            reason,
        },
        other => other,
    })
}

/// A URDF document as a description (see [`read_urdf`]); mesh paths are relative to the working
/// directory.
pub fn parse_urdf(text: &str, joint_names: &[&str]) -> Result<MachineDescription, UrdfError> {
    parse_urdf_in(text, joint_names, Path::new("."))
}

/// A URDF document as a description, its relative mesh paths under `base_dir`.
pub fn parse_urdf_in(
    text: &str,
    joint_names: &[&str],
    base_dir: &Path,
) -> Result<MachineDescription, UrdfError> {
    let robot: Robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Read {
        path: "URDF".into(),
        reason: e.to_string(),
    })?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        children.entry(j.parent.link.as_str()).or_default().push(j);
        if !links.contains_key(j.child.link.as_str()) || !links.contains_key(j.parent.link.as_str())
        {
            return Err(UrdfError::NotSerial(format!(
                "joint {:?} joins {:?} to {:?}, not both links of the robot",
                j.name, j.parent.link, j.child.link
            )));
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !robot.joints.iter().any(|j| j.child.link == *l))
        .collect();
    let [root] = roots.as_slice() else {
        return Err(UrdfError::NotSerial(format!(
            "root links {roots:?}; a machine has one"
        )));
    };
    let movable =
        |j: &urdf_rs::Joint| matches!(j.joint_type, JointType::Revolute | JointType::Continuous);
    // Whether a movable joint lies below `link`.
    fn moves_below(
        link: &str,
        children: &HashMap<&str, Vec<&urdf_rs::Joint>>,
        depth: usize,
    ) -> bool {
        depth < 256
            && children.get(link).is_some_and(|js| {
                js.iter().any(|j| {
                    !matches!(j.joint_type, JointType::Fixed)
                        || moves_below(&j.child.link, children, depth + 1)
                })
            })
    }

    let mut joints: Vec<Joint> = Vec::new();
    let mut solids: Vec<Solid> = Vec::new();
    // The bucket's cutting edge: the origin of a fixed link named `…tip`, the outermost one found.
    let mut tip: Option<(usize, nalgebra::Point3<f64>)> = None;
    // (link, its frame in the current moving link's frame)
    let mut link = *root;
    let mut in_moving = Iso3::identity();
    for _ in 0..=robot.joints.len() {
        // The solids of `link` and of every fixed subtree hanging off it that moves nothing.
        let mut stack = vec![(link, in_moving)];
        while let Some((name, at)) = stack.pop() {
            for c in &links[name].collision {
                solids.push(Solid {
                    link: joints.len().checked_sub(1),
                    link_from_solid: at * iso(&c.origin),
                    geometry: geometry(name, &c.geometry, base_dir)?,
                });
            }
            for j in children.get(name).into_iter().flatten() {
                if matches!(j.joint_type, JointType::Fixed)
                    && !moves_below(&j.child.link, &children, 0)
                {
                    let child_at = at * iso(&j.origin);
                    if let (Some(k), true) =
                        (joints.len().checked_sub(1), j.child.link.ends_with("tip"))
                    {
                        if tip.is_none_or(|(t, _)| t <= k) {
                            tip = Some((k, nalgebra::Point3::from(child_at.translation.vector)));
                        }
                    }
                    stack.push((j.child.link.as_str(), child_at));
                }
            }
        }
        let onward: Vec<&&urdf_rs::Joint> = children
            .get(link)
            .into_iter()
            .flatten()
            .filter(|j| {
                !matches!(j.joint_type, JointType::Fixed)
                    || moves_below(&j.child.link, &children, 0)
            })
            .collect();
        let next = match onward.as_slice() {
            [] => break,
            [j] => *j,
            many => {
                return Err(UrdfError::NotSerial(format!(
                    "link {link:?} branches into joints {:?}",
                    many.iter().map(|j| j.name.as_str()).collect::<Vec<_>>()
                )))
            }
        };
        match next.joint_type {
            JointType::Fixed => in_moving *= iso(&next.origin),
            _ if movable(next) => {
                let axis = Vector3::from(next.axis.xyz.0);
                let axis = Unit::try_new(axis, 1e-9).ok_or_else(|| {
                    UrdfError::Invalid(format!("joint {:?} has a zero axis", next.name))
                })?;
                let limits_rad = match next.joint_type {
                    JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                    _ => (next.limit.lower, next.limit.upper),
                };
                joints.push(Joint {
                    name: next.name.clone(),
                    parent_from_joint: in_moving * iso(&next.origin),
                    axis,
                    limits_rad,
                });
                in_moving = Iso3::identity();
            }
            _ => {
                return Err(UrdfError::UnsupportedJoint {
                    joint: next.name.clone(),
                    kind: format!("{:?}", next.joint_type).to_lowercase(),
                })
            }
        }
        link = next.child.link.as_str();
    }
    let found: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
    if found != joint_names {
        let missing: Vec<&&str> = joint_names.iter().filter(|n| !found.contains(n)).collect();
        let extra: Vec<&&str> = found.iter().filter(|n| !joint_names.contains(n)).collect();
        return Err(UrdfError::Joints(format!(
            "the URDF's movable chain is {found:?}, the site file names {joint_names:?}{}{}",
            if missing.is_empty() {
                String::new()
            } else {
                format!("; no joint {missing:?} in it")
            },
            if extra.is_empty() {
                String::new()
            } else {
                format!("; joint {extra:?} is not mapped")
            },
        )));
    }
    let description = MachineDescription {
        name: robot.name.clone(),
        joints,
        solids,
        tip,
    };
    description
        .validate()
        .map_err(|e| UrdfError::Invalid(e.to_string()))?;
    Ok(description)
}
