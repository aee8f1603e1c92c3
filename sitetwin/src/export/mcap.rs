//! `sitetwin export mcap --data <archive> [--site S] [--from T] [--to T] --out site.mcap`: an archive as
//! a scene Foxglove (or any MCAP reader with the `foxglove.*` protobuf schemas) plays back, with no
//! recording needed:
//!
//! - `/site/surface`: each `surface_cells` snapshot as a `foxglove.Grid` (`elevation`, Float32 m, NaN
//!   where the snapshot has no cell), frame `site`;
//! - `/site/cloud/<source>`: each archived frame of `site_cloud_points` as a `foxglove.PointCloud`
//!   (`x y z intensity`, Float32), frame `site`;
//! - `/tf`: each `machine_poses` row as a `foxglove.FrameTransform` from `site` to the source.
//!
//! Log times are the rows' capture times. Every table is read one part file at a time, so the export's
//! memory is bounded by a part, not by the archive.

use super::grid::SurfaceGrid;
use crate::archive::{check_root, parse_time, time_text};
use crate::scene::{self, log_time, SITE_FRAME};
use anyhow::{bail, Context as _};
use foxglove::messages::{FrameTransform, Grid, PointCloud};
use foxglove::{Channel, Context};
use sitetwin_analytics::archive::read::{self, FromBatch};
use sitetwin_analytics::archive::TableRows;
use sitetwin_analytics::tables::{
    CloudPointRow, PoseRow, SurfaceCellRow, MACHINE_POSES, SITE_CLOUD_POINTS, SURFACE_CELLS,
};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Arguments of `sitetwin export mcap`.
#[derive(Debug, clap::Args)]
pub struct McapArgs {
    /// The archive root (analytics' `out_dir`, the demo's `--out`).
    #[arg(long)]
    pub data: PathBuf,
    /// Site to export (needed when the archive holds more than one).
    #[arg(long)]
    pub site: Option<String>,
    /// Leave out rows before this RFC 3339 time.
    #[arg(long, value_parser = parse_time)]
    pub from: Option<i64>,
    /// Leave out rows after this RFC 3339 time.
    #[arg(long, value_parser = parse_time)]
    pub to: Option<i64>,
    /// Output file (`.mcap`).
    #[arg(long)]
    pub out: PathBuf,
}

/// Messages written per topic.
type Counts = BTreeMap<String, u64>;

/// The Foxglove context and its channels while the file is written.
struct Scene {
    ctx: Arc<Context>,
    surface: Channel<Grid>,
    tf: Channel<FrameTransform>,
    clouds: HashMap<Arc<str>, Channel<PointCloud>>,
    counts: Counts,
    window: (i64, i64),
}

impl Scene {
    fn new(window: (i64, i64)) -> Self {
        let ctx = Context::new();
        Self {
            surface: ctx.channel_builder("/site/surface").build(),
            tf: ctx.channel_builder("/tf").build(),
            ctx,
            clouds: HashMap::new(),
            counts: Counts::new(),
            window,
        }
    }

    fn keeps(&self, time_ns: i64) -> bool {
        (self.window.0..=self.window.1).contains(&time_ns)
    }

    fn count(&mut self, topic: &str) {
        *self.counts.entry(topic.to_string()).or_default() += 1;
    }

    fn pose(&mut self, row: &PoseRow) -> anyhow::Result<()> {
        let msg = frame_transform(row)?;
        self.tf.log_with_time(&msg, log_time(row.time_ns)?);
        self.count("/tf");
        Ok(())
    }

    fn cloud(&mut self, rows: &[CloudPointRow]) -> anyhow::Result<()> {
        let Some(first) = rows.first() else {
            return Ok(());
        };
        let msg = point_cloud(rows, first.time_ns)?;
        let channel = self
            .clouds
            .entry(Arc::clone(&first.source))
            .or_insert_with(|| {
                let topic = format!("/site/cloud/{}", first.source);
                self.ctx.channel_builder(topic).build()
            });
        channel.log_with_time(&msg, log_time(first.time_ns)?);
        let topic = channel.topic().to_string();
        self.count(&topic);
        Ok(())
    }

    fn grid(&mut self, grid: &SurfaceGrid, time_ns: i64) -> anyhow::Result<()> {
        let msg = grid_message(grid, time_ns)?;
        self.surface.log_with_time(&msg, log_time(time_ns)?);
        self.count("/site/surface");
        Ok(())
    }
}

/// A `machine_poses` row as the transform from the site frame to its source's frame.
fn frame_transform(row: &PoseRow) -> anyhow::Result<FrameTransform> {
    scene::frame_transform(&row.source, row.xyz_m, row.wxyz, row.time_ns)
}

