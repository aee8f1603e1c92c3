//! The Bayesian, forgetting, tiled elevation map of the site (issue #5; \[Molaei\] §2.1.1, \[Niskanen\]'s
//! 4D map).
//!
//! The layout is [`crate::grid`]'s: square tiles of [`GridSpec`](crate::grid::GridSpec) cells in the site
//! frame, allocated on a tile's first observation, so memory grows with the observed area (64 bytes a cell,
//! 256 KiB a 64 × 64 tile), not with the site's extent. Each [`Cell`] holds the fused height and its
//! variance, min, max, last-update time, observation count, mean intensity and the last source, plus the
//! terrain-change detector's candidate surface.
//!
//! A point meets, in order ([`cell::update_cell`], one function per rule in [`rules`]):
//! 1. its measurement variance from the sensor noise model ([`noise::measurement_variance`], range and
//!    incidence dependent) and the variance bound;
//! 2. if captured before the cell's last update, the out-of-order rule: fused with an age-inflated variance
//!    if it agrees, else dropped; it never overwrites newer data;
//! 3. forgetting (`σ² += q·Δt`), the Mahalanobis gate, and the Kalman fusion of \[Molaei\] eqs 4–5;
//! 4. a point outside the gate joins a candidate surface; a disagreement that persists (at least
//!    `change_min_points` points spanning `change_persist_s`, no agreeing point after it began) is a terrain
//!    change and resets the cell to the candidate.
//!
//! Cost per point: O(1) — the noise model (one division), the cell's place (two divisions, a shift and a
//! mask), a tile lookup amortised over the run of consecutive points in the same tile (one hash lookup per
//! run), and the cell update (at most three divisions), touching one cache line of cell state. Memory: 64
//! bytes a cell, tiles stored in 8 × 8-cell blocks of 4 KiB so a scan touches few pages.
//!
//! ```
//! use sitetwin_core::elevation::{ElevationMap, FusionConfig, ScanFrame};
//! use sitetwin_core::grid::GridSpec;
//! let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
//! let source = map.source_id("mast1")?;
//! let points = [[1.0, 1.0, 0.20], [1.01, 1.01, 0.22]];
//! let frame = ScanFrame::new(&points, [0.0, 0.0, 10.0], 1_000, source);
//! let stats = map.insert_frame(&frame)?;
//! assert_eq!(stats.fused, 2);
//! assert!((map.height_at(1.0, 1.0).unwrap_or(f32::NAN) - 0.21).abs() < 1e-3);
//! # Ok::<(), sitetwin_core::elevation::ElevationError>(())
//! ```

pub mod cell;
#[cfg(test)]
mod changed_tests;
pub mod crop;
#[cfg(test)]
mod cut_tests;
pub mod map;
pub mod noise;
pub mod reference;
pub mod rules;
pub mod snapshot;
#[cfg(test)]
mod tests;

pub use cell::{update_cell, Cell, CellParams, Observation, Outcome};
pub use crop::{crop_map, Crop, CropError, SiteRect};
pub use map::{ElevationMap, FuseStats, ScanFrame, SourceId, TileCells, TileChanges};
pub use noise::{measurement_variance, NoiseParams, SensorNoise};
pub use reference::{map_reference, ReferenceFilter};
pub use snapshot::{MapSnapshot, TileSnapshot};

