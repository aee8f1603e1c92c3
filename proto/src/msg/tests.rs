//! Round trips of every message, and the version rule.
#![allow(clippy::unwrap_used)]

use super::*;
use crate::codec::CodecSpec;
use crate::{pb, ProtoError, WireMessage};
use nalgebra::{Translation3, UnitQuaternion};
use sitetwin_core::elevation::SiteRect;
use sitetwin_core::grid::{GridSpec, Tile, TileKey};
use sitetwin_core::{Iso3, PointCloud};

fn pose() -> Iso3 {
    Iso3::from_parts(
        Translation3::new(1.0, -2.0, 3.5),
        UnitQuaternion::from_euler_angles(0.1, 0.2, -0.3),
    )
}

fn round_trip<M: WireMessage>(m: &M) {
    let bytes = m.encode();
    // Compared as bytes: NaN cells (unobserved map cells) are not equal to themselves.
    assert_eq!(M::decode(&bytes).unwrap().encode(), bytes, "{}", M::NAME);
    // A later field 1 overrides the first: the same message claiming major version 2 must be rejected.
    let mut future = bytes.clone();
    future.extend([0x08, 0x02]);
    assert!(matches!(
        M::decode(&future),
        Err(ProtoError::UnsupportedVersion {
            found: 2,
            supported: 1,
            ..
        })
    ));
    assert!(matches!(
        M::decode(&[]),
        Err(ProtoError::UnsupportedVersion { found: 0, .. })
    ));
}