/// One archived frame (rows of one time and source) as a packed `x y z intensity` Float32 cloud.
fn point_cloud(rows: &[CloudPointRow], time_ns: i64) -> anyhow::Result<PointCloud> {
    let points = rows
        .iter()
        .map(|r| (r.xyz_m.map(|v| v as f32), r.intensity));
    scene::point_cloud(points, time_ns)
}

/// A surface snapshot as a `foxglove.Grid`: the origin is the grid's south-west corner, row 0 the
/// southern row (the Grid's rows run along +y; [`SurfaceGrid`] holds them north to south).
fn grid_message(grid: &SurfaceGrid, time_ns: i64) -> anyhow::Result<Grid> {
    let south_first: Vec<f32> = grid
        .z_m
        .chunks(grid.cols.max(1))
        .rev()
        .flatten()
        .map(|&z| z as f32)
        .collect();
    let half = grid.cell_m / 2.0;
    let south_centre_m = grid.north_centre_m - (grid.rows.saturating_sub(1)) as f64 * grid.cell_m;
    scene::grid(
        [grid.west_centre_m - half, south_centre_m - half],
        grid.cell_m,
        grid.cols,
        &south_first,
        time_ns,
    )
}

/// The site to export: `site` when some scene table has it, else the only site the scene tables hold.
fn scene_site(root: &Path, site: Option<&str>) -> anyhow::Result<String> {
    let mut sites = std::collections::BTreeSet::new();
    for table in [
        SURFACE_CELLS.name,
        SITE_CLOUD_POINTS.name,
        MACHINE_POSES.name,
    ] {
        match read::sites(root, table) {
            Ok(s) => sites.extend(s),
            Err(read::ReadError::NoTable { .. }) => {}
            Err(e) => return Err(e.into()),
        }
    }
    let listed = sites.iter().cloned().collect::<Vec<_>>().join(", ");
    match (site, sites.len()) {
        (_, 0) => bail!(
            "{} holds none of {}, {} and {}: nothing to export (is it an analytics archive?)",
            root.display(),
            SURFACE_CELLS.name,
            SITE_CLOUD_POINTS.name,
            MACHINE_POSES.name
        ),
        (Some(s), _) if sites.contains(s) => Ok(s.to_string()),
        (Some(s), _) => bail!("{} has no site {s:?}; it has {listed}", root.display()),
        (None, 1) => Ok(sites.into_iter().next().unwrap_or_default()),
        (None, _) => bail!(
            "{} has sites {listed}; pick one with --site",
            root.display()
        ),
    }
}

/// The part files of `table` for `site`; none when the archive lacks the table or the site.
fn parts_of(root: &Path, table: &str, site: &str) -> anyhow::Result<Vec<read::PartFile>> {
    match read::list_parts(root, table, Some(site)) {
        Ok(parts) => Ok(parts),
        Err(read::ReadError::NoTable { .. } | read::ReadError::NoSite { .. }) => Ok(Vec::new()),
        Err(e) => Err(e.into()),
    }
}

/// Every row of one part file.
fn part_rows<R: FromBatch>(path: &Path) -> anyhow::Result<Vec<R>> {
    let mut rows = Vec::new();
    for batch in read::read_part(path, None)? {
        rows.extend(R::from_batch(&batch, path)?);
    }
    Ok(rows)
}

/// Writes the scene tables of `site` through `scene`.
fn write_tables(root: &Path, site: &str, scene: &mut Scene) -> anyhow::Result<()> {
    for part in parts_of(root, MACHINE_POSES.name, site)? {
        for row in part_rows::<PoseRow>(&part.path)? {
            if scene.keeps(row.time_ns) {
                scene.pose(&row)?;
            }
        }
    }
    for part in parts_of(root, SITE_CLOUD_POINTS.name, site)? {
        let rows: Vec<CloudPointRow> = part_rows(&part.path)?;
        let mut frames: BTreeMap<(i64, Arc<str>), Vec<CloudPointRow>> = BTreeMap::new();
        for row in rows.into_iter().filter(|r| scene.keeps(r.time_ns)) {
            frames
                .entry((row.time_ns, Arc::clone(&row.source)))
                .or_default()
                .push(row);
        }
        for frame in frames.values() {
            scene.cloud(frame)?;
        }
    }
    let parts = parts_of(root, SURFACE_CELLS.name, site)?;
    let mut cached: (Vec<PathBuf>, Vec<SurfaceCellRow>) = Default::default();
    for (time_ns, files) in read::times_in(&parts)? {
        if !scene.keeps(time_ns) {
            continue;
        }
        if cached.0 != files {
            let mut rows = Vec::new();
            for f in &files {
                rows.extend(part_rows::<SurfaceCellRow>(f)?);
            }
            cached = (files, rows);
        }
        let cells: Vec<[f64; 3]> = cached
            .1
            .iter()
            .filter(|r| r.time_ns() == time_ns && r.z_m.is_finite())
            .map(|r| [r.x_m, r.y_m, r.z_m])
            .collect();
        match SurfaceGrid::from_cells(&cells) {
            Ok(grid) => scene.grid(&grid, time_ns)?,
            Err(e) => tracing::warn!(
                time = time_text(time_ns),
                "surface snapshot left out: {e:#}"
            ),
        }
    }
    Ok(())
}

