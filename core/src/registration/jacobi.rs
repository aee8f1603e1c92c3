//! Eigen-decomposition of a symmetric 3 × 3 matrix by cyclic Jacobi rotations (Golub & Van Loan §8.5).
//!
//! `rigid` builds its SVD on this rather than on `nalgebra`'s SVD, which can return wrong singular
//! values for rank-deficient input (nalgebra issue #1172) — exactly the cross-covariance of three
//! matched points. Jacobi is unconditionally convergent and accurate to machine precision on small
//! symmetric matrices.

use nalgebra::{Matrix3, Vector3};

/// Eigenvalues sorted in descending order and the matching unit eigenvectors as columns, with
/// `det(vectors) = +1` (a rotation).
pub fn symmetric_eigen3(a: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let mut m = *a;
    let mut v = Matrix3::identity();
    let scale = m.abs().max().max(f64::MIN_POSITIVE);
    for _sweep in 0..50 {
        let off = m[(0, 1)].powi(2) + m[(0, 2)].powi(2) + m[(1, 2)].powi(2);
        if off.sqrt() <= 1e-15 * scale {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[(p, q)].abs() <= f64::MIN_POSITIVE {
                continue;
            }
            // The rotation angle that zeroes m[p][q] (G&VL algorithm 8.5.1, the smaller root).
            let theta = (m[(q, q)] - m[(p, p)]) / (2.0 * m[(p, q)]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            let mut j = Matrix3::identity();
            j[(p, p)] = c;
            j[(q, q)] = c;
            j[(p, q)] = s;
            j[(q, p)] = -s;
            m = j.transpose() * m * j;
            v *= j;
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &k| m[(k, k)].total_cmp(&m[(i, i)]));
    let values = Vector3::new(
        m[(order[0], order[0])],
        m[(order[1], order[1])],
        m[(order[2], order[2])],
    );
    let mut vectors =
        Matrix3::from_columns(&[v.column(order[0]), v.column(order[1]), v.column(order[2])]);
    if vectors.determinant() < 0.0 {
        vectors.column_mut(2).neg_mut();
    }
    (values, vectors)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(a: Matrix3<f64>) {
        let (values, vectors) = symmetric_eigen3(&a);
        let back = vectors * Matrix3::from_diagonal(&values) * vectors.transpose();
        assert!(
            (back - a).norm() <= 1e-12 * a.norm().max(1.0),
            "{a} → {back}"
        );
        assert!((vectors.transpose() * vectors - Matrix3::identity()).norm() < 1e-12);
        assert!((vectors.determinant() - 1.0).abs() < 1e-12);
        assert!(values[0] >= values[1] && values[1] >= values[2]);
    }

    #[test]
    fn decomposes_full_rank_deficient_and_repeated_cases() {
        check(Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0));
        check(Matrix3::repeat(1.0)); // rank one, the all-ones family of nalgebra #1172
        check(Matrix3::zeros());
        check(Matrix3::identity() * 2.0); // one eigenvalue three times
        let b = Matrix3::new(1.0, 2.0, 2.0, 2.0, -1.0, -1.0, 2.0, 1.0, -1.0);
        check(b.transpose() * b); // the full-rank matrix #1172 reports wrong values for
        let (values, _) = symmetric_eigen3(&Matrix3::repeat(1.0));
        assert!(
            (values[0] - 3.0).abs() < 1e-13 && values[1].abs() < 1e-13 && values[2].abs() < 1e-13
        );
    }
}
