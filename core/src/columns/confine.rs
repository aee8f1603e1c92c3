//! Algorithm 3 of \[Photogrammetry\] §4.3.3: the points of a column between its internal and external
//! surfaces (P0), inside the internal one (P1), and outside (Pn: clutter, scaffolding, workers).

use super::{ColumnModel, Shells};
use nalgebra::Point3;

/// Where a point lies relative to a column's shells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Zone {
    /// Between the internal and external surfaces: the column's own surface.
    P0,
    /// Inside the internal surface.
    P1,
    /// Outside the external surface.
    Pn,
}

/// A column's points by zone, in the column frame (metres; `z` above the base).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Confinement {
    /// P0: the shell.
    pub p0: Vec<[f64; 3]>,
    /// P1: inside.
    pub p1: Vec<[f64; 3]>,
    /// How many points fell in Pn.
    pub pn: usize,
    /// The Pn points just outside the external surface's sides (within `ring_m`, column frame): formwork
    /// around a fresh lift shows there.
    pub ring: Vec<[f64; 3]>,
}

/// The zone of `p` (column frame).
pub fn zone_of(shells: &Shells, p: [f64; 3]) -> Zone {
    if shells.internal.contains(p) {
        Zone::P1
    } else if shells.external.contains(p) {
        Zone::P0
    } else {
        Zone::Pn
    }
}

/// Algorithm 3: classifies the site-frame points `site_xyz` against `column`'s `shells` (steps 2–4) and
/// returns P0 and P1 in the column frame with the count of Pn,
/// and the Pn points within [`RING_M`] outside its sides.
pub fn confine(column: &ColumnModel, shells: &Shells, site_xyz: &[[f64; 3]]) -> Confinement {
    let mut out = Confinement::default();
    let ring = super::shells::grow(&shells.external, RING_M);
    for p in site_xyz {
        let q = column.column_from_site(&Point3::from(*p));
        let q = [q.x, q.y, q.z];
        match zone_of(shells, q) {
            Zone::P0 => out.p0.push(q),
            Zone::P1 => out.p1.push(q),
            Zone::Pn => {
                out.pn += 1;
                if ring.contains(q) {
                    out.ring.push(q);
                }
            }
        }
    }
    out
}

/// How far outside the external surface [`Confinement::ring`] reaches, m: formwork panels stand 2–10 cm
/// off the faces.
pub const RING_M: f64 = 0.12;