#[test]
fn every_message_round_trips_and_rejects_unknown_major_versions() {
    let cloud = PointCloud {
        xyz: vec![[1.0, 2.0, 3.0], [f32::NAN, 0.0, 0.0]],
        intensity: Some(vec![10.0, 20.0]),
    };
    let frame = CloudFrame::with_cloud(
        "s",
        "ex1",
        "lidar",
        7,
        1_000,
        &cloud,
        CodecSpec::default(),
        Some(pose()),
    )
    .unwrap();
    let decoded = CloudFrame::decode(&frame.encode()).unwrap();
    assert_eq!(decoded.points().unwrap().len(), 2);
    round_trip(&frame);
    round_trip(&MachinePose {
        site: "s".into(),
        source: "ex1".into(),
        stamp_ns: 5,
        site_from_machine: pose(),
        covariance: Some([0.5; 36]),
    });
    round_trip(&JointState {
        site: "s".into(),
        source: "ex1".into(),
        stamp_ns: 5,
        names: vec!["swing".into(), "boom".into()],
        positions_rad: vec![0.1, -0.4],
        velocities_rad_s: vec![],
        bucket_tip_site_m: None,
    });
    round_trip(&JointState {
        site: "s".into(),
        source: "ex1".into(),
        stamp_ns: 6,
        names: vec!["swing".into()],
        positions_rad: vec![0.1],
        velocities_rad_s: vec![0.0],
        bucket_tip_site_m: Some([10.5, -1.25, -0.4]),
    });
    round_trip(&SensorCalibration {
        site: "s".into(),
        source: "mast1".into(),
        sensor_frame_id: "lidar".into(),
        stamp_ns: 9,
        parent: CalibrationParent::Site,
        parent_from_sensor: pose(),
        covariance: None,
        method: "spheres".into(),
        residual_m: 0.004,
    });
    round_trip(&SensorCalibration {
        site: "s".into(),
        source: "ex1".into(),
        sensor_frame_id: "ex1/lidar".into(),
        stamp_ns: 10,
        parent: CalibrationParent::SiteCorrection,
        parent_from_sensor: pose(),
        covariance: None,
        method: "gicp".into(),
        residual_m: 0.1,
    });
    let mut tile = Tile::empty(16);
    tile.height_m[3] = 1.25;
    tile.count[3] = 4;
    tile.last_update_ns[3] = 77;
    tile.variance_m2[3] = 2.5e-5;
    tile.intensity[3] = 41.0;
    tile.last_source[3] = 1;
    tile.source_names = vec!["cab".into(), "mast1".into()];
    let spec = GridSpec {
        cell_size_m: 0.1,
        tile_cells: 4,
    };
    let map_tile = MapTile::from_tile("s", "elevation", TileKey { ix: -1, iy: 2 }, spec, &tile, 3);
    assert_eq!(map_tile.stamp_ns, 77);
    round_trip(&map_tile);
    // Schema 1.2 layers survive the wire, and last_source names its source.
    let decoded = MapTile::decode(&map_tile.encode()).unwrap();
    let f32_at = |name: &str| match decoded.layer(name) {
        Some(LayerData::F32(v)) => v[3],
        other => panic!("{name}: {other:?}"),
    };
    assert_eq!((f32_at("variance_m2"), f32_at("intensity")), (2.5e-5, 41.0));
    match decoded.layer("last_source") {
        Some(LayerData::U32(v)) => assert_eq!(decoded.source_names[v[3] as usize], "mast1"),
        other => panic!("last_source: {other:?}"),
    }
    round_trip(&GradingSample {
        site: "s".into(),
        design_id: "pad".into(),
        stamp_ns: 1,
        graded_area_m2: 2.0,
        design_area_m2: 8.0,
        tolerance_m: 0.1,
        productivity_m2_s: 0.02,
        machine: "ex1".into(),
        interval_s: 5.0,
        area_gained_m2: 0.12,
        area_lost_m2: 0.02,
        percent_complete: 25.0,
        cut_remaining_m3: 1.5,
        fill_remaining_m3: 0.25,
    });
    let grid = GradingStatusGrid {
        site: "s".into(),
        design_id: "pad".into(),
        stamp_ns: 5,
        origin_x_m: 4.05,
        origin_y_m: -1.95,
        cell_m: 0.1,
        cols: 3,
        rows: 2,
        status: vec![0, 1, 2, 3, 4, 3],
        error_mm: vec![0, 0, 150, -20, 0, 8],
        tolerance_m: 0.1,
    };
    round_trip(&grid);
    let short = GradingStatusGrid {
        status: vec![1; 5],
        ..grid.clone()
    };
    assert!(matches!(
        GradingStatusGrid::decode(&short.encode()),
        Err(ProtoError::InvalidField {
            field: "status",
            ..
        })
    ));
    round_trip(&LoadingEvent {
        site: "s".into(),
        truck_id: "t1".into(),
        machine: "ex1".into(),
        kind: LoadingEventKind::BucketDumped,
        stamp_ns: 1,
        excavation_point_m: Some([1.0, 2.0, 3.0]),
        loading_point_m: None,
        loaded_volume_m3: 1.2,
        completion: 0.2,
        site_from_truck: Some(Iso3::translation(1.0, 7.5, 0.0)),
        confidence: 0.9,
        passes: 2,
        cycle_s: 31.5,
    });
    round_trip(&ExcavationPoint {
        site: "s".into(),
        machine: "ex1".into(),
        stamp_ns: 3,
        point_m: [-8.0, 6.0, 1.4],
        observed_cells: 900,
        pit_cells: 1024,
    });
    round_trip(&LoadingPoint {
        site: "s".into(),
        truck_id: "t1".into(),
        stamp_ns: 4,
        point_m: [0.5, 7.4, 2.1],
    });
    let state = TruckState {
        site: "s".into(),
        truck_id: "t1".into(),
        stamp_ns: 5,
        phase: TruckPhase::Complete,
        site_from_truck: Iso3::translation(1.0, 7.5, 0.0),
        fitness: 0.8,
        vessel_corners_m: [
            [0.0, 0.0, 2.2],
            [1.0, 0.0, 2.2],
            [1.0, 1.0, 2.2],
            [0.0, 1.0, 2.2],
        ],
        arrived_ns: 1,
        passes: 6,
    };
    round_trip(&state);
    let mut three = pb::TruckState::from(&state);
    three.vessel_corners_m.pop();
    assert!(matches!(
        TruckState::decode(&prost::Message::encode_to_vec(&three)),
        Err(ProtoError::InvalidField {
            field: "vessel_corners_m",
            ..
        })
    ));
    round_trip(&TruckTag {
        site: "s".into(),
        reader: "gate".into(),
        stamp_ns: 9,
        truck_id: "T-17".into(),
    });
    let bad = pb::TruckTag {
        truck_id: "a/b".into(),
        ..pb::TruckTag::from(&TruckTag {
            site: "s".into(),
            reader: "gate".into(),
            stamp_ns: 9,
            truck_id: "x".into(),
        })
    };
    assert!(matches!(
        TruckTag::decode(&prost::Message::encode_to_vec(&bad)),
        Err(ProtoError::InvalidField {
            field: "truck_id",
            ..
        })
    ));
    round_trip(&LoadVolume {
        site: "s".into(),
        truck_id: "t1".into(),
        stamp_ns: 6,
        loaded_volume_m3: 4.2,
        capacity_m3: 4.5,
        completion: 4.2 / 4.5,
        complete: false,
        observed_share: 0.93,
        unfilled_share: 0.0,
        confidence: 0.93,
    });
    round_trip(&ColumnProgress {
        site: "s".into(),
        column_id: "C1".into(),
        stamp_ns: 1,
        height_m: 2.0,
        design_height_m: 4.0,
        planned_height_m: 3.0,
        completion: 0.5,
        delay_days: 1.5,
        global_id: "2O2Fr$t4X7Zf8NOew3FLOH".into(),
        volume_m3: 0.72,
        planned_percent: 75.0,
        status: ColumnStatus::Behind,
        points_in_shell: 812,
    });
    round_trip(&Notification {
        site: "s".into(),
        stamp_ns: 1,
        severity: Severity::Warning,
        kind: "column_behind_schedule".into(),
        subject: "C1".into(),
        message: "C1 is 1.5 days behind".into(),
    });
    round_trip(&Health {
        site: "s".into(),
        service: "hub".into(),
        instance: "hub".into(),
        stamp_ns: 1,
        state: ServiceState::Running,
        sources: vec![SourceStats {
            source: "ex1".into(),
            stage: "hub".into(),
            frames: 3,
            ..Default::default()
        }],
        data_stamp_ns: 2,
        gauges: [("cells".to_string(), 12.0)].into_iter().collect(),
    });
}

