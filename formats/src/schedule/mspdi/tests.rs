use super::*;

const H: i64 = 3_600_000_000_000;
/// 2026-01-03T00:00:00Z.
const JAN3: i64 = 1_767_398_400_000_000_000;
const GUID: &str = "2O2Fr$t4X7Zf8NOew3FLOH";

/// An MSPDI export as Project 2019 writes it (trimmed): the project summary task, a summary
/// phase, a task linked by an extended attribute (Text1, FieldID 188743731) with a planned
/// height in Number1 (188743767), one linked by the name convention, one with a GlobalId in its
/// name, an unlinked task, and assignments whose Start/Finish must not be taken for tasks'.
fn sample() -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8" standalone="yes"?>
<Project xmlns="http://schemas.microsoft.com/project">
  <SaveVersion>14</SaveVersion>
  <Name>Block A columns.xml</Name>
  <StartDate>2026-01-03T08:00:00</StartDate>
  <ExtendedAttributes>
    <ExtendedAttribute><FieldID>188743731</FieldID><FieldName>Text1</FieldName><Alias>IFC GlobalId</Alias></ExtendedAttribute>
    <ExtendedAttribute><FieldID>188743767</FieldID><FieldName>Number1</FieldName><Alias>Top m</Alias></ExtendedAttribute>
  </ExtendedAttributes>
  <Tasks>
    <Task><UID>0</UID><ID>0</ID><Name>Block A columns</Name><Summary>1</Summary>
      <Start>2026-01-03T08:00:00</Start><Finish>2026-01-09T17:00:00</Finish></Task>
    <Task><UID>1</UID><ID>1</ID><Name>Level 1</Name><OutlineLevel>1</OutlineLevel><Summary>1</Summary>
      <Start>2026-01-03T08:00:00</Start><Finish>2026-01-09T17:00:00</Finish></Task>
    <Task><UID>2</UID><ID>2</ID><Name>Pour lift 1 &amp; cure</Name><Summary>0</Summary>
      <Start>2026-01-03T08:00:00</Start><Finish>2026-01-03T16:00:00</Finish>
      <Baseline><Number>0</Number><Start>2025-12-01T08:00:00</Start></Baseline>
      <ExtendedAttribute><FieldID>188743731</FieldID><Value>{GUID}</Value></ExtendedAttribute>
      <ExtendedAttribute><FieldID>188743767</FieldID><Value>1.2</Value></ExtendedAttribute>
    </Task>
    <Task><UID>7</UID><ID>3</ID><Name>Column CA1 lift 2</Name><Summary>0</Summary>
      <Start>2026-01-05T08:00:00+01:00</Start><Finish>2026-01-05T16:00:00+01:00</Finish></Task>
    <Task><UID>8</UID><ID>4</ID><Name>Pour column CA2 [3xNy$zQbT5YhR0mVgWc8LK]</Name>
      <Start>2026-01-06T08:00:00</Start><Finish>2026-01-06T12:00:00</Finish></Task>
    <Task><UID>9</UID><ID>5</ID><Name>Site cleaning</Name>
      <Start>2026-01-07T08:00:00</Start><Finish>2026-01-07T12:00:00</Finish></Task>
  </Tasks>
  <Assignments>
    <Assignment><UID>1</UID><TaskUID>2</TaskUID><Start>2026-02-01T08:00:00</Start><Finish>2026-02-01T09:00:00</Finish></Assignment>
  </Assignments>
</Project>
"#
    )
}

fn options() -> MsProjectOptions {
    MsProjectOptions {
        element_field_id: None,
        height_field_id: Some("188743767".into()),
    }
}

#[test]
fn linked_tasks_are_read_and_others_skipped() {
    let plan = read_ms_project_xml(&sample(), &options()).expect("reads");
    let got: Vec<_> = plan
        .iter()
        .map(|a| {
            let span_h = (
                (a.planned_start_ns - JAN3) / H,
                (a.planned_finish_ns - JAN3) / H,
            );
            (
                a.activity_id.as_str(),
                a.element.as_str(),
                span_h,
                a.planned_height_m,
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            ("2", GUID, (8, 16), Some(1.2)),
            ("7", "CA1", (55, 63), None),
            ("8", "3xNy$zQbT5YhR0mVgWc8LK", (80, 84), None),
        ]
    );
    assert_eq!(plan[0].name, "Pour lift 1 & cure");
    // The default options: no planned height, the same links.
    let plain = super::super::read_schedule(&sample(), super::super::ScheduleKind::MsProjectXml)
        .expect("reads");
    assert_eq!(plain.len(), 3);
    assert_eq!(plain[0].planned_height_m, None);
}

#[test]
fn a_configured_field_links_by_tag() {
    let text = sample().replace(
        "<Name>Site cleaning</Name>",
        "<Name>Site cleaning</Name><ExtendedAttribute><FieldID>188743734</FieldID><Value>CB9</Value></ExtendedAttribute>",
    );
    let options = MsProjectOptions {
        element_field_id: Some("188743734".into()),
        height_field_id: None,
    };
    let plan = read_ms_project_xml(&text, &options).expect("reads");
    let elements: Vec<_> = plan.iter().map(|a| a.element.as_str()).collect();
    // Task 2's GlobalId is in another field: with nothing in 188743734 and no tag in its
    // name, it is not linked.
    assert_eq!(elements, ["CA1", "3xNy$zQbT5YhR0mVgWc8LK", "CB9"]);
}

#[test]
fn bad_tasks_and_documents_are_named() {
    let text = sample().replace(
        "<Finish>2026-01-05T16:00:00+01:00</Finish>",
        "<Finish>soon</Finish>",
    );
    let e = read_ms_project_xml(&text, &options());
    let Err(ScheduleError::BadTask {
        task,
        uid,
        line,
        reason,
    }) = e
    else {
        panic!("{e:?}");
    };
    assert_eq!((task, uid.as_str(), line), (4, "7", 22));
    assert!(reason.contains("Finish"), "{reason}");
    let text = sample().replace("<Value>1.2</Value>", "<Value>tall</Value>");
    assert!(matches!(
        read_ms_project_xml(&text, &options()),
        Err(ScheduleError::BadTask { task: 3, .. })
    ));
    let text = sample().replace("</Tasks>", "</Task>");
    assert!(matches!(
        read_ms_project_xml(&text, &options()),
        Err(ScheduleError::Syntax { .. })
    ));
    assert!(
        matches!(
            read_ms_project_xml("<LandXML/>", &options()),
            Err(ScheduleError::Syntax { line: 1, .. })
        ) || read_ms_project_xml("<LandXML/>", &options()).is_ok_and(|p| p.is_empty())
    );
    assert!(matches!(
        read_ms_project_xml("<LandXML><Tasks/></LandXML>", &options()),
        Err(ScheduleError::Syntax { line: 1, .. })
    ));
}
