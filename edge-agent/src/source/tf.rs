//! The static transform tree of `/tf_static` (and the latest `/tf`), for sensor mounts.

use sitetwin_core::Iso3;
use std::collections::HashMap;

/// Transforms by child frame: `parent_from_child`. A frame has one parent (REP 105 trees).
#[derive(Debug, Clone, Default)]
pub struct TfTree {
    parent_of: HashMap<String, (String, Iso3)>,
}

/// Deeper trees than this are treated as a loop in the data.
const MAX_DEPTH: usize = 64;

impl TfTree {
    /// Sets `parent_from_child` (a later transform for the same child replaces the earlier one).
    pub fn insert(&mut self, parent: &str, child: &str, parent_from_child: Iso3) {
        self.parent_of
            .insert(child.to_owned(), (parent.to_owned(), parent_from_child));
    }

    /// Number of transforms.
    pub fn len(&self) -> usize {
        self.parent_of.len()
    }

    /// True without transforms.
    pub fn is_empty(&self) -> bool {
        self.parent_of.is_empty()
    }

    /// `root_from_frame` for every ancestor `root` of `frame` (itself first, with identity).
    fn chain(&self, frame: &str) -> Vec<(String, Iso3)> {
        let mut out = vec![(frame.to_owned(), Iso3::identity())];
        let mut current = frame.to_owned();
        let mut acc = Iso3::identity();
        while let Some((parent, parent_from_child)) = self.parent_of.get(&current) {
            if out.len() > MAX_DEPTH {
                break;
            }
            acc = parent_from_child * acc;
            out.push((parent.clone(), acc));
            current.clone_from(parent);
        }
        out
    }

    /// `target_from_source` through their nearest common ancestor, `None` when the frames are
    /// not connected.
    pub fn lookup(&self, target: &str, source: &str) -> Option<Iso3> {
        let from_source = self.chain(source);
        let from_target = self.chain(target);
        from_source
            .iter()
            .find_map(|(frame, ancestor_from_source)| {
                from_target
                    .iter()
                    .find(|(f, _)| f == frame)
                    .map(|(_, ancestor_from_target)| {
                        ancestor_from_target.inverse() * ancestor_from_source
                    })
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn lookups_compose_through_the_common_ancestor() {
        let mut tf = TfTree::default();
        let base_from_lidar = Iso3::new(Vector3::new(0.5, 0.0, 2.0), Vector3::z() * 0.3);
        let base_from_gnss = Iso3::translation(-1.0, 0.2, 2.5);
        let site_from_base = Iso3::new(Vector3::new(10.0, 20.0, 1.0), Vector3::z() * 1.2);
        tf.insert("base_link", "lidar", base_from_lidar);
        tf.insert("base_link", "gnss", base_from_gnss);
        tf.insert("site", "base_link", site_from_base);
        let got = tf.lookup("base_link", "lidar").expect("connected");
        assert!((got.to_matrix() - base_from_lidar.to_matrix()).norm() < 1e-12);
        let gnss_from_lidar = tf.lookup("gnss", "lidar").expect("siblings");
        let want = base_from_gnss.inverse() * base_from_lidar;
        assert!((gnss_from_lidar.to_matrix() - want.to_matrix()).norm() < 1e-12);
        let site_from_lidar = tf.lookup("site", "lidar").expect("up two levels");
        let want = site_from_base * base_from_lidar;
        assert!((site_from_lidar.to_matrix() - want.to_matrix()).norm() < 1e-12);
        assert!(tf.lookup("base_link", "elsewhere").is_none());
        // A loop in the data ends the walk instead of hanging.
        tf.insert("lidar", "base_link", Iso3::identity());
        let _ = tf.lookup("site", "gnss");
    }
}
