//! One load: a truck found at the stand, its vessel surveyed by every source that sees it, the volume,
//! passes, loading point and completion (\[OPERA\] §2.3.3).
//!
//! Estimates are held back until the next presence check confirms the truck still stands where it was
//! registered: a truck driving off is binned into a stale vessel frame for a few seconds before its fitness
//! drops, and those estimates must not become the load. Each estimate carries its own cloud's presence score;
//! when a check fails, the held estimates whose cloud still showed the truck at its pose are kept (the last
//! level, scanned in the seconds before the truck drove off), the rest dropped.
//!
//! The load is the settled level of the volume series (a scan with the bucket over the vessel, or soil still
//! falling, does not move it), less the **tare**: the level of the empty vessel before the first pass, as the
//! same masts see it through the same registered pose. A registration 1 cm high reads every cell 1 cm low,
//! −0.08 m³ on a 7.6 m² floor; the tare cancels it. An empty vessel read below its floor is always tared
//! (no soil is negative: the pose is off); a truck that arrives with more than [`MAX_TARE_M`] of mean fill
//! above it is not (it brought a load, which counts toward completion).

use sitetwin_core::loading::height_grid::without_view_edges;
use sitetwin_core::loading::{
    loaded_volume, loading_point, Pass, PassDetector, ScanOutcome, SurveyConfig, VesselConfig,
    VesselModel, VesselSurvey, VolumeEstimate,
};
use sitetwin_core::Iso3;
use std::collections::BTreeMap;

/// Per cell, the median of the surfaces that observe it (the mean of the middle two of an even count: of two
/// masts' readings, the higher is no likelier right, and taking it read the bag's loads 0.3–0.4 % high).
fn median_over(surfaces: impl Iterator<Item = Vec<Option<f64>>>) -> Vec<Option<f64>> {
    let surfaces: Vec<Vec<Option<f64>>> = surfaces.collect();
    let cells = surfaces.iter().map(Vec::len).max().unwrap_or(0);
    (0..cells)
        .map(|i| {
            let mut v: Vec<f64> = surfaces
                .iter()
                .filter_map(|s| s.get(i).copied().flatten())
                .collect();
            if v.is_empty() {
                return None;
            }
            v.sort_by(f64::total_cmp);
            let n = v.len();
            Some(0.5 * (v[(n - 1) / 2] + v[n / 2]))
        })
        .collect()
}

/// The largest mean height of the empty vessel's reading that is taken as its tare, m.
pub const MAX_TARE_M: f64 = 0.03;

/// One estimate of the load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Capture time of the scan, ns.
    pub stamp_ns: i64,
    /// The volume of this scan and its shares (not tared).
    pub volume: VolumeEstimate,
    /// The load after this scan: the series' settled level less the tare, m³ (NaN until confirmed).
    pub settled_m3: f64,
    /// Scans in the scanning source's survey since its view of the load last changed.
    pub scans: usize,
    /// The loading point, site frame, m.
    pub loading_point_m: Option<[f64; 3]>,
    /// The scanning cloud's own exterior fitness at the truck's pose over its source's first (`None`
    /// before that source's first presence check).
    pub presence: Option<f64>,
}

/// A pass found in the volume series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassEvent {
    /// Capture time of the first estimate at the new level, ns.
    pub stamp_ns: i64,
    /// Load after the pass, m³.
    pub volume_m3: f64,
    /// Time since the previous pass, or since the arrival for the first, s.
    pub cycle_s: f64,
}

/// One truck's load, from arrival to departure.
#[derive(Debug)]
pub struct TruckLoad {
    /// Truck id.
    pub id: String,
    /// Arrival (the confirming match's newest cloud), ns.
    pub arrived_ns: i64,
    /// `site_from_template`.
    pub site_from_truck: Iso3,
    /// Fitness at the last presence check.
    pub fitness: f64,
    /// Completion (the first confirmed estimate at or above the threshold), ns.
    pub complete_ns: Option<i64>,
    /// Confirmed estimates, oldest first.
    pub history: Vec<Estimate>,
    /// Passes, oldest first.
    pub passes: Vec<PassEvent>,
    site_from_vessel: Iso3,
    floor_area_m2: f64,
    tare_m3: Option<f64>,
    /// One survey per source, each compared with its own earlier scans (two masts see different parts of a
    /// flank's cell); a change any source sees restarts every window at that scan (`changed_s`).
    surveys: BTreeMap<String, VesselSurvey>,
    /// When a source last saw the load change, s since the arrival: every survey starts over there.
    changed_s: f64,
    detector: PassDetector,
    pending: Vec<Estimate>,
    /// Each source's exterior fitness at its first presence check, which later checks are measured against.
    pub(super) references: std::collections::BTreeMap<String, f64>,
    /// Capture time of the last presence check, ns.
    pub(super) last_check_ns: i64,
    /// Presence checks below the threshold in a row, and the first one's capture time.
    pub(super) misses: (usize, i64),
    /// Capture time of the next presence check, ns.
    pub(super) next_check_ns: i64,
    /// Whether the pose was refined on the standing truck ([`Self::reregister`]); scans wait for it.
    pub(super) settled: bool,
}

