//! `sitetwin import-cloud <file> --site <site.toml> --source <name> --stamp <RFC3339>`: one point-cloud file
//! (LAS, LAZ, PLY or PCD — a daily photogrammetry export, a laser scan) into a running site.
//!
//! The file goes out as ONE frame of edge source `<name>` through the edge agent's store-and-forward (so the
//! hub acknowledges it), stamped with `--stamp` and posed with `site_from_sensor` = `--site-from-file`
//! (default the identity: the export is georeferenced to the site frame). The hub fuses it like any edge
//! frame and re-publishes it as a site cloud, which analytics' column analysis takes when `<name>` is in the
//! site file's `[columns] sources` (or that list is empty). The command exits 0 once the hub acknowledged the
//! frame, and fails when no hub answered within `--timeout-s`.

use crate::{config, services::ServiceArgs};
use anyhow::Context;
use sitetwin_bus::Bus;
use sitetwin_edge_agent::{
    EdgeAgent, EdgeConfig, EdgeReport, FilesSitePose, InputConfig, InputKind, PoseMode,
};
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::sync::watch;

/// Arguments of `sitetwin import-cloud`.
#[derive(Debug, clap::Args)]
pub struct ImportCloudArgs {
    /// The point-cloud file: LAS, LAZ, PLY or PCD, its points in the site frame (or placed by
    /// --site-from-file).
    pub file: PathBuf,
    /// The site file: its optional top-level `site` key is the site id the services run under (default: the
    /// edge config's, `demo`); its `[columns] sources`, when not empty, must list --source.
    #[arg(long)]
    pub site: PathBuf,
    /// The edge source the file is published as, e.g. `photo`.
    #[arg(long)]
    pub source: String,
    /// Capture time of the file, RFC 3339 (e.g. 2026-03-02T17:30:00Z; no offset: UTC).
    #[arg(long)]
    pub stamp: String,
    /// The file's frame on the site, "x_m,y_m,z_m,yaw_deg" (default 0,0,0,0: already in the site frame).
    #[arg(long)]
    pub site_from_file: Option<String>,
    /// Fail when the hub has not acknowledged the frame within this long, s.
    #[arg(long, default_value_t = 60.0)]
    pub timeout_s: f64,
    /// Edge config (codec, queue, `[zenoh]`; see deploy/edge.toml) and --connect, as `sitetwin edge` takes.
    #[command(flatten)]
    pub common: ServiceArgs,
}

/// The part of the site file the import reads; other keys are ignored.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(default)]
struct ImportSite {
    /// Site id of the running services (their configs' `site`).
    site: Option<String>,
    /// `[columns]`, for its `sources`.
    columns: Option<ColumnSources>,
}

/// `[columns] sources`.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(default)]
struct ColumnSources {
    sources: Vec<String>,
}

impl ImportSite {
    fn read(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("--site: reading {}", path.display()))?;
        toml::from_str(&text).with_context(|| format!("--site: parsing {}", path.display()))
    }
}

/// Parses `--site-from-file "x_m,y_m,z_m,yaw_deg"`.
fn parse_site_from_file(text: &str) -> anyhow::Result<FilesSitePose> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| {
            format!("--site-from-file {text:?}: not four numbers x_m,y_m,z_m,yaw_deg")
        })?;
    let [x_m, y_m, z_m, yaw_deg] = values[..] else {
        anyhow::bail!("--site-from-file {text:?}: want four numbers x_m,y_m,z_m,yaw_deg");
    };
    let pose = FilesSitePose {
        x_m,
        y_m,
        z_m,
        yaw_deg,
    };
    anyhow::ensure!(pose.is_finite(), "--site-from-file {text:?}: not finite");
    Ok(pose)
}

/// Checks the file reads as a point cloud (the agent would only count a bad file) and returns its points.
fn check_file(path: &Path) -> anyhow::Result<usize> {
    anyhow::ensure!(path.is_file(), "{}: no such file", path.display());
    anyhow::ensure!(
        sitetwin_formats::Format::from_path(path).is_some(),
        "{}: not a .las, .laz, .ply or .pcd file",
        path.display()
    );
    // The error names the file.
    let loaded = sitetwin_formats::read_cloud(path)?;
    if let Some(damage) = &loaded.damage {
        tracing::warn!(
            "{}: damaged, {} points of {} lost in {} corrupt chunks; importing the rest",
            path.display(),
            damage.points_lost,
            loaded.source_point_count,
            damage.lost_chunks.len()
        );
    }
    anyhow::ensure!(
        !loaded.cloud.is_empty(),
        "{}: holds no points",
        path.display()
    );
    Ok(loaded.cloud.len())
}

