//! IFC4 concrete columns: a writer BIM tools open, and a reader for what it writes.
//!
//! Concepts:
//! - An [`IfcColumnSpec`] is one vertical column: an id and GlobalId, a rectangular or round
//!   section turned by a yaw about site `z`, the centre of its base in site metres (`x` east,
//!   `y` north, `z` up) and its height.
//! - [`write_ifc_columns`] writes an ISO 10303-21 file, schema `IFC4`: a project in metres with a
//!   3D `Model` context and `Body` subcontext, site → building → storey (`IfcRelAggregates`),
//!   and every column (`IfcColumn`, `.COLUMN.`) contained in the storey, placed at its base
//!   and turned by its yaw, with a `Body`/`SweptSolid` representation: a profile extruded up
//!   by the height.
//! - A column's GlobalId is its own when given, else the 22-character IFC base-64 of a 128-bit
//!   FNV-1a hash of the id (see [`ifc_global_id`]), so the same input always gives the same
//!   bytes and a column keeps its GlobalId from one export to the next.
//! - [`read_ifc_columns`] reads columns from any IFC file whose columns are extruded rectangle
//!   or circle profiles: the whole `IfcLocalPlacement` chain, the extrusion's and the profile's
//!   positions are composed as rigid transforms (rotations included), and lengths converted
//!   from the project's unit (SI with any prefix, or conversion-based such as feet). Reading
//!   the writer's output gives back the same specs, with the GlobalId filled in.
//!
//! ```
//! use sitetwin_formats::ifc::{read_ifc_columns, write_ifc_columns, ColumnShape, IfcColumnSpec};
//!
//! let c1 = IfcColumnSpec {
//!     id: "C1".into(),
//!     global_id: String::new(), // derived from the id
//!     shape: ColumnShape::Rect { width_m: 0.4, depth_m: 0.6 },
//!     base_m: [12.0, 5.5, 100.25],
//!     height_m: 3.2,
//!     yaw_rad: 0.5,
//! };
//! let text = write_ifc_columns("Block A", &[c1.clone()], 0)?;
//! assert!(text.contains("FILE_SCHEMA(('IFC4'));"));
//! assert_eq!(read_ifc_columns(&text)?, vec![c1.with_derived_global_id()]);
//! # Ok::<(), sitetwin_formats::ifc::IfcError>(())
//! ```

mod frame;
mod read;
#[cfg(test)]
mod read_tests;
mod step;
mod units;

pub use read::read_ifc_columns;

use std::collections::HashSet;
use std::fmt::Write as _;

/// A column's cross-section, centred on its axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ColumnShape {
    /// A rectangle, `width_m` along the section's `x` axis (site `x`, east, at zero yaw),
    /// `depth_m` along its `y` axis.
    Rect {
        /// Extent along `x`, metres.
        width_m: f64,
        /// Extent along `y`, metres.
        depth_m: f64,
    },
    /// A circle.
    Round {
        /// Diameter, metres.
        diameter_m: f64,
    },
}

/// One vertical concrete column.
#[derive(Debug, Clone, PartialEq)]
pub struct IfcColumnSpec {
    /// The column's id on the drawings, e.g. `"C-12"`: written as Name and Tag, and hashed
    /// into its GlobalId when `global_id` is empty.
    pub id: String,
    /// The IFC GlobalId (22 characters of IFC base-64), or empty for the one derived from
    /// `id` ([`IfcColumnSpec::derived_global_id`]). The reader always fills it in.
    pub global_id: String,
    /// The cross-section.
    pub shape: ColumnShape,
    /// Centre of the base, site metres.
    pub base_m: [f64; 3],
    /// Height above the base, metres.
    pub height_m: f64,
    /// Rotation of the section about site `z`: the heading of its `x` axis (a rectangle's
    /// width) from site `x` towards site `y`, radians in (−π, π].
    pub yaw_rad: f64,
}

