//! Tests of [`super::read_ifc_columns`] on hand-written STEP: this crate's writer, nested and
//! rotated placements, length units, and what is refused.

use super::{read_ifc_columns, write_ifc_columns, ColumnShape, IfcColumnSpec, IfcError};
use std::f64::consts::PI;

fn columns() -> Vec<IfcColumnSpec> {
    vec![
        IfcColumnSpec {
            id: "C1".into(),
            global_id: String::new(),
            shape: ColumnShape::Rect {
                width_m: 0.4,
                depth_m: 0.6,
            },
            base_m: [12.0, 5.5, 100.25],
            height_m: 3.2,
            yaw_rad: 0.0,
        },
        IfcColumnSpec {
            id: "Stütze 'B'".into(),
            global_id: "2O2Fr$t4X7Zf8NOew3FLOH".into(),
            shape: ColumnShape::Round { diameter_m: 0.45 },
            base_m: [-3.1, 1e-3, 99.0],
            height_m: 4.05,
            yaw_rad: -2.0,
        },
    ]
}

#[test]
fn written_columns_read_back_exactly() {
    let text = write_ifc_columns("Site & Co", &columns(), 1_700_000_000).expect("writes");
    let expected: Vec<_> = columns()
        .into_iter()
        .map(IfcColumnSpec::with_derived_global_id)
        .collect();
    assert_eq!(expected[1].global_id, "2O2Fr$t4X7Zf8NOew3FLOH");
    assert_eq!(read_ifc_columns(&text), Ok(expected));
    let none = write_ifc_columns("Empty", &[], 0).expect("writes");
    assert_eq!(read_ifc_columns(&none), Ok(vec![]));
}

