//! The site as Foxglove scene messages — `foxglove.PointCloud`, `foxglove.Grid`,
//! `foxglove.FrameTransform` in the `site` frame — shared by `export mcap` (an archive as a file) and the
//! live WebSocket (`live_foxglove`).

use anyhow::Context as _;
use foxglove::messages::{
    packed_element_field::NumericType, FrameTransform, Grid, PackedElementField, PointCloud, Pose,
    Quaternion, Timestamp, Vector2, Vector3,
};

/// The frame every site position is in.
pub const SITE_FRAME: &str = "site";

/// `time_ns` as an MCAP / Foxglove log time (ns since the Unix epoch, unsigned).
pub fn log_time(time_ns: i64) -> anyhow::Result<u64> {
    u64::try_from(time_ns).with_context(|| {
        format!(
            "time {} is before 1970: log times are unsigned",
            crate::archive::time_text(time_ns)
        )
    })
}

/// `time_ns` as a Foxglove timestamp.
pub fn stamp(time_ns: i64) -> anyhow::Result<Timestamp> {
    let ns = log_time(time_ns)?;
    let sec = u32::try_from(ns / 1_000_000_000)
        .with_context(|| format!("time {} is past 2106", crate::archive::time_text(time_ns)))?;
    Ok(Timestamp::new(sec, (ns % 1_000_000_000) as u32))
}

/// A pose at `[x, y, z]` with no rotation.
pub fn identity_pose([x, y, z]: [f64; 3]) -> Pose {
    Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

/// The transform from the site frame to `child` (translation `xyz_m`, rotation `wxyz`).
pub fn frame_transform(
    child: &str,
    [x, y, z]: [f64; 3],
    [w, qx, qy, qz]: [f64; 4],
    time_ns: i64,
) -> anyhow::Result<FrameTransform> {
    Ok(FrameTransform {
        timestamp: Some(stamp(time_ns)?),
        parent_frame_id: SITE_FRAME.into(),
        child_frame_id: child.to_string(),
        translation: Some(Vector3 { x, y, z }),
        rotation: Some(Quaternion {
            x: qx,
            y: qy,
            z: qz,
            w,
        }),
    })
}

/// Site-frame points with intensity as a packed `x y z intensity` Float32 cloud (16 bytes a point).
pub fn point_cloud(
    points: impl ExactSizeIterator<Item = ([f32; 3], f32)>,
    time_ns: i64,
) -> anyhow::Result<PointCloud> {
    let field = |name: &str, offset: u32| PackedElementField {
        name: name.into(),
        offset,
        r#type: NumericType::Float32 as i32,
    };
    let mut data = Vec::with_capacity(points.len() * 16);
    for (xyz, intensity) in points {
        for v in xyz.into_iter().chain([intensity]) {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(PointCloud {
        timestamp: Some(stamp(time_ns)?),
        frame_id: SITE_FRAME.into(),
        pose: Some(identity_pose([0.0; 3])),
        point_stride: 16,
        fields: vec![
            field("x", 0),
            field("y", 4),
            field("z", 8),
            field("intensity", 12),
        ],
        data: data.into(),
    })
}

/// Heights on a raster as a `foxglove.Grid` with one Float32 `elevation` field: `cols` columns of
/// `cell_m`, rows from the south (the Grid's rows run along +y), `south_west_m` the outer corner of
/// cell (0, 0); NaN where there is no height.
pub fn grid(
    south_west_m: [f64; 2],
    cell_m: f64,
    cols: usize,
    heights_south_first: &[f32],
    time_ns: i64,
) -> anyhow::Result<Grid> {
    let column_count = u32::try_from(cols).context("the raster is too wide for a Grid")?;
    let row_stride = column_count
        .checked_mul(4)
        .context("the raster is too wide for a Grid")?;
    let mut data = Vec::with_capacity(heights_south_first.len() * 4);
    for z in heights_south_first {
        data.extend_from_slice(&z.to_le_bytes());
    }
    Ok(Grid {
        timestamp: Some(stamp(time_ns)?),
        frame_id: SITE_FRAME.into(),
        pose: Some(identity_pose([south_west_m[0], south_west_m[1], 0.0])),
        column_count,
        cell_size: Some(Vector2 {
            x: cell_m,
            y: cell_m,
        }),
        row_stride,
        cell_stride: 4,
        fields: vec![PackedElementField {
            name: "elevation".into(),
            offset: 0,
            r#type: NumericType::Float32 as i32,
        }],
        data: data.into(),
    })
}