impl IfcColumnSpec {
    /// The GlobalId [`write_ifc_columns`] gives this column when `global_id` is empty.
    pub fn derived_global_id(&self) -> String {
        ifc_global_id(&format!("column:{}", self.id))
    }

    /// The GlobalId the writer uses: `global_id`, or the derived one when it is empty.
    pub fn effective_global_id(&self) -> String {
        match self.global_id.is_empty() {
            true => self.derived_global_id(),
            false => self.global_id.clone(),
        }
    }

    /// This spec with `global_id` filled in as the writer fills it, i.e. as reading the
    /// writer's output returns it.
    pub fn with_derived_global_id(mut self) -> Self {
        self.global_id = self.effective_global_id();
        self
    }
}

/// What is wrong with columns given to the writer or with an IFC file being read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IfcError {
    /// Two columns share an id (their GlobalIds would collide).
    #[error("column id `{id}` is used twice")]
    DuplicateId {
        /// The id.
        id: String,
    },
    /// A column with a non-positive or non-finite size, or a non-finite base.
    #[error("column `{id}`: {reason}")]
    InvalidColumn {
        /// The id.
        id: String,
        /// What is wrong.
        reason: String,
    },
    /// The STEP text is malformed.
    #[error("IFC line {line}: {reason}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// What the parser expected.
        reason: String,
    },
    /// An entity a column needs is missing or is not what it should be.
    #[error("IFC #{entity}: {reason}")]
    BadEntity {
        /// The entity instance id.
        entity: u64,
        /// What is wrong.
        reason: String,
    },
}

const GUID_CHARS: &[u8; 64] = b"0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_$";

/// The IFC GlobalId of a 128-bit value: 22 base-64 digits, most significant first (the first
/// digit holds the top 2 bits), as `ifcopenshell.guid.compress` encodes a UUID.
pub fn ifc_guid(value: u128) -> String {
    (0..22)
        .rev()
        .map(|k| char::from(GUID_CHARS[((value >> (6 * k)) & 63) as usize]))
        .collect()
}

/// Whether `text` is a valid IFC GlobalId: 22 characters of IFC base-64
/// (`0-9A-Za-z_$`), the first at most `3` (the top digit holds 2 bits).
pub fn is_ifc_guid(text: &str) -> bool {
    let b = text.as_bytes();
    b.len() == 22 && b[0] <= b'3' && b.iter().all(|c| GUID_CHARS.contains(c))
}

/// A deterministic GlobalId for `seed`: [`ifc_guid`] of the 128-bit FNV-1a hash of
/// `"sitetwin-ifc:" + seed`, hashed once more over its own 16 bytes so that seeds differing
/// only in their last character (`C1`, `C2`) differ in every digit.
pub fn ifc_global_id(seed: &str) -> String {
    const OFFSET: u128 = 0x6c62_272e_07bb_0142_62b8_2175_6295_c58d;
    const PRIME: u128 = 0x0000_0000_0100_0000_0000_0000_0000_013b;
    let fnv = |bytes: &mut dyn Iterator<Item = u8>| {
        bytes.fold(OFFSET, |h, b| (h ^ u128::from(b)).wrapping_mul(PRIME))
    };
    let first = fnv(&mut "sitetwin-ifc:".bytes().chain(seed.bytes()));
    ifc_guid(fnv(&mut first.to_le_bytes().into_iter()))
}

fn check(columns: &[IfcColumnSpec]) -> Result<(), IfcError> {
    let (mut seen, mut seen_guid) = (HashSet::new(), HashSet::new());
    for c in columns {
        let bad = |reason: &str| IfcError::InvalidColumn {
            id: c.id.clone(),
            reason: reason.into(),
        };
        if !seen.insert(c.id.as_str()) {
            return Err(IfcError::DuplicateId { id: c.id.clone() });
        }
        let sizes = match c.shape {
            ColumnShape::Rect { width_m, depth_m } => vec![width_m, depth_m, c.height_m],
            ColumnShape::Round { diameter_m } => vec![diameter_m, c.height_m],
        };
        if !sizes.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(bad("sizes and height must be positive and finite"));
        }
        if !c.base_m.iter().all(|v| v.is_finite()) {
            return Err(bad("base must be finite"));
        }
        let pi = std::f64::consts::PI;
        if !(c.yaw_rad > -pi && c.yaw_rad <= pi) {
            return Err(bad("yaw must be in (−π, π] radians"));
        }
        if !c.global_id.is_empty() && !is_ifc_guid(&c.global_id) {
            return Err(bad(&format!(
                "GlobalId `{}` is not 22 characters of IFC base-64",
                c.global_id
            )));
        }
        if !seen_guid.insert(c.effective_global_id()) {
            return Err(bad("GlobalId is used twice"));
        }
    }
    Ok(())
}

