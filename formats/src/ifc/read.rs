//! [`read_ifc_columns`]: the columns of an IFC file, followed from `IfcColumn` through its
//! placement and `Body` representation.

use super::frame::{normalise, tilt_rad, yaw_rad, Frame};
use super::step::{self, Entity, Value};
use super::{ColumnShape, IfcColumnSpec, IfcError};
use std::collections::BTreeMap;

/// Placement chains deeper than this are taken as a cycle.
const MAX_PLACEMENT_DEPTH: usize = 64;

/// A column whose extrusion leans more than this from vertical is refused (1°).
const MAX_TILT_RAD: f64 = std::f64::consts::PI / 180.0;

/// The entity instances of a file, with typed access to their arguments.
pub(crate) struct Model {
    pub entities: BTreeMap<u64, Entity>,
}

impl Model {
    /// The first instance of entity type `name` (upper case), in id order.
    pub fn first(&self, name: &str) -> Option<(u64, &Entity)> {
        self.entities
            .iter()
            .find(|(_, e)| e.name == name)
            .map(|(&id, e)| (id, e))
    }

    /// The ids of every instance of `name`, in id order.
    pub fn ids_of(&self, name: &str) -> Vec<u64> {
        self.entities
            .iter()
            .filter(|(_, e)| e.name == name)
            .map(|(&id, _)| id)
            .collect()
    }

    pub fn get(&self, id: u64, want: &[&str]) -> Result<&Entity, IfcError> {
        let bad = |reason: String| IfcError::BadEntity { entity: id, reason };
        let e = self
            .entities
            .get(&id)
            .ok_or_else(|| bad("referenced but missing".into()))?;
        match want.contains(&e.name.as_str()) {
            true => Ok(e),
            false => Err(bad(format!(
                "is {}, expected {}",
                e.name,
                want.join(" or ")
            ))),
        }
    }

