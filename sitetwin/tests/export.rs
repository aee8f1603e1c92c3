//! `sitetwin export surface` as a user runs it, on an archive written by the analytics archive writer:
//! two sites, two snapshots of a holey 0.25 m grid with centres at `(i + ½)·cell` on both sides of the
//! origin (as analytics computes them). XYZ and LandXML are read back with `sitetwin_formats`; the
//! GeoTIFF with rasterio (GDAL) by `tests/python/check_geotiff.py`, against the Parquet rows through
//! pyarrow, in the test venv (`scripts/test` installs it).

mod common;
use common::sitetwin;
use sitetwin_analytics::archive::Archive;
use sitetwin_analytics::tables::SurfaceCellRow;
use std::path::Path;
use std::process::Output;

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// 2026-01-01T00:00:00Z.
const T0_NS: i64 = 1_767_225_600_000_000_000;
const CELL_M: f64 = 0.25;
/// The snapshots: 00:01:00 and 00:02:00.
const SNAPSHOTS_S: [i64; 2] = [60, 120];

/// The cells of the snapshot at `t_s`: a 24 × 16 block from (-3 m, -2 m) with a hole and a ragged
/// edge, heights that differ per snapshot.
fn snapshot(t_s: i64) -> Vec<SurfaceCellRow> {
    let mut rows = Vec::new();
    for j in -8..8 {
        for i in -12..12 {
            let hole = (-2..2).contains(&i) && (0..3).contains(&j);
            let ragged = i > 8 && j < -5 + i % 3;
            if hole || ragged {
                continue;
            }
            let (x, y) = ((f64::from(i) + 0.5) * CELL_M, (f64::from(j) + 0.5) * CELL_M);
            rows.push(SurfaceCellRow {
                time_ns: T0_NS + t_s * 1_000_000_000,
                x_m: x,
                y_m: y,
                z_m: 100.0 + 0.1 * x - 0.05 * y + 0.001 * (t_s as f64) + 1e-7 * f64::from(i * j),
                sigma_m: 0.01,
                points: 5,
                last_observed_ns: T0_NS + t_s * 1_000_000_000 - 1,
            });
        }
    }
    rows
}

fn write_archive(root: &Path) -> TestResult {
    let mut north = Archive::open(root, "north")?;
    for t in SNAPSHOTS_S {
        north.write(&snapshot(t))?;
    }
    Archive::open(root, "south")?.write(&snapshot(30))?;
    Ok(())
}

fn export(root: &Path, extra: &[&str], format: &str, out: &Path) -> Output {
    let (root, out) = (root.display().to_string(), out.display().to_string());
    let args = [
        "export", "surface", "--data", &root, "--format", format, "--out", &out,
    ];
    sitetwin(&[&args[..], extra].concat())
}

fn succeed(out: Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn fail_with(out: Output, message: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "succeeded; expected {message:?}");
    assert!(
        stderr.contains(message),
        "expected {message:?} in: {stderr}"
    );
}

/// `[x, y, z]` of a snapshot's rows.
fn xyz(rows: &[SurfaceCellRow]) -> Vec<[f64; 3]> {
    rows.iter().map(|r| [r.x_m, r.y_m, r.z_m]).collect()
}

#[test]
fn xyz_and_landxml_read_back_to_the_chosen_snapshots_cells() -> TestResult {
    let dir = tempfile::tempdir()?;
    let root = dir.path().join("archive");
    write_archive(&root)?;
    let site = ["--site", "north"];

    // Default: the newest snapshot.
    let file = dir.path().join("newest.xyz");
    succeed(export(&root, &site, "xyz", &file));
    let back = sitetwin_formats::xyz::read_xyz(&std::fs::read_to_string(&file)?, None)?;
    assert_eq!(back, xyz(&snapshot(120)));

    // --time picks the newest at or before it, with any offset.
    let file = dir.path().join("first.xyz");
    let at = ["--site", "north", "--time", "2026-01-01T01:01:59+01:00"];
    succeed(export(&root, &at, "xyz", &file));
    let back = sitetwin_formats::xyz::read_xyz(&std::fs::read_to_string(&file)?, None)?;
    assert_eq!(back, xyz(&snapshot(60)));

    // LandXML: every cell is a point; where a TIN face covers a cell centre its height is z_m.
    let file = dir.path().join("newest.xml");
    succeed(export(&root, &site, "landxml", &file));
    let surfaces = sitetwin_formats::landxml::read_landxml(&std::fs::read_to_string(&file)?)?;
    assert_eq!(surfaces.len(), 1);
    let tin = &surfaces[0];
    let rows = snapshot(120);
    assert_eq!(tin.points_m, xyz(&rows));
    assert!(
        tin.triangles.len() > rows.len(),
        "{} faces",
        tin.triangles.len()
    );
    let mut covered = 0;
    for r in &rows {
        if let Some(z) = tin.height_at(r.x_m, r.y_m) {
            assert!(
                (z - r.z_m).abs() < 1e-9,
                "({}, {}): {z} vs {}",
                r.x_m,
                r.y_m,
                r.z_m
            );
            covered += 1;
        }
    }
    assert!(
        covered > rows.len() * 9 / 10,
        "{covered} of {} covered",
        rows.len()
    );
    // Inside the hole there is no face: 4 × 3 missing cells leave their centres uncovered.
    assert_eq!(tin.height_at(0.125, 0.375), None);
    Ok(())
}