/// Appends numbered entity instances.
struct Data {
    out: String,
    next: u64,
}

impl Data {
    /// Writes `#n=TEXT;` and returns `n`.
    fn add(&mut self, text: &str) -> u64 {
        let id = self.next;
        self.next += 1;
        let _ = writeln!(self.out, "#{id}={text};");
        id
    }
}

/// Writes `columns` as an IFC4 file for project `project`, its header stamped `written_utc_s`
/// (seconds since the Unix epoch).
///
/// # Errors
/// [`IfcError::DuplicateId`] and [`IfcError::InvalidColumn`] for bad input.
pub fn write_ifc_columns(
    project: &str,
    columns: &[IfcColumnSpec],
    written_utc_s: i64,
) -> Result<String, IfcError> {
    check(columns)?;
    let (date, time) = crate::utc::date_time(written_utc_s);
    let s = step::string;
    let gid = |role: &str| s(&ifc_global_id(&format!("{role}:{project}")));
    let mut out = format!(
        "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('ViewDefinition [ReferenceView]'),'2;1');\n\
         FILE_NAME({},'{date}T{time}',(''),(''),'sitetwin-formats {}','sitetwin','');\n\
         FILE_SCHEMA(('IFC4'));\nENDSEC;\nDATA;\n",
        s(&format!("{project}.ifc")),
        env!("CARGO_PKG_VERSION")
    );
    let mut d = Data {
        out: String::new(),
        next: 1,
    };
    let units = [
        d.add("IFCSIUNIT(*,.LENGTHUNIT.,$,.METRE.)"),
        d.add("IFCSIUNIT(*,.AREAUNIT.,$,.SQUARE_METRE.)"),
        d.add("IFCSIUNIT(*,.VOLUMEUNIT.,$,.CUBIC_METRE.)"),
        d.add("IFCSIUNIT(*,.PLANEANGLEUNIT.,$,.RADIAN.)"),
    ];
    let units = d.add(&format!("IFCUNITASSIGNMENT(({}))", refs(&units)));
    let origin = d.add("IFCCARTESIANPOINT((0.,0.,0.))");
    let up = d.add("IFCDIRECTION((0.,0.,1.))");
    let east = d.add("IFCDIRECTION((1.,0.,0.))");
    let world = d.add(&format!("IFCAXIS2PLACEMENT3D(#{origin},#{up},#{east})"));
    let model = d.add(&format!(
        "IFCGEOMETRICREPRESENTATIONCONTEXT($,'Model',3,1.E-05,#{world},$)"
    ));
    let body = d.add(&format!(
        "IFCGEOMETRICREPRESENTATIONSUBCONTEXT('Body','Model',*,*,*,*,#{model},$,.MODEL_VIEW.,$)"
    ));
    let proj = d.add(&format!(
        "IFCPROJECT({},$,{},$,$,$,$,(#{model}),#{units})",
        gid("project"),
        s(project)
    ));
    let site_at = d.add(&format!("IFCLOCALPLACEMENT($,#{world})"));
    let site = d.add(&format!(
        "IFCSITE({},$,'Site',$,$,#{site_at},$,$,.ELEMENT.,$,$,$,$,$)",
        gid("site")
    ));
    let building_at = d.add(&format!("IFCLOCALPLACEMENT(#{site_at},#{world})"));
    let building = d.add(&format!(
        "IFCBUILDING({},$,'Building',$,$,#{building_at},$,$,.ELEMENT.,$,$,$)",
        gid("building")
    ));
    let storey_at = d.add(&format!("IFCLOCALPLACEMENT(#{building_at},#{world})"));
    let storey = d.add(&format!(
        "IFCBUILDINGSTOREY({},$,'Storey',$,$,#{storey_at},$,$,.ELEMENT.,0.)",
        gid("storey")
    ));
    for (role, parent, child) in [
        ("project-site", proj, site),
        ("site-building", site, building),
        ("building-storey", building, storey),
    ] {
        d.add(&format!(
            "IFCRELAGGREGATES({},$,$,$,#{parent},(#{child}))",
            gid(role)
        ));
    }
    let origin_2d = d.add("IFCCARTESIANPOINT((0.,0.))");
    let profile_at = d.add(&format!("IFCAXIS2PLACEMENT2D(#{origin_2d},$)"));
    let mut placed = Vec::with_capacity(columns.len());
    for c in columns {
        let [x, y, z] = c.base_m.map(step::real);
        let base = d.add(&format!("IFCCARTESIANPOINT(({x},{y},{z}))"));
        let axes = match c.yaw_rad == 0.0 {
            true => d.add(&format!("IFCAXIS2PLACEMENT3D(#{base},$,$)")),
            false => {
                let [cos, sin] = ref_direction(c.yaw_rad).map(step::real);
                let heading = d.add(&format!("IFCDIRECTION(({cos},{sin},0.))"));
                d.add(&format!("IFCAXIS2PLACEMENT3D(#{base},$,#{heading})"))
            }
        };
        let at = d.add(&format!("IFCLOCALPLACEMENT(#{storey_at},#{axes})"));
        let profile = match c.shape {
            ColumnShape::Rect { width_m, depth_m } => d.add(&format!(
                "IFCRECTANGLEPROFILEDEF(.AREA.,$,#{profile_at},{},{})",
                step::real(width_m),
                step::real(depth_m)
            )),
            ColumnShape::Round { diameter_m } => d.add(&format!(
                "IFCCIRCLEPROFILEDEF(.AREA.,$,#{profile_at},{})",
                step::real(diameter_m / 2.0)
            )),
        };
        let h = step::real(c.height_m);
        let solid = d.add(&format!(
            "IFCEXTRUDEDAREASOLID(#{profile},#{world},#{up},{h})"
        ));
        let rep = d.add(&format!(
            "IFCSHAPEREPRESENTATION(#{body},'Body','SweptSolid',(#{solid}))"
        ));
        let shape = d.add(&format!("IFCPRODUCTDEFINITIONSHAPE($,$,(#{rep}))"));
        let (guid, name) = (s(&c.effective_global_id()), s(&c.id));
        placed.push(d.add(&format!(
            "IFCCOLUMN({guid},$,{name},$,$,#{at},#{shape},{name},.COLUMN.)"
        )));
    }
    if !placed.is_empty() {
        d.add(&format!(
            "IFCRELCONTAINEDINSPATIALSTRUCTURE({},$,$,$,({}),#{storey})",
            gid("storey-contents"),
            refs(&placed)
        ));
    }
    out.push_str(&d.out);
    out.push_str("ENDSEC;\nEND-ISO-10303-21;\n");
    Ok(out)
}

