//! The map as a reference cloud for refining a source's pose ([`crate::registration::refine`]).
//!
//! Each cell that is trustworthy and not the source's own becomes one point at its centre and fused height,
//! `(x_c, y_c, ĥ)` (ĥ of \[Molaei\] eq. 4). A cell qualifies when its newest fused point came from another
//! source (`last_source ≠` the refined source: registering a source against its own data pulls towards the
//! pose it already has), its variance (eq. 5) is at most `max_variance_m2`, and at least `min_count` points
//! are in its estimate. Only cells whose centre lies in `region` are read, so the cost is the region's
//! tiles, not the site's.

use super::{ElevationMap, SiteRect, SourceId};
use crate::PointCloud;

/// Which cells make the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceFilter {
    /// Cells whose last source is this one are left out.
    pub exclude: SourceId,
    /// Largest cell variance, m².
    pub max_variance_m2: f32,
    /// Fewest points in a cell's estimate.
    pub min_count: u32,
}

/// The qualifying cells of `map` with their centre in `region`, as site-frame points (cell centre, height).
pub fn map_reference(
    map: &ElevationMap,
    region: &SiteRect,
    filter: &ReferenceFilter,
) -> PointCloud {
    let spec = map.spec();
    let tile_m = spec.tile_size_m();
    let mut xyz = Vec::new();
    for (key, cells) in map.tiles() {
        let (ox, oy) = spec.tile_origin_m(key);
        let overlaps = ox < region.max_x_m
            && ox + tile_m > region.min_x_m
            && oy < region.max_y_m
            && oy + tile_m > region.min_y_m;
        if !overlaps {
            continue;
        }
        for (i, cell) in cells.iter().enumerate() {
            let qualifies = cell.is_observed()
                && cell.last_source != filter.exclude.0
                && cell.count >= filter.min_count
                && cell.variance_m2 <= filter.max_variance_m2
                && cell.height_m.is_finite();
            if !qualifies {
                continue;
            }
            let (x, y) = spec.cell_center_m(key, i);
            if region.contains(x, y) {
                xyz.push([x as f32, y as f32, cell.height_m]);
            }
        }
    }
    PointCloud::from_xyz(xyz)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::elevation::{FusionConfig, ScanFrame};
    use crate::grid::GridSpec;

    /// Two sources on two patches, one overlapping cell each way: only the other source's well-observed
    /// cells inside the region come out, at cell centre and fused height.
    #[test]
    fn only_other_sources_confident_cells_in_the_region_are_taken() {
        let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
        let (a, b) = (map.source_id("a").unwrap(), map.source_id("b").unwrap());
        let patch = |x0: f32, z: f32, n: usize| -> Vec<[f32; 3]> {
            (0..10)
                .flat_map(|i| (0..10).map(move |j| (i, j)))
                .flat_map(|(i, j)| {
                    let p = [x0 + 0.05 * i as f32 + 0.025, 0.05 * j as f32 + 0.025, z];
                    std::iter::repeat_n(p, n)
                })
                .collect()
        };
        let pa = patch(0.0, 0.3, 3);
        map.insert_frame(&ScanFrame::new(&pa, [0.0, 0.0, 5.0], 1, a))
            .unwrap();
        let pb = patch(1.0, 0.5, 3);
        map.insert_frame(&ScanFrame::new(&pb, [0.0, 0.0, 5.0], 1, b))
            .unwrap();
        let one = patch(1.2, 0.5, 1);
        map.insert_frame(&ScanFrame::new(&one[..1], [0.0, 0.0, 5.0], 2, a))
            .unwrap();
        let region = SiteRect {
            min_x_m: -10.0,
            min_y_m: -10.0,
            max_x_m: 1.25,
            max_y_m: 10.0,
        };
        let filter = ReferenceFilter {
            exclude: a,
            max_variance_m2: 1.0,
            min_count: 2,
        };
        let reference = map_reference(&map, &region, &filter);
        // b's patch spans x ∈ [1.0, 1.5); the region stops at 1.25: 5 columns × 10 rows, minus the
        // cell a touched last.
        assert_eq!(reference.len(), 49);
        for p in &reference.xyz {
            assert!((1.0..1.25).contains(&p[0]), "{p:?}");
            assert!((p[2] - 0.5).abs() < 1e-3, "{p:?}");
            assert!(((p[0] / 0.05).fract() - 0.5).abs() < 1e-3, "centre {p:?}");
        }
        let strict = ReferenceFilter {
            min_count: 4,
            ..filter
        };
        assert!(map_reference(&map, &region, &strict).is_empty());
    }
}
