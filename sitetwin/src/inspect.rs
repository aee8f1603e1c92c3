//! `sitetwin inspect <file> [--json]`: what a file holds and what is damaged in it, without
//! running the pipeline — what to run first on a file from the field.
//!
//! - a ROS 2 bag (an `.mcap` file, or a rosbag2 folder, with or without `metadata.yaml`): its
//!   profile, per topic the type, messages, bytes and time span, whether the file is closed (a
//!   summary and footer), and each damaged region (offset, bytes, what is wrong, what was lost);
//! - a point cloud (`.las`, `.laz`, `.ply`, `.pcd`): format, points read and declared, bounds in
//!   the file's coordinates, CRS and units, and the LAZ chunks lost;
//! - a design or BIM file (`.xml`/`.landxml` LandXML surfaces, `.ifc` columns).
//!
//! The bag is read once, linearly, as `sitetwin replay` reads it.

use anyhow::Context;
use serde_json::{json, Value};
use sitetwin_formats::ros2::{BagInspection, BagReader};
use std::path::{Path, PathBuf};

/// Arguments of `sitetwin inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The file: an `.mcap` bag or a rosbag2 folder, `.las`/`.laz`/`.ply`/`.pcd`, LandXML, IFC.
    pub file: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `sitetwin inspect`.
///
/// # Errors
/// A file that cannot be opened, is of no known kind, or is unreadable as a whole (the error
/// says where and why).
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
    let report = inspect(&args.file)?;
    if args.json {
        println!("{report}");
    } else {
        print!("{}", text(&report));
    }
    Ok(())
}

fn inspect(path: &Path) -> anyhow::Result<Value> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if path.is_dir() {
        return bag_folder(path);
    }
    match ext.as_str() {
        "mcap" => bag(path),
        "las" | "laz" | "ply" | "pcd" => cloud(path),
        "xml" | "landxml" => landxml(path),
        "ifc" => ifc(path),
        _ => anyhow::bail!(
            "{}: not a file inspect knows (.mcap or a rosbag2 folder, .las, .laz, .ply, .pcd, .xml, .ifc)",
            path.display()
        ),
    }
}

fn bag_folder(dir: &Path) -> anyhow::Result<Value> {
    let files = sitetwin_formats::ros2::mcap_files_in(dir)?;
    anyhow::ensure!(
        !files.is_empty(),
        "{}: a folder without an .mcap file (only MCAP storage is read)",
        dir.display()
    );
    let bags = files
        .iter()
        .map(|f| bag(f))
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(json!({
        "kind": "rosbag2 folder",
        "path": dir.display().to_string(),
        "metadata_yaml": dir.join("metadata.yaml").is_file(),
        "files": bags,
    }))
}

fn bag(path: &Path) -> anyhow::Result<Value> {
    let reader = BagReader::open(path)?;
    let inspection = reader
        .inspect()
        .with_context(|| format!("{}: not an MCAP file", path.display()))?;
    Ok(bag_json(path, &inspection))
}

fn bag_json(path: &Path, b: &BagInspection) -> Value {
    let topics: Vec<Value> = b
        .channels
        .iter()
        .map(|c| {
            let t = b.topics.get(&c.topic).cloned().unwrap_or_default();
            json!({
                "topic": c.topic,
                "type": c.type_name,
                "messages": t.messages,
                "bytes": t.bytes,
                "first_s": t.first_ns.map(|n| n as f64 * 1e-9),
                "last_s": t.last_ns.map(|n| n as f64 * 1e-9),
            })
        })
        .collect();
    let r = &b.read;
    let damage: Vec<Value> = r
        .damage
        .iter()
        .map(|d| {
            json!({
                "offset": d.offset,
                "bytes": d.bytes,
                "what": d.kind.to_string(),
                "messages_lost": d.messages,
                "salvaged": d.salvaged,
                "span_s": d.span_ns.map(|(a, b)| [a as f64 * 1e-9, b as f64 * 1e-9]),
            })
        })
        .collect();
    json!({
        "kind": "mcap",
        "path": path.display().to_string(),
        "profile": b.profile,
        "closed": r.complete,
        "messages": r.messages,
        "chunks": r.chunks,
        "span_s": r.span_ns.map(|(a, b)| [a as f64 * 1e-9, b as f64 * 1e-9]),
        "topics": topics,
        "damage": damage,
        "messages_lost": r.messages_lost(),
        "messages_lost_counted": r.loss_is_counted(),
        "bytes_lost": r.bytes_lost(),
        "summary": r.describe(),
    })
}

