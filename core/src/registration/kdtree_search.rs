//! The one depth-first search of [`KdTree3`], generic over what it collects: the nearest point
//! ([`Best`]) or the `k` nearest ([`KBest`]).
//!
//! Descend to the query's side of each split first; visit the other side only when the squared
//! distance from the query to that cell, kept per axis and updated incrementally (Arya & Mount 1993),
//! is below the collector's current bound.

use super::kdtree::KdTree3;

/// What a search gathers from the leaves it visits.
pub(crate) trait Collector {
    /// Cells at this squared distance or more cannot improve the result.
    fn bound(&self) -> f32;
    /// Offers the point `index` at squared distance `d2`.
    fn offer(&mut self, d2: f32, index: u32);
}

/// The nearest point so far (`index == u32::MAX` while none lies below the initial bound).
pub(crate) struct Best {
    pub(crate) d2: f32,
    pub(crate) index: u32,
}

impl Best {
    /// No point yet; only points nearer than `sqrt(bound)` will be taken.
    pub(crate) fn new(bound: f32) -> Self {
        Self {
            d2: bound,
            index: u32::MAX,
        }
    }
}

impl Collector for Best {
    #[inline(always)]
    fn bound(&self) -> f32 {
        self.d2
    }
    #[inline(always)]
    fn offer(&mut self, d2: f32, index: u32) {
        if d2 < self.d2 {
            self.d2 = d2;
            self.index = index;
        }
    }
}

/// The `slots.len()` nearest points so far, nearest first (empty slots hold `(∞, u32::MAX)`).
pub(crate) struct KBest<'a> {
    pub(crate) slots: &'a mut [(f32, u32)],
}

impl Collector for KBest<'_> {
    #[inline(always)]
    fn bound(&self) -> f32 {
        self.slots.last().map_or(f32::INFINITY, |s| s.0)
    }
    #[inline(always)]
    fn offer(&mut self, d2: f32, index: u32) {
        let mut i = self.slots.len();
        if i == 0 || d2 >= self.slots[i - 1].0 {
            return;
        }
        // Insertion: shift the farther ones up by one, dropping the last.
        i -= 1;
        while i > 0 && self.slots[i - 1].0 > d2 {
            self.slots[i] = self.slots[i - 1];
            i -= 1;
        }
        self.slots[i] = (d2, index);
    }
}

impl KdTree3 {
    /// Runs the search for `query` into `collector`.
    pub(crate) fn search<C: Collector>(&self, collector: &mut C, query: [f32; 3]) {
        let mut offsets = [0.0f32; 3];
        self.visit(collector, &query, 1, 0, 0.0, &mut offsets);
    }

    /// Visits `node` at `level`, whose cell lies `cell_d2` (squared) from the query, with per-axis
    /// distances `offsets`.
    fn visit<C: Collector>(
        &self,
        collector: &mut C,
        query: &[f32; 3],
        node: usize,
        level: u32,
        cell_d2: f32,
        offsets: &mut [f32; 3],
    ) {
        if level == self.depth {
            let leaf = node - (1 << self.depth);
            let (lo, hi) = (
                self.leaf_start[leaf] as usize,
                self.leaf_start[leaf + 1] as usize,
            );
            let (xs, ys, zs) = (
                &self.xyz[0][lo..hi],
                &self.xyz[1][lo..hi],
                &self.xyz[2][lo..hi],
            );
            for (i, ((x, y), z)) in xs.iter().zip(ys).zip(zs).enumerate() {
                let (dx, dy, dz) = (x - query[0], y - query[1], z - query[2]);
                collector.offer(dx * dx + dy * dy + dz * dz, self.index[lo + i]);
            }
            return;
        }
        let axis = usize::from(self.axis[node]);
        let diff = query[axis] - self.split[node];
        let (near, far) = if diff < 0.0 {
            (2 * node, 2 * node + 1)
        } else {
            (2 * node + 1, 2 * node)
        };
        self.visit(collector, query, near, level + 1, cell_d2, offsets);
        let old = offsets[axis];
        let far_d2 = cell_d2 - old * old + diff * diff;
        if far_d2 < collector.bound() {
            offsets[axis] = diff;
            self.visit(collector, query, far, level + 1, far_d2, offsets);
            offsets[axis] = old;
        }
    }
}
