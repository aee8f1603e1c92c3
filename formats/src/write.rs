//! Writers for PCD and PLY: `x y z [intensity]` as little-endian `f32`.
//!
//! Intensity is written when the cloud has one value per point, and omitted otherwise.

use crate::lzf;
use sitetwin_core::PointCloud;

/// Writes the PCD header for `n` points of `x y z [intensity]` as F4.
fn header(n: usize, with_intensity: bool, data: &str) -> Vec<u8> {
    let (names, sizes, types, counts) = match with_intensity {
        true => ("x y z intensity", "4 4 4 4", "F F F F", "1 1 1 1"),
        false => ("x y z", "4 4 4", "F F F", "1 1 1"),
    };
    format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {names}\nSIZE {sizes}\n\
         TYPE {types}\nCOUNT {counts}\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    )
    .into_bytes()
}

/// The intensity column to write: present only when it has one value per point.
fn intensity_of(cloud: &PointCloud) -> Option<&[f32]> {
    cloud
        .intensity
        .as_deref()
        .filter(|v| v.len() == cloud.xyz.len())
}

/// Encodes `cloud` as a `DATA binary` PCD file with fields `x y z [intensity]`, all F4.
///
/// Intensity is written when present with one value per point, and omitted otherwise.
pub fn write_pcd_binary(cloud: &PointCloud) -> Vec<u8> {
    let inten = intensity_of(cloud);
    let mut out = header(cloud.len(), inten.is_some(), "binary");
    for (i, p) in cloud.xyz.iter().enumerate() {
        p.iter()
            .chain(inten.and_then(|v| v.get(i)))
            .for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
    }
    out
}

/// Encodes `cloud` as a `DATA binary_compressed` (LZF) PCD file with fields `x y z [intensity]`, F4.
///
/// Intensity follows the same rule as [`write_pcd_binary`].
pub fn write_pcd_binary_compressed(cloud: &PointCloud) -> Vec<u8> {
    let inten = intensity_of(cloud);
    let mut columns = Vec::with_capacity(cloud.len() * 16);
    for k in 0..3 {
        cloud
            .xyz
            .iter()
            .for_each(|p| columns.extend_from_slice(&p[k].to_le_bytes()));
    }
    inten
        .into_iter()
        .flatten()
        .for_each(|v| columns.extend_from_slice(&v.to_le_bytes()));
    let packed = lzf::compress(&columns);
    let mut out = header(cloud.len(), inten.is_some(), "binary_compressed");
    out.extend_from_slice(&(packed.len() as u32).to_le_bytes());
    out.extend_from_slice(&(columns.len() as u32).to_le_bytes());
    out.extend_from_slice(&packed);
    out
}

