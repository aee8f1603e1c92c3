//! A 3-D k-d tree over `f32` points for registration's correspondence and k-NN queries, wrapping
//! `kiddo`'s immutable tree (built once per cloud, then only queried).
//!
//! `f32` coordinates halve the tree's memory against `f64` and keep more of it in cache; the queries
//! only pick neighbours, every residual is then computed in `f64` from the caller's own points.

use kiddo::{Eytzinger, SquaredEuclidean, VecOfArenas};
use std::num::NonZeroUsize;

/// Points per leaf bucket. kiddo's `ImmutableKdTree` alias uses 32; on voxel-downsampled clouds (≈6 000
/// points, queries at or near stored points) 8 makes k-NN (k = 10) 1.8× and nearest-point queries 1.6×
/// faster (`examples/align_cost.rs`), with Eytzinger and Donnelly stems alike.
const BUCKET: usize = 8;

/// kiddo's immutable layout (Eytzinger stems, arena leaves) with [`BUCKET`]-point leaves.
type Tree = kiddo::KdTree<f32, u32, Eytzinger, VecOfArenas<f32, u32, 3, BUCKET>, 3, BUCKET>;

/// An immutable k-d tree; items are indices into the slice it was built from.
pub struct KdTree3 {
    tree: Tree,
    len: usize,
}

impl std::fmt::Debug for KdTree3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KdTree3").field("len", &self.len).finish()
    }
}

impl KdTree3 {
    /// A tree over `points_m` (finite coordinates; the caller filters them), or `None` when there are
    /// none or more than `u32::MAX`.
    pub fn new(points_m: &[[f64; 3]]) -> Option<Self> {
        if points_m.is_empty() || points_m.len() > u32::MAX as usize {
            return None;
        }
        let points: Vec<[f32; 3]> = points_m.iter().map(|p| p.map(|v| v as f32)).collect();
        let tree = Tree::new_from_slice(&points).ok()?;
        Some(Self {
            tree,
            len: points.len(),
        })
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a tree holds at least one point.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest point to `query_m`: its index and squared distance, m².
    pub fn nearest(&self, query_m: &[f64; 3]) -> (usize, f64) {
        let q = query_m.map(|v| v as f32);
        let hit = self
            .tree
            .query(&q)
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute();
        (hit.item as usize, f64::from(hit.distance))
    }

    /// The nearest point to `query_m` if its squared distance is at most `max_d2` (m²): index and squared
    /// distance. The bound prunes the search, so a point with no partner in range costs a few leaves.
    pub fn nearest_within(&self, query_m: &[f64; 3], max_d2: f64) -> Option<(usize, f64)> {
        let q = query_m.map(|v| v as f32);
        let hits = self
            .tree
            .query(&q)
            .nearest_n::<SquaredEuclidean<f32>>(NonZeroUsize::MIN)
            .within(max_d2 as f32)
            .unsorted()
            .execute();
        hits.first()
            .map(|h| (h.item as usize, f64::from(h.distance)))
    }

    /// The indices of the `k` nearest points to `query_m` (fewer if the tree is smaller), nearest
    /// first, written into `out` (cleared first).
    pub fn nearest_k(&self, query_m: &[f64; 3], k: usize, out: &mut Vec<usize>) {
        out.clear();
        let Some(k) = NonZeroUsize::new(k.min(self.len)) else {
            return;
        };
        let q = query_m.map(|v| v as f32);
        let hits = self
            .tree
            .query(&q)
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute();
        out.extend(hits.iter().map(|h| h.item as usize));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registration::rng::SplitMix64;

    fn brute_force(points: &[[f64; 3]], q: &[f64; 3]) -> Vec<(f64, usize)> {
        let mut d: Vec<(f64, usize)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| ((0..3).map(|k| (p[k] - q[k]).powi(2)).sum(), i))
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0));
        d
    }

    #[test]
    fn nearest_and_k_nearest_match_brute_force() {
        let mut rng = SplitMix64::new(3);
        let mut uniform = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0;
        let points: Vec<[f64; 3]> = (0..2000)
            .map(|_| [uniform(), uniform(), uniform()])
            .collect();
        let tree = KdTree3::new(&points).expect("a non-empty tree");
        assert_eq!(tree.len(), 2000);
        let mut out = Vec::new();
        for _ in 0..200 {
            let q = [uniform(), uniform(), uniform()];
            let truth = brute_force(&points, &q);
            let (i, d2) = tree.nearest(&q);
            assert_eq!(i, truth[0].1);
            assert!((d2 - truth[0].0).abs() < 1e-4 * truth[0].0.max(1.0));
            tree.nearest_k(&q, 20, &mut out);
            let expect: Vec<usize> = truth[..20].iter().map(|t| t.1).collect();
            assert_eq!(out, expect);
        }
        for _ in 0..200 {
            let q = [uniform(), uniform(), uniform()];
            let nearest = brute_force(&points, &q)[0];
            let bound = 0.25;
            let within = tree.nearest_within(&q, bound);
            if nearest.0 <= bound * 0.999 {
                assert_eq!(within.map(|w| w.0), Some(nearest.1));
            } else if nearest.0 > bound * 1.001 {
                assert_eq!(within, None, "nothing within the bound");
            }
        }
        tree.nearest_k(&[0.0; 3], 5000, &mut out);
        assert_eq!(out.len(), 2000, "k is capped at the tree's size");
        assert!(KdTree3::new(&[]).is_none());
    }
}