    /// The `k`-th argument of entity `id`, or an error naming both.
    pub fn arg<'a>(&self, id: u64, e: &'a Entity, k: usize) -> Result<&'a Value, IfcError> {
        e.args.get(k).ok_or_else(|| IfcError::BadEntity {
            entity: id,
            reason: format!("{} has no argument {}", e.name, k + 1),
        })
    }

    pub fn num(&self, id: u64, e: &Entity, k: usize) -> Result<f64, IfcError> {
        let value = self.arg(id, e, k)?;
        let number = match value {
            Value::Num(v) => Some(*v),
            Value::Typed(_, inner) => match inner.as_slice() {
                [Value::Num(v)] => Some(*v),
                _ => None,
            },
            _ => None,
        };
        number.ok_or_else(|| IfcError::BadEntity {
            entity: id,
            reason: format!("argument {} is {value:?}, not a number", k + 1),
        })
    }

    pub fn reference(&self, id: u64, e: &Entity, k: usize) -> Result<Option<u64>, IfcError> {
        match self.arg(id, e, k)? {
            Value::Ref(r) => Ok(Some(*r)),
            Value::Null => Ok(None),
            other => Err(IfcError::BadEntity {
                entity: id,
                reason: format!("argument {} is {other:?}, not a reference", k + 1),
            }),
        }
    }

    pub fn refs(&self, id: u64, e: &Entity, k: usize) -> Result<Vec<u64>, IfcError> {
        match self.arg(id, e, k)? {
            Value::List(items) => Ok(items
                .iter()
                .filter_map(|v| match v {
                    Value::Ref(r) => Some(*r),
                    _ => None,
                })
                .collect()),
            other => Err(IfcError::BadEntity {
                entity: id,
                reason: format!("argument {} is {other:?}, not a list", k + 1),
            }),
        }
    }

    fn text(e: &Entity, k: usize) -> Option<&str> {
        match e.args.get(k)? {
            Value::Str(s) => Some(s),
            Value::Typed(_, inner) => match inner.first()? {
                Value::Str(s) => Some(s),
                _ => None,
            },
            _ => None,
        }
    }

    /// The coordinates of an `IfcCartesianPoint` or the ratios of an `IfcDirection`, padded
    /// with zeros to three.
    fn triple(&self, id: u64) -> Result<[f64; 3], IfcError> {
        let e = self.get(id, &["IFCCARTESIANPOINT", "IFCDIRECTION"])?;
        let bad = |reason: &str| IfcError::BadEntity {
            entity: id,
            reason: reason.into(),
        };
        let Value::List(c) = self.arg(id, e, 0)? else {
            return Err(bad("coordinates are not a list"));
        };
        if !(1..=3).contains(&c.len()) {
            return Err(bad("coordinates are not a list of 1 to 3 numbers"));
        }
        let mut xyz = [0.0; 3];
        for (slot, v) in xyz.iter_mut().zip(c) {
            let Value::Num(v) = v else {
                return Err(bad("coordinate is not a number"));
            };
            *slot = *v;
        }
        Ok(xyz)
    }

    /// The optional `IfcDirection` in argument `k` of `e`.
    fn opt_direction(&self, id: u64, e: &Entity, k: usize) -> Result<Option<[f64; 3]>, IfcError> {
        match self.reference(id, e, k)? {
            Some(d) => {
                self.get(d, &["IFCDIRECTION"])?;
                self.triple(d).map(Some)
            }
            None => Ok(None),
        }
    }

    /// An `IfcAxis2Placement3D` or `IfcAxis2Placement2D` as a frame in its parent.
    fn axes(&self, axes: u64) -> Result<Frame, IfcError> {
        let e = self.get(axes, &["IFCAXIS2PLACEMENT3D", "IFCAXIS2PLACEMENT2D"])?;
        let point = self
            .reference(axes, e, 0)?
            .ok_or_else(|| IfcError::BadEntity {
                entity: axes,
                reason: "no location".into(),
            })?;
        self.get(point, &["IFCCARTESIANPOINT"])?;
        let at = self.triple(point)?;
        let frame = match e.name.as_str() {
            "IFCAXIS2PLACEMENT3D" => Frame::axis2_3d(
                at,
                self.opt_direction(axes, e, 1)?,
                self.opt_direction(axes, e, 2)?,
            ),
            _ => Frame::axis2_2d(
                [at[0], at[1]],
                self.opt_direction(axes, e, 1)?.map(|d| [d[0], d[1]]),
            ),
        };
        frame.ok_or_else(|| IfcError::BadEntity {
            entity: axes,
            reason: "axes are zero or parallel".into(),
        })
    }

    /// The optional placement in argument `k` of `e`, the identity when unset.
    fn opt_axes(&self, id: u64, e: &Entity, k: usize) -> Result<Frame, IfcError> {
        match self.reference(id, e, k)? {
            Some(axes) => self.axes(axes),
            None => Ok(Frame::IDENTITY),
        }
    }

    /// `site_from_local` of an `IfcLocalPlacement`: its `RelativePlacement` composed with
    /// every placement up its `PlacementRelTo` chain.
    fn placement(&self, mut placement: u64) -> Result<Frame, IfcError> {
        let mut chain = Vec::new();
        for _ in 0..MAX_PLACEMENT_DEPTH {
            let e = self.get(placement, &["IFCLOCALPLACEMENT"])?;
            chain.push(self.opt_axes(placement, e, 1)?);
            match self.reference(placement, e, 0)? {
                Some(parent) => placement = parent,
                None => {
                    let site = chain
                        .iter()
                        .rev()
                        .fold(Frame::IDENTITY, |site_from_parent, f| {
                            site_from_parent.compose(f)
                        });
                    return Ok(site);
                }
            }
        }
        Err(IfcError::BadEntity {
            entity: placement,
            reason: "placement chain too deep (a cycle?)".into(),
        })
    }

    /// The first `IfcExtrudedAreaSolid` of the `Body` representation of a product shape.
    fn body_solid(&self, shape: u64) -> Result<u64, IfcError> {
        let e = self.get(shape, &["IFCPRODUCTDEFINITIONSHAPE"])?;
        for rep in self.refs(shape, e, 2)? {
            let r = self.get(rep, &["IFCSHAPEREPRESENTATION"])?;
            if Self::text(r, 1) != Some("Body") {
                continue;
            }
            for item in self.refs(rep, r, 3)? {
                if self.get(item, &["IFCEXTRUDEDAREASOLID"]).is_ok() {
                    return Ok(item);
                }
            }
        }
        Err(IfcError::BadEntity {
            entity: shape,
            reason: "no Body representation with an IfcExtrudedAreaSolid".into(),
        })
    }

    /// The section of a rectangle or circle profile, in file units, and its `Position`.
    fn profile(&self, profile: u64) -> Result<(ColumnShape, Frame), IfcError> {
        let e = self.get(profile, &["IFCRECTANGLEPROFILEDEF", "IFCCIRCLEPROFILEDEF"])?;
        let shape = match e.name.as_str() {
            "IFCRECTANGLEPROFILEDEF" => ColumnShape::Rect {
                width_m: self.num(profile, e, 3)?,
                depth_m: self.num(profile, e, 4)?,
            },
            _ => ColumnShape::Round {
                diameter_m: 2.0 * self.num(profile, e, 3)?,
            },
        };
        Ok((shape, self.opt_axes(profile, e, 2)?))
    }

    fn column(&self, id: u64, e: &Entity, unit_m: f64) -> Result<IfcColumnSpec, IfcError> {
        let name = Self::text(e, 2)
            .or(Self::text(e, 7))
            .or(Self::text(e, 0))
            .unwrap_or_default();
        let missing = |what: &str| IfcError::BadEntity {
            entity: id,
            reason: format!("column has no {what}"),
        };
        let site_from_column = self.placement(
            self.reference(id, e, 5)?
                .ok_or_else(|| missing("placement"))?,
        )?;
        let solid_id = self.body_solid(
            self.reference(id, e, 6)?
                .ok_or_else(|| missing("representation"))?,
        )?;
        let solid = self.get(solid_id, &["IFCEXTRUDEDAREASOLID"])?;
        let site_from_solid = site_from_column.compose(&self.opt_axes(solid_id, solid, 1)?);
        let extruded = self
            .opt_direction(solid_id, solid, 2)?
            .unwrap_or([0.0, 0.0, 1.0]);
        let up =
            normalise(site_from_solid.direction(extruded)).ok_or_else(|| IfcError::BadEntity {
                entity: solid_id,
                reason: "extrusion direction is zero".into(),
            })?;
        let (shape, profile_frame) = self.profile(
            self.reference(solid_id, solid, 0)?
                .ok_or_else(|| missing("profile"))?,
        )?;
        let site_from_profile = site_from_solid.compose(&profile_frame);
        check_vertical(id, up, site_from_profile.z)?;
        let depth = self.num(solid_id, solid, 3)?;
        // A downward extrusion's base is at its end.
        let shift = if up[2] < 0.0 { depth } else { 0.0 };
        let base = [0, 1, 2].map(|k| site_from_profile.origin[k] + shift * up[k]);
        Ok(IfcColumnSpec {
            id: name.to_owned(),
            global_id: Self::text(e, 0).unwrap_or_default().to_owned(),
            shape: scaled(shape, unit_m),
            base_m: base.map(|v| v * unit_m),
            height_m: depth * up[2].abs() * unit_m,
            yaw_rad: yaw_rad(site_from_profile.x),
        })
    }
}