fn cloud(path: &Path) -> anyhow::Result<Value> {
    // The error names the file and the place.
    let l = sitetwin_formats::read_cloud(path)?;
    let bounds = l.cloud.bounds().map(|(lo, hi)| {
        let world = |p: [f32; 3]| [0, 1, 2].map(|k| l.origin[k] + f64::from(p[k]));
        [world(lo), world(hi)]
    });
    let damage = l.damage.as_ref().map(|d| {
        json!({
            "points_lost": d.points_lost,
            "chunks": d.chunk_count,
            "chunk_table_problem": d.chunk_table_problem,
            "lost_chunks": d.lost_chunks.iter().map(|c| json!({
                "chunk": c.chunk,
                "offset": c.offset,
                "first_point": c.first_point,
                "points": c.points,
                "reason": c.reason,
            })).collect::<Vec<_>>(),
        })
    });
    Ok(json!({
        "kind": format!("{:?}", l.format).to_ascii_lowercase(),
        "path": path.display().to_string(),
        "points": l.cloud.len(),
        "declared_points": l.source_point_count,
        "intensity": l.cloud.intensity.is_some(),
        "bounds": bounds,
        "units": l.units,
        "crs": l.crs.map(|c| c.chars().take(200).collect::<String>()),
        "damage": damage,
    }))
}

fn landxml(path: &Path) -> anyhow::Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let surfaces = sitetwin_formats::landxml::read_landxml(&text)
        .with_context(|| format!("{}: LandXML", path.display()))?;
    let list: Vec<Value> = surfaces
        .iter()
        .map(
            |s| json!({"name": s.name, "points": s.points_m.len(), "triangles": s.triangles.len()}),
        )
        .collect();
    Ok(json!({"kind": "landxml", "path": path.display().to_string(), "surfaces": list}))
}

fn ifc(path: &Path) -> anyhow::Result<Value> {
    let columns = sitetwin_formats::columns::read_columns_file(path)
        .with_context(|| format!("{}: IFC columns", path.display()))?;
    let list: Vec<Value> = columns
        .iter()
        .map(|c| json!({"id": c.id, "global_id": c.global_id, "base_m": c.base_m, "height_m": c.height_m}))
        .collect();
    Ok(json!({"kind": "ifc", "path": path.display().to_string(), "columns": list}))
}

/// The report as text.
fn text(v: &Value) -> String {
    let mut out = String::new();
    let s = |x: &Value| x.as_str().unwrap_or_default().to_string();
    match v["kind"].as_str().unwrap_or_default() {
        "rosbag2 folder" => {
            out.push_str(&format!(
                "{}: rosbag2 folder ({})\n",
                s(&v["path"]),
                if v["metadata_yaml"] == true {
                    "metadata.yaml present"
                } else {
                    "no metadata.yaml: its .mcap files are read directly"
                }
            ));
            for f in v["files"].as_array().into_iter().flatten() {
                out.push_str(&text(f));
            }
        }
        "mcap" => {
            let closed = if v["closed"] == true {
                "closed (summary and footer)"
            } else {
                "NOT closed: no summary or footer (cut short?)"
            };
            out.push_str(&format!(
                "{}: MCAP, profile {}, {closed}\n",
                s(&v["path"]),
                s(&v["profile"])
            ));
            for t in v["topics"].as_array().into_iter().flatten() {
                out.push_str(&format!(
                    "  {:<32} {:<36} {:>8} messages {:>12} bytes  {}–{} s\n",
                    s(&t["topic"]),
                    s(&t["type"]),
                    t["messages"],
                    t["bytes"],
                    t["first_s"]
                        .as_f64()
                        .map_or("-".into(), |x| format!("{x:.3}")),
                    t["last_s"]
                        .as_f64()
                        .map_or("-".into(), |x| format!("{x:.3}")),
                ));
            }
            out.push_str(&format!("  {}\n", s(&v["summary"])));
        }
        kind @ ("las" | "laz" | "ply" | "pcd") => {
            out.push_str(&format!(
                "{}: {}, {} points of {} declared, intensity: {}, units: {}\n  bounds: {}\n",
                s(&v["path"]),
                kind.to_ascii_uppercase(),
                v["points"],
                v["declared_points"],
                v["intensity"],
                v["units"].as_str().unwrap_or("unstated"),
                v["bounds"],
            ));
            if let Some(crs) = v["crs"].as_str() {
                out.push_str(&format!("  CRS: {crs}\n"));
            }
            match v["damage"].as_object() {
                None => out.push_str("  no damage found\n"),
                Some(d) => {
                    out.push_str(&format!("  DAMAGED: {} points lost\n", d["points_lost"]));
                    for c in d["lost_chunks"].as_array().into_iter().flatten() {
                        out.push_str(&format!(
                            "    chunk {} at byte {}: {} points lost: {}\n",
                            c["chunk"],
                            c["offset"],
                            c["points"],
                            s(&c["reason"])
                        ));
                    }
                    if let Some(p) = d["chunk_table_problem"].as_str() {
                        out.push_str(&format!("    chunk table: {p}\n"));
                    }
                }
            }
        }
        _ => out.push_str(&format!("{v:#}\n")),
    }
    out
}
