//! The scene trace (`[trace]`): each machine's pose and a thinned copy of the hub's registered clouds,
//! archived as `machine_poses` and `site_cloud_points` so an archive replays as a scene
//! (`sitetwin export mcap`) without the recording it came from.

use crate::tables::{CloudPointRow, PoseRow};
use sitetwin_proto::msg::MachinePose;
use std::collections::HashMap;
use std::sync::Arc;

/// What the archive keeps of poses and clouds. Every field has a documented default.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TraceConfig {
    /// At most one `machine_poses` row per source per this much capture time, s (0: every pose;
    /// negative: none). Default 0.1.
    pub pose_interval_s: f64,
    /// At most one registered frame per source per this much capture time goes to
    /// `site_cloud_points`, s (negative: none). Default 2.
    pub cloud_interval_s: f64,
    /// Each archived frame is thinned evenly to at most this many points. Default 10 000.
    pub cloud_max_points: usize,
}

impl Default for TraceConfig {
    fn default() -> Self {
        Self {
            pose_interval_s: 0.1,
            cloud_interval_s: 2.0,
            cloud_max_points: 10_000,
        }
    }
}

impl TraceConfig {
    /// Whether any registered cloud is archived.
    pub fn keeps_clouds(&self) -> bool {
        self.cloud_interval_s >= 0.0 && self.cloud_max_points > 0
    }
}

/// The rows waiting for the next flush, and when each source was last kept.
#[derive(Debug)]
pub struct Trace {
    config: TraceConfig,
    site: Arc<str>,
    sources: HashMap<String, Arc<str>>,
    last_pose_ns: HashMap<Arc<str>, i64>,
    last_cloud_ns: HashMap<Arc<str>, i64>,
    /// `machine_poses` rows not yet written.
    pub poses: Vec<PoseRow>,
    /// `site_cloud_points` rows not yet written.
    pub points: Vec<CloudPointRow>,
}

/// Whether a sample at `stamp_ns` is due after one kept at `last`, `interval_s` apart (negative: never).
fn due(last: Option<&i64>, stamp_ns: i64, interval_s: f64) -> bool {
    if interval_s < 0.0 || !interval_s.is_finite() {
        return false;
    }
    last.is_none_or(|&t| stamp_ns < t || (stamp_ns - t) as f64 >= interval_s * 1e9)
}