#[test]
fn malformed_fields_are_typed_errors() {
    let bad_pose = MachinePose {
        site: "s".into(),
        source: "x".into(),
        stamp_ns: 0,
        site_from_machine: pose(),
        covariance: None,
    };
    let mut bytes = bad_pose.encode();
    // Append a covariance of 2 values (field 7, packed doubles): must be rejected, not truncated.
    bytes.extend([0x3a, 16]);
    bytes.extend(1.0f64.to_le_bytes());
    bytes.extend(2.0f64.to_le_bytes());
    assert!(matches!(
        MachinePose::decode(&bytes),
        Err(ProtoError::InvalidField {
            field: "covariance",
            ..
        })
    ));
    assert!(matches!(
        CloudFrame::decode(&[0x08, 0x01]),
        Err(ProtoError::MissingField { field: "codec", .. })
    ));
    assert!(matches!(
        Health::decode(&[0xff, 0xff, 0xff]),
        Err(ProtoError::Decode { .. })
    ));
}

const RECT: SiteRect = SiteRect {
    min_x_m: -1.5,
    min_y_m: 2.0,
    max_x_m: 4.25,
    max_y_m: 9.0,
};

#[test]
fn map_queries_and_replies_round_trip_with_their_layers_and_tiles() {
    let query = MapQuery {
        bbox: RECT,
        layers: vec![MapLayer::Elevation, MapLayer::LastUpdate],
        resolution_m: 0.2,
    };
    round_trip(&query);
    assert_eq!(MapQuery::decode(&query.encode()).unwrap(), query);
    let mut tile = Tile::empty(16);
    tile.height_m[5] = 0.75;
    tile.count[5] = 2;
    let spec = GridSpec {
        cell_size_m: 0.2,
        tile_cells: 4,
    };
    let mut map_tile =
        MapTile::from_tile("s", "elevation", TileKey { ix: 0, iy: 3 }, spec, &tile, 0);
    map_tile.retain_layers(&query.layers);
    let names: Vec<&str> = map_tile.layers.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["height_m", "last_update_ns"]);
    let reply = MapQueryReply {
        site: "s".into(),
        bbox: RECT,
        resolution_m: 0.2,
        data_stamp_ns: 9,
        tiles: vec![map_tile],
    };
    round_trip(&reply);
    let decoded = MapQueryReply::decode(&reply.encode()).unwrap();
    assert_eq!((decoded.bbox, decoded.tiles.len()), (RECT, 1));
    match decoded.tiles[0].layer("height_m") {
        Some(LayerData::F32(v)) => assert_eq!(v[5], 0.75),
        other => panic!("height_m: {other:?}"),
    }
    // Empty layer list: every layer; query and tile names both parse.
    let mut all = MapTile::from_tile("s", "elevation", TileKey { ix: 0, iy: 0 }, spec, &tile, 0);
    all.retain_layers(&[]);
    assert_eq!(all.layers.len(), MapLayer::ALL.len());
    for layer in MapLayer::ALL {
        assert_eq!(MapLayer::parse(layer.query_name()), Some(layer));
        assert_eq!(MapLayer::parse(layer.tile_name()), Some(layer));
        assert!(all.layer(layer.tile_name()).is_some(), "{layer:?}");
    }
}

#[test]
fn a_query_without_a_bbox_or_with_an_unknown_layer_is_a_typed_error() {
    // Only the version fields: no bbox.
    assert!(matches!(
        MapQuery::decode(&[0x08, 0x01, 0x10, 0x03]),
        Err(ProtoError::MissingField { field: "bbox", .. })
    ));
    let mut bytes = MapQuery {
        bbox: RECT,
        layers: vec![],
        resolution_m: 0.0,
    }
    .encode();
    // Field 4 (layers), a string "colour".
    bytes.extend([0x22, 6]);
    bytes.extend(b"colour");
    match MapQuery::decode(&bytes) {
        Err(
            e @ ProtoError::InvalidField {
                field: "layers", ..
            },
        ) => {
            assert!(e.to_string().contains("\"colour\""), "{e}")
        }
        other => panic!("{other:?}"),
    }
}
