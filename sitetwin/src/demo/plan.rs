//! What a demo run simulates: the foundation loop (one excavator) or a named site scenario (one edge agent
//! per sensor), and the ground truth its summary is checked against.

use super::DemoArgs;
use sitetwin_analytics::grading::config::{DesignConfig, MachineSources};
use sitetwin_analytics::AnalyticsConfig;
use sitetwin_core::crs::SiteFrameTables;
use sitetwin_core::registration::targets::SurveyedSphere;
use sitetwin_core::Iso3;
use sitetwin_edge_agent::SelfFilterConfig;
use sitetwin_fusion_hub::calibration::CalibrationConfig;
use sitetwin_sim::site::{preset, sensors_of, Mount, SiteSim, World, SCENARIO_NAMES};
use sitetwin_sim::{Scenario, ScenarioConfig, Terrain};
use std::path::Path;

/// The source name of the loop's excavator.
pub const LOOP_SOURCE: &str = "excavator1";

/// The simulated span of `--duration-s 0`, s: 30 days, longer than anyone leaves a demo running
/// before the Ctrl-C that ends it.
pub const UNTIL_CTRL_C_S: f64 = 30.0 * 86_400.0;

/// The sources to run and how long.
pub struct Plan {
    /// Named scenario, if any.
    pub scenario: Option<String>,
    /// Simulated duration, s (after a run until Ctrl-C: the span the inputs reached).
    pub duration_s: f64,
    /// `--duration-s 0`: the run goes on until Ctrl-C.
    pub until_interrupted: bool,
    /// The loop's settings (for a scenario only `seed` and `duration_s` matter).
    pub sim: ScenarioConfig,
    /// One edge agent per source.
    pub sources: Vec<String>,
    /// Each source's self-filter: on for cab LiDARs, with their machine's model.
    pub self_filters: Vec<SelfFilterConfig>,
    /// Frames all sources produce.
    pub frames: u64,
    /// The hub's sphere registration: every mast, from the site's surveyed spheres.
    pub calibration: CalibrationConfig,
    /// Each mast's true `site_from_lidar`, to report the registrations' error against.
    pub mast_truth: Vec<(String, Iso3)>,
    /// Which sources ride on which excavator, for attributing grading.
    pub machines: Vec<MachineSources>,
    /// The simulated site's true frame (`--site-frame`).
    pub frame: SiteFrameTables,
    /// The frame the services get: `[site_crs]` and the calibration from the control points.
    pub services_frame: SiteFrameTables,
    /// The control points' residuals after that calibration.
    pub calibration_residuals: Vec<sitetwin_core::localisation::Residual>,
}

impl Plan {
    /// Resolves the arguments: a named scenario's sensors, or the loop's excavator.
    pub fn new(args: &DemoArgs) -> anyhow::Result<Self> {
        let until_interrupted = args.duration_s == Some(0.0);
        let requested_s = match until_interrupted {
            true => Some(UNTIL_CTRL_C_S),
            false => args.duration_s,
        };
        let mut plan = Self::for_duration(args, requested_s)?;
        if until_interrupted {
            plan.until_interrupted = true;
            plan.frames = 0; // unknown: the progress shows a spinner
        }
        Ok(plan)
    }