#[test]
fn geotiff_matches_the_parquet_rows_in_rasterio() -> TestResult {
    let dir = tempfile::tempdir()?;
    let root = dir.path().join("archive");
    write_archive(&root)?;
    let python = common::venv_python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python/check_geotiff.py");
    for (time, time_ns) in [
        (None, None),
        (Some("2026-01-01T00:01:30Z"), Some(T0_NS + 90_000_000_000)),
    ] {
        let file = dir.path().join("surface.tif");
        let mut extra = vec!["--site", "north"];
        extra.extend(time.iter().flat_map(|t| ["--time", *t]));
        succeed(export(&root, &extra, "geotiff", &file));
        let mut check = std::process::Command::new(&python);
        check.arg(&script).arg(&file).arg(&root).arg("north");
        if let Some(ns) = time_ns {
            check.arg("--time-ns").arg(ns.to_string());
        }
        let out = check.output()?;
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stdout}\n{stderr}");
        assert!(stdout.contains(" passed, 0 failed"), "{stdout}");
    }
    Ok(())
}

#[test]
fn a_site_with_a_crs_exports_its_geotiff_in_that_epsg_grid() -> TestResult {
    // The site file's [site_crs]: JGD2011 zone IX, the site frame at E -7 900, N -35 300, H 3.0. rasterio
    // must read EPSG:6677, the raster at the cells' grid positions and the heights orthometric.
    let dir = tempfile::tempdir()?;
    let root = dir.path().join("archive");
    write_archive(&root)?;
    let site = dir.path().join("site.toml");
    std::fs::write(
        &site,
        "scenario = \"x\"\n[site_crs]\nepsg = 6677\norigin_easting_m = -7900.0\norigin_northing_m = -35300.0\n\
         origin_height_m = 3.0\ngeoid_separation_m = 36.71\n",
    )?;
    let file = dir.path().join("surface.tif");
    let site_arg = site.display().to_string();
    succeed(export(
        &root,
        &["--site", "north", "--site-file", &site_arg],
        "geotiff",
        &file,
    ));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python/check_geotiff.py");
    let out = std::process::Command::new(common::venv_python())
        .arg(&script)
        .arg(&file)
        .arg(&root)
        .arg("north")
        .args(["--epsg", "6677", "--origin=-7900,-35300,3.0"])
        .output()?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("ok   the CRS is EPSG:6677"), "{stdout}");
    // A geographic CRS is no grid to export in.
    std::fs::write(
        &site,
        "[site_crs]\nepsg = 4326\norigin_easting_m = 0.0\norigin_northing_m = 0.0\n",
    )?;
    let refused = export(
        &root,
        &["--site", "north", "--site-file", &site_arg],
        "geotiff",
        &file,
    );
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("EPSG:4326"));
    Ok(())
}

#[test]
fn missing_tables_sites_snapshots_and_bad_arguments_are_clear_errors() -> TestResult {
    let dir = tempfile::tempdir()?;
    let root = dir.path().join("archive");
    let file = dir.path().join("out.tif");
    std::fs::create_dir_all(&root)?;
    fail_with(
        export(&root, &[], "geotiff", &file),
        "no table surface_cells",
    );
    write_archive(&root)?;
    fail_with(
        export(&root, &[], "geotiff", &file),
        "has sites north, south; pick one with --site",
    );
    fail_with(
        export(&root, &["--site", "west"], "xyz", &file),
        "no site \"west\"; it has north, south",
    );
    fail_with(
        export(
            &root,
            &["--site", "north", "--time", "2026-01-01T00:00:59Z"],
            "xyz",
            &file,
        ),
        "no surface_cells snapshot at or before 2026-01-01T00:00:59Z",
    );
    fail_with(
        export(&root, &["--site", "north", "--time", "noon"], "xyz", &file),
        "RFC 3339",
    );
    fail_with(
        export(&root, &["--site", "north"], "shapefile", &file),
        "invalid value 'shapefile'",
    );
    fail_with(
        export(&dir.path().join("nowhere"), &[], "xyz", &file),
        "nowhere",
    );
    assert!(!file.exists(), "a failed export left {}", file.display());
    Ok(())
}
