//! People walking between random waypoints with pauses: a closed-form path per worker, so their position at
//! any time needs no stepping.

use super::config::WorkersConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One worker's walk: waypoints and the times they leave each (a loop).
#[derive(Debug, Clone, PartialEq)]
pub struct WorkerPath {
    points_m: Vec<[f64; 2]>,
    /// `(arrive_s, leave_s)` at each waypoint, within one loop of `period_s`.
    times_s: Vec<(f64, f64)>,
    period_s: f64,
}

impl WorkerPath {
    /// `config.count` workers drawn from `seed`.
    pub fn crew(config: &WorkersConfig, seed: u64) -> Vec<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x3017);
        (0..config.count)
            .map(|_| Self::draw(config, &mut rng))
            .collect()
    }

    fn draw(config: &WorkersConfig, rng: &mut ChaCha8Rng) -> Self {
        let mut points_m = Vec::new();
        for _ in 0..24 {
            let (r, a) = (
                config.area_radius_m * rng.random::<f64>().sqrt(),
                rng.random_range(0.0..std::f64::consts::TAU),
            );
            points_m.push([
                config.area_center_m[0] + r * a.cos(),
                config.area_center_m[1] + r * a.sin(),
            ]);
        }
        let mut times_s = Vec::new();
        let mut t = 0.0;
        for k in 0..points_m.len() {
            let pause = rng.random_range(5.0..40.0);
            times_s.push((t, t + pause));
            t += pause;
            let next = points_m[(k + 1) % points_m.len()];
            let d = (next[0] - points_m[k][0]).hypot(next[1] - points_m[k][1]);
            t += d / config.speed_m_s.max(0.1);
        }
        Self {
            points_m,
            times_s,
            period_s: t,
        }
    }

    /// Position at `t_s`, site frame, m.
    pub fn position_at(&self, t_s: f64) -> [f64; 2] {
        let t = t_s.rem_euclid(self.period_s.max(1e-9));
        let n = self.points_m.len();
        let k = self
            .times_s
            .partition_point(|(arrive, _)| *arrive <= t)
            .saturating_sub(1);
        let (_, leave) = self.times_s[k];
        let (a, b) = (self.points_m[k], self.points_m[(k + 1) % n]);
        if t <= leave {
            return a;
        }
        let next_arrive = self.times_s.get(k + 1).map_or(self.period_s, |x| x.0);
        let s = ((t - leave) / (next_arrive - leave).max(1e-9)).clamp(0.0, 1.0);
        [a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workers_stay_in_their_area_and_walk_at_their_speed() {
        let config = WorkersConfig {
            count: 3,
            area_center_m: [5.0, -2.0],
            area_radius_m: 8.0,
            speed_m_s: 1.2,
        };
        for w in WorkerPath::crew(&config, 9) {
            let mut last = w.position_at(0.0);
            for k in 1..3000 {
                let p = w.position_at(f64::from(k) * 0.5);
                assert!((p[0] - 5.0).hypot(p[1] + 2.0) <= 8.0 + 1e-9);
                let step = (p[0] - last[0]).hypot(p[1] - last[1]);
                assert!(step <= 1.2 * 0.5 + 1e-6, "walked {step} m in 0.5 s");
                last = p;
            }
        }
    }
}