/// `export mcap`.
pub fn mcap(args: &McapArgs) -> anyhow::Result<()> {
    check_root(&args.data)?;
    let site = scene_site(&args.data, args.site.as_deref())?;
    let window = (args.from.unwrap_or(i64::MIN), args.to.unwrap_or(i64::MAX));
    if window.0 > window.1 {
        bail!("--from is after --to");
    }
    let tmp = super::temporary_beside(&args.out)?;
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut scene = Scene::new(window);
    let writer = scene
        .ctx
        .mcap_writer()
        .create(std::io::BufWriter::new(file))
        .context("starting the MCAP writer")?;
    let metadata = BTreeMap::from([
        ("site".to_string(), site.clone()),
        ("archive".to_string(), args.data.display().to_string()),
        ("frame".to_string(), SITE_FRAME.to_string()),
    ]);
    writer.write_metadata("sitetwin", metadata)?;
    let written = write_tables(&args.data, &site, &mut scene);
    let closed = writer.close().context("finishing the MCAP file");
    if let Err(e) = written.and(closed.map(drop)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e.context(format!("exporting site {site} of {}", args.data.display())));
    }
    std::fs::rename(&tmp, &args.out)
        .with_context(|| format!("renaming to {}", args.out.display()))?;
    let total: u64 = scene.counts.values().sum();
    if total == 0 {
        tracing::warn!("no rows in the chosen window: the file holds no messages");
    }
    println!("{}: {total} messages, site {site}", args.out.display());
    for (topic, n) in &scene.counts {
        println!("  {topic}: {n}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_message_puts_the_southern_row_first_at_the_south_west_corner() -> anyhow::Result<()> {
        // Two columns, two rows of 0.5 m: the north row is (1, 2), the south row (3, NaN).
        let cells = [[0.25, 0.75, 1.0], [0.75, 0.75, 2.0], [0.25, 0.25, 3.0]];
        let grid = SurfaceGrid::from_cells(&cells)?;
        let msg = grid_message(&grid, 1_000_000_123)?;
        let z: Vec<f32> = msg
            .data
            .chunks(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(z.len(), 4);
        assert_eq!(z[0], 3.0);
        assert!(z[1].is_nan());
        assert_eq!(z[2..], [1.0, 2.0]);
        let origin = msg.pose.and_then(|p| p.position).context("no origin")?;
        assert_eq!((origin.x, origin.y), (0.0, 0.0));
        assert_eq!(
            (msg.column_count, msg.row_stride, msg.cell_stride),
            (2, 8, 4)
        );
        assert_eq!(msg.timestamp.map(|t| t.total_nanos()), Some(1_000_000_123));
        Ok(())
    }

    #[test]
    fn a_cloud_packs_four_floats_a_point() -> anyhow::Result<()> {
        let row = |x: f64, i: f32| CloudPointRow {
            time_ns: 5,
            site: "s".into(),
            source: "ex1".into(),
            xyz_m: [x, 2.0, 3.0],
            intensity: i,
        };
        let msg = point_cloud(&[row(1.0, 9.0), row(-1.5, f32::NAN)], 5)?;
        assert_eq!(msg.data.len(), 32);
        assert_eq!(msg.data[16..20], (-1.5f32).to_le_bytes());
        assert_eq!(msg.data[0..4], 1.0f32.to_le_bytes());
        assert_eq!(msg.data[12..16], 9.0f32.to_le_bytes());
        assert_eq!(msg.fields.len(), 4);
        Ok(())
    }

    #[test]
    fn times_before_1970_are_refused_with_the_time() {
        let e = log_time(-1).map(drop).err().map(|e| e.to_string());
        assert!(e.is_some_and(|e| e.contains("before 1970")));
    }
}