/// Why a map operation was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ElevationError {
    /// A fusion setting is out of range.
    #[error("fusion config: {field} = {value} is out of range ({expected})")]
    Config {
        /// The setting.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// The source table is full (ids are `u16`).
    #[error("more than {max} sources; {name:?} cannot be added")]
    TooManySources {
        /// The source that did not fit.
        name: String,
        /// Table size.
        max: usize,
    },
    /// A per-point array of a frame does not match its points.
    #[error("frame has {points} points but {len} values of {field}")]
    LengthMismatch {
        /// The array.
        field: &'static str,
        /// Its length.
        len: usize,
        /// Number of points.
        points: usize,
    },
    /// A frame names a source id the map did not hand out.
    #[error("unknown source id {0}")]
    UnknownSource(u16),
    /// A snapshot was taken on another grid.
    #[error(
        "snapshot grid is {cell_size_m} m cells × {tile_cells}, the map's is {expected_cell_size_m} m × \
         {expected_tile_cells}"
    )]
    SnapshotGrid {
        /// The snapshot's cell size, m.
        cell_size_m: f64,
        /// The snapshot's tile edge, cells.
        tile_cells: u32,
        /// The map's cell size, m.
        expected_cell_size_m: f64,
        /// The map's tile edge, cells.
        expected_tile_cells: u32,
    },
    /// A snapshot tile repeats an earlier one or does not hold one tile of cells.
    #[error("snapshot tile ({}, {}) is a duplicate or has a wrong cell count ({cells})", tile.ix, tile.iy)]
    SnapshotTile {
        /// The tile.
        tile: crate::grid::TileKey,
        /// Cells it holds.
        cells: usize,
    },
    /// A snapshot's observed cell names a source outside its table.
    #[error(
        "snapshot tile ({}, {}) cell {cell} names source {source_id} of {sources}",
        tile.ix,
        tile.iy
    )]
    SnapshotSource {
        /// The tile.
        tile: crate::grid::TileKey,
        /// Row-major cell index.
        cell: usize,
        /// The source id found.
        source_id: u16,
        /// Size of the source table.
        sources: usize,
    },
    /// A snapshot's source table names a source twice.
    #[error("snapshot source table names {0:?} twice")]
    SnapshotDuplicateSource(String),
}

/// Settings of the fusion rules (the hub's `[fusion]` table). Every field has a documented default.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FusionConfig {
    /// The sensor noise model giving each point's measurement variance.
    pub noise: SensorNoise,
    /// Forgetting rate q: a cell's variance grows by q per second since its last update, m²/s
    /// (default 1e-5: a cell unseen for a minute weighs like one fresh 2 cm point).
    pub forget_rate_m2_per_s: f64,
    /// Points whose measurement variance exceeds this are rejected, m² (default 0.01, σ = 10 cm).
    pub max_variance_m2: f64,
    /// Mahalanobis gate, standard deviations (default 3).
    pub gate_sigma: f64,
    /// Disagreeing points needed before a terrain change is accepted (default 3).
    pub change_min_points: u16,
    /// Time a disagreement must persist before it is a terrain change, s (default 0.5).
    pub change_persist_s: f64,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self {
            noise: SensorNoise::default(),
            forget_rate_m2_per_s: 1e-5,
            max_variance_m2: 0.01,
            gate_sigma: 3.0,
            change_min_points: 3,
            change_persist_s: 0.5,
        }
    }
}

impl FusionConfig {
    /// Checks every setting is finite and in range.
    pub fn validate(&self) -> Result<(), ElevationError> {
        let checks: [(&'static str, f64, bool, &'static str); 7] = [
            (
                "noise.range_sigma_m",
                self.noise.range_sigma_m,
                self.noise.range_sigma_m > 0.0,
                "> 0",
            ),
            (
                "noise.range_sigma_per_m",
                self.noise.range_sigma_per_m,
                self.noise.range_sigma_per_m >= 0.0,
                ">= 0",
            ),
            (
                "noise.angular_sigma_rad",
                self.noise.angular_sigma_rad,
                self.noise.angular_sigma_rad >= 0.0,
                ">= 0",
            ),
            (
                "forget_rate_m2_per_s",
                self.forget_rate_m2_per_s,
                self.forget_rate_m2_per_s >= 0.0,
                ">= 0",
            ),
            (
                "max_variance_m2",
                self.max_variance_m2,
                self.max_variance_m2 > 0.0,
                "> 0",
            ),
            ("gate_sigma", self.gate_sigma, self.gate_sigma > 0.0, "> 0"),
            (
                "change_persist_s",
                self.change_persist_s,
                self.change_persist_s >= 0.0,
                ">= 0",
            ),
        ];
        for (field, value, ok, expected) in checks {
            if !(value.is_finite() && ok) {
                return Err(ElevationError::Config {
                    field,
                    value,
                    expected,
                });
            }
        }
        if self.change_min_points == 0 {
            return Err(ElevationError::Config {
                field: "change_min_points",
                value: 0.0,
                expected: ">= 1",
            });
        }
        Ok(())
    }

    /// The per-point form of the settings.
    pub fn cell_params(&self) -> CellParams {
        CellParams {
            forget_rate_m2_per_s: self.forget_rate_m2_per_s as f32,
            max_variance_m2: self.max_variance_m2 as f32,
            gate_sigma_sq: (self.gate_sigma * self.gate_sigma) as f32,
            change_min_points: self.change_min_points,
            change_persist_ns: (self.change_persist_s * 1e9) as i64,
        }
    }
}
