//! How the measured truck loads compare with the simulator's truth (issue #7's bound: the volume within
//! 1 % of the true load at completion), matched by truck id.

use sitetwin_analytics::loading::LoadOutcome;
use sitetwin_sim::site::World;
use sitetwin_sim::SIM_EPOCH_NS;

/// One truck's measured against true load.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LoadAccuracy {
    /// Truck id.
    pub truck_id: String,
    /// Volume analytics measured, m³.
    pub volume_m3: f64,
    /// Volume in the vessel at the end of the run (a departed truck's load does not change), m³.
    pub truth_volume_m3: f64,
    /// (measured − true) / true, %.
    pub error_percent: f64,
    /// Passes counted.
    pub passes: usize,
    /// Buckets the simulated excavator dumped into the truck.
    pub truth_passes: usize,
    /// Arrival measured and true, s of simulated time.
    pub arrived_s: f64,
    /// True arrival, s.
    pub truth_arrived_s: Option<f64>,
    /// Completion measured, s.
    pub complete_s: Option<f64>,
    /// True completion (the load reached the fleet's `leave_at_completion`), s.
    pub truth_complete_s: Option<f64>,
    /// Departure measured, s.
    pub departed_s: Option<f64>,
    /// True departure, s.
    pub truth_departed_s: Option<f64>,
    /// Confidence of the last estimate.
    pub confidence: f64,
}

fn sim_s(ns: i64) -> f64 {
    (ns - SIM_EPOCH_NS) as f64 * 1e-9
}

/// Each measured load against `world`'s truck of the same id (loads of unknown trucks are left out).
pub fn load_accuracy(outcomes: &[LoadOutcome], world: &World) -> Vec<LoadAccuracy> {
    outcomes
        .iter()
        .filter_map(|o| {
            let k = world.trucks.iter().find(|k| k.id == o.truck_id)?;
            let truth = k.vessel.volume_m3();
            Some(LoadAccuracy {
                truck_id: o.truck_id.clone(),
                volume_m3: o.volume_m3,
                truth_volume_m3: truth,
                error_percent: if truth > 0.0 {
                    100.0 * (o.volume_m3 - truth) / truth
                } else {
                    f64::NAN
                },
                passes: o.passes,
                truth_passes: k.dumps,
                arrived_s: sim_s(o.arrived_ns),
                truth_arrived_s: k.arrive_s,
                complete_s: o.complete_ns.map(sim_s),
                truth_complete_s: k.full_s,
                departed_s: o.departed_ns.map(sim_s),
                truth_departed_s: k.leave_s.filter(|&l| l <= world.t_s()),
                confidence: o.confidence,
            })
        })
        .collect()
}

/// `12.3 s` or `—`.
pub fn seconds(s: Option<f64>) -> String {
    s.map_or_else(|| "—".to_string(), |s| format!("{s:.1} s"))
}