#[test]
fn written_yaws_read_back_to_the_bit() {
    let specs: Vec<_> = (0..400)
        .map(|k| IfcColumnSpec {
            id: format!("Y{k}"),
            yaw_rad: PI - f64::from(k) * 0.015_707_963_267_9,
            ..columns()[0].clone()
        })
        .collect();
    let text = write_ifc_columns("Yaws", &specs, 0).expect("writes");
    let read = read_ifc_columns(&text).expect("reads");
    let yaws = |c: &[IfcColumnSpec]| c.iter().map(|c| c.yaw_rad).collect::<Vec<_>>();
    assert_eq!(yaws(&read), yaws(&specs));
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
    assert_eq!(
        (cols[0].id.as_str(), cols[0].global_id.as_str()),
        ("K7", "3xyz")
    );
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

/// A project in `unit` (entities #1–#9) with a site rotated 30° about z, a building offset
/// within it, a storey rotated −90° and one 400 × 600 column rotated 15° on it, its
/// extrusion raised 100 and its profile shifted 50 along its own x (lengths in millimetres
/// times `per_mm`). `extrusion` is the solid's `ExtrudedDirection`.
fn nested_project(unit: &str, per_mm: f64, extrusion: &str) -> String {
    let l = |v: f64| format!("{:?}", v * per_mm);
    let (c30, s30) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let (c15, s15) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
    format!(
        "ISO-10303-21;\nHEADER;ENDSEC;\nDATA;\n{unit}\n\
         #10=IFCPROJECT('0project0000000000000$',$,'P',$,$,$,$,$,#9);\n\
         #20=IFCCARTESIANPOINT(({},{},0.));#21=IFCDIRECTION(({c30:?},{s30:?},0.));\n\
         #22=IFCAXIS2PLACEMENT3D(#20,$,#21);#23=IFCLOCALPLACEMENT($,#22);\n\
         #24=IFCCARTESIANPOINT(({},0.,{}));#25=IFCAXIS2PLACEMENT3D(#24,$,$);#26=IFCLOCALPLACEMENT(#23,#25);\n\
         #27=IFCCARTESIANPOINT((0.,{},{}));#28=IFCDIRECTION((0.,-1.,0.));\n\
         #29=IFCAXIS2PLACEMENT3D(#27,#40,#28);#30=IFCLOCALPLACEMENT(#26,#29);\n\
         #31=IFCCARTESIANPOINT(({},{},0.));#32=IFCDIRECTION(({c15:?},{s15:?},0.));\n\
         #33=IFCAXIS2PLACEMENT3D(#31,$,#32);#34=IFCLOCALPLACEMENT(#30,#33);\n\
         #40=IFCDIRECTION((0.,0.,1.));#41=IFCCARTESIANPOINT((0.,0.,{}));\n\
         #42=IFCAXIS2PLACEMENT3D(#41,#40,$);#43=IFCDIRECTION({extrusion});\n\
         #44=IFCCARTESIANPOINT(({},0.));#45=IFCAXIS2PLACEMENT2D(#44,$);\n\
         #46=IFCRECTANGLEPROFILEDEF(.AREA.,$,#45,{},{});\n\
         #47=IFCEXTRUDEDAREASOLID(#46,#42,#43,{});\n\
         #48=IFCSHAPEREPRESENTATION($,'Body','SweptSolid',(#47));#49=IFCPRODUCTDEFINITIONSHAPE($,$,(#48));\n\
         #50=IFCCOLUMN('1column000000000000000',$,'CA1',$,$,#34,#49,'CA1',.COLUMN.);\n\
         ENDSEC;\nEND-ISO-10303-21;\n",
        l(100_000.0),
        l(50_000.0),
        l(20_000.0),
        l(1000.0),
        l(5000.0),
        l(3000.0),
        l(1000.0),
        l(2000.0),
        l(100.0),
        l(50.0),
        l(400.0),
        l(600.0),
        l(3000.0),
    )
}

/// The column of [`nested_project`], composed by hand: the site at (100, 50, 0) m turned 30°;
/// the building 20 m along the site's x and 1 m up; the storey 5 m along the building's y
/// (turned 30°: (−2.5, 4.330 127)) and 3 m up, turned to 30° − 90° = −60°; the column at
/// (1, 2) in the storey, i.e. (0.5 + 1.732 051, −0.866 025 + 1) m, turned to −45°; the
/// extrusion 0.1 m up; the profile 0.05 m along the column's x, (0.035 355, −0.035 355) m.
fn hand_computed(column: &IfcColumnSpec) {
    let (c30, s30) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let (c60, s60) = (60f64.to_radians().cos(), 60f64.to_radians().sin());
    let h = 0.05 * 0.5f64.sqrt();
    let x = 100.0 + 20.0 * c30 - 5.0 * s30 + (1.0 * c60 + 2.0 * s60) + h;
    let y = 50.0 + 20.0 * s30 + 5.0 * c30 + (2.0 * c60 - s60) - h;
    let expected = [x, y, 1.0 + 3.0 + 0.1];
    assert!(
        (0..3).all(|k| (column.base_m[k] - expected[k]).abs() < 1e-9),
        "{:?} vs {expected:?}",
        column.base_m
    );
    assert!((expected[0] - 117.087_914).abs() < 1e-6 && (expected[1] - 64.428_746).abs() < 1e-6);
    assert!(
        (column.yaw_rad - -PI / 4.0).abs() < 1e-12,
        "{}",
        column.yaw_rad
    );
    assert!((column.height_m - 3.0).abs() < 1e-12);
    let ColumnShape::Rect { width_m, depth_m } = column.shape else {
        panic!("{:?}", column.shape);
    };
    assert!((width_m - 0.4).abs() < 1e-12 && (depth_m - 0.6).abs() < 1e-12);
    assert_eq!(
        (column.id.as_str(), column.global_id.as_str()),
        ("CA1", "1column000000000000000")
    );
}

const MILLIMETRES: &str =
    "#1=IFCSIUNIT(*,.LENGTHUNIT.,.MILLI.,.METRE.);#9=IFCUNITASSIGNMENT((#1));";
const METRES: &str = "#1=IFCSIUNIT(*,.LENGTHUNIT.,$,.METRE.);#9=IFCUNITASSIGNMENT((#1));";
/// Feet through an `IfcConversionBasedUnit`; a stray millimetre unit outside the project's
/// assignment must not be used.
const FEET: &str = "#1=IFCSIUNIT(*,.LENGTHUNIT.,$,.METRE.);#2=IFCDIMENSIONALEXPONENTS(1,0,0,0,0,0,0);\n\
    #3=IFCMEASUREWITHUNIT(IFCLENGTHMEASURE(0.3048),#1);#4=IFCCONVERSIONBASEDUNIT(#2,.LENGTHUNIT.,'FOOT',#3);\n\
    #5=IFCSIUNIT(*,.LENGTHUNIT.,.MILLI.,.METRE.);#6=IFCSIUNIT(*,.PLANEANGLEUNIT.,$,.RADIAN.);\n\
    #9=IFCUNITASSIGNMENT((#6,#4));";

#[test]
fn nested_rotated_placements_in_millimetres_metres_and_feet() {
    for (unit, per_mm) in [(MILLIMETRES, 1.0), (METRES, 1e-3), (FEET, 1e-3 / 0.3048)] {
        let cols = read_ifc_columns(&nested_project(unit, per_mm, "(0.,0.,2.)")).expect("reads");
        assert_eq!(cols.len(), 1);
        hand_computed(&cols[0]);
    }
}

#[test]
fn ignoring_rotations_would_be_caught() {
    let cols = read_ifc_columns(&nested_project(MILLIMETRES, 1.0, "(0.,0.,1.)")).expect("reads");
    // Translations summed alone: (100 + 20 + 0 + 1 + 0.05, 50 + 0 + 5 + 2) m.
    assert!((cols[0].base_m[0] - 121.05).abs() > 1.0);
    hand_computed(&cols[0]);
}

#[test]
fn tilted_extrusions_are_refused() {
    // 0.1 in 1: 5.7° from vertical.
    let e = read_ifc_columns(&nested_project(MILLIMETRES, 1.0, "(0.,0.1,1.)"));
    let Err(IfcError::BadEntity { entity, reason }) = e else {
        panic!("{e:?}");
    };
    assert_eq!(entity, 50);
    assert!(
        reason.contains("tilted column") && reason.contains("not supported"),
        "{reason}"
    );
    // 0.01 in 1 is 0.57°: accepted, the height being the vertical extent.
    let cols = read_ifc_columns(&nested_project(MILLIMETRES, 1.0, "(0.,0.01,1.)")).expect("reads");
    assert!((cols[0].height_m - 3.0 / 1.0001f64.sqrt()).abs() < 1e-12);
    // Extruded downwards: the base is the lower end, the height still 3 m.
    let cols = read_ifc_columns(&nested_project(MILLIMETRES, 1.0, "(0.,0.,-1.)")).expect("reads");
    assert!((cols[0].base_m[2] - 1.1).abs() < 1e-12 && (cols[0].height_m - 3.0).abs() < 1e-12);
    // A unit that is not a length unit in metres is an error, not a silent metre.
    let bad = nested_project(MILLIMETRES, 1.0, "(0.,0.,1.)").replace(".METRE.", ".GRAM.");
    assert!(matches!(
        read_ifc_columns(&bad),
        Err(IfcError::BadEntity { entity: 1, .. })
    ));
}