impl TruckLoad {
    /// A truck `id` found at `site_from_truck` with `fitness`, at `stamp_ns`.
    pub fn new(
        id: String,
        stamp_ns: i64,
        site_from_truck: Iso3,
        fitness: f64,
        model: &VesselModel,
        min_pass_m3: f64,
        pass_confirm: usize,
    ) -> Self {
        Self {
            id,
            arrived_ns: stamp_ns,
            site_from_vessel: model.site_from_vessel(&site_from_truck),
            site_from_truck,
            fitness,
            floor_area_m2: model.length_m * model.width_m,
            tare_m3: None,
            complete_ns: None,
            history: Vec::new(),
            passes: Vec::new(),
            surveys: BTreeMap::new(),
            changed_s: f64::NEG_INFINITY,
            detector: PassDetector::new(min_pass_m3, pass_confirm),
            pending: Vec::new(),
            references: Default::default(),
            last_check_ns: i64::MIN,
            misses: (0, 0),
            next_check_ns: stamp_ns,
            settled: false,
        }
    }

    /// The pose refined on the standing truck: the vessel frame moves there and what was measured in the
    /// old one (surveys, held estimates, presence references) starts over. Before the first pass.
    pub(super) fn reregister(&mut self, site_from_truck: Iso3, model: &VesselModel) {
        self.site_from_truck = site_from_truck;
        self.site_from_vessel = model.site_from_vessel(&site_from_truck);
        self.surveys.clear();
        self.pending.clear();
        self.references.clear();
        self.changed_s = f64::NEG_INFINITY;
    }

    fn t_s(&self, stamp_ns: i64) -> f64 {
        (stamp_ns - self.arrived_ns) as f64 * 1e-9
    }

    /// Bins `source`'s cloud (site frame) into the vessel and queues the estimate it gives; `None` when
    /// no point fell into the vessel, or the cloud was captured before the arrival (a source the hub
    /// caught up on late still shows the truck before).
    pub fn scan(
        &mut self,
        model: &VesselModel,
        config: &VesselConfig,
        source: &str,
        stamp_ns: i64,
        site_xyz: &[[f32; 3]],
        presence: Option<f64>,
    ) -> Option<Estimate> {
        if stamp_ns < self.arrived_ns {
            return None;
        }
        let mut grid = model.grid(config);
        if model.bin(&mut grid, &self.site_from_vessel, site_xyz, config) == 0 {
            return None;
        }
        let t_s = self.t_s(stamp_ns);
        if t_s < self.changed_s {
            return None; // captured before the load last changed (a source the hub delivered late)
        }
        let survey = self
            .surveys
            .entry(source.to_string())
            .or_insert_with(|| VesselSurvey::new(SurveyConfig::default()));
        let outcome = survey.add(t_s, source, grid);
        let scans = survey.len();
        let layout = survey.layout()?.clone();
        if outcome == ScanOutcome::Changed {
            // The load changed for every source: one whose view of the change was too small to tell (a
            // distant mast seeing a strip of the vessel) would hold the old level in the median.
            self.changed_s = t_s;
            for (other, survey) in &mut self.surveys {
                if other != source {
                    survey.forget_before(t_s);
                }
            }
        }
        // Each source's edge of view reads high (`without_view_edges`): the others, or the fill, have those cells.
        let surface = median_over(
            self.surveys
                .values()
                .map(|s| without_view_edges(&s.surface(), layout.nx)),
        );
        let highest = median_over(self.surveys.values().map(VesselSurvey::highest));
        // The floor is the template's, moved by T (\[OPERA\] §2.3.3); the empty vessel reads within 0.01 m³.
        let volume = loaded_volume(model, &layout, &surface, 0.0);
        let estimate = Estimate {
            stamp_ns,
            volume,
            settled_m3: f64::NAN,
            scans,
            loading_point_m: loading_point(
                model,
                &layout,
                &highest,
                &self.site_from_vessel,
                config,
            ),
            presence,
        };
        tracing::trace!(
            source,
            t_s,
            ?outcome,
            scans,
            volume_m3 = volume.volume_m3,
            observed = volume.observed_share,
            "vessel scan"
        );
        self.pending.push(estimate);
        Some(estimate)
    }

