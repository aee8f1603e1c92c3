//! The operator of an excavator: dig cycles as bucket-edge waypoints in the machine frame, turned into joint
//! angles by inverse kinematics (`core::kinematics::excavator_ik`).
//!
//! A cycle is a list of [`Move`]s: position above the cut, penetrate, drag (the edge cuts the ground wherever
//! it is below it), lift (a share of the load spills), swing to the dump, dump, and back. Grading cycles
//! work a design in lanes and layers, the last layer at design level with the operator's level error and an
//! occasional over-dig (\[Molaei\] §3); loading cycles dig the mound's face and fill the standing truck.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// What happens when a move ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MoveEvent {
    /// Nothing.
    None,
    /// A share of the load falls off the bucket where it is.
    Spill(f64),
    /// The bucket empties over the dump target.
    Dump,
}

/// One smooth move of the bucket edge from where it is to `tip_m` (machine frame) with the last link at
/// `pitch_rad`, taking `duration_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// Target edge position, machine frame, m.
    pub tip_m: [f64; 3],
    /// Target bucket pitch, rad.
    pub pitch_rad: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Event at the end.
    pub event: MoveEvent,
}

/// Where a cycle dumps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DumpAt {
    /// Over this machine-frame point at this height (a truck's vessel, a spoil heap).
    Point([f64; 3]),
}

/// Level error of the operator's final passes: 1σ, m, and the chance and depth of an over-dig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorSkill {
    /// Level error (1σ) of a finishing pass, m.
    pub level_sigma_m: f64,
    /// Chance that a finishing pass digs too deep.
    pub overdig_probability: f64,
    /// How much too deep, m.
    pub overdig_m: f64,
    /// Share of the load lost on lifting out of the cut: uniform in this range.
    pub spill_share: (f64, f64),
}

impl Default for OperatorSkill {
    fn default() -> Self {
        Self {
            level_sigma_m: 0.03,
            overdig_probability: 0.15,
            overdig_m: 0.12,
            spill_share: (0.02, 0.08),
        }
    }
}

/// One digging pass along a straight line in the machine frame, from `far` to `near`, at edge height
/// `floor_z_m` (machine frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pass {
    /// Start of the drag (x, y), machine frame, m.
    pub far_m: [f64; 2],
    /// End of the drag, m.
    pub near_m: [f64; 2],
    /// Edge height during the drag, machine frame, m.
    pub floor_z_m: f64,
    /// Ground height at the start, machine frame (to place the approach above it), m.
    pub ground_z_m: f64,
    /// An over-dig on part of the drag: from and to (shares of the drag) and how much deeper, m.
    pub overdig: Option<(f64, f64, f64)>,
}

/// The moves of one dig-and-dump cycle.
pub fn cycle(pass: &Pass, dump: DumpAt, spill_share: f64) -> Vec<Move> {
    let above = pass.ground_z_m + 0.6;
    let DumpAt::Point(dump_m) = dump;
    let mv = |tip_m, pitch_rad, duration_s, event| Move {
        tip_m,
        pitch_rad,
        duration_s,
        event,
    };
    let mut moves = vec![
        mv(
            [pass.far_m[0], pass.far_m[1], above],
            -1.3,
            4.0,
            MoveEvent::None,
        ),
        mv(
            [pass.far_m[0], pass.far_m[1], pass.floor_z_m],
            -1.7,
            1.5,
            MoveEvent::None,
        ),
    ];
    // The drag, split where the operator digs too deep for a stretch.
    let along = |s: f64, dz: f64| {
        [
            pass.far_m[0] + (pass.near_m[0] - pass.far_m[0]) * s,
            pass.far_m[1] + (pass.near_m[1] - pass.far_m[1]) * s,
            pass.floor_z_m + dz,
        ]
    };
    let pitch_at = |s: f64| -1.7 - 0.6 * s;
    let stops: Vec<(f64, f64)> = match pass.overdig {
        Some((a, b, depth)) => vec![
            (a, 0.0),
            (a + 0.05, -depth),
            (b - 0.05, -depth),
            (b, 0.0),
            (1.0, 0.0),
        ],
        None => vec![(1.0, 0.0)],
    };
    let mut last = 0.0;
    for (s, dz) in stops {
        moves.push(mv(
            along(s, dz),
            pitch_at(s),
            (8.0 * (s - last)).max(0.2),
            MoveEvent::None,
        ));
        last = s;
    }
    moves.extend([
        mv(
            [pass.near_m[0], pass.near_m[1], pass.floor_z_m + 0.05],
            -2.6,
            0.5,
            MoveEvent::Spill(spill_share),
        ),
        mv(
            [pass.near_m[0] + 0.5, pass.near_m[1], above + 1.2],
            -2.8,
            2.5,
            MoveEvent::None,
        ),
        mv(dump_m, -2.8, 5.0, MoveEvent::None),
        mv(
            [dump_m[0], dump_m[1], dump_m[2] + 0.2],
            -0.4,
            2.0,
            MoveEvent::Dump,
        ),
    ]);
    moves
}

