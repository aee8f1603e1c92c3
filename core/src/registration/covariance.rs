//! Local surface shape per point: the covariance of its `k` nearest neighbours, its normal, and the
//! plane-like covariance GICP uses (Segal, Haehnel & Thrun 2009, §III-C).
//!
//! Segal et al. replace each sample covariance by `R diag(ε, 1, 1) Rᵀ` with `R` its eigenvectors and the
//! `ε` axis along the normal (the smallest eigenvector): every point is treated as a piece of plane,
//! whatever the spread of its neighbours. Written with the unit normal `n`, that is
//! `C = I − (1 − ε) n nᵀ`. small_gicp's `estimate_covariances` does the same with `ε = 10⁻³` and
//! `k = 20` neighbours including the point itself, as here.

use super::jacobi::symmetric_eigen3;
use super::kdtree::KdTree3;
use super::parallel::map_indices;
use super::result::RegistrationError;
use nalgebra::{Matrix3, Vector3};

/// `ε` of the plane-like covariance: the variance along the normal relative to the in-plane ones.
pub const PLANE_EPSILON: f64 = 1e-3;

/// A downsampled cloud ready for registration: points, their tree, normals and plane covariances.
#[derive(Debug)]
pub struct PreparedCloud {
    /// Points, m, in the cloud's own frame.
    pub points_m: Vec<[f64; 3]>,
    /// A k-d tree over `points_m`.
    pub tree: KdTree3,
    /// Unit normal per point (sign arbitrary).
    pub normals: Vec<Vector3<f64>>,
    /// Plane-like covariance per point, `I − (1 − ε) n nᵀ`.
    pub covariances: Vec<Matrix3<f64>>,
}

/// The unit normal of the neighbourhood `points` (its covariance's smallest eigenvector, Segal eq. 5's
/// sample covariance); the z axis when the neighbourhood is a single point.
pub fn neighbourhood_normal(points: impl Iterator<Item = [f64; 3]>) -> Vector3<f64> {
    let mut sum = Vector3::zeros();
    let mut sum_outer = Matrix3::zeros();
    let mut n = 0.0;
    for p in points {
        let v = Vector3::from(p);
        sum += v;
        sum_outer += v * v.transpose();
        n += 1.0;
    }
    if n < 2.0 {
        return Vector3::z();
    }
    let mean = sum / n;
    smallest_eigenvector(&(sum_outer / n - mean * mean.transpose()))
}

/// The unit eigenvector of a symmetric positive semi-definite 3 × 3 matrix's smallest eigenvalue, in
/// closed form: the eigenvalue by Smith's trigonometric formula (Smith 1961, "Eigenvalues of a symmetric
/// 3 × 3 matrix"), the vector as the largest cross product of two rows of `A − λI` (as Eigen's
/// `computeDirect`, which small_gicp uses). Falls back to Jacobi ([`symmetric_eigen3`]) when the two
/// smallest eigenvalues coincide (a line-like neighbourhood) and the cross products vanish.
pub fn smallest_eigenvector(a: &Matrix3<f64>) -> Vector3<f64> {
    let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let q = a.trace() / 3.0;
    let p2 = (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2) + 2.0 * p1;
    if !(p2 > 0.0 && p2.is_finite()) {
        return Vector3::z(); // a multiple of the identity: every direction is an eigenvector
    }
    let p = (p2 / 6.0).sqrt();
    let b = (a - Matrix3::identity() * q) / p;
    let phi = (b.determinant() / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let m = a - Matrix3::identity() * smallest;
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = candidates
        .iter()
        .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))
        .copied()
        .unwrap_or_else(Vector3::z);
    let scale = p * p;
    if best.norm_squared() <= 1e-20 * scale * scale {
        let (_, vectors) = symmetric_eigen3(a);
        return vectors.column(2).into_owned();
    }
    best.normalize()
}

/// The plane-like covariance `R diag(ε, 1, 1) Rᵀ = I − (1 − ε) n nᵀ` of a point with unit normal `n`.
pub fn plane_covariance(normal: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() - (1.0 - PLANE_EPSILON) * normal * normal.transpose()
}

