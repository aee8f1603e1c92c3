use super::*;
use crate::registration::rng::SplitMix64;

fn brute_force(points: &[[f64; 3]], q: &[f64; 3]) -> Vec<(f64, usize)> {
    let mut d: Vec<(f64, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| ((0..3).map(|k| (p[k] - q[k]).powi(2)).sum(), i))
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    d
}

#[test]
fn nearest_and_k_nearest_match_brute_force() {
    let mut rng = SplitMix64::new(3);
    let mut uniform = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0;
    let points: Vec<[f64; 3]> = (0..2000)
        .map(|_| [uniform(), uniform(), uniform()])
        .collect();
    let tree = KdTree3::new(&points).expect("a non-empty tree");
    assert_eq!(tree.len(), 2000);
    let mut out = Vec::new();
    for _ in 0..200 {
        let q = [uniform(), uniform(), uniform()];
        let truth = brute_force(&points, &q);
        let (i, d2) = tree.nearest(&q);
        assert_eq!(i, truth[0].1);
        assert!((d2 - truth[0].0).abs() < 1e-4 * truth[0].0.max(1.0));
        tree.nearest_k(&q, 20, &mut out);
        let expect: Vec<usize> = truth[..20].iter().map(|t| t.1).collect();
        assert_eq!(out, expect);
        tree.nearest_k(&q, 40, &mut out); // more than the on-stack slots
        let expect: Vec<usize> = truth[..40].iter().map(|t| t.1).collect();
        assert_eq!(out, expect);
    }
    tree.nearest_k(&[0.0; 3], 5000, &mut out);
    assert_eq!(out.len(), 2000, "k is capped at the tree's size");
    assert!(KdTree3::new(&[]).is_none());
}

#[test]
fn nearest_within_finds_only_points_inside_the_radius() {
    let mut rng = SplitMix64::new(5);
    let mut uniform = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0;
    let points: Vec<[f64; 3]> = (0..500).map(|_| [uniform(), uniform(), 0.0]).collect();
    let tree = KdTree3::new(&points).expect("a non-empty tree");
    for _ in 0..300 {
        let q = [uniform(), uniform(), uniform() * 0.2];
        let truth = brute_force(&points, &q)[0];
        match tree.nearest_within(&q, 1.0) {
            Some((i, d2)) => {
                assert_eq!(i, truth.1);
                assert!(d2 <= 1.0 && (d2 - truth.0).abs() < 1e-4);
            }
            None => assert!(truth.0 > 1.0 - 1e-5, "missed {truth:?}"),
        }
    }
}

#[test]
fn tiny_and_duplicate_clouds_work() {
    let one = KdTree3::new(&[[1.0, 2.0, 3.0]]).expect("one point");
    assert_eq!(one.nearest(&[0.0; 3]).0, 0);
    let same = vec![[0.5; 3]; 100];
    let tree = KdTree3::new(&same).expect("duplicates");
    let mut out = Vec::new();
    tree.nearest_k(&[0.5; 3], 10, &mut out);
    assert_eq!(out.len(), 10);
    assert!(out.iter().all(|&i| i < 100));
}