    /// The plan for `duration_s` of simulated time (`None`: the loop's or the scenario's default).
    fn for_duration(args: &DemoArgs, duration_s: Option<f64>) -> anyhow::Result<Self> {
        match &args.scenario {
            None => {
                let duration_s = duration_s.unwrap_or(60.0);
                let sim = ScenarioConfig {
                    seed: args.seed,
                    duration_s,
                    points_per_frame: args.points_per_frame,
                    ..ScenarioConfig::default()
                };
                sim.validate()?;
                Ok(Self {
                    scenario: None,
                    duration_s,
                    until_interrupted: false,
                    frames: Scenario::new(sim.clone()).frame_count(),
                    sim,
                    sources: vec![LOOP_SOURCE.to_string()],
                    // The loop renders no machine: nothing to filter.
                    self_filters: vec![SelfFilterConfig::default()],
                    calibration: CalibrationConfig::default(),
                    mast_truth: Vec::new(),
                    machines: Vec::new(),
                    frame: SiteFrameTables::default(),
                    services_frame: SiteFrameTables::default(),
                    calibration_residuals: Vec::new(),
                })
            }
            Some(name) => {
                let mut config = preset(name, args.seed).ok_or_else(|| {
                    anyhow::anyhow!(
                        "unknown scenario {name:?}; known: {}",
                        SCENARIO_NAMES.join(", ")
                    )
                })?;
                if let Some(d) = duration_s {
                    config.duration_s = d;
                }
                let frame = match &args.site_frame {
                    Some(path) => crate::site_frame::read_site_frame(path)?,
                    None => SiteFrameTables::default(),
                };
                config.site_crs = frame.site_crs;
                config.site_calibration = frame.site_calibration;
                config.validate()?;
                let duration_s = config.duration_s;
                let sensors = sensors_of(&config);
                let site = SiteSim::new(config.clone())?;
                let (calibration, mast_truth) = sphere_registration(&site);
                let (services_frame, calibration_residuals) =
                    crate::site_frame::surveyed(site.world(), &frame)?;
                Ok(Self {
                    scenario: Some(name.clone()),
                    duration_s,
                    until_interrupted: false,
                    sim: ScenarioConfig {
                        seed: args.seed,
                        duration_s,
                        site_crs: frame.site_crs,
                        site_calibration: frame.site_calibration,
                        ..ScenarioConfig::default()
                    },
                    frame,
                    services_frame,
                    calibration_residuals,
                    sources: sensors.iter().map(|s| s.source.clone()).collect(),
                    self_filters: sensors
                        .iter()
                        .map(|s| match s.mount {
                            Mount::Cab { machine } => SelfFilterConfig {
                                enabled: true,
                                machine: config.excavators[machine].model.name.clone(),
                                ..SelfFilterConfig::default()
                            },
                            _ => SelfFilterConfig::default(),
                        })
                        .collect(),
                    frames: sensors.iter().map(|s| s.frame_count(duration_s)).sum(),
                    calibration,
                    mast_truth,
                    machines: config
                        .excavators
                        .iter()
                        .enumerate()
                        .map(|(k, e)| MachineSources {
                            id: e.id.clone(),
                            sources: sensors
                                .iter()
                                .filter(|s| matches!(s.mount, Mount::Cab { machine } | Mount::Arm { machine } if machine == k))
                                .map(|s| s.source.clone())
                                .collect(),
                        })
                        .collect(),
                })
            }
        }
    }

    /// Analytics for the run: the scenario's design files written under `out/designs/` (the files a site
    /// would hand over: grading designs as LandXML, the truck template as PLY), the `[trucks]` and `[pit]`
    /// its site file would hold, and which sources ride on which machine.
    pub fn analytics(&self, out: &Path) -> anyhow::Result<AnalyticsConfig> {
        let Some(name) = &self.scenario else {
            return Ok(AnalyticsConfig::default());
        };
        let site = SiteSim::named_in(name, self.sim.seed, Some(self.duration_s), &self.frame)?;
        let written = crate::record::designs::write_designs(out, site.world())?;
        let files = &written.designs;
        let designs = site
            .world()
            .designs
            .iter()
            .filter_map(|d| {
                let (_, file) = files.iter().find(|(id, _)| *id == d.plane.id)?;
                Some(DesignConfig {
                    id: d.plane.id.clone(),
                    file: file.into(),
                    cell_m: d.cell_m,
                    tolerance_m: d.tolerance_m,
                    ..DesignConfig::default()
                })
            })
            .collect();
        let site_toml = crate::record::site_toml::SiteToml::new(&site, "", &written, &[]);
        let mut grading = sitetwin_analytics::grading::config::GradingConfig::default();
        if site.world().config().seconds_per_day >= 86_400.0 && !site.world().columns.is_empty() {
            // A project of days scanned hourly: one as-built surface per project day, not one per scan.
            grading.surface_interval_s = 86_400.0;
        }
        Ok(AnalyticsConfig {
            designs,
            machines: self.machines.clone(),
            trucks: site_toml.trucks,
            pit: site_toml.pit,
            columns: site_toml.columns.unwrap_or_default(),
            grading,
            base_dir: out.to_path_buf(),
            site_crs: self.services_frame.site_crs,
            site_calibration: self.services_frame.site_calibration,
            ..AnalyticsConfig::default()
        })
    }

