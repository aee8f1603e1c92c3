//! A column's height fused over scans. Between pours concrete does not change, so each scan's estimate of
//! the same height is one more measurement of it: the inverse-variance weighted mean of the estimates
//! (the product of their Gaussians, as the elevation map fuses heights, \[Molaei\] eq 4–5) until one
//! disagrees beyond a gate — a new lift, or a first sight — which starts the track anew. A column hidden
//! behind taller ones, its top glimpsed by five points a scan, reads within a millimetre after a few
//! scans instead of within the noise of five points.

/// The fused height of one column.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HeightTrack {
    /// Fused height above the base, m.
    pub height_m: f64,
    /// Its variance, m².
    pub variance_m2: f64,
    /// Scans fused into it.
    pub scans: u32,
}

impl HeightTrack {
    /// A track of one estimate.
    pub fn new(height_m: f64, sigma_m: f64) -> Self {
        Self {
            height_m,
            variance_m2: sigma_m * sigma_m,
            scans: 1,
        }
    }

    /// The standard deviation of the fused height, m.
    pub fn sigma_m(&self) -> f64 {
        self.variance_m2.sqrt()
    }
}

/// Fuses the estimate `height_m` ± `sigma_m` into `track`: the inverse-variance mean when the two differ by
/// at most `gate_sigmas` combined standard deviations, else a new track of the estimate. A non-finite or
/// non-positive `sigma_m` starts a new track.
pub fn fuse_height(
    track: Option<HeightTrack>,
    height_m: f64,
    sigma_m: f64,
    gate_sigmas: f64,
) -> HeightTrack {
    let fresh = HeightTrack::new(height_m, sigma_m);
    let Some(t) = track else {
        return fresh;
    };
    let v = sigma_m * sigma_m;
    if !(v.is_finite() && v > 0.0 && t.variance_m2 > 0.0) {
        return fresh;
    }
    let gate = gate_sigmas * (t.variance_m2 + v).sqrt();
    if (height_m - t.height_m).abs() > gate {
        return fresh;
    }
    let (w_t, w_e) = (1.0 / t.variance_m2, 1.0 / v);
    HeightTrack {
        height_m: (w_t * t.height_m + w_e * height_m) / (w_t + w_e),
        variance_m2: 1.0 / (w_t + w_e),
        scans: t.scans + 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::columns::test_support::gauss;
    use crate::registration::rng::SplitMix64;

    /// Twenty scans of a 1.2 m column at ±3 mm each fuse to within 1.5 mm (3σ of 3/√20 mm); a lift of
    /// 1.2 m starts a new track; an estimate of no stated precision starts one too.
    #[test]
    fn scans_of_one_height_fuse_and_a_new_lift_restarts() {
        let mut rng = SplitMix64::new(4);
        let mut track = None;
        for _ in 0..20 {
            track = Some(fuse_height(
                track,
                1.2 + 0.003 * gauss(&mut rng),
                0.003,
                3.0,
            ));
        }
        let t = track.expect("a track");
        assert_eq!(t.scans, 20);
        assert!((t.height_m - 1.2).abs() < 0.0015, "{t:?}");
        assert!((t.sigma_m() - 0.003 / 20f64.sqrt()).abs() < 1e-9, "{t:?}");
        let lifted = fuse_height(Some(t), 2.4, 0.003, 3.0);
        assert_eq!((lifted.height_m, lifted.scans), (2.4, 1));
        assert_eq!(fuse_height(Some(t), 1.2, f64::NAN, 3.0).scans, 1);
    }
}