/// The passes that grade a machine-frame rectangle `[x0, x1] × [y0, y1]` from ground level `ground_z_m`
/// down to `design_z_m`: lanes 0.85 bucket widths apart, equal roughing layers (the last 3 cm above design),
/// then a finishing layer at design level with the operator's level error and occasional over-digs.
pub fn grading_passes(
    rect_m: [f64; 4],
    ground_z_m: f64,
    design_z_m: f64,
    bucket_width_m: f64,
    layer_m: f64,
    skill: &OperatorSkill,
    rng: &mut ChaCha8Rng,
) -> Vec<Pass> {
    let [x0, x1, y0, y1] = rect_m;
    let lanes = ((y1 - y0) / (0.85 * bucket_width_m)).ceil().max(1.0) as usize;
    let lane_y = |k: usize| {
        if lanes == 1 {
            0.5 * (y0 + y1)
        } else {
            y0 + 0.4 * bucket_width_m
                + (y1 - y0 - 0.8 * bucket_width_m) * k as f64 / (lanes - 1) as f64
        }
    };
    let depth = (ground_z_m - design_z_m).max(0.0);
    let layers = (depth / layer_m.max(0.01)).ceil().max(1.0) as usize;
    let noise = Normal::new(0.0, skill.level_sigma_m.max(0.0)).ok();
    let mut passes = Vec::new();
    for layer in 1..=layers + 1 {
        for k in 0..lanes {
            let (floor_z_m, overdig) = if layer <= layers {
                // Roughing layers; the last one stops 3 cm above design for the finishing pass.
                let z = ground_z_m - depth * layer as f64 / layers as f64;
                (z.max(design_z_m + 0.03), None)
            } else {
                // The finishing pass aims at design level with the operator's error, and now and then
                // digs too deep over a stretch of the lane.
                let error = noise.map_or(0.0, |n| n.sample(rng));
                let overdig = (rng.random::<f64>() < skill.overdig_probability).then(|| {
                    let start = rng.random_range(0.1..0.7);
                    (start, start + rng.random_range(0.1..0.25), skill.overdig_m)
                });
                (design_z_m + error, overdig)
            };
            passes.push(Pass {
                far_m: [x1 - 0.3, lane_y(k)],
                near_m: [x0 + 0.3, lane_y(k)],
                floor_z_m,
                ground_z_m,
                overdig,
            });
        }
    }
    passes
}

/// Smoothstep `3s² − 2s³`: zero velocity at both ends of a move.
pub fn ease(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn grading_passes_cover_the_lanes_and_end_at_design_level() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let skill = OperatorSkill {
            level_sigma_m: 0.0,
            overdig_probability: 0.0,
            ..OperatorSkill::default()
        };
        let passes = grading_passes(
            [2.8, 6.8, -1.0, 1.0],
            0.0,
            -0.5,
            0.8,
            0.13,
            &skill,
            &mut rng,
        );
        // 2 m wide at 0.85 × 0.8 m per lane: 3 lanes; 0.5 m at 0.13 m per layer: 4 layers plus finishing.
        assert_eq!(passes.len(), 3 * 5);
        let last: Vec<_> = passes.iter().rev().take(3).collect();
        assert!(last.iter().all(|p| (p.floor_z_m + 0.5).abs() < 1e-12));
        // The last roughing layer leaves 3 cm for the finishing pass.
        assert!(passes[9..12]
            .iter()
            .all(|p| (p.floor_z_m + 0.47).abs() < 1e-12));
        let ys: Vec<f64> = passes[..3].iter().map(|p| p.far_m[1]).collect();
        assert!((ys[0] + 0.68).abs() < 1e-9 && ys[1].abs() < 1e-9 && (ys[2] - 0.68).abs() < 1e-9);
        // Layers go down monotonically.
        assert!(passes
            .windows(3)
            .step_by(3)
            .all(|w| w[0].floor_z_m >= passes[passes.len() - 1].floor_z_m));
    }

    #[test]
    fn a_cycle_spills_on_lifting_and_dumps_last() {
        let pass = Pass {
            far_m: [6.0, 0.0],
            near_m: [3.0, 0.0],
            floor_z_m: -0.3,
            ground_z_m: 0.0,
            overdig: Some((0.2, 0.4, 0.1)),
        };
        let moves = cycle(&pass, DumpAt::Point([1.0, 5.0, 2.5]), 0.05);
        let spill = moves.iter().position(|m| m.event == MoveEvent::Spill(0.05));
        // Approach, penetrate, five drag stretches (the over-dig splits it), then the spill on lifting.
        assert_eq!(spill, Some(7));
        assert!(
            (moves[4].tip_m[2] + 0.4).abs() < 1e-12,
            "over-dig stretch 0.1 m deeper"
        );
        assert_eq!(moves.last().map(|m| m.event), Some(MoveEvent::Dump));
        assert!(moves.iter().all(|m| m.duration_s > 0.0));
    }
}
