//! [`read_ifc_columns`]: the columns of an IFC file, followed from `IfcColumn` through its
//! placement and `Body` representation.

use super::step::{self, Entity, Value};
use super::{ColumnShape, IfcColumnSpec, IfcError};
use std::collections::BTreeMap;

/// Placement chains deeper than this are taken as a cycle.
const MAX_PLACEMENT_DEPTH: usize = 64;

struct Model {
    entities: BTreeMap<u64, Entity>,
}

impl Model {
    fn get(&self, id: u64, want: &[&str]) -> Result<&Entity, IfcError> {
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
    fn arg<'a>(&self, id: u64, e: &'a Entity, k: usize) -> Result<&'a Value, IfcError> {
        e.args.get(k).ok_or_else(|| IfcError::BadEntity {
            entity: id,
            reason: format!("{} has no argument {}", e.name, k + 1),
        })
    }

    fn num(&self, id: u64, e: &Entity, k: usize) -> Result<f64, IfcError> {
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

    fn reference(&self, id: u64, e: &Entity, k: usize) -> Result<Option<u64>, IfcError> {
        match self.arg(id, e, k)? {
            Value::Ref(r) => Ok(Some(*r)),
            Value::Null => Ok(None),
            other => Err(IfcError::BadEntity {
                entity: id,
                reason: format!("argument {} is {other:?}, not a reference", k + 1),
            }),
        }
    }

    fn refs(&self, id: u64, e: &Entity, k: usize) -> Result<Vec<u64>, IfcError> {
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

    /// The location of an `IfcAxis2Placement2D/3D`, padded with zeros to three coordinates.
    fn location(&self, axes: u64) -> Result<[f64; 3], IfcError> {
        let e = self.get(axes, &["IFCAXIS2PLACEMENT3D", "IFCAXIS2PLACEMENT2D"])?;
        let point_id = self
            .reference(axes, e, 0)?
            .ok_or_else(|| IfcError::BadEntity {
                entity: axes,
                reason: "no location".into(),
            })?;
        let point = self.get(point_id, &["IFCCARTESIANPOINT"])?;
        let mut xyz = [0.0; 3];
        match self.arg(point_id, point, 0)? {
            Value::List(c) if (1..=3).contains(&c.len()) => {
                for (slot, v) in xyz.iter_mut().zip(c) {
                    let Value::Num(v) = v else {
                        return Err(IfcError::BadEntity {
                            entity: point_id,
                            reason: "coordinate is not a number".into(),
                        });
                    };
                    *slot = *v;
                }
                Ok(xyz)
            }
            _ => Err(IfcError::BadEntity {
                entity: point_id,
                reason: "coordinates are not a list of 1 to 3 numbers".into(),
            }),
        }
    }

    /// The origin of a placement in world coordinates: the sum of the translations up its
    /// `PlacementRelTo` chain (rotations are not applied).
    fn origin(&self, mut placement: u64) -> Result<[f64; 3], IfcError> {
        let mut sum = [0.0; 3];
        for _ in 0..MAX_PLACEMENT_DEPTH {
            let e = self.get(placement, &["IFCLOCALPLACEMENT"])?;
            if let Some(axes) = self.reference(placement, e, 1)? {
                let at = self.location(axes)?;
                (0..3).for_each(|k| sum[k] += at[k]);
            }
            match self.reference(placement, e, 0)? {
                Some(parent) => placement = parent,
                None => return Ok(sum),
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

    fn column(&self, id: u64, e: &Entity, unit_m: f64) -> Result<IfcColumnSpec, IfcError> {
        let name = Self::text(e, 2)
            .or(Self::text(e, 7))
            .or(Self::text(e, 0))
            .unwrap_or_default();
        let missing = |what: &str| IfcError::BadEntity {
            entity: id,
            reason: format!("column has no {what}"),
        };
        let mut base = self.origin(
            self.reference(id, e, 5)?
                .ok_or_else(|| missing("placement"))?,
        )?;
        let solid_id = self.body_solid(
            self.reference(id, e, 6)?
                .ok_or_else(|| missing("representation"))?,
        )?;
        let solid = self.get(solid_id, &["IFCEXTRUDEDAREASOLID"])?;
        if let Some(axes) = self.reference(solid_id, solid, 1)? {
            let at = self.location(axes)?;
            (0..3).for_each(|k| base[k] += at[k]);
        }
        let height_m = self.num(solid_id, solid, 3)? * unit_m;
        let profile_id = self
            .reference(solid_id, solid, 0)?
            .ok_or_else(|| missing("profile"))?;
        let profile = self.get(
            profile_id,
            &["IFCRECTANGLEPROFILEDEF", "IFCCIRCLEPROFILEDEF"],
        )?;
        let shape = match profile.name.as_str() {
            "IFCRECTANGLEPROFILEDEF" => ColumnShape::Rect {
                width_m: self.num(profile_id, profile, 3)? * unit_m,
                depth_m: self.num(profile_id, profile, 4)? * unit_m,
            },
            _ => ColumnShape::Round {
                diameter_m: 2.0 * self.num(profile_id, profile, 3)? * unit_m,
            },
        };
        Ok(IfcColumnSpec {
            id: name.to_owned(),
            shape,
            base_m: base.map(|v| v * unit_m),
            height_m,
        })
    }
}

/// Metres per length unit: the first `IfcSIUnit` of type `.LENGTHUNIT.`, with its prefix.
fn length_unit_m(entities: &BTreeMap<u64, Entity>) -> f64 {
    let unit = entities.values().find(|e| {
        e.name == "IFCSIUNIT" && e.args.get(1) == Some(&Value::Enum("LENGTHUNIT".into()))
    });
    match unit.and_then(|u| u.args.get(2)) {
        Some(Value::Enum(p)) if p == "MILLI" => 1e-3,
        Some(Value::Enum(p)) if p == "CENTI" => 1e-2,
        Some(Value::Enum(p)) if p == "DECI" => 1e-1,
        Some(Value::Enum(p)) if p == "KILO" => 1e3,
        _ => 1.0,
    }
}

/// Reads every `IfcColumn` of an IFC (STEP) file, in entity order: id from Name (else Tag,
/// else GlobalId), base from the placement chain plus the extrusion's position, section and
/// height from the `Body` extrusion of a rectangle or circle profile, in metres (SI length
/// prefixes are applied). Other entities are ignored.
///
/// Rotations in placements are not applied and extrusions are taken as vertical: enough for
/// the files [`super::write_ifc_columns`] writes and for plain axis-aligned column exports.
///
/// # Errors
/// [`IfcError::Syntax`] for malformed STEP text, [`IfcError::BadEntity`] for a column whose
/// placement or geometry cannot be followed.
pub fn read_ifc_columns(text: &str) -> Result<Vec<IfcColumnSpec>, IfcError> {
    let model = Model {
        entities: step::parse(text)?,
    };
    let unit_m = length_unit_m(&model.entities);
    model
        .entities
        .iter()
        .filter(|(_, e)| e.name == "IFCCOLUMN")
        .map(|(&id, e)| model.column(id, e, unit_m))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ifc::write_ifc_columns;

    fn columns() -> Vec<IfcColumnSpec> {
        vec![
            IfcColumnSpec {
                id: "C1".into(),
                shape: ColumnShape::Rect {
                    width_m: 0.4,
                    depth_m: 0.6,
                },
                base_m: [12.0, 5.5, 100.25],
                height_m: 3.2,
            },
            IfcColumnSpec {
                id: "Stütze 'B'".into(),
                shape: ColumnShape::Round { diameter_m: 0.45 },
                base_m: [-3.1, 1e-3, 99.0],
                height_m: 4.05,
            },
        ]
    }

    #[test]
    fn written_columns_read_back_exactly() {
        let text = write_ifc_columns("Site & Co", &columns(), 1_700_000_000).expect("writes");
        assert_eq!(read_ifc_columns(&text), Ok(columns()));
        let none = write_ifc_columns("Empty", &[], 0).expect("writes");
        assert_eq!(read_ifc_columns(&none), Ok(vec![]));
    }

    #[test]
    fn other_exporters_millimetres_and_offsets_are_followed() {
        let text = "ISO-10303-21;\nHEADER;ENDSEC;\nDATA;\n#1=IFCSIUNIT(*,.LENGTHUNIT.,.MILLI.,.METRE.);\n\
            #2=IFCCARTESIANPOINT((1000.,2000.,0.));#3=IFCAXIS2PLACEMENT3D(#2,$,$);#4=IFCLOCALPLACEMENT($,#3);\n\
            #5=IFCCARTESIANPOINT((500.,0.,300.));#6=IFCAXIS2PLACEMENT3D(#5,$,$);#7=IFCLOCALPLACEMENT(#4,#6);\n\
            #8=IFCCARTESIANPOINT((0.,0.));#9=IFCAXIS2PLACEMENT2D(#8,$);#10=IFCCIRCLEPROFILEDEF(.AREA.,'D600',#9,300.);\n\
            #11=IFCEXTRUDEDAREASOLID(#10,$,$,IFCPOSITIVELENGTHMEASURE(3500.));\n\
            #12=IFCSHAPEREPRESENTATION($,'Axis','Curve3D',());#13=IFCSHAPEREPRESENTATION($,'Body','SweptSolid',(#11));\n\
            #14=IFCPRODUCTDEFINITIONSHAPE($,$,(#12,#13));#15=IFCWALL('w',$,$,$,$,$,$,$,$);\n\
            #16=IFCCOLUMN('3xyz',$,$,$,$,#7,#14,IFCIDENTIFIER('K7'),$);\nENDSEC;\nEND-ISO-10303-21;\n";
        let cols = read_ifc_columns(text).expect("reads");
        assert_eq!(cols.len(), 1);
        assert_eq!(cols[0].id, "K7");
        assert_eq!(cols[0].shape, ColumnShape::Round { diameter_m: 0.6 });
        assert_eq!((cols[0].base_m, cols[0].height_m), ([1.5, 2.0, 0.3], 3.5));
        let broken = text.replace("#7,#14", "#7,#99");
        let e = read_ifc_columns(&broken);
        assert!(
            matches!(e, Err(IfcError::BadEntity { entity: 99, .. })),
            "{e:?}"
        );
        let cycle = text.replace("IFCLOCALPLACEMENT($,#3)", "IFCLOCALPLACEMENT(#7,#3)");
        assert!(matches!(
            read_ifc_columns(&cycle),
            Err(IfcError::BadEntity { .. })
        ));
    }
}
