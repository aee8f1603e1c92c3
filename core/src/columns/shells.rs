//! Algorithm 1 of \[Photogrammetry\] §4.3.1: internal and external surfaces offset from the six faces of a
//! column (a box, or a cylinder for a round column), in the column frame.

use super::{ColumnModel, Section};

/// A solid in the column frame, from `z_min_m` to `z_max_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solid {
    /// An axis-aligned box: `|x| ≤ half_x_m`, `|y| ≤ half_y_m`.
    Box {
        /// Half extent along `x`, m.
        half_x_m: f64,
        /// Half extent along `y`, m.
        half_y_m: f64,
        /// Bottom, m.
        z_min_m: f64,
        /// Top, m.
        z_max_m: f64,
    },
    /// An upright cylinder about the column axis.
    Cylinder {
        /// Radius, m.
        radius_m: f64,
        /// Bottom, m.
        z_min_m: f64,
        /// Top, m.
        z_max_m: f64,
    },
}

impl Solid {
    /// Whether `p` (column frame) is inside or on the solid.
    pub fn contains(&self, p: [f64; 3]) -> bool {
        match *self {
            Solid::Box {
                half_x_m,
                half_y_m,
                z_min_m,
                z_max_m,
            } => {
                p[0].abs() <= half_x_m
                    && p[1].abs() <= half_y_m
                    && (z_min_m..=z_max_m).contains(&p[2])
            }
            Solid::Cylinder {
                radius_m,
                z_min_m,
                z_max_m,
            } => p[0].hypot(p[1]) <= radius_m && (z_min_m..=z_max_m).contains(&p[2]),
        }
    }

    /// Whether the horizontal position of `p` is inside the solid's footprint.
    pub fn footprint_contains(&self, x_m: f64, y_m: f64) -> bool {
        match *self {
            Solid::Box {
                half_x_m, half_y_m, ..
            } => x_m.abs() <= half_x_m && y_m.abs() <= half_y_m,
            Solid::Cylinder { radius_m, .. } => x_m.hypot(y_m) <= radius_m,
        }
    }
}

/// The pair of surfaces around one column: `external` (S_e0…S_e5) and `internal` (S_i0…S_i5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shells {
    /// The faces moved out by the offset.
    pub external: Solid,
    /// The faces moved in by the offset (empty when the offset exceeds half the section).
    pub internal: Solid,
}

/// Algorithm 1: every face of `column` (four sides or the cylinder's mantle, bottom and top) moved out by
/// `offset_m` (D_off1) into the external solid and in by `offset_m` (D_off2) into the internal one.
pub fn offset_shells(column: &ColumnModel, offset_m: f64) -> Shells {
    let h = column.design_height_m;
    let (lo_e, hi_e) = (-offset_m, h + offset_m);
    let (lo_i, hi_i) = (offset_m, (h - offset_m).max(offset_m));
    match column.section {
        Section::Rect { width_m, depth_m } => {
            let solid = |dx: f64, lo, hi| Solid::Box {
                half_x_m: (0.5 * width_m + dx).max(0.0),
                half_y_m: (0.5 * depth_m + dx).max(0.0),
                z_min_m: lo,
                z_max_m: hi,
            };
            Shells {
                external: solid(offset_m, lo_e, hi_e),
                internal: solid(-offset_m, lo_i, hi_i),
            }
        }
        Section::Round { diameter_m } => {
            let solid = |dr: f64, lo, hi| Solid::Cylinder {
                radius_m: (0.5 * diameter_m + dr).max(0.0),
                z_min_m: lo,
                z_max_m: hi,
            };
            Shells {
                external: solid(offset_m, lo_e, hi_e),
                internal: solid(-offset_m, lo_i, hi_i),
            }
        }
    }
}

/// `solid` with its sides moved in by `margin_m` (its heights kept).
pub fn shrink(solid: &Solid, margin_m: f64) -> Solid {
    match *solid {
        Solid::Box {
            half_x_m,
            half_y_m,
            z_min_m,
            z_max_m,
        } => Solid::Box {
            half_x_m: (half_x_m - margin_m).max(0.0),
            half_y_m: (half_y_m - margin_m).max(0.0),
            z_min_m,
            z_max_m,
        },
        Solid::Cylinder {
            radius_m,
            z_min_m,
            z_max_m,
        } => Solid::Cylinder {
            radius_m: (radius_m - margin_m).max(0.0),
            z_min_m,
            z_max_m,
        },
    }
}

/// The column's own section (midway between the shells) shrunk by `margin_m`, as a solid of the external
/// shell's heights.
pub fn section_footprint(shells: &Shells, margin_m: f64) -> Solid {
    let offset_m = match (shells.external, shells.internal) {
        (Solid::Box { half_x_m: e, .. }, Solid::Box { half_x_m: i, .. }) => 0.5 * (e - i),
        (Solid::Cylinder { radius_m: e, .. }, Solid::Cylinder { radius_m: i, .. }) => 0.5 * (e - i),
        _ => 0.0,
    };
    shrink(&shells.external, offset_m + margin_m)
}

/// `solid` with its sides moved out by `margin_m` (its heights kept).
pub fn grow(solid: &Solid, margin_m: f64) -> Solid {
    shrink(solid, -margin_m)
}