    /// The truck is still there: the held estimates of surveys with at least `min_scans` scans since the
    /// load last changed (the first scans after a dump often still hold the bucket) and `min_observed_share`
    /// of the vessel seen become the load's; returns them with the passes they complete.
    pub fn confirm(
        &mut self,
        min_scans: usize,
        min_observed_share: f64,
    ) -> (Vec<Estimate>, Vec<PassEvent>) {
        self.confirm_where(min_scans, min_observed_share, None)
    }

    /// The presence check failed (the truck is leaving): of the held estimates, those whose own cloud still
    /// showed the truck at its pose (`presence` ≥ `min_presence`) are confirmed as by [`Self::confirm`], the
    /// rest dropped. A truck driving off 8 s after its last dump leaves one or two rounds of scans of the
    /// final load between the last passing check and the failing one; they are the load's last level.
    pub fn confirm_present(
        &mut self,
        min_scans: usize,
        min_observed_share: f64,
        min_presence: f64,
    ) -> (Vec<Estimate>, Vec<PassEvent>) {
        self.confirm_where(min_scans, min_observed_share, Some(min_presence))
    }

    fn confirm_where(
        &mut self,
        min_scans: usize,
        min_observed_share: f64,
        min_presence: Option<f64>,
    ) -> (Vec<Estimate>, Vec<PassEvent>) {
        let present = |e: &Estimate| match min_presence {
            None => true,
            Some(m) => e.presence.is_some_and(|p| p >= m),
        };
        let mut confirmed: Vec<Estimate> = std::mem::take(&mut self.pending)
            .into_iter()
            .filter(|e| {
                e.scans >= min_scans && e.volume.observed_share >= min_observed_share && present(e)
            })
            .collect();
        let mut passes = Vec::new();
        for e in &mut confirmed {
            let pass = self
                .detector
                .update(self.t_s(e.stamp_ns), e.volume.volume_m3);
            if self.passes.is_empty() {
                // Before the first pass the vessel is as it arrived: its level is the tare, if it is empty.
                let level = pass.map_or(self.detector.level_m3(), |p| Some(p.volume_before_m3));
                // Below the floor is no soil but the pose: always the tare. Above it, up to MAX_TARE_M.
                self.tare_m3 = level.filter(|v| *v <= MAX_TARE_M * self.floor_area_m2);
            }
            if let Some(p) = pass {
                passes.push(self.record_pass(&p));
            }
            e.settled_m3 = self.volume_m3().unwrap_or(f64::NAN);
        }
        self.history.extend(confirmed.iter().copied());
        (confirmed, passes)
    }

    /// The truck has left: a last pass whose estimates agreed but were too few to confirm (the truck drove
    /// off soon after the dump) is taken from at least `min` of them; returns it.
    pub fn finish(&mut self, min: usize) -> Option<PassEvent> {
        let p = self.detector.finish(min)?;
        Some(self.record_pass(&p))
    }

    /// Records the detector's pass `p` as the load's next, tared, with its cycle time.
    fn record_pass(&mut self, p: &Pass) -> PassEvent {
        let stamp_ns = self.arrived_ns + (p.t_s * 1e9) as i64;
        let previous = self.passes.last().map_or(self.arrived_ns, |q| q.stamp_ns);
        let pass = PassEvent {
            stamp_ns,
            volume_m3: p.volume_after_m3 - self.tare(),
            cycle_s: (stamp_ns - previous) as f64 * 1e-9,
        };
        self.passes.push(pass);
        pass
    }

    /// Estimates held for the next presence check.
    pub fn pending_len(&self) -> usize {
        self.pending.len()
    }

    fn tare(&self) -> f64 {
        self.tare_m3.unwrap_or(0.0)
    }

    /// The load now: the settled level of the volume series less the tare, m³.
    pub fn volume_m3(&self) -> Option<f64> {
        self.detector.level_m3().map(|v| v - self.tare())
    }

    /// The newest confirmed estimate.
    pub fn latest(&self) -> Option<&Estimate> {
        self.history.last()
    }
}