/// The edge config of the import: `base` (from --config) with the file as its only input frame.
fn import_config(
    mut cfg: EdgeConfig,
    args: &ImportCloudArgs,
    site: &ImportSite,
    stamp_ns: i64,
    pose: FilesSitePose,
) -> EdgeConfig {
    if let Some(id) = &site.site {
        cfg.site.clone_from(id);
    }
    cfg.source.clone_from(&args.source);
    cfg.input = InputConfig {
        kind: InputKind::Files,
        path: args.file.clone(),
        files_start_unix_ns: stamp_ns,
        files_site_pose: Some(pose),
        ..InputConfig::default()
    };
    // The file is in the site frame, so the codec's grid is the site's: at the edges' 1 cm every horizontal
    // face would land on a grid plane (the third-party LAZ epoch's tops all read on x.xx0 m of site z,
    // 3 mm low). 1 mm.
    cfg.codec.resolution_m = cfg.codec.resolution_m.min(0.001);
    // The pose is the file's own: no EKF, no de-skew.
    cfg.pose.mode = PoseMode::Truth;
    // The file is the site, not one sensor's view: no range window.
    cfg.filter.min_range_m = 0.0;
    cfg.filter.max_range_m = f64::INFINITY;
    cfg.speed_factor = 0.0;
    cfg.queue.frames_are_critical = true;
    cfg.wait_for_subscribers_s = args.timeout_s;
    cfg.queue.drain_timeout_s = args.timeout_s;
    cfg
}

/// Publishes the file and waits for the hub's acknowledgement.
pub async fn run(args: ImportCloudArgs) -> anyhow::Result<()> {
    let stamp_ns = sitetwin_formats::utc::parse_datetime_ns(&args.stamp)
        .with_context(|| format!("--stamp {:?}", args.stamp))?;
    anyhow::ensure!(
        args.timeout_s.is_finite() && args.timeout_s > 0.0,
        "--timeout-s must be positive, got {}",
        args.timeout_s
    );
    let pose = match &args.site_from_file {
        Some(text) => parse_site_from_file(text)?,
        None => FilesSitePose::default(),
    };
    let site = ImportSite::read(&args.site)?;
    let listed = site.columns.as_ref().map(|c| &c.sources);
    if let Some(sources) = listed.filter(|s| !s.is_empty() && !s.contains(&args.source)) {
        anyhow::bail!(
            "--source {}: {} lists [columns] sources = {sources:?}, so the column analysis would ignore it",
            args.source,
            args.site.display()
        );
    }
    let points = check_file(&args.file)?;
    let mut base: EdgeConfig = config::load(args.common.config.as_deref())?;
    args.common.apply(&mut base.zenoh);
    let cfg = import_config(base, &args, &site, stamp_ns, pose);
    cfg.validate().context("import-cloud's edge config")?;
    let (site_id, endpoints) = (cfg.site.clone(), cfg.zenoh.connect.join(", "));
    let bus = Bus::open(&cfg.zenoh)
        .await
        .with_context(|| format!("joining site {site_id} over Zenoh at {endpoints}"))?;
    let report = send(cfg, bus.clone(), &args, &site_id, &endpoints).await;
    bus.close().await?;
    let report = report?;
    anyhow::ensure!(
        report.frames == 1,
        "{}: {} frames sent, not 1 (input errors: {})",
        args.file.display(),
        report.frames,
        report.input_errors
    );
    println!(
        "import-cloud: {} ({points} points, {} after filtering) as source {} of site {site_id} at {}: acknowledged by the hub in {:.1} s",
        args.file.display(),
        report.points,
        args.source,
        args.stamp,
        report.wall_s
    );
    Ok(())
}

/// Runs the agent until the hub acknowledged the frame, or `--timeout-s` passed.
async fn send(
    cfg: EdgeConfig,
    bus: Bus,
    args: &ImportCloudArgs,
    site_id: &str,
    endpoints: &str,
) -> anyhow::Result<EdgeReport> {
    let (_stop, stop_rx) = watch::channel(false);
    let agent = EdgeAgent::new(cfg, bus).run(stop_rx);
    match tokio::time::timeout(Duration::from_secs_f64(args.timeout_s), agent).await {
        Ok(report) => report.with_context(|| format!("sending {}", args.file.display())),
        Err(_) => anyhow::bail!(
            "no hub of site {site_id} acknowledged {} within --timeout-s {} s (is a hub running, \
             reachable at {endpoints}?)",
            args.file.display(),
            args.timeout_s
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn site_from_file_takes_four_numbers() -> anyhow::Result<()> {
        let pose = parse_site_from_file("1, 2.5,-3,90")?;
        assert_eq!(
            (pose.x_m, pose.y_m, pose.z_m, pose.yaw_deg),
            (1.0, 2.5, -3.0, 90.0)
        );
        for bad in ["1,2,3", "1,2,3,x", "1,2,3,4,5", "1,2,3,inf"] {
            let err = parse_site_from_file(bad).expect_err(bad);
            assert!(format!("{err:#}").contains("--site-from-file"), "{err:#}");
        }
        Ok(())
    }

    #[test]
    fn the_site_file_gives_the_site_id_and_column_sources() -> anyhow::Result<()> {
        let site: ImportSite = toml::from_str(
            "site = \"tower\"\nscenario = \"x\"\n[columns]\nifc = \"m.ifc\"\nsources = [\"photo\"]\n",
        )?;
        assert_eq!(site.site.as_deref(), Some("tower"));
        assert_eq!(site.columns.map(|c| c.sources), Some(vec!["photo".into()]));
        Ok(())
    }
}