impl Trace {
    /// An empty trace of `site`.
    pub fn new(site: &str, config: TraceConfig) -> Self {
        Self {
            config,
            site: site.into(),
            sources: HashMap::new(),
            last_pose_ns: HashMap::new(),
            last_cloud_ns: HashMap::new(),
            poses: Vec::new(),
            points: Vec::new(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TraceConfig {
        &self.config
    }

    fn source(&mut self, name: &str) -> Arc<str> {
        if let Some(s) = self.sources.get(name) {
            return Arc::clone(s);
        }
        let s: Arc<str> = name.into();
        self.sources.insert(name.to_string(), Arc::clone(&s));
        s
    }

    /// Keeps `pose` when its source's interval has passed.
    pub fn on_pose(&mut self, pose: &MachinePose) {
        let source = self.source(&pose.source);
        let last = self.last_pose_ns.get(&source);
        if !due(last, pose.stamp_ns, self.config.pose_interval_s) {
            return;
        }
        let t = pose.site_from_machine.translation.vector;
        let q = pose.site_from_machine.rotation;
        if !(t.iter().all(|v| v.is_finite()) && q.coords.iter().all(|v| v.is_finite())) {
            return;
        }
        self.last_pose_ns.insert(Arc::clone(&source), pose.stamp_ns);
        self.poses.push(PoseRow {
            time_ns: pose.stamp_ns,
            site: Arc::clone(&self.site),
            source,
            xyz_m: [t.x, t.y, t.z],
            wxyz: [q.w, q.i, q.j, q.k],
        });
    }

    /// Whether a registered frame of `source` at `stamp_ns` would be kept (decode it only then).
    pub fn cloud_due(&self, source: &str, stamp_ns: i64) -> bool {
        self.config.keeps_clouds()
            && due(
                self.last_cloud_ns.get(source),
                stamp_ns,
                self.config.cloud_interval_s,
            )
    }

    /// Keeps the site-frame points of a frame [`Self::cloud_due`] accepted, thinned evenly.
    pub fn on_cloud(
        &mut self,
        source: &str,
        stamp_ns: i64,
        xyz: &[[f32; 3]],
        intensity: Option<&[f32]>,
    ) {
        if !self.cloud_due(source, stamp_ns) {
            return;
        }
        let source = self.source(source);
        self.last_cloud_ns.insert(Arc::clone(&source), stamp_ns);
        for k in sitetwin_core::cloud::even_indices(xyz.len(), self.config.cloud_max_points) {
            let p = xyz[k];
            if !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            self.points.push(CloudPointRow {
                time_ns: stamp_ns,
                site: Arc::clone(&self.site),
                source: Arc::clone(&source),
                xyz_m: p.map(f64::from),
                intensity: intensity
                    .and_then(|i| i.get(k))
                    .copied()
                    .unwrap_or(f32::NAN),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sitetwin_core::Iso3;

    fn pose(stamp_ns: i64) -> MachinePose {
        MachinePose {
            site: "s".into(),
            source: "ex1".into(),
            stamp_ns,
            site_from_machine: Iso3::translation(1.0, 2.0, 3.0),
            covariance: None,
        }
    }

    #[test]
    fn poses_and_clouds_are_kept_once_per_interval_per_source() {
        let config = TraceConfig {
            pose_interval_s: 0.1,
            cloud_interval_s: 1.0,
            cloud_max_points: 20_000,
        };
        let mut trace = Trace::new("s", config);
        for k in 0..20 {
            trace.on_pose(&pose(k * 50_000_000)); // 20 Hz for 1 s
        }
        assert_eq!(trace.poses.len(), 10);
        assert_eq!(trace.poses[1].time_ns, 100_000_000);
        assert_eq!(trace.poses[0].xyz_m, [1.0, 2.0, 3.0]);
        assert_eq!(trace.poses[0].wxyz, [1.0, 0.0, 0.0, 0.0]);

        let xyz: Vec<[f32; 3]> = (0..50_000).map(|k| [k as f32, 0.0, 0.0]).collect();
        for k in 0..25 {
            trace.on_cloud("ex1", k * 100_000_000, &xyz, None); // 10 Hz for 2.5 s
        }
        trace.on_cloud("mast", 0, &xyz[..10], Some(&[7.0; 10]));
        let frames: std::collections::BTreeSet<(&str, i64)> = trace
            .points
            .iter()
            .map(|p| (&*p.source, p.time_ns))
            .collect();
        let ex1: Vec<i64> = frames
            .iter()
            .filter(|f| f.0 == "ex1")
            .map(|f| f.1)
            .collect();
        assert_eq!(ex1, [0, 1_000_000_000, 2_000_000_000]);
        let per_frame = trace
            .points
            .iter()
            .filter(|p| p.time_ns == 0 && &*p.source == "ex1");
        assert_eq!(per_frame.count(), 20_000);
        let mast: Vec<_> = trace
            .points
            .iter()
            .filter(|p| &*p.source == "mast")
            .collect();
        assert_eq!(mast.len(), 10);
        assert!(mast.iter().all(|p| p.intensity == 7.0));
        assert!(trace.points[0].intensity.is_nan());
    }

    #[test]
    fn a_negative_interval_keeps_nothing() {
        let config = TraceConfig {
            pose_interval_s: -1.0,
            cloud_interval_s: -1.0,
            ..TraceConfig::default()
        };
        let mut trace = Trace::new("s", config);
        trace.on_pose(&pose(0));
        trace.on_cloud("ex1", 0, &[[0.0; 3]], None);
        assert!(trace.poses.is_empty() && trace.points.is_empty());
        assert!(!trace.cloud_due("ex1", 0));
    }
}
