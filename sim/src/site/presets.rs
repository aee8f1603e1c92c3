//! The named scenarios, each a [`SiteConfig`] with a seed and a duration.
//!
//! - `grading`: \[Molaei\]'s experiment. A 2 m × 4 m target (2 m deep from the machine, 4 m across, where the
//!   cab LiDAR, tilted 40° down, sees it), 10 cm grid and tolerance, design 50 cm below the initial flat
//!   ground, one PC138US-class excavator with a 1.2 m grading bucket grading it in lanes and layers.
//! - `loading`: \[OPERA\]'s use case. A ZX200-class excavator digs a mound and loads three trucks arriving in
//!   sequence, each stopped off the stand's nominal pose and loaded its own way (several heaps, one heap,
//!   levelled); two mast LiDARs over the pit, four over the truck stand (three of them 9 m high on both
//!   sides of the truck), eleven calibration spheres.
//! - `columns`: \[Photogrammetry\]'s use case. A 4 × 3 grid of columns rising over six project days, three mast
//!   LiDARs scanning once an hour, some columns behind or ahead of plan, workers among them.
//! - `site`: all of these on one site, with the column schedule compressed (one project day per 120 s).

use super::config::{
    ExcavatorConfig, GradingDesignConfig, LoadPattern, MastConfig, MoundConfig, SiteConfig,
    TaskConfig, TruckFleetConfig, WorkersConfig,
};
use crate::columns::ColumnFieldConfig;
use crate::lidar::LidarModel;
use crate::scene::SphereConfig;
use crate::terrain::TerrainConfig;
use crate::truck::VesselConfig;
use sitetwin_core::machine::ExcavatorModel;

/// The names [`preset`] knows.
pub const SCENARIO_NAMES: [&str; 4] = ["grading", "loading", "columns", "site"];

/// The named scenario with `seed`, or `None` for an unknown name.
pub fn preset(name: &str, seed: u64) -> Option<SiteConfig> {
    let config = match name {
        "grading" => grading(),
        "loading" => loading(),
        "columns" => columns(),
        "site" => site(),
        _ => return None,
    };
    Some(SiteConfig { seed, ..config })
}

fn flat(extent_m: f64, resolution_m: f64) -> TerrainConfig {
    TerrainConfig {
        waves: 0,
        amplitude_m: 0.0,
        extent_m,
        resolution_m,
        ..TerrainConfig::default()
    }
}

fn sphere(id: &str, x_m: f64, y_m: f64) -> SphereConfig {
    SphereConfig {
        id: id.into(),
        x_m,
        y_m,
        height_m: 1.6,
        radius_m: 0.25,
    }
}

/// A mast at `position_m`, `height_m` up, looking at `target_m`.
fn mast(
    id: &str,
    position_m: [f64; 2],
    target_m: [f64; 2],
    lidar: LidarModel,
    every_s: f64,
) -> MastConfig {
    MastConfig {
        id: id.into(),
        position_m,
        height_m: 6.0,
        yaw_deg: (target_m[1] - position_m[1])
            .atan2(target_m[0] - position_m[0])
            .to_degrees(),
        pitch_down_deg: 22.0,
        lidar,
        scan_every_s: every_s,
        frames_per_scan: 1,
        extrinsic_error_m: 0.03,
        extrinsic_error_deg: 0.5,
    }
}

/// Where the loading stand's vessel is when a truck stops on the stand: the stand [1, 7.5] plus the vessel's
/// centre in the truck frame (2.4 m behind the truck's centre).
const VESSEL_CENTRE_M: [f64; 2] = [-1.4, 7.5];

/// A 9 m HAP mast over a truck stand, pitched so the vessel sits in the upper part of its 25° view (the
/// spheres farther out in the lower): from 9 m at about 8 m the near wall hides under 0.6 m of the floor,
/// and masts on both sides of the truck see what the other's near wall hides.
fn stand_mast(id: &str, position_m: [f64; 2], vessel_m: [f64; 2]) -> MastConfig {
    let height_m = 9.0;
    let distance = (vessel_m[0] - position_m[0]).hypot(vessel_m[1] - position_m[1]);
    MastConfig {
        height_m,
        pitch_down_deg: ((height_m - 2.0) / distance).atan().to_degrees() - 6.0,
        ..mast(id, position_m, vessel_m, LidarModel::hap(), 2.0)
    }
}