    /// The true state at the end of the run.
    pub fn truth(&self) -> anyhow::Result<Truth> {
        match &self.scenario {
            None => Ok(Truth {
                terrain: Scenario::new(self.sim.clone()).terrain().clone(),
                world: None,
            }),
            Some(name) => {
                let mut site =
                    SiteSim::named_in(name, self.sim.seed, Some(self.duration_s), &self.frame)?;
                site.world_mut().advance_to(self.duration_s);
                let world = site.world().clone();
                Ok(Truth {
                    terrain: world.terrain().clone(),
                    world: Some(world),
                })
            }
        }
    }
}

/// The masts of `sim` registered from its surveyed spheres (none with fewer than three spheres), and
/// their true poses.
fn sphere_registration(sim: &SiteSim) -> (CalibrationConfig, Vec<(String, Iso3)>) {
    let survey = sim.world().survey();
    if survey.len() < 3 {
        return (CalibrationConfig::default(), Vec::new());
    }
    let masts: Vec<(String, Iso3)> = sim
        .sensors()
        .iter()
        .enumerate()
        .filter(|(_, s)| matches!(s.mount, Mount::Mast { .. }))
        .filter_map(|(k, s)| Some((s.source.clone(), sim.site_from_sensor(k)?)))
        .collect();
    let calibration = CalibrationConfig {
        sphere_sources: masts.iter().map(|(s, _)| s.clone()).collect(),
        spheres: survey
            .into_iter()
            .map(|(s, p)| SurveyedSphere {
                id: s.id,
                site_m: p.coords.into(),
                radius_m: s.radius_m,
            })
            .collect(),
        ..CalibrationConfig::default()
    };
    (calibration, masts)
}

/// Ground truth at the end of a run.
pub struct Truth {
    /// The true ground.
    pub terrain: Terrain,
    /// The site's state, for named scenarios.
    pub world: Option<World>,
}

impl Truth {
    /// What the scenario's analyses should find, as JSON (empty for the loop).
    pub fn scenario_json(&self) -> serde_json::Value {
        let Some(w) = &self.world else {
            return serde_json::json!({});
        };
        let graded: Vec<_> = (0..w.designs.len())
            .filter_map(|k| w.graded_truth(k).map(|(_, a, d)| (w.designs[k].plane.id.clone(), a, d)))
            .map(|(id, area, design)| serde_json::json!({"design_id": id, "graded_area_m2": area, "design_area_m2": design}))
            .collect();
        let trucks: Vec<_> = w
            .truck_truth()
            .into_iter()
            .map(|k| serde_json::json!({"truck_id": k.id, "volume_m3": k.volume_m3}))
            .collect();
        let columns = w.column_truth();
        let finished = columns
            .iter()
            .zip(&w.columns)
            .filter(|(t, c)| t.height_m >= c.design_height_m - 1e-9)
            .count();
        serde_json::json!({
            "grading": graded,
            "trucks": trucks,
            "columns": columns.len(),
            "columns_finished": finished,
            "soil_cut_m3": w.ledger.cut_m3,
        })
    }
}
