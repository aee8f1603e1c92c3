#![allow(clippy::unwrap_used)]

use super::*;
use crate::ifc::write_ifc_columns;

const HEADER: &str = "id,global_id,shape,x_m,y_m,z_m,width_m,depth_m,diameter_m,height_m,yaw_deg";

fn csv() -> String {
    format!(
        "{HEADER}\nC1,,rect,10,5,100.25,0.4,0.6,,3.2,15\n\
         R1,2O2Fr$t4X7Zf8NOew3FLOH,round,14,-5,100,,,0.5,3.5,\n\
         C2,,rect,1,2,3,0.3,0.5,,2.5,190\n"
    )
}

#[test]
fn csv_and_json_give_the_same_columns() {
    let from_csv = read_column_list(&csv(), ColumnListKind::Csv).unwrap();
    assert_eq!(from_csv.len(), 3);
    assert_eq!(from_csv[0].yaw_rad, 15f64.to_radians());
    assert_eq!(from_csv[0].global_id, from_csv[0].derived_global_id());
    assert_eq!(from_csv[1].global_id, "2O2Fr$t4X7Zf8NOew3FLOH");
    assert_eq!(from_csv[1].shape, ColumnShape::Round { diameter_m: 0.5 });
    assert_eq!(
        (from_csv[1].base_m, from_csv[1].yaw_rad),
        ([14.0, -5.0, 100.0], 0.0)
    );
    assert!((from_csv[2].yaw_rad - (-170f64).to_radians()).abs() < 1e-12);
    let json = r#"[
      {"id": "C1", "shape": "rect", "x_m": 10, "y_m": 5, "z_m": 100.25,
       "width_m": 0.4, "depth_m": 0.6, "height_m": 3.2, "yaw_deg": 15},
      {"id": "R1", "global_id": "2O2Fr$t4X7Zf8NOew3FLOH", "shape": "round", "x_m": 14,
       "y_m": -5, "z_m": 100, "diameter_m": 0.5, "width_m": null, "height_m": 3.5},
      {"id": "C2", "shape": "rect", "x_m": 1, "y_m": 2, "z_m": 3, "width_m": "0.3",
       "depth_m": 0.5, "height_m": 2.5, "yaw_deg": 190}
    ]"#;
    assert_eq!(
        read_column_list(json, ColumnListKind::Json).unwrap(),
        from_csv
    );
    // The IFC writer and reader keep them.
    let ifc = write_ifc_columns("L", &from_csv, 0).unwrap();
    assert_eq!(read_ifc_columns(&ifc).unwrap(), from_csv);
}

#[test]
fn bad_rows_name_their_line_and_field() {
    let line_field = |text: &str, kind| match read_column_list(text, kind) {
        Err(ColumnListError::BadValue { line, field, .. })
        | Err(ColumnListError::Missing { line, field }) => (line, field),
        other => panic!("{other:?}"),
    };
    let bad = csv().replace("0.5,3.5", "0.5,-3.5");
    assert_eq!(
        line_field(&bad, ColumnListKind::Csv),
        (3, "height_m".into())
    );
    let bad = csv().replace("round", "square");
    assert_eq!(line_field(&bad, ColumnListKind::Csv), (3, "shape".into()));
    let bad = csv().replace(",0.3,0.5,", ",0.3,,");
    assert_eq!(line_field(&bad, ColumnListKind::Csv), (4, "depth_m".into()));
    let bad = csv().replace("C2", "C1");
    assert_eq!(line_field(&bad, ColumnListKind::Csv), (4, "id".into()));
    let bad = csv().replace("2O2Fr$t4X7Zf8NOew3FLOH", "not-a-guid");
    assert_eq!(
        line_field(&bad, ColumnListKind::Csv),
        (3, "global_id".into())
    );
    let bad = csv().replace(",5,100.25", ",north,100.25");
    assert_eq!(line_field(&bad, ColumnListKind::Csv), (2, "y_m".into()));
    let json = "[\n{\"id\": \"A\", \"shape\": \"round\", \"x_m\": 1, \"y_m\": 2, \"z_m\": 3,\n \"diameter_m\": 0.5, \"height_m\": 3},\n\n {\"id\": \"B\", \"shape\": \"round\"}]";
    assert_eq!(
        line_field(json, ColumnListKind::Json),
        (5, "diameter_m".into())
    );
    let e = read_column_list("[1, 2", ColumnListKind::Json);
    assert!(
        matches!(e, Err(ColumnListError::Syntax { line: 1, .. })),
        "{e:?}"
    );
    let e = read_column_list("[\n 7\n]", ColumnListKind::Json);
    assert!(
        matches!(e, Err(ColumnListError::Syntax { line: 2, .. })),
        "{e:?}"
    );
}

#[test]
fn files_are_read_by_extension() {
    let dir = tempfile::tempdir().unwrap();
    let specs = read_column_list(&csv(), ColumnListKind::Csv).unwrap();
    let paths = ["cols.CSV", "cols.ifc"].map(|n| dir.path().join(n));
    std::fs::write(&paths[0], csv()).unwrap();
    std::fs::write(&paths[1], write_ifc_columns("F", &specs, 0).unwrap()).unwrap();
    for p in &paths {
        assert_eq!(read_columns_file(p).unwrap(), specs, "{}", p.display());
    }
    assert!(matches!(
        read_columns_file(Path::new("cols.txt")),
        Err(ColumnListError::UnknownExtension { .. })
    ));
    assert!(matches!(
        read_columns_file(&dir.path().join("missing.json")),
        Err(ColumnListError::Io { .. })
    ));
    assert_eq!(
        (
            wrap_rad(std::f64::consts::PI),
            wrap_rad(-std::f64::consts::PI)
        ),
        (std::f64::consts::PI, std::f64::consts::PI)
    );
}
