//! The registered clouds in the site frame, for analyses that need 3D (loading, columns; issue #5).
//!
//! After a frame is fused, its site-frame points are voxel-filtered (`core::voxel`: the first measured point
//! of each `voxel_m` cube, not a centroid) and published on `sitetwin/v1/<site>/hub/cloud/<source>` as a
//! `CloudFrame` with `frame_id` "site", `site_from_sensor` the identity, the edge frame's `seq`, `stamp_ns`
//! and codec (so its resolution), with the bulk QoS. Fusion runs synchronously, so frames wait in
//! [`SiteClouds`] until the loop publishes them (after each frame's acknowledgement).

use crate::HubError;
use sitetwin_bus::{unix_now_ns, Bus, Qos};
use sitetwin_core::voxel::voxel_keep;
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_proto::codec::CodecError;
use sitetwin_proto::keys;
use sitetwin_proto::msg::CloudFrame;

/// Frame id of the published clouds.
pub const SITE_FRAME_ID: &str = "site";

/// The `[site_cloud]` table of the hub's config.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SiteCloudConfig {
    /// Publish each fused frame's site-frame points (default true).
    pub enabled: bool,
    /// Edge of the voxels the points are thinned to, one measured point each, m (default 0.05; 0 keeps every
    /// point).
    pub voxel_m: f64,
    /// Quantisation of the published points, m (default 0.001; 0: the edge frame's own codec resolution).
    /// The site frame's axes are the ones analyses measure along: at the edges' 1 cm a horizontal face (a
    /// column's top) lands on a 1 cm grid of site z, and a column's height reads up to 5 mm off.
    pub resolution_m: f64,
}

impl Default for SiteCloudConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            voxel_m: 0.05,
            resolution_m: 0.001,
        }
    }
}

impl SiteCloudConfig {
    /// Checks `voxel_m` and `resolution_m` are finite and not negative.
    pub fn validate(&self) -> Result<(), HubError> {
        if self.voxel_m.is_finite()
            && self.voxel_m >= 0.0
            && self.resolution_m.is_finite()
            && self.resolution_m >= 0.0
        {
            Ok(())
        } else {
            Err(HubError::Config(format!(
                "site_cloud.voxel_m and resolution_m must be finite and >= 0, got {} and {}",
                self.voxel_m, self.resolution_m
            )))
        }
    }
}

/// The site-frame message of `frame`, whose points `site_points` are already in the site frame: the first
/// point of each `voxel_m` voxel (non-finite points dropped when `voxel_m > 0`), encoded with the frame's
/// codec, with its seq and stamp.
pub fn site_cloud_frame(
    frame: &CloudFrame,
    site_points: &PointCloud,
    voxel_m: f64,
    resolution_m: f64,
) -> Result<CloudFrame, CodecError> {
    let keep = voxel_keep(&site_points.xyz, voxel_m);
    let kept = |i: &usize| keep.get(*i).copied().unwrap_or(false);
    let indices: Vec<usize> = (0..site_points.len()).filter(kept).collect();
    let cloud = PointCloud {
        xyz: indices.iter().map(|&i| site_points.xyz[i]).collect(),
        intensity: site_points
            .intensity
            .as_ref()
            .map(|v| indices.iter().filter_map(|&i| v.get(i).copied()).collect()),
    };
    let mut out = CloudFrame::with_cloud(
        &frame.site,
        &frame.source,
        SITE_FRAME_ID,
        frame.seq,
        frame.stamp_ns,
        &cloud,
        sitetwin_proto::codec::CodecSpec {
            resolution_m: if resolution_m > 0.0 {
                resolution_m
            } else {
                frame.codec.resolution_m
            },
            ..frame.codec
        },
        Some(Iso3::identity()),
    )?;
    out.oldest_queued_seq = 0;
    Ok(out)
}

/// Site-frame clouds waiting to be published, with counters.
#[derive(Debug)]
pub(crate) struct SiteClouds {
    config: SiteCloudConfig,
    pending: Vec<(String, CloudFrame)>,
    /// Clouds published.
    pub published: u64,
    /// Their encoded bytes.
    pub bytes: u64,
    /// Frames whose site-frame cloud could not be encoded (e.g. coordinates beyond the codec's range).
    pub encode_errors: u64,
}

impl SiteClouds {
    pub(crate) fn new(config: SiteCloudConfig) -> Self {
        Self {
            config,
            pending: Vec::new(),
            published: 0,
            bytes: 0,
            encode_errors: 0,
        }
    }

