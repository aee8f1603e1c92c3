//! `docs/tables.md` holds every archived table's columns as rendered from the code: a change of a table is a
//! change of this file, made on purpose. `SITETWIN_UPDATE_DOCS=1 cargo test --test tables_doc` rewrites it.

use std::path::Path;

const BEGIN: &str =
    "<!-- tables:begin (rendered from analytics/src/tables; do not edit by hand) -->";
const END: &str = "<!-- tables:end -->";

#[test]
fn docs_tables_md_matches_the_schemas() -> Result<(), Box<dyn std::error::Error>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/tables.md");
    let doc = std::fs::read_to_string(&path)?;
    let mut rendered = String::new();
    for (table, empty) in sitetwin_analytics::tables::all()? {
        rendered.push('\n');
        rendered.push_str(&table.markdown(&empty));
    }
    let (Some(b), Some(e)) = (doc.find(BEGIN), doc.find(END)) else {
        return Err(format!("{} lacks the markers {BEGIN} … {END}", path.display()).into());
    };
    let current = &doc[b + BEGIN.len()..e];
    let wanted = format!("{rendered}\n");
    if current == wanted {
        return Ok(());
    }
    if std::env::var_os("SITETWIN_UPDATE_DOCS").is_some() {
        let updated = format!("{}{BEGIN}{wanted}{}", &doc[..b], &doc[e..]);
        std::fs::write(&path, updated)?;
        return Ok(());
    }
    Err(format!(
        "docs/tables.md is out of date with the table schemas; if the change is deliberate (and the \
         schema version was bumped), run SITETWIN_UPDATE_DOCS=1 cargo test --test tables_doc.\n\
         rendered:\n{wanted}"
    )
    .into())
}

#[test]
fn every_table_declares_units_in_field_metadata_and_its_version_in_file_metadata(
) -> Result<(), Box<dyn std::error::Error>> {
    for (table, empty) in sitetwin_analytics::tables::all()? {
        let schema = empty.schema();
        assert_eq!(
            schema.metadata().get("sitetwin.schema_version"),
            Some(&table.version.to_string())
        );
        for (field, column) in schema.fields().iter().zip(table.columns) {
            assert_eq!(field.name(), column.name);
            assert!(
                field.metadata().contains_key("description"),
                "{}",
                column.name
            );
            if column.name.ends_with("_m") || column.name.ends_with("_m2") {
                assert!(
                    field.metadata().contains_key("unit"),
                    "{}.{}",
                    table.name,
                    column.name
                );
            }
        }
    }
    Ok(())
}
