//! People walking between random waypoints with pauses: a closed-form path per worker, so their position at
//! any time needs no stepping. Nobody walks through a column: waypoints and the straight legs between them
//! keep clear of every [`KeepOut`].

use super::config::WorkersConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A disc nobody walks into (a column and the space a body needs beside it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepOut {
    /// Centre, site frame, m.
    pub center_m: [f64; 2],
    /// Radius, m.
    pub radius_m: f64,
}

impl KeepOut {
    /// Whether the leg from `a` to `b` stays outside the disc.
    fn clears(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let (px, py) = (self.center_m[0] - a[0], self.center_m[1] - a[1]);
        let s = if len2 > 0.0 {
            ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (px - s * dx).hypot(py - s * dy) > self.radius_m
    }
}

/// Draws waypoints until one whose leg from `from` (and on to `to`, when given) clears `keep_out`; after
/// 200 tries the walker stays where it is.
fn next_waypoint(
    config: &WorkersConfig,
    keep_out: &[KeepOut],
    from: Option<[f64; 2]>,
    to: Option<[f64; 2]>,
    rng: &mut ChaCha8Rng,
) -> Option<[f64; 2]> {
    (0..200).find_map(|_| {
        let (r, a) = (
            config.area_radius_m * rng.random::<f64>().sqrt(),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        let p = [
            config.area_center_m[0] + r * a.cos(),
            config.area_center_m[1] + r * a.sin(),
        ];
        let leg = |a: [f64; 2], b: [f64; 2]| keep_out.iter().all(|k| k.clears(a, b));
        let ok = leg(from.unwrap_or(p), p) && to.is_none_or(|t| leg(p, t));
        ok.then_some(p)
    })
}

/// One worker's walk: waypoints and the times they leave each (a loop).
#[derive(Debug, Clone, PartialEq)]
pub struct WorkerPath {
    points_m: Vec<[f64; 2]>,
    /// `(arrive_s, leave_s)` at each waypoint, within one loop of `period_s`.
    times_s: Vec<(f64, f64)>,
    period_s: f64,
}

impl WorkerPath {
    /// `config.count` workers drawn from `seed`, keeping out of `keep_out`.
    pub fn crew(config: &WorkersConfig, seed: u64, keep_out: &[KeepOut]) -> Vec<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x3017);
        (0..config.count)
            .map(|_| Self::draw(config, keep_out, &mut rng))
            .collect()
    }

    fn draw(config: &WorkersConfig, keep_out: &[KeepOut], rng: &mut ChaCha8Rng) -> Self {
        let mut points_m: Vec<[f64; 2]> = Vec::new();
        for k in 0..24 {
            let from = points_m.last().copied();
            // The last leg closes the loop.
            let to = (k == 23).then(|| points_m.first().copied()).flatten();
            let next = next_waypoint(config, keep_out, from, to, rng)
                .or(from)
                .unwrap_or(config.area_center_m);
            points_m.push(next);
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
        for w in WorkerPath::crew(&config, 9, &[]) {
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

    #[test]
    fn workers_walk_around_columns() {
        let config = WorkersConfig {
            count: 4,
            area_center_m: [0.0, 0.0],
            area_radius_m: 10.0,
            speed_m_s: 1.2,
        };
        let keep_out: Vec<KeepOut> = (0..4)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| KeepOut {
                center_m: [-9.0 + 6.0 * f64::from(i), -6.0 + 6.0 * f64::from(j)],
                radius_m: 0.9,
            })
            .collect();
        let mut nearest = f64::INFINITY;
        for w in WorkerPath::crew(&config, 42, &keep_out) {
            for k in 0..20_000 {
                let p = w.position_at(f64::from(k) * 0.25);
                for c in &keep_out {
                    nearest = nearest.min((p[0] - c.center_m[0]).hypot(p[1] - c.center_m[1]));
                }
            }
        }
        assert!(
            nearest > 0.9,
            "a worker came {nearest} m from a column's centre"
        );
        // Without the keep-out the same crew walks through them.
        let mut through = f64::INFINITY;
        for w in WorkerPath::crew(&config, 42, &[]) {
            for k in 0..20_000 {
                let p = w.position_at(f64::from(k) * 0.25);
                for c in &keep_out {
                    through = through.min((p[0] - c.center_m[0]).hypot(p[1] - c.center_m[1]));
                }
            }
        }
        assert!(through < 0.9, "the check cannot fail: {through}");
    }
}
