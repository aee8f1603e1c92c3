//! The convex hull of a point set in 3D, as the outward planes of its faces: what a collision mesh's hull
//! is to the self-filter (as `robot_body_filter` takes a mesh's convex hull).
//!
//! The incremental ("beneath-beyond") construction that Quickhull refines (Barber, Dobkin & Huhdanpaa,
//! *The Quickhull Algorithm for Convex Hulls*, ACM TOMS 22(4), 1996, §2): start from a tetrahedron of
//! extreme points; for each further point, the faces it sees (`n·p − d > ε`) are removed and the horizon
//! — the edges between a seen and an unseen face — is joined to the point. O(n·F), ample for collision
//! meshes of a few thousand vertices.

use nalgebra::{Point3, Vector3};

/// A face's outward unit normal and offset: the face lies on `n·x = d`, the hull on `n·x ≤ d`.
pub type Plane = (Vector3<f64>, f64);

/// Why no hull.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HullError {
    /// Fewer than four points, or all on one plane (a flat or empty mesh).
    #[error("{0} points span no volume: a hull needs four not on one plane")]
    Flat(usize),
    /// A coordinate is not finite.
    #[error("a point is not finite")]
    NotFinite,
}

#[derive(Debug, Clone)]
struct Face {
    v: [usize; 3],
    normal: Vector3<f64>,
    offset: f64,
}

fn face(points: &[Point3<f64>], v: [usize; 3]) -> Face {
    let [a, b, c] = v.map(|i| points[i]);
    let normal = (b - a).cross(&(c - a)).normalize();
    Face {
        v,
        normal,
        offset: normal.dot(&a.coords),
    }
}

/// The hull's face planes (outward) of `points`.
pub fn convex_hull(points: &[Point3<f64>]) -> Result<Vec<Plane>, HullError> {
    if points
        .iter()
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return Err(HullError::NotFinite);
    }
    let flat = || HullError::Flat(points.len());
    let first = points.first().ok_or_else(flat)?;
    let scale = points
        .iter()
        .map(|p| (p - first).amax())
        .fold(0.0, f64::max);
    let eps = 1e-9 * scale.max(1e-9);
    // The initial tetrahedron: the lowest-x point, the farthest from it, from their line, from their plane.
    let by = |f: &dyn Fn(&Point3<f64>) -> f64| {
        (0..points.len())
            .max_by(|&i, &j| f(&points[i]).total_cmp(&f(&points[j])))
            .ok_or_else(flat)
    };
    let i0 = by(&|p| -p.x)?;
    let i1 = by(&|p| (p - points[i0]).norm())?;
    let line = (points[i1] - points[i0]).normalize();
    let i2 = by(&|p| (p - points[i0]).cross(&line).norm())?;
    let n = (points[i1] - points[i0]).cross(&(points[i2] - points[i0]));
    if n.norm() <= eps * scale {
        return Err(flat());
    }
    let i3 = by(&|p| (p - points[i0]).dot(&n).abs())?;
    if (points[i3] - points[i0]).dot(&n.normalize()).abs() <= eps {
        return Err(flat());
    }
    let inside = Point3::from(
        (points[i0].coords + points[i1].coords + points[i2].coords + points[i3].coords) / 4.0,
    );
    let mut faces: Vec<Face> = [[i0, i1, i2], [i0, i1, i3], [i0, i2, i3], [i1, i2, i3]]
        .into_iter()
        .map(|v| {
            let f = face(points, v);
            match f.normal.dot(&inside.coords) > f.offset {
                true => face(points, [v[0], v[2], v[1]]),
                false => f,
            }
        })
        .collect();
    for (k, p) in points.iter().enumerate() {
        if [i0, i1, i2, i3].contains(&k) {
            continue;
        }
        let seen: Vec<bool> = faces
            .iter()
            .map(|f| f.normal.dot(&p.coords) - f.offset > eps)
            .collect();
        if !seen.iter().any(|s| *s) {
            continue;
        }
        let edges: Vec<(usize, usize)> = faces
            .iter()
            .zip(&seen)
            .filter(|(_, s)| **s)
            .flat_map(|(f, _)| [(f.v[0], f.v[1]), (f.v[1], f.v[2]), (f.v[2], f.v[0])])
            .collect();
        let horizon: Vec<(usize, usize)> = edges
            .iter()
            .filter(|(a, b)| !edges.contains(&(*b, *a)))
            .copied()
            .collect();
        let mut kept: Vec<Face> = faces
            .into_iter()
            .zip(&seen)
            .filter(|(_, s)| !**s)
            .map(|(f, _)| f)
            .collect();
        kept.extend(horizon.into_iter().map(|(a, b)| face(points, [a, b, k])));
        faces = kept;
    }
    Ok(faces.into_iter().map(|f| (f.normal, f.offset)).collect())
}