/// Encodes `cloud` as a `binary_little_endian` PLY with `float` properties `x y z [intensity]`.
///
/// Intensity is written when present with one value per point, and omitted otherwise.
pub fn write_ply_binary(cloud: &PointCloud) -> Vec<u8> {
    let inten = cloud
        .intensity
        .as_deref()
        .filter(|v| v.len() == cloud.xyz.len());
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by sitetwin-formats\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n{}end_header\n",
        cloud.len(),
        if inten.is_some() {
            "property float intensity\n"
        } else {
            ""
        },
    )
    .into_bytes();
    for (i, p) in cloud.xyz.iter().enumerate() {
        p.iter()
            .chain(inten.and_then(|v| v.get(i)))
            .for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::{read_cloud, read_cloud_bytes, Format};
    use std::fmt::Write as _;

    fn livox() -> std::path::PathBuf {
        crate::test_data::real_data("livox_frame.pcd")
    }

    fn small() -> PointCloud {
        PointCloud {
            xyz: vec![
                [0.1, -2.5, 3.0e6],
                [f32::MIN_POSITIVE, 1.0e-7, -0.0],
                [7.0, 8.0, 9.0],
            ],
            intensity: Some(vec![0.0, 1.5, 65535.0]),
        }
    }

    fn round_trips(cloud: &PointCloud) {
        let pcd = read_cloud_bytes(&write_pcd_binary(cloud), Format::Pcd).unwrap();
        assert_eq!(&pcd.cloud, cloud, "binary PCD");
        let lzf = read_cloud_bytes(&write_pcd_binary_compressed(cloud), Format::Pcd).unwrap();
        assert_eq!(&lzf.cloud, cloud, "binary_compressed PCD");
        let ply = read_cloud_bytes(&write_ply_binary(cloud), Format::Ply).unwrap();
        assert_eq!(&ply.cloud, cloud, "binary PLY");
        assert_eq!(pcd.source_point_count, cloud.len());
    }

    #[test]
    fn writers_round_trip_small_empty_and_xyz_only_clouds() {
        round_trips(&small());
        round_trips(&PointCloud::default());
        round_trips(&PointCloud::from_xyz(small().xyz));
        // A mismatched intensity column is omitted rather than written half-way.
        let mut odd = small();
        odd.intensity = Some(vec![1.0]);
        let back = read_cloud_bytes(&write_ply_binary(&odd), Format::Ply).unwrap();
        assert_eq!(back.cloud, PointCloud::from_xyz(odd.xyz));
    }

    #[test]
    fn writers_round_trip_the_livox_frame_and_keep_nan_bits() {
        let livox = read_cloud(&livox()).unwrap().cloud;
        round_trips(&livox);
        let packed = write_pcd_binary_compressed(&livox);
        assert!(packed.len() < write_pcd_binary(&livox).len());
        let nan = PointCloud::from_xyz(vec![[f32::NAN, 1.0, f32::INFINITY]]);
        for bytes in [
            write_pcd_binary(&nan),
            write_pcd_binary_compressed(&nan),
            write_ply_binary(&nan),
        ] {
            let format = if bytes.starts_with(b"ply") {
                Format::Ply
            } else {
                Format::Pcd
            };
            let back = read_cloud_bytes(&bytes, format).unwrap().cloud;
            assert_eq!(back.xyz[0].map(f32::to_bits), nan.xyz[0].map(f32::to_bits));
        }
    }

    #[test]
    fn hand_written_ascii_pcd_and_ply_read_back_equal() {
        let cloud = small();
        let n = cloud.len();
        let mut pcd = format!(
            "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n\
             COUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n"
        );
        let mut ply = format!(
            "ply\nformat ascii 1.0\ncomment hand-written\nelement vertex {n}\nproperty float x\n\
             property float y\nproperty float z\nproperty float intensity\nelement face 1\n\
             property list uchar int vertex_indices\nend_header\n"
        );
        for (p, i) in cloud.xyz.iter().zip(cloud.intensity.iter().flatten()) {
            for out in [&mut pcd, &mut ply] {
                writeln!(out, "{} {} {} {i}", p[0], p[1], p[2]).unwrap();
            }
        }
        ply.push_str("3 0 1 2\n");
        assert_eq!(
            read_cloud_bytes(pcd.as_bytes(), Format::Pcd).unwrap().cloud,
            cloud
        );
        assert_eq!(
            read_cloud_bytes(ply.as_bytes(), Format::Ply).unwrap().cloud,
            cloud
        );
    }

    #[test]
    fn mutated_headers_never_panic() {
        let cloud = small();
        for (bytes, format) in [
            (write_pcd_binary(&cloud), Format::Pcd),
            (write_pcd_binary_compressed(&cloud), Format::Pcd),
            (write_ply_binary(&cloud), Format::Ply),
        ] {
            for at in 0..bytes.len() {
                for b in [b'9', b' ', b'\n', b'_', 0xff, 0] {
                    let mut bad = bytes.clone();
                    bad[at] = b;
                    let _ = read_cloud_bytes(&bad, format); // any result but a panic
                }
            }
        }
    }
}