    /// Queues the site-frame cloud of `source`'s fused `frame` (nothing when disabled).
    pub(crate) fn add(&mut self, source: &str, frame: &CloudFrame, site_points: &PointCloud) {
        if !self.config.enabled {
            return;
        }
        match site_cloud_frame(
            frame,
            site_points,
            self.config.voxel_m,
            self.config.resolution_m,
        ) {
            Ok(cloud) => self.pending.push((source.to_string(), cloud)),
            Err(reason) => {
                self.encode_errors += 1;
                tracing::warn!(%source, seq = frame.seq, "cannot encode site-frame cloud: {reason}");
            }
        }
    }

    /// Publishes the queued clouds on `sitetwin/v1/<site>/hub/cloud/<source>`. A source whose name cannot
    /// be a site-cloud key is skipped (logged); only a Zenoh failure is an error.
    pub(crate) async fn publish(&mut self, bus: &Bus, site: &str) -> Result<(), HubError> {
        for (source, mut cloud) in std::mem::take(&mut self.pending) {
            let key = match keys::hub_site_cloud(site, &source) {
                Ok(key) => key,
                Err(reason) => {
                    self.encode_errors += 1;
                    tracing::warn!(%source, "no site-frame cloud: {reason}");
                    continue;
                }
            };
            cloud.sent_unix_ns = unix_now_ns();
            self.bytes += bus.put(&key, &cloud, Qos::BULK).await? as u64;
            self.published += 1;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sitetwin_proto::codec::CodecSpec;

    #[test]
    fn the_site_cloud_keeps_the_first_point_of_each_voxel_with_the_frames_seq_and_stamp() {
        let sensor = PointCloud::from_xyz(vec![[0.0; 3]]);
        let frame = CloudFrame::with_cloud(
            "s",
            "ex1",
            "lidar",
            41,
            7_000,
            &sensor,
            CodecSpec::default(),
            None,
        )
        .expect("encodes");
        // Voxels of 5 cm: the second point shares the first's voxel, the third is a voxel further, NaN dropped.
        let site = PointCloud {
            xyz: vec![
                [10.01, 20.01, 1.01],
                [10.02, 20.03, 1.04],
                [10.06, 20.01, 1.01],
                [f32::NAN; 3],
            ],
            intensity: Some(vec![1.0, 2.0, 3.0, 4.0]),
        };
        let out = site_cloud_frame(&frame, &site, 0.05, 0.0).expect("encodes");
        assert_eq!(
            (out.frame_id.as_str(), out.seq, out.stamp_ns),
            ("site", 41, 7_000)
        );
        assert_eq!(out.site_from_sensor, Some(Iso3::identity()));
        let points = out.points().expect("decodes");
        assert_eq!(points.len(), 2);
        // Codec 2 at 1 cm: within 5 mm plus float rounding.
        for (got, want) in points.xyz.iter().zip([site.xyz[0], site.xyz[2]]) {
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() <= 0.005 + 1e-5,
                    "{got:?} vs {want:?}"
                );
            }
        }
        // voxel_m = 0 keeps every point, as sent.
        assert_eq!(
            site_cloud_frame(&frame, &site, 0.0, 0.0).map(|f| f.point_count),
            Ok(4)
        );
        // At the default 1 mm a horizontal face keeps its height: 1.2345 m, not 1.23 (the edge's 1 cm grid).
        let top = PointCloud::from_xyz(vec![[3.0, 4.0, 1.2345]]);
        let fine = site_cloud_frame(&frame, &top, 0.05, SiteCloudConfig::default().resolution_m)
            .and_then(|f| f.points())
            .expect("encodes and decodes");
        assert!(
            (fine.xyz[0][2] - 1.2345).abs() <= 0.0005 + 1e-6,
            "{:?}",
            fine.xyz
        );
        let coarse = site_cloud_frame(&frame, &top, 0.05, 0.0)
            .and_then(|f| f.points())
            .expect("encodes and decodes");
        assert!(
            (coarse.xyz[0][2] - 1.2345).abs() > 0.004,
            "{:?}",
            coarse.xyz
        );
    }

    #[test]
    fn a_negative_or_non_finite_voxel_is_a_config_error() {
        for voxel_m in [-0.1, f64::NAN, f64::INFINITY] {
            let config = SiteCloudConfig {
                voxel_m,
                ..SiteCloudConfig::default()
            };
            assert!(config.validate().is_err(), "{voxel_m}");
        }
        assert!(SiteCloudConfig::default().validate().is_ok());
    }
}
