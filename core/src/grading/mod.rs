//! Grading productivity against a design surface (\[Molaei\] §2.3, Fig 8).
//!
//! The design is sampled on a grid of design points ([`points`]). At each update the actual height of every
//! point is the mean of the fused map over its region of interest ([`roi`], eq 8), and the point's status
//! follows the rule of Fig 8 ([`status`]): a point within tolerance becomes valid and adds its area, a valid
//! point that leaves the tolerance becomes invalid again and subtracts it. The interval's totals — area
//! gained and lost, productivity Q = A/T (eq 1), cut and fill still to do — are summed in [`interval`].
//!
//! [`grid`] rasters the statuses for viewers. [`plane`] holds the planar design and the per-cell rule the simulator's truth uses (with [`roi_mean_of`], eq 8 on the true terrain).

pub mod grader;
pub mod grid;
pub mod interval;
pub mod plane;
pub mod points;
pub mod roi;
pub mod status;

pub use grader::{DesignSummary, Evaluation, Grader, GradingRule, PointState};
pub use grid::{status_code, status_grid, StatusGrid};
pub use interval::{cut_fill_m3, percent_complete, IntervalTotals, PointChange};
pub use plane::{graded_area_m2, graded_cells, roi_mean_of, DesignPlane, GradedCell};
pub use points::{DesignPoint, DesignPoints};
pub use roi::{roi_mean_height, MapCell, RoiHeight};
pub use status::{next_status, Evidence, PointStatus};

/// A design surface: the design height at a site position, `None` where the design is undefined.
pub trait DesignSurface {
    /// Design height at `(x_m, y_m)` in the site frame, m.
    fn design_height_m(&self, x_m: f64, y_m: f64) -> Option<f64>;
}

impl DesignSurface for DesignPlane {
    fn design_height_m(&self, x_m: f64, y_m: f64) -> Option<f64> {
        let inside = (self.x_min_m..=self.x_max_m).contains(&x_m)
            && (self.y_min_m..=self.y_max_m).contains(&y_m);
        inside.then(|| self.height_at(x_m, y_m))
    }
}
