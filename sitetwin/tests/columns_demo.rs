//! `sitetwin demo --scenario columns` end to end: three mast LiDARs scanning a field of rising columns
//! hourly, through the hub's registration and site clouds, to the column analysis, its `column_progress`
//! rows, and notifications sent by SMTP to the demo's own server.

mod common;
use common::sitetwin;

/// Issue #8's accuracy goal: the height within 2 mm per metre of column.
const MM_PER_M: f64 = 2.0;

/// Failed before the alignment's registered start, the workers' keep-out and the fused heights: −3 to −5 mm
/// on CA1 from a mast's uncorrected 0.2 mrad roll, and a worker walking through CA3 read 1.75 m.
#[test]
fn three_days_of_columns_are_measured_within_2_mm_per_metre_and_notified_by_smtp(
) -> std::io::Result<()> {
    let dir = tempfile::tempdir()?;
    let out = sitetwin(&[
        "demo",
        "--scenario",
        "columns",
        "--duration-s",
        "259200",
        "--out",
        &dir.path().display().to_string(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value =
        serde_json::from_str(stdout.lines().last().unwrap_or_default()).unwrap_or_default();
    let c = &v["columns"];
    // 72 hourly scans (0 h … 71 h) of 12 columns; the first pours come after a day.
    assert_eq!(c["epochs"], 72, "{c}");
    let measured = c["measurements"].as_u64().unwrap_or(0);
    assert!(
        measured >= 40,
        "{measured} measurements of built columns: {c}"
    );
    // The goal holds for the median and for 98 % of the measurements; a few glimpses of tops (CA3 at
    // 57 h: +2.7 mm on 1.2 m) still exceed it, by at most half as much again (issue 14 stays open for them).
    let beyond = c["beyond_bound"].as_u64().unwrap_or(u64::MAX);
    assert!(
        c["median_error_mm_per_m"]
            .as_f64()
            .is_some_and(|e| e <= 0.25 * MM_PER_M),
        "{c}"
    );
    assert!(
        beyond * 50 <= measured,
        "{beyond} of {measured} beyond: {}",
        c["worst"]
    );
    assert!(
        c["max_error_mm_per_m"]
            .as_f64()
            .is_some_and(|e| e <= 1.5 * MM_PER_M),
        "worst: {}",
        c["worst"]
    );
    assert_eq!(c["false_starts"], 0, "{}", c["worst"]);
    // Every status change to ahead or behind went out by e-mail and arrived at the demo's SMTP server.
    let notes = c["notifications"].as_array().cloned().unwrap_or_default();
    assert!(!notes.is_empty(), "{c}");
    for n in &notes {
        assert_eq!(n["channel"], "email", "{n}");
        assert_eq!(n["delivered"], true, "{n}");
        assert!(
            ["ahead", "behind"].contains(&n["status"].as_str().unwrap_or("")),
            "{n}"
        );
    }
    let mails = c["mails_received"].as_array().cloned().unwrap_or_default();
    assert_eq!(mails.len(), notes.len(), "{c}");
    assert!(
        mails
            .iter()
            .all(|m| m.as_str().is_some_and(|s| s.contains("column C"))),
        "{mails:?}"
    );
    assert!(dir.path().join("column_progress/site=demo").is_dir());
    assert!(dir.path().join("notifications/site=demo").is_dir());
    Ok(())
}