fn grading_machine(
    id: &str,
    position_m: [f64; 2],
    design_id: &str,
    spoil_m: [f64; 2],
) -> ExcavatorConfig {
    ExcavatorConfig {
        id: id.into(),
        position_m,
        task: TaskConfig::Grading {
            design_id: design_id.into(),
            spoil_m,
        },
        // Tilted so its 25° fan (27.5°–52.5° down from 2.8 m) covers the pad's floor 50 cm down from
        // 2.5 m to 6.3 m ahead of the sensor, where it grades.
        cab_pitch_down_deg: 40.0,
        // A grading (ditch-cleaning) bucket: wide, for few lanes.
        bucket_width_m: 1.2,
        // A machine-control installation calibrates its cab sensor (the default 2 cm / 0.5° error of a tape
        // measure would bias heights 4 cm at the pad's 5 m range, close to the ±10 cm tolerance).
        extrinsic_error_m: 0.005,
        extrinsic_error_deg: 0.1,
        ..ExcavatorConfig::default()
    }
}

fn loading_machine(id: &str, position_m: [f64; 2], dig_m: [f64; 2]) -> ExcavatorConfig {
    ExcavatorConfig {
        id: id.into(),
        model: ExcavatorModel::zx200(),
        position_m,
        drive_in_m: 4.0,
        drive_in_s: 10.0,
        task: TaskConfig::Loading {
            dig_m,
            heap_m: [position_m[0], position_m[1] - 7.0],
        },
        profilometer: Some(LidarModel::profilometer()),
        bucket_m3: 0.8,
        bucket_width_m: 1.0,
        ..ExcavatorConfig::default()
    }
}

fn fleet(stand_m: [f64; 2]) -> TruckFleetConfig {
    TruckFleetConfig {
        stand_m,
        first_arrival_s: 25.0,
        vessel: VesselConfig {
            inner_length_m: 3.6,
            inner_width_m: 2.1,
            depth_m: 0.7,
            heap_above_rim_m: 0.4,
            rated_volume_m3: 6.0,
            ..VesselConfig::default()
        },
        // Drivers stop within ±0.5 m and ±10° of the stand; the operator fills the first truck in
        // several heaps, the second in one, and levels the third's load.
        leave_delay_s: 8.0,
        park_offset_m: 0.5,
        park_yaw_deg: 10.0,
        load_patterns: vec![
            LoadPattern::Spread,
            LoadPattern::OneHeap,
            LoadPattern::Flattened,
        ],
        ..TruckFleetConfig::default()
    }
}

fn grading() -> SiteConfig {
    SiteConfig {
        name: "grading".into(),
        duration_s: 600.0,
        terrain: flat(100.0, 0.05),
        designs: vec![GradingDesignConfig::default()],
        excavators: vec![grading_machine(
            "excavator1",
            [0.0, 0.0],
            "pad1",
            [1.5, 5.5],
        )],
        ..SiteConfig::default()
    }
}

fn loading() -> SiteConfig {
    let hap = LidarModel::hap();
    SiteConfig {
        name: "loading".into(),
        // Three trucks, one per load pattern, each filled in seven passes and gone.
        duration_s: 640.0,
        terrain: TerrainConfig {
            extent_m: 120.0,
            ..TerrainConfig::default()
        },
        mound: Some(MoundConfig {
            center_m: [10.0, 0.0],
            radius_m: 4.5,
            height_m: 2.0,
        }),
        spheres: vec![
            sphere("S1", 5.0, -6.0),
            sphere("S2", 13.0, 5.0),
            sphere("S3", -5.0, 11.0),
            sphere("S4", 7.0, 12.0),
            // West of the excavator's swing, so every mast sees three or more.
            sphere("S5", -10.0, 0.0),
            sphere("S6", -12.0, 4.0),
            // In front of the stand's sparse Mid-360, off the line of S2, S5 and S6 it otherwise sees.
            sphere("S7", -9.0, 7.0),
            // Around the stand, for its high masts (each sees three or more).
            sphere("S8", -4.0, 13.5),
            sphere("S9", 8.0, 17.0),
            sphere("S10", -6.0, 3.0),
            // South of the swing, so mast_stand4 sees spheres on both sides of its view.
            sphere("S11", 4.0, -2.0),
        ],
        excavators: vec![loading_machine("excavator1", [0.0, 0.0], [7.2, 0.0])],
        masts: vec![
            mast("mast_pit1", [15.0, -7.0], [8.0, 0.0], hap, 2.0),
            mast("mast_pit2", [15.0, 7.0], [8.0, 0.0], hap, 2.0),
            mast(
                "mast_stand1",
                [-1.0, 17.0],
                [-1.0, 7.5],
                LidarModel::mid360(),
                2.0,
            ),
            stand_mast("mast_stand2", [-9.0, 12.0], VESSEL_CENTRE_M),
            stand_mast("mast_stand3", [3.0, 14.0], VESSEL_CENTRE_M),
            stand_mast("mast_stand4", [-8.0, 2.0], VESSEL_CENTRE_M),
        ],
        trucks: Some(fleet([1.0, 7.5])),
        workers: WorkersConfig {
            count: 1,
            area_center_m: [-6.0, 4.0],
            area_radius_m: 4.0,
            ..WorkersConfig::default()
        },
        ..SiteConfig::default()
    }
}

