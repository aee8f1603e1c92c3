//! `index.html`: the four pictures and a table of each design's final numbers.

use super::data::{CellSnapshot, DesignSeries};
use crate::archive::time_text;
use std::fmt::Write as _;

/// The pictures in page order: file name and what it shows.
pub const PICTURES: [(&str, &str); 4] = [
    (
        "productivity.png",
        "Grading productivity per update interval, m²/s ([Molaei] Fig 12)",
    ),
    (
        "graded_area.png",
        "Aggregate graded area against the design area ([Molaei] Fig 13)",
    ),
    (
        "status_map.png",
        "Status of the design points at four times ([Molaei] Fig 14)",
    ),
    (
        "cut_fill.png",
        "Cut/fill (actual − design) at the last snapshot",
    ),
];

/// `text` with the HTML special characters escaped.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number for the table, `–` when not finite.
fn num(v: f64, decimals: usize) -> String {
    match v.is_finite() {
        true => format!("{v:.decimals$}"),
        false => "–".into(),
    }
}

/// The loading pictures in page order.
pub const LOADING_PICTURES: [(&str, &str); 2] = [
    (
        "truck_volumes.png",
        "Loaded volume per truck over time, rated volume dashed ([OPERA] §2.3.3)",
    ),
    (
        "pit_map.png",
        "The pit's lowest-point height map before and after ([OPERA] §2.3.2)",
    ),
];

/// The page for `site`: the grading section when there are designs, then `sections` (HTML: the loads and
/// column tables), then `pictures`.
pub fn index_html(
    site: &str,
    designs: &[DesignSeries],
    last: Option<&CellSnapshot>,
    sections: &str,
    pictures: &[(&str, &str)],
) -> String {
    let site = escape(site);
    let mut page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>sitetwin grading report: {site}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 2em; color: #222; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.3em 0.7em; }}\n\
         td.n {{ text-align: right; font-variant-numeric: tabular-nums; }}\n\
         img {{ max-width: 100%; border: 1px solid #ddd; }}\n</style>\n</head>\n<body>\n\
         <h1>{title}, site {site}</h1>\n",
        title = if designs.is_empty() {
            "Site report"
        } else {
            "Grading report"
        }
    );
    if designs.is_empty() {
        page.push_str(sections);
        push_pictures(&mut page, pictures);
        return page;
    }
    let end = designs.iter().filter_map(|d| d.time_ns.last()).max();
    if let Some(&end) = end {
        let _ = writeln!(
            page,
            "<p>Final numbers at {} (last <code>grading_productivity</code> interval).</p>",
            time_text(end)
        );
    }
    page.push_str(
        "<table>\n<tr><th>design</th><th>graded area (m²)</th><th>design area (m²)</th>\
         <th>complete (%)</th><th>cut remaining (m³)</th><th>fill remaining (m³)</th></tr>\n",
    );
    for d in designs {
        let graded = d.graded_area_m2.last().copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            page,
            "<tr><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            escape(&d.design_id),
            num(graded, 2),
            num(d.design_area_m2, 2),
            num(d.percent_complete, 1),
            num(d.cut_remaining_m3, 3),
            num(d.fill_remaining_m3, 3)
        );
    }
    page.push_str("</table>\n");
    if let Some(snap) = last {
        let count = |s: &str| snap.cells.iter().filter(|c| c.status == s).count();
        let _ = writeln!(
            page,
            "<p>Design points at the last snapshot ({}): {} valid, {} invalid, {} stale, {} unobserved.</p>",
            time_text(snap.time_ns),
            count("valid"),
            count("invalid"),
            count("stale"),
            count("unobserved")
        );
    }
    page.push_str(sections);
    push_pictures(&mut page, pictures);
    page
}

fn push_pictures(page: &mut String, pictures: &[(&str, &str)]) {
    for (file, caption) in pictures {
        let caption = escape(caption);
        let _ = writeln!(
            page,
            "<figure>\n<a href=\"{file}\"><img src=\"{file}\" alt=\"{caption}\"></a>\n\
             <figcaption>{caption}</figcaption>\n</figure>"
        );
    }
    page.push_str("</body>\n</html>\n");
}
