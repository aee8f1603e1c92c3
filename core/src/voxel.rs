//! Voxel-grid downsampling: keep one point per occupied cube of side `voxel_m`.
//!
//! The kept point is the first one in the frame's order that falls in its voxel — a measured point,
//! not a centroid, so intensity and per-point time stay those of a real return and no surface is
//! blurred by averaging. (PCL's `VoxelGrid` keeps the centroid; its `ApproximateVoxelGrid` and
//! kiss-icp's `VoxelDownsample` keep one point per voxel, as here.)

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

/// Bits per axis in a packed voxel key: ±2²⁰ voxels (±10 km at 1 cm).
const AXIS_BITS: u32 = 21;
const AXIS_LIMIT: i64 = 1 << (AXIS_BITS - 1);

/// The voxel of `p`, packed into one `u64`; `None` outside the key's range or for non-finite input.
fn voxel_key(p: &[f32; 3], inv_voxel_m: f64) -> Option<u64> {
    let mut key = 0u64;
    for v in p {
        let x = f64::from(*v) * inv_voxel_m;
        // floor(x) for |x| < 2²⁰ without a libm call (the baseline x86-64 target has no `roundsd`);
        // the range test also rejects NaN and ±∞.
        if x.is_nan() || x.abs() >= AXIS_LIMIT as f64 - 1.0 {
            return None;
        }
        let t = x as i64;
        let i = t - i64::from((t as f64) > x);
        key = (key << AXIS_BITS) | ((i + AXIS_LIMIT) as u64);
    }
    Some(key)
}

/// A multiplicative hash for packed voxel keys (Fx-style): one multiply, the keys already mix all
/// three axes, and SipHash's DoS resistance buys nothing on sensor data.
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 =
                (self.0.rotate_left(5) ^ u64::from(*b)).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, v: u64) {
        // Folded multiply: the high and low halves of the 128-bit product, so both the bucket
        // index (low bits) and hashbrown's control byte (top bits) get entropy from every axis.
        let m = u128::from(v) * 0x9e37_79b9_7f4a_7c15;
        self.0 = (m as u64) ^ ((m >> 64) as u64);
    }
}

/// Which points to keep: the first of each occupied voxel of side `voxel_m` (points outside ±10⁶
/// voxels of the origin or non-finite are dropped). `voxel_m ≤ 0` keeps every point.
pub fn voxel_keep(xyz: &[[f32; 3]], voxel_m: f64) -> Vec<bool> {
    let mut keep = vec![true; xyz.len()];
    voxel_thin(xyz, voxel_m, &mut keep);
    keep
}

/// Clears `keep[i]` for every point that is not the first kept point of its voxel; points already
/// cleared are skipped and take no voxel. `voxel_m ≤ 0` changes nothing.
pub fn voxel_thin(xyz: &[[f32; 3]], voxel_m: f64, keep: &mut [bool]) {
    if !(voxel_m.is_finite() && voxel_m > 0.0) {
        return;
    }
    let inv = 1.0 / voxel_m;
    let mut seen: HashSet<u64, BuildHasherDefault<KeyHasher>> =
        HashSet::with_capacity_and_hasher(xyz.len() / 4, BuildHasherDefault::default());
    // Scan order puts neighbours next to each other: most repeats are the previous point's voxel.
    let mut previous = None;
    for (p, k) in xyz.iter().zip(keep.iter_mut()) {
        if !*k {
            continue;
        }
        let key = voxel_key(p, inv);
        *k = match key {
            None => false,
            Some(key) if previous == Some(key) => false,
            Some(key) => seen.insert(key),
        };
        if key.is_some() {
            previous = key;
        }
    }
}

/// The centroid of the points in each occupied voxel of side `voxel_m`, in first-seen voxel order, in
/// f64 (small_gicp's `voxelgrid_sampling`, which registration mirrors so both see the same cloud).
/// Non-finite points and points outside the key range are dropped; `voxel_m ≤ 0` keeps every finite point.
pub fn voxel_centroids(xyz: &[[f32; 3]], voxel_m: f64) -> Vec<[f64; 3]> {
    let finite = xyz.iter().filter(|p| p.iter().all(|c| c.is_finite()));
    let as_f64 = |p: &[f32; 3]| p.map(f64::from);
    if !(voxel_m.is_finite() && voxel_m > 0.0) {
        return finite.map(as_f64).collect();
    }
    let inv = 1.0 / voxel_m;
    let mut slot: HashMap<u64, u32, BuildHasherDefault<KeyHasher>> =
        HashMap::with_capacity_and_hasher(xyz.len() / 4, BuildHasherDefault::default());
    let mut sums: Vec<([f64; 3], u32)> = Vec::with_capacity(xyz.len() / 4);
    let mut previous: Option<(u64, usize)> = None;
    for p in finite {
        let Some(key) = voxel_key(p, inv) else {
            continue;
        };
        let i = match previous {
            Some((k, i)) if k == key => i,
            _ => *slot.entry(key).or_insert_with(|| {
                sums.push(([0.0; 3], 0));
                (sums.len() - 1) as u32
            }) as usize,
        };
        previous = Some((key, i));
        let (sum, n) = &mut sums[i];
        for k in 0..3 {
            sum[k] += f64::from(p[k]);
        }
        *n += 1;
    }
    sums.into_iter()
        .map(|(sum, n)| sum.map(|v| v / f64::from(n)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_point_per_voxel_the_first_one() {
        let xyz = [
            [0.01, 0.01, 0.01],
            [0.09, 0.02, 0.05], // same 10 cm voxel as the first
            [0.11, 0.0, 0.0],   // next voxel in x
            [-0.01, 0.0, 0.0],  // negative side: its own voxel
            [f32::NAN, 0.0, 0.0],
            [1e9, 0.0, 0.0], // outside the key range
            [0.11, 0.05, 0.05],
        ];
        assert_eq!(
            voxel_keep(&xyz, 0.1),
            [true, false, true, true, false, false, false]
        );
        assert_eq!(voxel_keep(&xyz, 0.0), [true; 7]);
    }

    #[test]
    fn a_dense_plane_thins_to_its_voxel_count() {
        // 100 × 100 points 1 cm apart on a 1 m² plane: 10 cm voxels leave 10 × 10.
        let xyz: Vec<[f32; 3]> = (0..10_000)
            .map(|i| {
                [
                    (i % 100) as f32 * 0.01 + 0.005,
                    (i / 100) as f32 * 0.01 + 0.005,
                    0.5,
                ]
            })
            .collect();
        let kept = voxel_keep(&xyz, 0.1).iter().filter(|k| **k).count();
        assert_eq!(kept, 100);
    }

    #[test]
    fn centroids_average_each_voxel() {
        let xyz = [
            [0.01, 0.01, 0.01],
            [0.11, 0.0, 0.0],
            [0.09, 0.03, 0.05], // back in the first voxel: averaged with the first point
            [f32::NAN, 0.0, 0.0],
        ];
        let c = voxel_centroids(&xyz, 0.1);
        assert_eq!(c.len(), 2);
        let expect = [0.05, 0.02, 0.03];
        assert!((0..3).all(|k| (c[0][k] - expect[k]).abs() < 1e-7), "{c:?}");
        assert!((c[1][0] - 0.11).abs() < 1e-7);
        assert_eq!(voxel_centroids(&xyz, 0.0).len(), 3);
    }
}