/// Whether `p` lies within `padding_m` of the hull of `planes` (each face pushed out by the padding).
pub fn hull_contains(planes: &[Plane], p: &Point3<f64>, padding_m: f64) -> bool {
    planes
        .iter()
        .all(|(n, d)| n.dot(&p.coords) - d <= padding_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (xorshift).
    fn unit(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn a_cube_s_hull_is_its_six_faces_and_inner_points_change_nothing() {
        let mut points: Vec<Point3<f64>> = (0..8)
            .map(|k| Point3::new(f64::from(k & 1), f64::from((k >> 1) & 1), f64::from(k >> 2)))
            .collect();
        let mut s = 7u64;
        points.extend((0..200).map(|_| Point3::new(unit(&mut s), unit(&mut s), unit(&mut s))));
        let planes = convex_hull(&points).expect("a cube");
        // Two triangles a face, all on the cube's six planes.
        assert_eq!(planes.len(), 12);
        for (n, d) in &planes {
            let axis = n.iamax();
            assert!((n[axis].abs() - 1.0).abs() < 1e-12, "{n}");
            assert!((d - if n[axis] > 0.0 { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
        assert!(hull_contains(&planes, &Point3::new(0.5, 0.5, 0.5), 0.0));
        assert!(!hull_contains(&planes, &Point3::new(1.05, 0.5, 0.5), 0.0));
        assert!(hull_contains(&planes, &Point3::new(1.05, 0.5, 0.5), 0.1));
    }

    #[test]
    fn points_on_a_sphere_are_each_within_their_hull_and_the_hull_within_the_sphere() {
        let mut s = 11u64;
        let points: Vec<Point3<f64>> = (0..600)
            .map(|_| {
                let z = 2.0 * unit(&mut s) - 1.0;
                let a = std::f64::consts::TAU * unit(&mut s);
                let r = (1.0 - z * z).sqrt();
                Point3::new(2.0 + r * a.cos(), -1.0 + r * a.sin(), 0.5 + z)
            })
            .collect();
        let planes = convex_hull(&points).expect("a ball");
        // Euler: a triangulated convex polyhedron of V vertices has 2V − 4 faces.
        assert_eq!(planes.len(), 2 * points.len() - 4);
        assert!(points.iter().all(|p| hull_contains(&planes, p, 1e-9)));
        let centre = Point3::new(2.0, -1.0, 0.5);
        assert!(hull_contains(&planes, &centre, 0.0));
        assert!(!hull_contains(&planes, &Point3::new(3.01, -1.0, 0.5), 0.0));
        assert!(planes
            .iter()
            .all(|(n, d)| (d - n.dot(&centre.coords)) <= 1.0 + 1e-9));
    }

    #[test]
    fn flat_and_broken_inputs_are_refused() {
        let square: Vec<Point3<f64>> = (0..4)
            .map(|k| Point3::new(f64::from(k & 1), f64::from(k >> 1), 0.0))
            .collect();
        assert_eq!(convex_hull(&square), Err(HullError::Flat(4)));
        assert_eq!(convex_hull(&[]), Err(HullError::Flat(0)));
        let mut bad = square.clone();
        bad.push(Point3::new(0.0, 0.0, f64::NAN));
        assert_eq!(convex_hull(&bad), Err(HullError::NotFinite));
    }
}
