//! A 3-D k-d tree over `f32` points for registration's correspondence and k-NN queries (Friedman,
//! Bentley & Finkel 1977), built once per cloud and then only queried.
//!
//! The tree is implicit and balanced: every level halves each index range at its median along the
//! range's widest axis, down to leaves of at most [`LEAF`] points, so a node's children are `2i` and
//! `2i + 1` and no pointers are stored. Leaves keep their points contiguous in `x`, `y`, `z` arrays
//! (structure of arrays, so a leaf scan vectorises). Searches carry the squared distance from the query
//! to the current cell, updated one axis at a time (Arya & Mount 1993, the "incremental distance" of
//! nanoflann), and skip cells no nearer than the current bound; correspondence searches start with the
//! maximum correspondence distance as that bound, so a point with no partner costs a few cells.
//!
//! `f32` coordinates halve the memory against `f64` and keep more of the tree in cache; the queries only
//! pick neighbours, every residual is then computed in `f64` from the caller's own points.

use super::kdtree_search::{Best, KBest};

/// Points per leaf at most: on voxel-downsampled clouds (≈6 000 points, queries at or near stored
/// points) 8 measured fastest for both k-NN (k = 10) and nearest-point queries (`examples/align_cost.rs`).
pub(crate) const LEAF: usize = 8;

/// An immutable k-d tree; items are indices into the slice it was built from.
pub struct KdTree3 {
    /// Coordinates in leaf order, per axis.
    pub(crate) xyz: [Vec<f32>; 3],
    /// The caller's index of each point in leaf order.
    pub(crate) index: Vec<u32>,
    /// Split value per internal node (heap order, root at 1; slot 0 unused).
    pub(crate) split: Vec<f32>,
    /// Split axis per internal node.
    pub(crate) axis: Vec<u8>,
    /// Start of each leaf's range in leaf order, plus the end (`leaves + 1` entries).
    pub(crate) leaf_start: Vec<u32>,
    /// Levels of internal nodes: leaves are the nodes `2^depth ..  2^(depth + 1)`.
    pub(crate) depth: u32,
}

impl std::fmt::Debug for KdTree3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KdTree3")
            .field("len", &self.len())
            .field("depth", &self.depth)
            .finish()
    }
}

impl KdTree3 {
    /// A tree over `points_m` (finite coordinates; the caller filters them), or `None` when there are
    /// none or more than `u32::MAX`.
    pub fn new(points_m: &[[f64; 3]]) -> Option<Self> {
        let n = points_m.len();
        if n == 0 || n > u32::MAX as usize {
            return None;
        }
        let points: Vec<[f32; 3]> = points_m.iter().map(|p| p.map(|v| v as f32)).collect();
        let mut depth = 0;
        while n.div_ceil(1 << depth) > LEAF {
            depth += 1;
        }
        let nodes = 1usize << depth;
        let mut tree = Self {
            xyz: [Vec::new(), Vec::new(), Vec::new()],
            index: (0..n as u32).collect(),
            split: vec![0.0; nodes],
            axis: vec![0; nodes],
            leaf_start: vec![0; nodes + 1],
            depth,
        };
        tree.build(&points, 1, 0, n, 0);
        tree.leaf_start[nodes] = n as u32;
        for (a, axis) in tree.xyz.iter_mut().enumerate() {
            *axis = tree.index.iter().map(|&i| points[i as usize][a]).collect();
        }
        Some(tree)
    }

    /// Splits `index[lo..hi]` for `node` at `level`, recursively, recording splits and leaf starts.
    fn build(&mut self, points: &[[f32; 3]], node: usize, lo: usize, hi: usize, level: u32) {
        if level == self.depth {
            self.leaf_start[node - (1 << self.depth)] = lo as u32;
            return;
        }
        let range = &mut self.index[lo..hi];
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for &i in range.iter() {
            let p = points[i as usize];
            for a in 0..3 {
                min[a] = min[a].min(p[a]);
                max[a] = max[a].max(p[a]);
            }
        }
        let axis = (0..3)
            .max_by(|&a, &b| (max[a] - min[a]).total_cmp(&(max[b] - min[b])))
            .unwrap_or(0);
        let mid = range.len() / 2;
        if mid < range.len() {
            range.select_nth_unstable_by(mid, |&i, &j| {
                points[i as usize][axis].total_cmp(&points[j as usize][axis])
            });
            self.split[node] = points[range[mid] as usize][axis];
        }
        self.axis[node] = axis as u8;
        self.build(points, 2 * node, lo, lo + mid, level + 1);
        self.build(points, 2 * node + 1, lo + mid, hi, level + 1);
    }

    /// The nearest point to `q` below `bound`.
    fn nearest_below(&self, q: [f32; 3], bound: f32) -> Best {
        let mut best = Best::new(bound);
        self.search(&mut best, q);
        best
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Always false: a tree holds at least one point.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The nearest point to `query_m`: its index and squared distance, m².
    pub fn nearest(&self, query_m: &[f64; 3]) -> (usize, f64) {
        let best = self.nearest_below(query_m.map(|v| v as f32), f32::INFINITY);
        (best.index as usize, f64::from(best.d2))
    }

    /// The nearest point to `query_m` if one lies within `sqrt(max_d2_m2)`: its index and squared
    /// distance, m². Cheaper than [`Self::nearest`] for queries with no near point.
    pub fn nearest_within(&self, query_m: &[f64; 3], max_d2_m2: f64) -> Option<(usize, f64)> {
        // The f32 bound a hair above the f64 one, so the caller's own `d2 ≤ max` decides the edge.
        let bound = (max_d2_m2 * (1.0 + 1e-6)) as f32;
        let best = self.nearest_below(query_m.map(|v| v as f32), bound);
        let d2 = f64::from(best.d2);
        (best.index != u32::MAX && d2 <= max_d2_m2).then_some((best.index as usize, d2))
    }

    /// The indices of the `k` nearest points to `query_m` (fewer if the tree is smaller), nearest
    /// first, written into `out` (cleared first).
    pub fn nearest_k(&self, query_m: &[f64; 3], k: usize, out: &mut Vec<usize>) {
        out.clear();
        let k = k.min(self.len());
        if k == 0 {
            return;
        }
        let q = query_m.map(|v| v as f32);
        let mut stack = [(f32::INFINITY, u32::MAX); 32];
        let mut heap;
        let slots = if k <= stack.len() {
            &mut stack[..k]
        } else {
            heap = vec![(f32::INFINITY, u32::MAX); k];
            &mut heap[..]
        };
        let mut best = KBest { slots };
        self.search(&mut best, q);
        out.extend(best.slots.iter().map(|&(_, i)| i as usize));
    }
}

#[cfg(test)]
#[path = "kdtree_tests.rs"]
mod tests;