/// Builds the tree, normals and plane covariances of `points_m` from `k` nearest neighbours (the point
/// itself included) on `threads` threads.
///
/// # Errors
/// [`RegistrationError::EmptyCloud`] for no points, [`RegistrationError::TooFewPoints`] for fewer
/// than `max(k, 3)`.
pub fn prepare_cloud(
    points_m: Vec<[f64; 3]>,
    k: usize,
    threads: usize,
    which: &'static str,
) -> Result<PreparedCloud, RegistrationError> {
    let needed = k.max(3);
    if points_m.is_empty() {
        return Err(RegistrationError::EmptyCloud { which });
    }
    if points_m.len() < needed {
        return Err(RegistrationError::TooFewPoints {
            which,
            points: points_m.len(),
            needed,
        });
    }
    let tree = KdTree3::new(&points_m).ok_or(RegistrationError::EmptyCloud { which })?;
    let normals = map_indices(points_m.len(), threads, |i, scratch| {
        tree.nearest_k(&points_m[i], k, scratch);
        neighbourhood_normal(scratch.iter().map(|&j| points_m[j]))
    });
    let covariances = normals.iter().map(plane_covariance).collect();
    Ok(PreparedCloud {
        points_m,
        tree,
        normals,
        covariances,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_tilted_plane_gives_its_normal_and_a_flat_covariance() {
        // Points on the plane z = 0.5 x (normal ∝ (−0.5, 0, 1)).
        let points: Vec<[f64; 3]> = (0..25)
            .map(|i| {
                let (x, y) = ((i % 5) as f64 * 0.1, (i / 5) as f64 * 0.1);
                [x, y, 0.5 * x]
            })
            .collect();
        let n = neighbourhood_normal(points.iter().copied());
        let expect = Vector3::new(-0.5, 0.0, 1.0).normalize();
        assert!(n.dot(&expect).abs() > 1.0 - 1e-12, "{n}");
        let c = plane_covariance(&n);
        assert!(((c * n).norm() - PLANE_EPSILON).abs() < 1e-12);
        let in_plane = Vector3::y();
        assert!(((c * in_plane) - in_plane).norm() < 1e-12);
        let prepared = prepare_cloud(points, 20, 1, "target").expect("25 points suffice");
        assert!(prepared
            .normals
            .iter()
            .all(|m| m.dot(&expect).abs() > 0.999));
    }

    #[test]
    fn closed_form_smallest_eigenvector_matches_jacobi() {
        let mut rng = crate::registration::rng::SplitMix64::new(9);
        let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        for i in 0..2000 {
            // Flat-ish scatters (as neighbourhoods on surfaces are) and general ones.
            let flat = if i % 2 == 0 { 1e-3 } else { 1.0 };
            let x = nalgebra::Matrix3x4::from_fn(|r, _| u() * if r == 2 { flat } else { 1.0 });
            let rotation = nalgebra::Rotation3::from_euler_angles(u() * 6.0, u() * 6.0, u() * 6.0);
            let pts = rotation * x;
            let a = pts * pts.transpose();
            let (values, vectors) = symmetric_eigen3(&a);
            let got = smallest_eigenvector(&a);
            let expect = vectors.column(2).into_owned();
            let gap = (values[1] - values[2]) / values[0];
            if gap > 1e-6 {
                assert!(
                    got.dot(&expect).abs() > 1.0 - 1e-9 / gap,
                    "{a} → {got} vs {expect}"
                );
            }
            assert!((got.norm() - 1.0).abs() < 1e-12);
        }
        // A line: the two smallest eigenvalues coincide; any unit normal to it will do.
        let line = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(smallest_eigenvector(&line).x.abs() < 1e-12);
        assert_eq!(smallest_eigenvector(&Matrix3::identity()), Vector3::z());
    }

    #[test]
    fn too_few_points_is_a_typed_error() {
        let e = prepare_cloud(vec![[0.0; 3]; 5], 20, 1, "source").unwrap_err();
        assert_eq!(
            e,
            RegistrationError::TooFewPoints {
                which: "source",
                points: 5,
                needed: 20
            }
        );
        let e = prepare_cloud(Vec::new(), 20, 1, "target").unwrap_err();
        assert_eq!(e, RegistrationError::EmptyCloud { which: "target" });
    }
}
