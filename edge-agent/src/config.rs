//! Edge agent configuration (`sitetwin edge --config edge.toml`); see `deploy/edge.toml`.

use sitetwin_bus::ZenohConfig;
use sitetwin_proto::codec::CodecSpec;
use sitetwin_sim::ScenarioConfig;

/// Everything an edge agent needs. Every field has a documented default; no file means defaults.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EdgeConfig {
    /// Site name (one key chunk: `A-Z a-z 0-9 _ - .`).
    pub site: String,
    /// This agent's source name, unique on the site.
    pub source: String,
    /// Simulation speed relative to real time; 0 runs as fast as the link and CPU allow.
    pub speed_factor: f64,
    /// How long to wait at start for a subscriber (the hub) before publishing anyway, s.
    pub wait_for_subscribers_s: f64,
    /// Health period in capture time, s.
    pub health_interval_s: f64,
    /// Point filtering before encoding.
    pub filter: FilterConfig,
    /// The kinematic self-filter (off by default: it needs the machine's model).
    pub self_filter: crate::SelfFilterConfig,
    /// Payload codec.
    pub codec: CodecConfig,
    /// Store-and-forward queue of encoded clouds (`queue/config.rs`).
    pub queue: crate::QueueConfig,
    /// Zenoh connection.
    pub zenoh: ZenohConfig,
    /// A named site scenario (`grading`, `loading`, `columns`, `site`) to simulate instead of `sim`'s
    /// foundation loop; the agent then publishes the sensor named `source` of that site, with `sim.seed`
    /// and `sim.duration_s`. Empty: the loop.
    pub scenario: String,
    /// The simulated source (`input.kind = "sim"`, the default).
    pub sim: ScenarioConfig,
    /// Where frames come from: the simulator, a ROS 2 bag or point-cloud files.
    pub input: crate::InputConfig,
    /// Where the machine pose comes from (EKF, the source's poses, or truth) and de-skew.
    pub pose: crate::PoseConfig,
    /// Apply the calibrations the hub publishes for this source (sphere registration, refinement against
    /// the map) to the frames' `site_from_sensor` (default true; `calibration.rs`).
    pub apply_calibration: bool,
}

impl Default for EdgeConfig {
    fn default() -> Self {
        Self {
            site: "demo".into(),
            source: "excavator1".into(),
            speed_factor: 0.0,
            wait_for_subscribers_s: 30.0,
            health_interval_s: 1.0,
            filter: FilterConfig::default(),
            self_filter: crate::SelfFilterConfig::default(),
            codec: CodecConfig::default(),
            queue: crate::QueueConfig::default(),
            zenoh: ZenohConfig::default(),
            scenario: String::new(),
            sim: ScenarioConfig::default(),
            input: crate::InputConfig::default(),
            pose: crate::PoseConfig::default(),
            apply_calibration: true,
        }
    }
}

impl EdgeConfig {
    /// Checks what would otherwise fail later: names usable in keys, codec parameters, ranges.
    pub fn validate(&self) -> Result<(), crate::EdgeError> {
        sitetwin_proto::keys::check_name("site", &self.site)?;
        sitetwin_proto::keys::check_name("source", &self.source)?;
        self.codec.spec().validate()?;
        self.queue.validate().map_err(crate::EdgeError::Config)?;
        self.sim
            .validate()
            .map_err(|e| crate::EdgeError::Config(e.to_string()))?;
        if self.self_filter.enabled {
            self.self_filter
                .description(&self.input.joint_map)
                .map_err(crate::EdgeError::Config)?;
        }
        self.input.validate().map_err(crate::EdgeError::Config)?;
        self.pose
            .validate()
            .map_err(|e| crate::EdgeError::Config(e.to_string()))?;
        if !self.scenario.is_empty() && self.input.kind == crate::InputKind::Sim {
            crate::source::SiteSource::new(&self.scenario, &self.source, &self.sim)?;
        }
        if !(self.filter.voxel_m.is_finite() && self.filter.voxel_m >= 0.0) {
            return Err(crate::EdgeError::Config(format!(
                "filter.voxel_m must be ≥ 0, got {}",
                self.filter.voxel_m
            )));
        }
        if !(self.filter.min_range_m >= 0.0 && self.filter.max_range_m > self.filter.min_range_m) {
            return Err(crate::EdgeError::Config(format!(
                "filter range [{}, {}] m is empty",
                self.filter.min_range_m, self.filter.max_range_m
            )));
        }
        Ok(())
    }
}

/// Range filtering.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    /// Points closer than this to the sensor are dropped, m.
    pub min_range_m: f64,
    /// Points farther than this are dropped, m.
    pub max_range_m: f64,
    /// Voxel downsampling: one point per cube of this side, m; 0 keeps every point. A mapping
    /// stream at a 10 cm map cell needs one point per few cm; a column-progress stream keeps all.
    pub voxel_m: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            min_range_m: 0.5,
            max_range_m: 120.0,
            voxel_m: 0.0,
        }
    }
}

/// Codec settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CodecConfig {
    /// Quantisation step, m (max XYZ error is half of it).
    pub resolution_m: f64,
    /// Intensity bits: 0 or 8.
    pub intensity_bits: u8,
}

impl Default for CodecConfig {
    fn default() -> Self {
        let spec = CodecSpec::default();
        Self {
            resolution_m: spec.resolution_m,
            intensity_bits: spec.intensity_bits,
        }
    }
}

impl CodecConfig {
    /// The codec spec on the wire.
    pub fn spec(&self) -> CodecSpec {
        CodecSpec {
            id: CodecSpec::default().id,
            resolution_m: self.resolution_m,
            intensity_bits: self.intensity_bits,
        }
    }
}