/// The placement `RefDirection` `(cos, sin)` of `yaw_rad`, its last bits nudged (by at most a
/// few ulps) so that the reader's heading of it is `yaw_rad` exactly.
fn ref_direction(yaw_rad: f64) -> [f64; 2] {
    let (sin, cos) = yaw_rad.sin_cos();
    let nudge = |v: f64, k: i64| f64::from_bits(v.to_bits().wrapping_add_signed(k));
    let steps = [0, 1, -1, 2, -2, 3, -3];
    let read = |c: f64, s: f64| {
        frame::Frame::axis2_3d([0.0; 3], None, Some([c, s, 0.0])).map(|f| frame::yaw_rad(f.x))
    };
    for ks in steps {
        for kc in steps {
            let (c, s) = (nudge(cos, kc), nudge(sin, ks));
            if read(c, s) == Some(yaw_rad) {
                return [c, s];
            }
        }
    }
    [cos, sin]
}

/// `#1,#2,#3`.
fn refs(ids: &[u64]) -> String {
    ids.iter()
        .map(|i| format!("#{i}"))
        .collect::<Vec<_>>()
        .join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guid_encoding_matches_ifcopenshell_compress() {
        // ifcopenshell.guid.compress(h) for h = 32 hex digits.
        assert_eq!(ifc_guid(0), "0000000000000000000000");
        assert_eq!(ifc_guid(u128::MAX), "3$$$$$$$$$$$$$$$$$$$$$");
        assert_eq!(
            ifc_guid(0x0123_4567_89ab_cdef_fedc_ba98_7654_3210),
            "018qLdYQlDx$xSkfXsL38G"
        );
        let id = ifc_global_id("column:C1");
        assert_eq!((id.len(), id.as_bytes()[0] <= b'3'), (22, true));
        assert_ne!(id, ifc_global_id("column:C2"));
    }

    #[test]
    fn same_input_same_bytes_and_bad_input_refused() {
        let c = |id: &str, shape| IfcColumnSpec {
            id: id.into(),
            global_id: String::new(),
            shape,
            base_m: [1.0, 2.0, 3.0],
            height_m: 3.0,
            yaw_rad: 0.0,
        };
        let cols = [
            c("A1", ColumnShape::Round { diameter_m: 0.5 }),
            c(
                "A2",
                ColumnShape::Rect {
                    width_m: 0.3,
                    depth_m: 0.3,
                },
            ),
        ];
        let a = write_ifc_columns("P", &cols, 1_700_000_000).expect("writes");
        assert_eq!(
            a,
            write_ifc_columns("P", &cols, 1_700_000_000).expect("writes")
        );
        assert!(a.contains("IFCCIRCLEPROFILEDEF(.AREA.,$,#23,0.25)"), "{a}");
        assert!(a.contains("IFCRELCONTAINEDINSPATIALSTRUCTURE("));
        assert_eq!(a.matches("IFCCOLUMN(").count(), 2);
        let dup = [cols[0].clone(), cols[0].clone()];
        assert!(matches!(
            write_ifc_columns("P", &dup, 0),
            Err(IfcError::DuplicateId { .. })
        ));
        let flat = [c(
            "B",
            ColumnShape::Rect {
                width_m: 0.0,
                depth_m: 0.3,
            },
        )];
        assert!(matches!(
            write_ifc_columns("P", &flat, 0),
            Err(IfcError::InvalidColumn { .. })
        ));
        let named = |global_id: &str, yaw_rad| IfcColumnSpec {
            global_id: global_id.into(),
            yaw_rad,
            ..cols[0].clone()
        };
        for bad in [
            named("2O2Fr$t4X7Zf8NOew3FLO", 0.0),  // 21 characters
            named("2O2Fr$t4X7Zf8NOew3FLO!", 0.0), // not base-64
            named("4O2Fr$t4X7Zf8NOew3FLOH", 0.0), // first digit above 3
            named("", 4.0),
            named("", f64::NAN),
        ] {
            let e = write_ifc_columns("P", std::slice::from_ref(&bad), 0);
            assert!(matches!(e, Err(IfcError::InvalidColumn { .. })), "{bad:?}");
        }
        let same_guid = [named(&cols[1].derived_global_id(), 0.0), cols[1].clone()];
        assert!(matches!(
            write_ifc_columns("P", &same_guid, 0),
            Err(IfcError::InvalidColumn { .. })
        ));
        let turned = write_ifc_columns("P", &[named("", 0.5)], 0).expect("writes");
        assert!(
            turned.contains("IFCDIRECTION((0.8775825618903728,0.479425538604203"),
            "{turned}"
        );
    }
}
