//! Concrete columns rising by pour events (\[Photogrammetry\]): a planned schedule from the BIM model and a
//! true one that runs behind or ahead of plan for some columns. Heights are the ground truth the
//! column-progress analysis is checked against.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Cross-section of a column.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ColumnShape {
    /// Rectangular, axis-aligned.
    Rect {
        /// Along x, m.
        width_m: f64,
        /// Along y, m.
        depth_m: f64,
    },
    /// Circular.
    Round {
        /// Diameter, m.
        diameter_m: f64,
    },
}

/// One pour: on `day` (days since the project start) the column grows by `lift_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pour {
    /// Day of the pour.
    pub day: f64,
    /// Height added, m.
    pub lift_m: f64,
}

/// A column with its planned and true pour schedules.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Column id (the IFC tag).
    pub id: String,
    /// Centre of the footprint, site frame, m.
    pub x_m: f64,
    /// Centre of the footprint, site frame, m.
    pub y_m: f64,
    /// Cross-section.
    pub shape: ColumnShape,
    /// Height when finished, m.
    pub design_height_m: f64,
    /// Pours as planned.
    pub planned: Vec<Pour>,
    /// Pours as they happen (ground truth).
    pub actual: Vec<Pour>,
}

/// Sum of the lifts poured by `day`, capped at the design height (a last lift that reaches it within 1 nm
/// counts as finished, so 3 × 1.2 m is 3.6 m).
fn height_by(pours: &[Pour], day: f64, cap_m: f64) -> f64 {
    let h: f64 = pours
        .iter()
        .filter(|p| p.day <= day)
        .map(|p| p.lift_m)
        .sum();
    if h >= cap_m - 1e-9 {
        cap_m
    } else {
        h
    }
}

impl Column {
    /// True height on `day`, m.
    pub fn true_height_at(&self, day: f64) -> f64 {
        height_by(&self.actual, day, self.design_height_m)
    }

    /// Planned height on `day`, m.
    pub fn planned_height_at(&self, day: f64) -> f64 {
        height_by(&self.planned, day, self.design_height_m)
    }

    /// True delay against plan, days: the true schedule's last pour minus the plan's (positive = behind).
    pub fn delay_days(&self) -> f64 {
        let last = |p: &[Pour]| p.last().map_or(0.0, |p| p.day);
        last(&self.actual) - last(&self.planned)
    }
}

/// A grid of columns and its schedule.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ColumnFieldConfig {
    /// Columns along x.
    pub columns_x: u32,
    /// Columns along y.
    pub columns_y: u32,
    /// Spacing between column centres, m.
    pub spacing_m: f64,
    /// Centre of the first column, site frame, m.
    pub origin_m: [f64; 2],
    /// Every other column is round with this diameter; the others square with this edge, m.
    pub section_m: f64,
    /// Finished height, m.
    pub design_height_m: f64,
    /// Height of one pour, m.
    pub lift_m: f64,
    /// Planned days between pours of one column.
    pub days_per_lift: f64,
    /// Planned stagger between consecutive columns' starts, days.
    pub stagger_days: f64,
    /// Share of columns whose every pour slips by `delay_days`.
    pub share_behind: f64,
    /// Share of columns whose every pour comes `delay_days` early.
    pub share_ahead: f64,
    /// Size of the slip, days.
    pub delay_days: f64,
}

impl Default for ColumnFieldConfig {
    fn default() -> Self {
        Self {
            columns_x: 4,
            columns_y: 3,
            spacing_m: 6.0,
            origin_m: [-9.0, 20.0],
            section_m: 0.6,
            design_height_m: 3.6,
            lift_m: 1.2,
            days_per_lift: 2.0,
            stagger_days: 0.5,
            share_behind: 0.25,
            share_ahead: 0.1,
            delay_days: 1.5,
        }
    }
}

/// Lays out the field and draws which columns run behind or ahead, from `seed`.
pub fn column_field(config: &ColumnFieldConfig, seed: u64) -> Vec<Column> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xc01);
    let lifts = (config.design_height_m / config.lift_m.max(1e-6)).ceil() as usize;
    let mut columns = Vec::new();
    for iy in 0..config.columns_y {
        for ix in 0..config.columns_x {
            let k = columns.len();
            let start = k as f64 * config.stagger_days;
            let planned: Vec<Pour> = (0..lifts)
                .map(|i| Pour {
                    day: start + (i as f64 + 1.0) * config.days_per_lift,
                    lift_m: config.lift_m,
                })
                .collect();
            let draw: f64 = rng.random();
            let slip = if draw < config.share_behind {
                config.delay_days
            } else if draw < config.share_behind + config.share_ahead {
                -config.delay_days
            } else {
                0.0
            };
            let actual = planned
                .iter()
                .map(|p| Pour {
                    day: (p.day + slip).max(0.0),
                    ..*p
                })
                .collect();
            let shape = if k % 2 == 0 {
                ColumnShape::Rect {
                    width_m: config.section_m,
                    depth_m: config.section_m,
                }
            } else {
                ColumnShape::Round {
                    diameter_m: config.section_m,
                }
            };
            columns.push(Column {
                id: format!("C{}{}", (b'A' + (iy % 26) as u8) as char, ix + 1),
                x_m: config.origin_m[0] + f64::from(ix) * config.spacing_m,
                y_m: config.origin_m[1] + f64::from(iy) * config.spacing_m,
                shape,
                design_height_m: config.design_height_m,
                planned,
                actual,
            });
        }
    }
    columns
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heights_grow_by_pours_up_to_the_design_and_follow_the_true_schedule() {
        let columns = column_field(&ColumnFieldConfig::default(), 7);
        assert_eq!(columns.len(), 12);
        assert_eq!(columns[0].id, "CA1");
        assert_eq!(
            column_field(&ColumnFieldConfig::default(), 7),
            columns,
            "same seed, same field"
        );
        for c in &columns {
            let mut last = 0.0;
            for day in 0..40 {
                let h = c.true_height_at(f64::from(day));
                assert!(
                    h >= last && h <= c.design_height_m,
                    "{}: {h} on day {day}",
                    c.id
                );
                last = h;
            }
            assert_eq!(c.true_height_at(1e6), c.design_height_m);
            // A column behind plan is lower than planned while it is being built, and reaches the design
            // height delay_days later.
            let delay = c.delay_days();
            let finish = c.planned.last().map_or(0.0, |p| p.day);
            assert!((c.true_height_at(finish + delay) - c.design_height_m).abs() < 1e-12);
            if delay > 0.0 {
                assert!(c.true_height_at(finish) < c.planned_height_at(finish));
            }
        }
        let behind = columns.iter().filter(|c| c.delay_days() > 0.0).count();
        let ahead = columns.iter().filter(|c| c.delay_days() < 0.0).count();
        assert!(
            behind >= 1 && ahead + behind < columns.len(),
            "behind {behind}, ahead {ahead}"
        );
        assert!(matches!(columns[1].shape, ColumnShape::Round { .. }));
    }
}