fn column_field_config(origin_m: [f64; 2]) -> ColumnFieldConfig {
    ColumnFieldConfig {
        origin_m,
        days_per_lift: 1.0,
        stagger_days: 0.25,
        ..ColumnFieldConfig::default()
    }
}

/// A column mast: an hourly survey of 0.3 s (three HAP frames, 135 600 points) at the 10 mm range noise
/// of \[Photogrammetry\]'s accuracy class.
fn survey_mast(id: &str, position_m: [f64; 2], target_m: [f64; 2]) -> MastConfig {
    let lidar = LidarModel {
        range_noise_m: 0.01,
        ..LidarModel::hap()
    };
    // 8 m up and pitched 20°, the 25° view spans 7.5°–32.5° below the horizon: the tops of 3.6 m columns
    // 30 m away (8°) are in it. From 6 m pitched 22° (9.5°–34.5°) they were not beyond 14 m, and the
    // tallest columns read their sides' highest visible row.
    MastConfig {
        frames_per_scan: 3,
        height_m: 8.0,
        pitch_down_deg: 20.0,
        ..mast(id, position_m, target_m, lidar, 3600.0)
    }
}

fn columns() -> SiteConfig {
    let center = [0.0, 0.0];
    SiteConfig {
        name: "columns".into(),
        duration_s: 6.0 * 86_400.0,
        terrain: flat(80.0, 0.25),
        spheres: vec![
            sphere("S1", -12.0, 0.0),
            sphere("S2", 12.0, 2.0),
            sphere("S3", 0.0, -11.0),
        ],
        masts: vec![
            survey_mast("mast_col1", [-16.0, -12.0], center),
            survey_mast("mast_col2", [16.0, -12.0], center),
            survey_mast("mast_col3", [0.0, 16.0], center),
        ],
        columns: Some(column_field_config([-9.0, -6.0])),
        workers: WorkersConfig {
            count: 3,
            area_center_m: center,
            area_radius_m: 10.0,
            ..WorkersConfig::default()
        },
        ..SiteConfig::default()
    }
}

fn site() -> SiteConfig {
    let hap = LidarModel::hap();
    let mut pad = GradingDesignConfig {
        center_m: [-15.0, -15.0],
        ..GradingDesignConfig::default()
    };
    pad.id = "pad1".into();
    SiteConfig {
        name: "site".into(),
        duration_s: 180.0,
        terrain: TerrainConfig {
            extent_m: 100.0,
            resolution_m: 0.1,
            ..TerrainConfig::default()
        },
        seconds_per_day: 120.0,
        mound: Some(MoundConfig {
            center_m: [25.0, -10.0],
            radius_m: 4.5,
            height_m: 2.0,
        }),
        spheres: vec![
            sphere("S1", 20.0, -16.0),
            sphere("S2", 28.0, -4.0),
            sphere("S3", 8.0, 2.0),
            sphere("S4", -22.0, -8.0),
        ],
        designs: vec![pad],
        excavators: vec![
            grading_machine("excavator1", [-20.0, -15.0], "pad1", [-18.5, -9.5]),
            loading_machine("excavator2", [15.0, -10.0], [22.2, -10.0]),
        ],
        masts: vec![
            mast("mast_pit1", [30.0, -17.0], [23.0, -10.0], hap, 2.0),
            mast(
                "mast_stand1",
                [16.0, 7.0],
                [16.0, -2.5],
                LidarModel::mid360(),
                2.0,
            ),
            mast("mast_col1", [-16.0, 12.0], [0.0, 21.0], hap, 60.0),
            mast("mast_col2", [16.0, 12.0], [0.0, 21.0], hap, 60.0),
        ],
        trucks: Some(fleet([16.0, -2.5])),
        columns: Some(column_field_config([-9.0, 15.0])),
        workers: WorkersConfig {
            count: 3,
            area_center_m: [0.0, 21.0],
            area_radius_m: 9.0,
            ..WorkersConfig::default()
        },
        ..SiteConfig::default()
    }
}