/// Refuses a column whose extrusion (`up`) or profile normal, in site coordinates, is more
/// than [`MAX_TILT_RAD`] from vertical.
fn check_vertical(column: u64, up: [f64; 3], normal: [f64; 3]) -> Result<(), IfcError> {
    for (what, direction) in [("extrusion", up), ("profile normal", normal)] {
        let tilt = tilt_rad(direction);
        if tilt > MAX_TILT_RAD {
            return Err(IfcError::BadEntity {
                entity: column,
                reason: format!(
                    "tilted column ({what} {:.2}° from vertical) not supported",
                    tilt.to_degrees()
                ),
            });
        }
    }
    Ok(())
}

/// `shape` with its sizes multiplied by `unit_m`.
fn scaled(shape: ColumnShape, unit_m: f64) -> ColumnShape {
    match shape {
        ColumnShape::Rect { width_m, depth_m } => ColumnShape::Rect {
            width_m: width_m * unit_m,
            depth_m: depth_m * unit_m,
        },
        ColumnShape::Round { diameter_m } => ColumnShape::Round {
            diameter_m: diameter_m * unit_m,
        },
    }
}

/// Reads every `IfcColumn` of an IFC (STEP) file, in entity order: id from Name (else Tag,
/// else GlobalId), its GlobalId, and the base, section, yaw and height from the full
/// placement chain and the `Body` extrusion of a rectangle or circle profile, in metres.
///
/// Each `IfcLocalPlacement` up the `PlacementRelTo` chain, the extrusion's `Position` and the
/// profile's `Position` are composed as rigid transforms (IFC's `IfcAxis2Placement3D` rules:
/// `Axis` default +Z, `RefDirection` default +X made orthogonal to it). The base is the profile
/// origin at the start of the extrusion (at its end for a downward extrusion); the height is
/// the vertical extent; the yaw is the heading of the profile's x axis (a rectangle's
/// `XDim`, the width). Lengths are converted with the project's length unit (any SI prefix,
/// or a conversion-based unit such as feet). An `ExtrudedDirection` left unset is +Z.
///
/// # Errors
/// [`IfcError::Syntax`] for malformed STEP text, [`IfcError::BadEntity`] for a column whose
/// placement or geometry cannot be followed, for a tilted column (extrusion or profile plane
/// more than 1° from vertical), and for a length unit that cannot be resolved.
pub fn read_ifc_columns(text: &str) -> Result<Vec<IfcColumnSpec>, IfcError> {
    let model = Model {
        entities: step::parse(text)?,
    };
    let unit_m = model.length_unit_m()?;
    model
        .entities
        .iter()
        .filter(|(_, e)| e.name == "IFCCOLUMN")
        .map(|(&id, e)| model.column(id, e, unit_m))
        .collect()
}
